"""The therapist's console in a real browser (docs/console.md): headless Chromium from Debian driven by Selenium, the
softankle binary serving the page, the simulated robot in real time, the database file checked afterwards.

Run with Debian's interpreter (it has python3-selenium and python3-pytest):
    SOFTANKLE=build/ci/softankle /usr/bin/python3 -m pytest -q tests/console/browser_test.py
ctest runs it so (tests/CMakeLists.txt). SOFTANKLE_SHOTS names the folder for the screenshots of each page.
"""
import csv
import functools
import json
import os
import signal
import sqlite3
import subprocess
import tempfile
import time
import urllib.request

import pytest
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.common.exceptions import NoSuchElementException, StaleElementReferenceException
from selenium.webdriver.common.by import By
from selenium.webdriver.support import expected_conditions as EC
from selenium.webdriver.support.ui import Select, WebDriverWait

SOFTANKLE = os.environ.get("SOFTANKLE", "build/ci/softankle")
SHOTS = os.environ.get("SOFTANKLE_SHOTS", os.path.join(tempfile.gettempdir(), "softankle-console-shots"))


class ConsoleProcess:
    """`softankle console` on a free loopback port; the URL is its first line of stdout."""

    def __init__(self, data_dir, *extra):
        self.proc = subprocess.Popen([SOFTANKLE, "console", "--data", data_dir, "--listen", "127.0.0.1:0", *extra],
                                     stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True)
        self.url = self.proc.stdout.readline().strip()
        assert self.url.startswith("http://127.0.0.1:"), (self.url, self.proc.stderr.read())

    def api(self, path, body=None):
        req = urllib.request.Request(self.url.rstrip("/") + path, method="GET" if body is None else "POST",
                                     data=None if body is None else json.dumps(body).encode(),
                                     headers={"Content-Type": "application/json"})
        with urllib.request.urlopen(req, timeout=5) as r:
            return json.loads(r.read())

    def stop(self):
        """Ctrl-C: a protective stop, then exit 0."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            return self.proc.wait(timeout=30)
        return self.proc.returncode


@pytest.fixture
def data_dir():
    with tempfile.TemporaryDirectory(prefix="softankle-browser-") as d:
        yield d


@pytest.fixture
def browser():
    opts = webdriver.ChromeOptions()
    opts.binary_location = "/usr/bin/chromium"
    for a in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1280,1000",
              "--disable-gpu", "--no-first-run"):
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
    driver.set_page_load_timeout(20)
    yield driver
    driver.quit()


def shot(driver, name):
    os.makedirs(SHOTS, exist_ok=True)
    time.sleep(0.3)  # a frame of the plots
    driver.save_screenshot(os.path.join(SHOTS, name + ".png"))


def wait(driver, seconds=10):
    # The page redraws its tables as data arrives: an element found a moment ago may be replaced before its text is
    # read (StaleElementReferenceException). The condition is then tried again on the new element.
    return WebDriverWait(driver, seconds, poll_frequency=0.05,
                         ignored_exceptions=(NoSuchElementException, StaleElementReferenceException))


def text_of(driver, css):
    return driver.find_element(By.CSS_SELECTOR, css).text


def add_patient(driver, url, code):
    driver.get(url + "#/patients")
    wait(driver).until(EC.element_to_be_clickable((By.ID, "add-patient"))).click()
    form = wait(driver).until(EC.visibility_of_element_located((By.ID, "patient-form")))
    form.find_element(By.ID, "f-code").send_keys(code)
    Select(form.find_element(By.ID, "f-side")).select_by_value("left")
    for name, value in (("mass_kg", "500"), ("height_m", "1.72")):  # 500 kg: refused beside its field
        el = form.find_element(By.ID, "f-" + name)
        el.clear()
        el.send_keys(value)
    driver.find_element(By.ID, "patient-save").click()
    err = wait(driver).until(lambda d: d.find_element(By.ID, "err-mass_kg").text.strip() or None)
    assert "20 to 250" in err, err
    el = form.find_element(By.ID, "f-mass_kg")
    el.clear()
    el.send_keys("68")
    driver.find_element(By.ID, "patient-save").click()
    wait(driver).until(lambda d: code in d.find_element(By.TAG_NAME, "body").text and "#/patient" in d.current_url
                       or code in d.find_element(By.ID, "patients-table").text)


def open_patient(driver, url, code):
    driver.get(url + "#/patient/" + code)
    wait(driver).until(EC.visibility_of_element_located((By.ID, "foot-range")))


def wait_result(driver, seconds):
    wait(driver, seconds).until(EC.visibility_of_element_located((By.ID, "session-result")))

    def status_and_text(d):  # found again on every try: the page may have replaced the element
        el = d.find_element(By.ID, "session-result")
        status = el.get_attribute("data-status")
        return (status, el.text) if status else None
    return wait(driver, 5).until(status_and_text)


def db_session(data, session_id):
    con = sqlite3.connect(os.path.join(data, "softankle.db"))
    try:
        con.row_factory = sqlite3.Row
        return dict(con.execute("SELECT * FROM session WHERE id = ?", (session_id,)).fetchone())
    finally:
        con.close()


def machine_stalled(data):
    """True when the supervisor stopped a session of this data folder on loop-overrun."""
    path = os.path.join(data, "softankle.db")
    if not os.path.exists(path):
        return False
    con = sqlite3.connect(path)
    try:
        return any(rule == "loop-overrun" for (rule,) in con.execute("SELECT rule FROM session"))
    finally:
        con.close()


def tried_again_when_the_machine_stalls(test):
    """Runs the test once more, in a new data folder, when it failed on a session that the supervisor stopped on
    loop-overrun. The loop runs SCHED_FIFO, but on this 2-core virtual machine beside Chromium it has been held for
    3 periods of more than 5 ms in a row (the rule's limit): the machine, not the console. The rule itself is tested
    by the fault matrix; any other failure, and a second stall, fail the test."""
    @functools.wraps(test)
    def run(browser, data_dir):
        try:
            return test(browser, data_dir)
        except Exception:
            if not machine_stalled(data_dir):
                raise
            print("the supervisor stopped a session on loop-overrun (the machine held the loop): once more")
        with tempfile.TemporaryDirectory(prefix="softankle-browser-") as again:
            return test(browser, again)
    return run


@tried_again_when_the_machine_stalls
def test_add_assess_run_and_estop_a_session(browser, data_dir):
    c = ConsoleProcess(data_dir)
    try:
        url = c.url
        add_patient(browser, url, "P100")
        shot(browser, "patients")
        assert c.api("/api/patients/P100")["patient"]["mass_kg"] == 68

        # A range-of-motion assessment from the patient's page, to its end.
        open_patient(browser, url, "P100")
        shot(browser, "patient")
        browser.find_element(By.ID, "assess-rom").click()
        wait(browser).until(lambda d: "#/live" in d.current_url)
        status, text = wait_result(browser, 240)
        assert status == "completed", text
        shot(browser, "assessment-result")
        page = c.api("/api/patients/P100")
        assert [a["kind"] for a in page["assessments"]] == ["rom"]

        # A passive session, set up on its page, e-stopped after 3 s of motion.
        browser.get(url + "#/setup/P100")
        Select(wait(browser).until(EC.visibility_of_element_located((By.ID, "protocol-select")))).select_by_value(
            "passive-rom")
        reps = browser.find_element(By.ID, "setup-repetitions")
        reps.clear()
        reps.send_keys("3")
        shot(browser, "setup")
        browser.find_element(By.ID, "start-session").click()
        wait(browser, 15).until(lambda d: c.api("/api/status")["robot_state"] == "moving")
        time.sleep(3.0)
        wait(browser).until(lambda d: "of" in text_of(d, "#live-repetition"))
        shot(browser, "live")
        samples = browser.execute_script("return window.__softankleLive ? window.__softankleLive.samples() : 0")
        assert samples > 20 * 2.5, samples  # >= 20 Hz over the last 3 s
        lat = browser.execute_script("return window.__softankleLive.latency()")
        print(f"stream: robot sample to screen over {lat['n']} frames: median {lat['p50']:.1f} ms, "
              f"95 % {lat['p95']:.1f} ms, max {lat['max']:.1f} ms")
        assert lat["n"] > 30 and lat["p95"] <= 150.0, lat
        session_id = c.api("/api/status")["session"]["id"]
        browser.find_element(By.ID, "estop").click()
        wait(browser, 5).until(lambda d: d.execute_script("return window.__estopAnsweredAt") is not None)
        clicked, answered = browser.execute_script("return [window.__estopClickedAt, window.__estopAnsweredAt]")
        latency_ms = answered - clicked
        print(f"e-stop: click to the supervisor's confirmation {latency_ms:.1f} ms")
        assert latency_ms < 50.0, latency_ms
        status, text = wait_result(browser, 30)
        assert status == "aborted", text
        shot(browser, "estopped")

        rec = db_session(data_dir, session_id)
        assert rec["status"] == "aborted" and rec["rule"] == "estop", rec
        with open(rec["log_file"], newline="") as f:
            rows = list(csv.DictReader(f))
        t = [float(r["t_s"]) for r in rows]
        assert t[-1] > 3.0, t[-1]  # 3 s of motion, then the stop
        assert [int(r["cycle"]) for r in rows] == list(range(len(rows)))  # every cycle up to the end, none lost
        assert rows[-1]["vent"] == "1", rows[-1]  # the valves vented
        estopped = [r for r in rows if "estop" in r.get("fault", "")]
        assert estopped, "no row records the e-stop"
    finally:
        assert c.stop() == 0


@tried_again_when_the_machine_stalls
def test_reloading_the_page_mid_session_pauses_it_until_resumed(browser, data_dir):
    c = ConsoleProcess(data_dir, "--page-timeout-s", "1")
    try:
        url = c.url
        add_patient(browser, url, "P200")
        browser.get(url + "#/setup/P200")
        Select(wait(browser).until(EC.visibility_of_element_located((By.ID, "protocol-select")))).select_by_value(
            "passive-rom")
        browser.find_element(By.ID, "start-session").click()
        wait(browser, 15).until(lambda d: c.api("/api/status")["robot_state"] == "moving")
        time.sleep(1.0)
        browser.refresh()  # the page that ran the session is gone; the reloaded one is another page
        # The page timeout is 1 s; 15 s leaves room for a machine loaded by other tests (5 s once ran out under
        # ctest -j2). Whatever the state becomes, the assertion shows the whole status.
        wait(browser, 15).until(lambda d: c.api("/api/status")["robot_state"] != "moving")
        st = c.api("/api/status")
        assert st["robot_state"] == "paused" and st["session"]["paused_reason"] == "page-lost", st
        browser.get(url + "#/live")
        banner = wait(browser).until(EC.visibility_of_element_located((By.ID, "paused-banner")))
        assert "Resume" in banner.text, banner.text
        shot(browser, "paused")
        t_paused = c.api("/api/status")["session"]["time_left_s"]
        time.sleep(1.0)
        assert abs(c.api("/api/status")["session"]["time_left_s"] - t_paused) < 0.3  # the path holds
        browser.find_element(By.ID, "resume").click()
        wait(browser, 5).until(lambda d: c.api("/api/status")["robot_state"] == "moving")
        time.sleep(1.5)  # the new page keeps it going
        assert c.api("/api/status")["robot_state"] == "moving"
        browser.find_element(By.ID, "stop").click()
        status, text = wait_result(browser, 30)
        assert status == "stopped", text
    finally:
        assert c.stop() == 0


@tried_again_when_the_machine_stalls
def test_a_killed_console_shows_the_session_interrupted_after_restart(browser, data_dir):
    c = ConsoleProcess(data_dir)
    add_patient(browser, c.url, "P300")
    browser.get(c.url + "#/setup/P300")
    Select(wait(browser).until(EC.visibility_of_element_located((By.ID, "protocol-select")))).select_by_value(
        "passive-rom")
    browser.find_element(By.ID, "start-session").click()
    wait(browser, 15).until(lambda d: c.api("/api/status")["robot_state"] == "moving")
    session_id = c.api("/api/status")["session"]["id"]
    c.proc.kill()  # kill -9
    c.proc.wait(timeout=10)
    c2 = ConsoleProcess(data_dir)
    try:
        open_patient(browser, c2.url, "P300")
        wait(browser).until(lambda d: "interrupted" in d.find_element(By.ID, "sessions-table").text)
        assert db_session(data_dir, session_id)["status"] == "interrupted"
    finally:
        assert c2.stop() == 0
