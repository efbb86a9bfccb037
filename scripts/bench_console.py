"""Benchmark the operator's console: what it costs the loop it watches, and what reaches the page.

    python scripts/bench_console.py [--repeats 5] [--field-robots 100] [--json runs/bench_console.json]

1. Overhead: testbed3 on the fast simulated clock (zenoh transport, rendered hand through the
   CNN: what `hsi run` does), wall time, median of ``--repeats``, three ways: no console; the
   console with no browser; the console with a real browser (Debian's chromium through
   Playwright) attached. The page stays open across runs and reconnects within 250 ms of each
   run's console coming up (the share of the run it was attached is reported).
2. Delivery: testbed3 in real time (`hsi run --console`), the browser attached throughout:
   frames and state snapshots per second that reached the page, and the latency from each
   gesture event (its stamp, Unix time) to the page first showing it (the page's Date.now()).
3. Recording size: run.mcap bytes per simulated minute, testbed3 and the field with N robots.

Prints a table and writes JSON. Needs chromium (apt-get install -y chromium) for 1c and 2.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from hsi.config import TransportConfig, load_world
from hsi.console.server import Console, ConsoleOptions, run_console
from hsi.nodes.run import RunOptions, run
from hsi.transport.zenoh_bus import free_port
from hsi.vision.eyes import make_eyes

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"


def options(world, *, realtime: bool = False, components=(), out: Path | None = None, eyes: str = "render") -> RunOptions:
    return RunOptions(world=world, transport=TransportConfig(kind="zenoh"), realtime=realtime,
                      eyes=lambda: make_eyes(eyes, fps=world.operator.fps), components=components, out=out, video=False)


class Watched:
    """A console component that remembers when its first browser connected."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.up_at: float | None = None
        self.browser_at: float | None = None
        self.console: Console | None = None

    async def __call__(self, bus, keys, clock) -> None:
        self.console = Console(ConsoleOptions(port=self.port), keys)

        async def watch() -> None:
            while not self.console.clients:
                await asyncio.sleep(0.005)
            self.browser_at = time.perf_counter()

        watcher = asyncio.create_task(watch())
        try:
            await run_console(bus, keys, clock, self.console, announce=lambda _url: setattr(self, "up_at", time.perf_counter()))
        finally:
            watcher.cancel()


async def timed(opts: RunOptions) -> tuple[float, dict]:
    t, cpu = time.perf_counter(), time.process_time()
    s = await run(opts)
    s["cpu_s"] = time.process_time() - cpu  # this process, all its threads (zenoh's too); not the browser's
    return time.perf_counter() - t, s


CONDITIONS = ("no console", "console, no browser", "console + chromium")


async def overhead(repeats: int, page) -> list[dict]:
    """The three conditions interleaved (A B C A B C ...), so that a change in the machine's load
    (it is shared) falls on all three alike."""
    world = load_world("testbed3")
    walls = {c: [] for c in CONDITIONS}
    cpus = {c: [] for c in CONDITIONS}
    attached = []
    for _ in range(repeats):
        for label in CONDITIONS:
            if label == "no console":
                wall, s = await timed(options(world))
            else:
                w = Watched(free_port() if label == "console, no browser" else overhead.port)
                start = time.perf_counter()
                wall, s = await timed(options(world, components=(w,)))
                if label == "console + chromium":
                    attached.append(0.0 if w.browser_at is None else (start + wall - w.browser_at) / wall)
            assert s["success"], s
            walls[label].append(wall)
            cpus[label].append(s["cpu_s"])
    return [{"condition": c, "wall_s_median": round(statistics.median(walls[c]), 3), "wall_s": [round(w, 3) for w in walls[c]],
             "cpu_s_median": round(statistics.median(cpus[c]), 3), "sim_time_s": s["sim_time_s"],
             "browser_attached_share": round(statistics.median(attached), 3) if c == "console + chromium" else None}
            for c in CONDITIONS]


async def delivery(page, port: int) -> dict:
    world = load_world("testbed3")
    w = Watched(port)
    count = "({f: Number(document.body.dataset.frames||0), s: Number(document.body.dataset.states||0)})"
    run_task = asyncio.create_task(run(options(world, realtime=True, components=(w,))))
    while w.up_at is None and not run_task.done():
        await asyncio.sleep(0.01)
    await page.reload()  # a fresh page: counters and first-shown times from this run only
    while w.browser_at is None and not run_task.done():
        await asyncio.sleep(0.01)
    attached_unix = time.time()
    t0 = time.perf_counter()
    c0 = await page.evaluate(count)
    last = (t0, c0)
    while not run_task.done():  # sample while this run's console is up
        await asyncio.sleep(0.5)
        last = (time.perf_counter(), await page.evaluate(count))
    summary = await run_task
    elapsed, c1 = last[0] - t0, last[1]
    shown = await page.evaluate("window.hsiFirstShown")
    lat = sorted(v["shown"] / 1000 - v["t"] for k, v in shown.items() if v["t"] > attached_unix and k.startswith("scripted"))
    return {
        "sim_time_s": summary["sim_time_s"], "attached_s": round(elapsed, 2),
        "frames_per_s": round((c1["f"] - c0["f"]) / elapsed, 2), "states_per_s": round((c1["s"] - c0["s"]) / elapsed, 2),
        "gesture_to_page_ms": {"n": len(lat), "median": round(1000 * statistics.median(lat), 1) if lat else None,
                               "max": round(1000 * max(lat), 1) if lat else None},
    }


async def recording_sizes(field_robots: int) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, world in [("testbed3", load_world("testbed3")),
                            (f"field N={field_robots}", load_world("field", robots=field_robots).model_copy(update={"time_limit_s": 30.0}))]:
            out = Path(tmp) / name.replace(" ", "_")
            s = await run(RunOptions(world=world, transport=TransportConfig(kind="memory"), out=out, video=False,
                                     eyes=lambda: make_eyes("label")))
            size = (out / "run.mcap").stat().st_size
            rows.append({"world": name, "robots": world.swarm.count, "sim_time_s": s["sim_time_s"], "mcap_bytes": size,
                         "mb_per_sim_minute": round(size / 1e6 / (s["sim_time_s"] / 60), 3)})
    return rows


async def main_async(args) -> dict:
    from playwright.async_api import async_playwright

    result: dict = {"machine": platform.node(), "python": platform.python_version(), "repeats": args.repeats}
    async with async_playwright() as p:
        browser = await p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = await browser.new_page(viewport={"width": 1500, "height": 860})
        overhead.port = free_port()
        # a first run to open the page; it stays open and reconnects to every later run's console
        w = Watched(overhead.port)
        first = asyncio.create_task(run(options(load_world("testbed3"), components=(w,))))
        while w.up_at is None:
            await asyncio.sleep(0.01)
        await page.goto(f"http://127.0.0.1:{overhead.port}/")
        await first
        result["overhead"] = await overhead(args.repeats, page)
        result["delivery"] = await delivery(page, overhead.port)
        await browser.close()
    result["recording"] = await recording_sizes(args.field_robots)
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--field-robots", type=int, default=100)
    ap.add_argument("--json", type=Path, default=Path("runs/bench_console.json"))
    args = ap.parse_args()
    r = asyncio.run(main_async(args))
    base = r["overhead"][0]["wall_s_median"]
    cpu0 = r["overhead"][0]["cpu_s_median"]
    print(f"{'testbed3, fast clock':<22} {'wall s (median)':>16} {'overhead':>9} {'CPU s, hsi process':>19} {'overhead':>9} {'browser attached':>17}")
    for row in r["overhead"]:
        share = "" if row["browser_attached_share"] is None else f"{100 * row['browser_attached_share']:.0f}% of run"
        print(f"{row['condition']:<22} {row['wall_s_median']:>16.3f} {100 * (row['wall_s_median'] / base - 1):>8.1f}% "
              f"{row['cpu_s_median']:>19.3f} {100 * (row['cpu_s_median'] / cpu0 - 1):>8.1f}% {share:>17}")
    d = r["delivery"]
    print(f"\nreal time, browser attached {d['attached_s']} s: {d['frames_per_s']} frames/s, {d['states_per_s']} states/s; "
          f"gesture -> page {d['gesture_to_page_ms']['median']} ms median, {d['gesture_to_page_ms']['max']} ms max "
          f"({d['gesture_to_page_ms']['n']} gestures)")
    print(f"\n{'recording':<16} {'robots':>6} {'sim s':>7} {'run.mcap':>10} {'MB / sim minute':>16}")
    for row in r["recording"]:
        print(f"{row['world']:<16} {row['robots']:>6} {row['sim_time_s']:>7.1f} {row['mcap_bytes'] / 1e6:>8.2f} MB {row['mb_per_sim_minute']:>16.3f}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(r, indent=2) + "\n")
    print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
