"""The operator sees what the landmark eyes saw, in a real browser (Playwright driving Debian's
chromium): ``hsi operator --source video:FILE --recognizer landmarks --console`` on a colour video
of real photos; the camera tile draws the 21 landmarks and the hand's box over the frame, and
says why a frame gave no command (the lens covered: no hand; a hand shape outside the
vocabulary). The screenshot is saved as runs/console-landmarks.png."""

import numpy as np
import pytest

from hsi.transport.zenoh_bus import free_port
from hsi.vision.training.color_video import SetPhotos, write_color_video
from hsi.vision.training.landmark_data import find_rgb_hands
from hsi.vision.training.webcam import UNKNOWN
from tests.console.test_browser import CHROMIUM, ROOT, Console, browser_or_skip
from tests.processes import hsi_processes

pytestmark = pytest.mark.slow  # processes, a whole video through the models, a browser

SCRIPT = [("None", 2.5), ("Palm", 2.0), (UNKNOWN, 2.0), ("None", 2.0), ("Peace", 2.0), ("L", 2.0), (UNKNOWN, 2.0),
          ("Fist", 2.0), ("None", 1.5)]
REASON = "document.getElementById('eyes-reason')"
HAND = "document.getElementById('frame-hand')"


def test_the_camera_tile_draws_the_hand_and_says_why_no_command(tmp_path):
    browser_or_skip()
    from playwright.sync_api import sync_playwright

    clip = tmp_path / "room.mp4"
    write_color_video(SetPhotos.of(find_rgb_hands() / "hands4all"), SCRIPT, np.random.default_rng(2), clip)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with sync_playwright() as p, hsi_processes() as start:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"], timeout=60_000)
        start("hub", "--listen", endpoint)
        run = Console("--source", f"video:{clip}", "--recognizer", "landmarks", "--connect", endpoint, "--console",
                      "--console-listen", "127.0.0.1:0", command=("hsi", "operator"))
        try:
            page = browser.new_page(viewport={"width": 1500, "height": 1000})
            page.goto(run.url(timeout_s=90.0), timeout=30_000)
            # the lens covered: no hand, no skeleton
            page.wait_for_function(f"{REASON}.dataset.reason === 'no_hand' && {HAND}.hidden", timeout=90_000)
            assert page.locator("#eyes-reason").text_content() == "no command: no hand in view"
            # a gesture: its 21 landmarks and the box drawn over the frame, and the frame says what it shows
            page.wait_for_function(f"{REASON}.dataset.reason === 'command' && {HAND}.dataset.points === '21'"
                                   " && !document.getElementById('frame').hidden", timeout=90_000)
            assert page.locator("#eyes-reason").text_content().startswith("this frame shows ")
            assert "landmarks" in page.locator("#frame-box").get_attribute("class")
            assert page.locator("#probs .bar").count() == 7
            canvas = page.evaluate(f"[{HAND}.width, {HAND}.height, document.getElementById('frame').clientWidth,"
                                   " document.getElementById('frame').clientHeight]")
            assert canvas[:2] == canvas[2:] and canvas[0] > 0  # the overlay lies exactly over the frame
            (ROOT / "runs").mkdir(exist_ok=True)
            page.screenshot(path=str(ROOT / "runs" / "console-landmarks.png"), full_page=True)
            page.locator("#operator-eyes").screenshot(path=str(ROOT / "runs" / "console-landmarks-tile.png"))
            # a hand shape outside the vocabulary (the video shows two): said so, no command
            page.wait_for_function("window.hsiReasons.includes('unknown_shape')", timeout=90_000)
            assert {"no_hand", "command", "unknown_shape"} <= set(page.evaluate("window.hsiReasons"))
        finally:
            browser.close()
            run.stop()
