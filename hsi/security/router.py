"""The secure hub's zenoh router, as a child process of `hsi.security.hub.SecureHub`.

    python -m hsi.security.router      # one line of JSON (the router's config) on stdin

zenoh 1.10 reports access-control decisions only in its TRACE log, which the Rust side writes
to this process's stdout; the parent reads and counts them. This process opens the router,
prints ``READY <zid>`` (or ``FAILED <reason>``) on stdout, and runs until its stdin closes (the
parent closed it, or died).
"""

from __future__ import annotations

import os
import sys

TRACE = "error,zenoh::net::routing::interceptor::access_control=trace"


def main() -> int:
    import zenoh

    os.environ.setdefault("RUST_LOG", TRACE)
    zenoh.init_log_from_env_or("error")
    try:
        conf = zenoh.Config.from_json5(sys.stdin.readline())
        session = zenoh.open(conf)
    except Exception as e:  # zenoh's ZError: its message is readable
        print(f"FAILED {str(e).splitlines()[0] if str(e) else type(e).__name__}", flush=True)
        return 2
    print(f"READY {session.info.zid()}", flush=True)
    try:
        while sys.stdin.readline():  # the parent never writes more: EOF is the signal to stop
            pass
    except KeyboardInterrupt:
        pass
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
