"""The dashboard in a real browser: headless Chromium (Debian's chromium and chromium-driver)
opens the printed URL (its token becomes a cookie, the address bar loses it), loads the page
of a paced simulated session under its Content-Security-Policy, sees the view move, types a
command and sees the state change; it saves a screenshot to $EVA_SCREENSHOT (or the test's
tmp folder)."""

from __future__ import annotations

import os
import shutil
import tempfile
import threading
import time
from pathlib import Path

import pytest

from app.dashboard import Dashboard
from app.status import StatusBoard

webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed (pip)")
from selenium.common.exceptions import StaleElementReferenceException  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402
from test_dashboard import simulated_session  # noqa: E402

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(
    not (CHROMIUM and CHROMEDRIVER),
    reason="needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)",
)


@pytest.fixture
def browser():
    profile = tempfile.mkdtemp(prefix="eva-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in [
        "--headless",
        "--no-sandbox",  # runs as root in CI
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
        "--window-size=1400,1300",  # tall enough for view, chart and transcript at once
        f"--user-data-dir={profile}",
    ]:
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})  # CSP reports go there
    driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def test_browser_sees_the_view_move_and_the_state_follow_a_typed_command(browser, tmp_path):
    import cv2

    from facedb import FaceDB
    from facedb.store import StoredFace
    from hardware.sim.scenarios import astronaut_face

    data = tmp_path / "data"
    crop = cv2.resize(cv2.cvtColor(astronaut_face(), cv2.COLOR_BGR2GRAY), (100, 100))
    with FaceDB(data) as db:
        db.add("Ada", [StoredFace(crop, source="test")])  # enrolled before Eva starts
    board = StatusBoard()
    with simulated_session(board, data=data), Dashboard(board, port=0) as dash:
        browser.get(dash.url)
        assert browser.current_url == f"http://127.0.0.1:{dash.port}/"  # the token left
        wait = WebDriverWait(browser, 15)
        wait.until(lambda d: d.find_element(By.ID, "state").text == "main")
        view = browser.find_element(By.ID, "view")
        wait.until(lambda d: view.get_property("naturalWidth") == 640)
        first = view.screenshot_as_png
        time.sleep(0.5)
        assert view.screenshot_as_png != first, "the camera view did not change"

        box = browser.find_element(By.ID, "command")
        box.send_keys("follow me")
        browser.find_element(By.CSS_SELECTOR, "#command-form button").click()
        wait.until(lambda d: d.find_element(By.ID, "state").text == "follow_face")
        wait.until(lambda d: "follow me" in d.find_element(By.ID, "heard").text)
        assert "follow" in browser.find_element(By.ID, "heard").text
        chart = browser.find_element(By.ID, "chart")
        wait.until(lambda d: "state=follow_face" in chart.get_attribute("src"))
        wait.until(lambda d: chart.get_property("naturalWidth") > 0)
        assert browser.find_element(By.ID, "people").text == "Ada"
        thumb = browser.find_element(By.CSS_SELECTOR, "#people img")
        wait.until(lambda d: thumb.get_property("naturalWidth") == 96)
        log = [entry["message"] for entry in browser.get_log("browser")]
        refused = [m for m in log if "Content Security Policy" in m or "status of 401" in m]
        assert refused == [], "the page's policy or token refused its own requests"
        time.sleep(1.0)  # let the head turn to the face for the picture

        path = Path(os.environ.get("EVA_SCREENSHOT") or tmp_path / "dashboard.png")
        path.parent.mkdir(parents=True, exist_ok=True)
        assert browser.save_screenshot(str(path))
        assert path.stat().st_size > 10_000


def test_browser_sees_the_object_highlighted_and_named_at_what_is_this(
    browser, data_dir_with_models
):
    """The demo's room and table, paced, from "look down" on: at "what is this" the page
    names the object and the view shows its amber highlight. The screenshot is kept in
    $EVA_ARTEFACTS (default: test-artefacts/ in the project) for a person to look at."""
    import cv2
    import numpy as np

    from app.config import Config, set_value
    from app.devices import build, session_language
    from app.schedule import CommandSchedule
    from app.session import SimulatedSession
    from speech.command_file import TimedCommand

    config = Config()
    set_value(config, "sim.scenario", "walk")  # the demo's world
    set_value(config, "speaker.kind", "transcript")
    built = build(config, simulated=True, data=data_dir_with_models)
    script = [(0.5, "look down"), (2.0, "what is this")]
    board = StatusBoard()
    session = SimulatedSession(
        built.robot,
        built.world,
        session_language(config),
        CommandSchedule([TimedCommand(t, text, i + 1) for i, (t, text) in enumerate(script)]),
        paced=True,
        max_s=60.0,
        status=board,
    )

    thread = threading.Thread(target=session.run, daemon=True)
    thread.start()
    try:
        with Dashboard(board, port=0) as dash:
            browser.get(dash.url)
            # the page redraws #seen at every poll: an element found may be gone when read
            wait = WebDriverWait(browser, 40, ignored_exceptions=[StaleElementReferenceException])
            named = wait.until(
                lambda d: next(
                    (e.text for e in d.find_elements(By.CSS_SELECTOR, "#seen .final")), None
                )
            )
            assert named.startswith("mug "), named
            time.sleep(0.5)  # the stream's next frames carry the highlight
            view = browser.find_element(By.ID, "view")
            image = cv2.imdecode(np.frombuffer(view.screenshot_as_png, np.uint8), cv2.IMREAD_COLOR)
            b, g, r = (image[..., k].astype(int) for k in range(3))
            amber = (r > 200) & (g > 140) & (g < 230) & (b < 90)
            assert amber.sum() > 100, "no amber highlight in the camera view"
            folder = Path(
                os.environ.get("EVA_ARTEFACTS") or Path(__file__).parents[1] / "test-artefacts"
            )
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / "dashboard-what-is-this.png"
            assert browser.save_screenshot(str(path))
            assert path.stat().st_size > 10_000
    finally:
        if not board.closed:
            board.submit("goodbye")
        thread.join(timeout=20)
