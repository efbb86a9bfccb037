"""The console of an onboard run in a real browser (Playwright driving Debian's chromium), as a
person sees it (issue 18): each robot's own sighting and decisions in a table, its camera as a
thumbnail, and the robot that falls behind the swarm highlighted red.

The run (`tests.console.onboard_console_run`): testbed3 with four robots, onboard perception,
real time; robot 3's radio fails at 3 s (after the swarm decided Peace and Palm): the other
three go on deciding (more than two thirds of four), robot 3 applies nothing more. The
screenshot is saved as runs/console-onboard.png.
"""

import re

import pytest

from tests.console.test_browser import CHROMIUM, ROOT, Console, browser_or_skip

pytestmark = pytest.mark.slow  # a real-time run in its own process, a browser

CUT, AT = 3, 3.0


ODD = "[...document.querySelectorAll('#seen tr.odd')].map(r => Number(r.dataset.robot))"
ROWS = "[...document.querySelectorAll('#seen tbody tr')].map(r => [...r.cells].map(c => c.textContent))"


@pytest.mark.xdist_group("onboard-deployments")  # real time, every robot its own camera and eyes: one at a time
def test_the_operator_sees_what_each_robot_saw_and_decided_and_which_one_fell_behind():
    browser_or_skip()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"], timeout=60_000)
        run = Console("--cut", str(CUT), "--at", str(AT), command=("tests.console.onboard_console_run",))
        try:
            page = browser.new_page(viewport={"width": 1500, "height": 1000})
            page.goto(run.url(timeout_s=90.0), timeout=30_000)
            page.wait_for_function("document.getElementById('perception').textContent.startsWith('perception: onboard')",
                                   timeout=60_000)
            page.wait_for_function("document.querySelectorAll('#seen tbody tr').length === 4", timeout=30_000)
            # every robot's camera as a thumbnail (four robots: at most THUMBNAILS), frames coming
            page.wait_for_function("document.querySelectorAll('#cameras figure').length === 4"
                                   " && document.querySelectorAll('#cameras figure img').length >= 1", timeout=30_000)
            assert page.locator("#operator-eyes").is_hidden()  # nobody recognises for the swarm
            # the swarm decides past robot 3's last command (Palm, #1); robot 3 stays behind and stands out
            page.wait_for_function(f"{ODD}.length > 0", timeout=60_000)
            assert page.evaluate(ODD) == [CUT]
            assert "odd" in page.locator(f"#cameras figure[data-robot='{CUT}']").get_attribute("class")
            assert page.locator(f"#cameras figure.odd").count() == 1
            rows = {int(r[0]): r for r in page.evaluate(ROWS)}
            assert rows[CUT][3].startswith("2 of ")  # it applied Peace and Palm, of more
            assert re.match(r"\d+ s behind|.*\(\d+\.\d s behind\)", rows[CUT][3])
            for robot in (0, 1, 2):  # the others: readable gestures, one count, one digest
                assert rows[robot][1] in ("C", "Fist", "L", "Ok", "Palm", "Peace"), rows[robot]
                assert int(rows[robot][3]) >= 3 and rows[robot][5] == rows[0][5] != rows[CUT][5]
            assert rows[robot][4].split()[0] in ("C", "Fist", "L", "Ok", "Palm", "Peace")
            assert f"robot {CUT}: lags" in page.locator("#sequences").text_content()
            (ROOT / "runs").mkdir(exist_ok=True)
            page.screenshot(path=str(ROOT / "runs" / "console-onboard.png"), full_page=True)
            # frames are thinned: at most camera_hz (3) per robot and second reach the page, of 15 heard
            shown, first, now = page.evaluate("[Number(document.body.dataset.cameraFrames), Number(document.body.dataset.cameraFirst),"
                                              " Date.now()]")
            heard = page.evaluate("fetch('/api/state').then(r => r.json()).then(s => s.console.camera_frames_heard)")
            assert shown <= 3 * 4 * ((now - first) / 1000 + 1.0), (shown, now - first)
            assert heard >= 3 * shown, (heard, shown)  # (the cameras run at 15 frames/s: most never leave the console)
        finally:
            browser.close()
            run.stop()
