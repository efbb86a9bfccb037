"""The console in a real browser (Playwright driving Debian's chromium): a person's view.

Starts ``hsi run --console`` (real time, rendered hand through the CNN, over zenoh), opens the
page, waits for three robots on the map and for the modes to change after the plan's Palm (from
the page's own log of what it rendered, so a slow poll cannot miss it),
presses the emergency stop and checks that every robot reports ``stopped``. The screenshot is
saved as runs/console.png. `make test` installs chromium where it can (root and apt, as in CI);
elsewhere this test is skipped with the reason, except under CI, where a missing browser fails.
"""

import os
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # separate processes, whole runs: `pytest -m "not slow"` leaves them out

ROOT = Path(__file__).parents[2]
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"


def browser_or_skip():
    missing = []
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        missing.append("the playwright package (pip install -e '.[test]')")
    if not os.access(CHROMIUM, os.X_OK):
        missing.append("chromium (apt-get install -y chromium; `make test` does it as root)")
    if missing:
        reason = "console browser test needs " + " and ".join(missing)
        if os.environ.get("CI"):
            pytest.fail(reason + " (CI must run this test)")
        pytest.skip(reason)


class Console:
    """``hsi run --console`` (or ``python -m <command>`` with a console) in a subprocess; its URL
    read from stdout (bounded)."""

    def __init__(self, *args: str, command: tuple[str, ...] = ("hsi", "run")) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", *command, *args], cwd=ROOT, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self.reader = threading.Thread(target=lambda: self.lines.extend(self.proc.stdout), daemon=True)
        self.reader.start()

    def url(self, timeout_s: float = 60.0) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if m := re.match(r"console: (http://127\.0\.0\.1:\d+/)", line):
                    return m.group(1)
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError("no console URL; output:\n" + "".join(self.lines))

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)


MODES = "Array.from(document.querySelectorAll('#robots tr[data-robot]')).map(r => r.dataset.mode)"


SEEN = "window.hsiSeen"  # every distinct (modes, plan's Palm shown) the page rendered, in order
PLAN = "0:Peace;0.45:Palm,Fist,C,Peace;1.3:Palm,Fist,L,Peace"  # testbed3's, its first Palm a little later


def test_the_operator_sees_the_swarm_and_stops_it():
    browser_or_skip()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        # the browser first (seconds on a loaded machine), then the run, so the page sees it from its start
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"], timeout=60_000)
        run = Console("--console", "--console-listen", "127.0.0.1:0", "--eyes", "render", "--no-out", "--plan", PLAN)
        try:
            page = browser.new_page(viewport={"width": 1500, "height": 860})
            page.goto(run.url(), timeout=30_000)
            page.wait_for_function("document.getElementById('map').dataset.robots === '3'", timeout=30_000)
            # the plan's Palm: the modes change (stopped, then armed by Fist)
            page.wait_for_function(f"{SEEN}.some(e => e.palm && e.modes.length === 3"
                                   " && e.modes.some(m => m === 'stopped' || m === 'armed'))", timeout=60_000)
            seen = page.evaluate(SEEN)
            first_palm = next(i for i, e in enumerate(seen) if e["palm"])
            assert any(e["modes"] == ["moving"] * 3 for e in seen[:first_palm]), seen  # moving before it
            # the chain ends with Peace: moving again, then the emergency stop
            page.wait_for_function(f"{MODES}.every(m => m === 'moving')", timeout=30_000)
            page.click("#stop")
            page.wait_for_function(f"{MODES}.every(m => m === 'stopped')", timeout=10_000)
            last = page.locator("#gestures .chip").last
            assert last.text_content() == "estop" and "console" in last.get_attribute("class")  # the override, no gesture
            page.wait_for_function("Number(document.body.dataset.frames || 0) > 0", timeout=10_000)
            assert page.locator("#probs .bar").count() == 7  # the CNN's seven classes
            # central perception looks as it did before onboard perception came: only a label says so
            assert page.locator("#perception").text_content() == "perception: central"
            assert page.locator("#perception-panel").is_hidden() and page.locator("#cameras-panel").is_hidden()
            assert page.locator("#operator-eyes").is_visible()
            # issue 19: the run's grammar (the paper's), its rules, every robot running it
            from hsi.config import load_grammar

            paper = load_grammar()
            assert f"digest {paper.digest}" in page.locator("#grammar-id").text_content()
            assert page.locator("#grammar-rules tbody tr").count() == len(paper.rules)
            assert page.locator("#grammar-note").text_content() == "every robot runs this grammar"
            (ROOT / "runs").mkdir(exist_ok=True)
            page.screenshot(path=str(ROOT / "runs" / "console.png"), full_page=True)
        finally:
            browser.close()
            run.stop()


def test_run_with_the_console_still_ends_with_the_run():
    """--fast: the simulated clock; the process exits when the run ends, after printing the URL."""
    p = subprocess.run([sys.executable, "-m", "hsi", "run", "--console", "--console-listen", "127.0.0.1:0", "--fast",
                        "--eyes", "label", "--no-out", "--json"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0].startswith("console: http://127.0.0.1:")
    assert '"success": true' in lines[-1]
