"""The secure hub's zenoh router, as a child process of `hsi.security.hub.SecureHub`.

    python -m hsi.security.router      # one line of JSON (the router's config) on stdin

zenoh 1.10 reports access-control decisions only in its TRACE log, which the Rust side writes
to file descriptor 1. This process points that descriptor at a pipe that a thread of its own
reads and counts (`DenialCounter`: the parsing costs this process, not the hub's owner); on
what was its stdout it writes ``READY <zid>`` (or ``FAILED <reason>``), then ``DENIALS <json>``
whenever the counts changed, at most every `REPORT_EVERY_S`. Its bounded-rate log of denials
goes to stderr. It runs until its stdin closes (the parent closed it, or died).
"""

from __future__ import annotations

import json
import logging
import os
import sys
import threading
import time

TRACE = "error,zenoh::net::routing::interceptor::access_control=trace"
REPORT_EVERY_S = 0.2


def _count(fd: int, counter, log: logging.Logger) -> None:  # a thread: zenoh's log, line by line
    with os.fdopen(fd, "rb", buffering=1 << 16) as stream:
        for raw in stream:
            try:
                counter.feed(raw)
            except Exception as e:  # a line misread must never stop the counting
                log.debug("unparsed router line (%s): %r", e, raw[:200])
            if b" ERROR " in raw or b" WARN " in raw:
                log.warning("router: %s", raw.decode("utf-8", "replace").strip())


def _report(out, counter, stop: threading.Event) -> None:  # a thread: the counts, when they change
    sent = 0
    while not stop.wait(REPORT_EVERY_S):
        if counter.total != sent:
            sent = counter.total
            out.write("DENIALS " + json.dumps(counter.snapshot()) + "\n")
            out.flush()


def main() -> int:
    import zenoh

    from hsi.security.hub import DenialCounter

    logging.basicConfig(stream=sys.stderr, level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    log = logging.getLogger("hsi.hub")
    out = os.fdopen(os.dup(1), "w", buffering=1)  # our own lines, on what was stdout
    r, w = os.pipe()
    os.dup2(w, 1)  # from now on fd 1 (zenoh's log, and any stray print) goes to the counter
    os.close(w)
    sys.stdout = sys.stderr
    counter, stop = DenialCounter(), threading.Event()
    threading.Thread(target=_count, args=(r, counter, log), name="acl-log", daemon=True).start()
    os.environ.setdefault("RUST_LOG", TRACE)
    zenoh.init_log_from_env_or("error")
    try:
        conf = zenoh.Config.from_json5(sys.stdin.readline())
        session = zenoh.open(conf)
    except Exception as e:  # zenoh's ZError: its message is readable
        out.write(f"FAILED {str(e).splitlines()[0] if str(e) else type(e).__name__}\n")
        return 2
    out.write(f"READY {session.info.zid()}\n")
    reporter = threading.Thread(target=_report, args=(out, counter, stop), name="acl-report", daemon=True)
    reporter.start()
    try:
        while sys.stdin.readline():  # the parent never writes more: EOF is the signal to stop
            pass
    except KeyboardInterrupt:
        pass
    finally:
        session.close()
        stop.set()
        reporter.join(1.0)
        time.sleep(0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
