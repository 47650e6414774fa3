"""The operator console in a real browser: headless Chromium (Debian ``chromium`` + ``chromium-driver``, driven
by ``selenium``) loads the page of a running pipeline under the operator policy, reads the object list, counts
the page's updates (changes of its status line, seen in the page) while the pipeline runs, clicks Approve (the
Approval is seen on Zenoh, the page shows it), clicks Stop while the arm moves (a StopCommand is seen, the joint
states on Zenoh stop changing, the page says stopped), then approves the next proposal and sees it picked and
its outcome after the hold (held, lifted).

``GLOVEBOX_CONSOLE_SCREENSHOT=docs/console.png`` also saves the screenshot there (how docs/console.png is made).
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from helpers.launch import Launch, wait_until

from msgs import keys
from msgs.codec import decode
from msgs.operator import Approval
from msgs.robot import JointState, StopCommand
from nodes.runtime.session import open_zenoh

pytestmark = pytest.mark.integration

CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--window-size=1200,760")
COUNT_UPDATES = """
window.__gbUpdates = 0;
let last = '';
new MutationObserver(() => {
  const e = document.getElementById('gb-status');
  const text = e ? e.innerText : '';
  if (text !== last) { last = text; window.__gbUpdates += 1; }
}).observe(document.body, {subtree: true, childList: true, characterData: true});
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def browser():
    if not (CHROMIUM and DRIVER):
        pytest.skip("needs Debian's chromium and chromium-driver (setup.sh installs them)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="glovebox-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={profile}"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    # the page renders three.js in software (no GPU): on a loaded 2-core machine one script call can wait
    # tens of seconds for the page's main thread, past selenium's 30 s default
    driver.set_script_timeout(120)
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def text_of(driver, element_id: str) -> str:
    """The element's text, read in one script call (the page replaces its HTML blocks as they change, so an
    element found in one call may be gone by the next)."""
    return driver.execute_script(f"const e = document.getElementById('{element_id}'); return e ? e.innerText : '';")


def click(driver, label: str) -> None:
    button = driver.find_element("xpath", f"//button[normalize-space()='{label}']")
    driver.execute_script("arguments[0].scrollIntoView({block: 'center'});", button)
    button.click()


def test_console_in_chromium_lists_approves_stops_mid_motion_and_shows_the_pick(browser, model_path, tmp_path):
    port = free_port()
    launch = Launch("--approval", "operator", "--execute", "--console", "--set", f"console.port={port}",
                    "--set", "camera.rate_hz=10.0", "--table-every", "0", model=model_path)
    heard: list = []
    joints: list[tuple[float, list[float], str]] = []
    lock = threading.Lock()
    session = subs = None
    try:
        launch.wait_for(rf"launch: operator console on http://127.0.0.1:{port}/", 30)
        launch.wait_for(r"all nodes running", 90)
        session = open_zenoh("client", [launch.router])

        def take(kind):
            def on_sample(sample) -> None:
                with lock:
                    heard.append(decode(sample.payload.to_bytes(), kind))
            return on_sample

        def on_joints(sample) -> None:
            state = decode(sample.payload.to_bytes(), JointState)
            with lock:
                joints.append((time.monotonic(), list(state.position), state.trajectory_id))

        subs = [session.declare_subscriber(keys.operator_approvals(launch.namespace), take(Approval)),
                session.declare_subscriber(keys.robot_stop(launch.namespace), take(StopCommand)),
                session.declare_subscriber(keys.robot_joint_states(launch.namespace), on_joints)]
        launch.wait_for(r"proposed as (\S+): waiting for an operator", 60)

        browser.get(f"http://127.0.0.1:{port}/")
        # software WebGL on a busy 2-core machine: the first frames of the page take a while
        assert wait_until(lambda: "waiting" in text_of(browser, "gb-objects"), 60), text_of(browser, "gb-objects")
        objects = text_of(browser, "gb-objects")
        rows = {line.split()[0] for line in objects.splitlines()[1:] if line.strip()}
        assert {"small_can", "medium_can"} <= rows, objects
        assert "approval policy: operator" in text_of(browser, "gb-proposals")

        # page updates while the pipeline runs: changes of the status line (the newest perception frame and its
        # age) the page shows, counted in the page by a MutationObserver over 3 s
        browser.execute_script(COUNT_UPDATES)
        t0 = time.monotonic()
        time.sleep(3.0)
        rate_hz = browser.execute_script("return window.__gbUpdates") / (time.monotonic() - t0)
        print(f"console page updates: {rate_hz:.1f} Hz")
        assert rate_hz >= 5.0

        click(browser, "Approve")
        assert wait_until(lambda: "approved" in text_of(browser, "gb-action"), 10), text_of(browser, "gb-action")
        plan_id = re.search(r"approved (\S+) as operator:console", text_of(browser, "gb-action")).group(1)
        assert wait_until(lambda: any(isinstance(m, Approval) and m.plan_id == plan_id for m in heard), 10)
        assert [m.by for m in heard if isinstance(m, Approval)] == ["operator:console"]
        # the outcome on the page: the proposals service now says approved, by whom
        assert wait_until(lambda: f"{plan_id} approved by operator:console" in text_of(browser, "gb-objects"), 10)
        launch.wait_for(rf"\({re.escape(plan_id)}\): approved by operator:console", 10)

        # the pick runs: the page shows its progress; a Stop click mid-motion halts the arm (the joint states on
        # Zenoh stop changing and the trajectory is abandoned) and the page shows the outcome, stopped
        assert wait_until(lambda: text_of(browser, "gb-execution").startswith("running "), 90), \
            launch.text[-3000:]
        moving_at = time.monotonic()
        click(browser, "Stop")
        assert wait_until(lambda: any(isinstance(m, StopCommand) for m in heard), 10)
        stop_heard = time.monotonic()
        stop = next(m for m in heard if isinstance(m, StopCommand))
        assert (stop.by, stop.why) == ("operator:console", "console stop")
        assert wait_until(lambda: "stop sent as operator:console" in text_of(browser, "gb-action"), 10)
        assert wait_until(lambda: "stopped" in text_of(browser, "gb-execution"), 20), text_of(browser, "gb-execution")
        time.sleep(max(0.0, stop_heard + 1.0 - time.monotonic()))  # half a second of joint states after the halt
        with lock:
            during = [q for t, q, tid in joints if moving_at <= t < stop_heard and tid]
            after = [(q, tid) for t, q, tid in joints if t > stop_heard + 0.5]
        assert len(during) >= 2 and max(np.ptp(np.array(during), axis=0)) > 1e-4, "the arm was not moving"
        assert len(after) >= 10 and all(tid == "" for _q, tid in after)
        assert max(np.ptp(np.array([q for q, _ in after]), axis=0)) < 1e-9, "the arm moved after the stop"

        # the next proposal, approved from where the arm stopped, runs to its end: the page says picked
        click(browser, "Approve")
        def second_approval() -> str:
            said = re.search(r"approved (\S+) as operator:console", text_of(browser, "gb-action"))
            return said.group(1) if said and said.group(1) != plan_id else ""

        assert wait_until(second_approval, 10), text_of(browser, "gb-action")
        assert wait_until(lambda: ": picked" in text_of(browser, "gb-execution"), 120), \
            (text_of(browser, "gb-execution"), launch.text[-3000:])
        # ...and, after the hold, the pick's outcome (the executor's PickOutcome on pick/outcome)
        assert wait_until(lambda: "outcome: held small_can: lifted" in text_of(browser, "gb-outcome"), 30), \
            text_of(browser, "gb-outcome")

        # the client's notice that WebGL runs in software (headless, no GPU) would hide part of the scene
        browser.execute_script("document.querySelectorAll('.mantine-Notification-closeButton')"
                               ".forEach(b => b.click());")
        time.sleep(0.5)
        screenshot = tmp_path / "console.png"
        browser.save_screenshot(str(screenshot))
        assert screenshot.stat().st_size > 10_000
        if os.environ.get("GLOVEBOX_CONSOLE_SCREENSHOT"):
            shutil.copy(screenshot, Path(os.environ["GLOVEBOX_CONSOLE_SCREENSHOT"]))
    finally:
        for sub in subs or []:
            sub.undeclare()
        if session is not None:
            session.close()
        launch.stop()
