"""The operator station in a real browser (Debian's headless Chromium through
chromium-driver and python3-selenium), during a lockstep run of the paper
example with ff+fb started with `marths run --dashboard PORT`, DDS domain 193;
and the access token and the identities with DDS Security on (domain 195).

- the page loads, its plots receive data (their point counts grow) and the
  step counter advances;
- hold and resume from the buttons give HELD and RUNNING, and the run
  completes;
- an out-of-bounds value and a raise of the velocity limit while running are
  refused, and the page shows the reason;
- a change of the feedback's gain scale from the page shows in the
  controller's published parameter, in an Event, in record.mat and in
  summary.json;
- on another address than 127.0.0.1 (127.0.0.2, domain 201) the page, its
  data and its buttons are refused without the token printed at the start,
  saying why, and nothing reaches the test; with the token the page works;
- with DDS Security on, the monitor's identity sees the test on the page and
  its buttons and parameters are refused there with the reason.
A screenshot of the page is kept (MARTHS_ARTIFACT_DIR, default the build's
test-artifacts/dashboard.png).
"""
import json
import os
import socket
import subprocess
import sys
import time
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import compensation_testlib as lib  # noqa: E402
from compensation_testlib import BIN, MARTHS, SRC, PAPER_EXAMPLE  # noqa: E402

WEIGHTS = os.path.join(SRC, "data/models/paper-sdof-lqg.yaml")
DOMAIN = 193
ARTIFACTS = os.environ.get("MARTHS_ARTIFACT_DIR", os.path.join(BIN, "..", "test-artifacts"))


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def call(url, post=False):
    """The JSON answer of the dashboard (also of a refusal), and its status."""
    import urllib.error
    import urllib.request
    req = urllib.request.Request(url, data=b"" if post else None, method="POST" if post else "GET")
    try:
        with urllib.request.urlopen(req, timeout=20) as f:
            return f.status, f.read().decode()
    except urllib.error.HTTPError as e:
        return e.code, e.read().decode()


def until(test, what, fn, seconds=60):
    import urllib.error
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            v = fn()
            if v:
                return v
        except (urllib.error.URLError, ConnectionError):
            pass
        time.sleep(0.2)
    test.fail(f"not within {seconds} s: {what}")


def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    o = webdriver.ChromeOptions()
    o.binary_location = "/usr/bin/chromium"
    for a in ["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1400,1500"]:
        o.add_argument(a)
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=o)


class Dashboard(lib.TmpDirTest):
    tmp_name = "marths_dashboard"

    def wait(self, driver, what, js, seconds=60):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            v = driver.execute_script(js)
            if v:
                return v
            time.sleep(0.1)
        self.fail(f"not within {seconds} s: {what}")

    def answer_after(self, driver, button_id):
        driver.execute_script("document.getElementById('answer').textContent = ''")
        driver.find_element("id", button_id).click()
        return self.wait(driver, f"an answer to {button_id}",
                         "const t = document.getElementById('answer').textContent;"
                         "return t && t !== '...' ? t : null;", 20)

    def set_param(self, driver, name, value):
        key = name.replace(".", "_")
        field = driver.find_element("id", "in_" + key)
        field.clear()
        field.send_keys(value)
        return self.answer_after(driver, "set_" + key)

    def snapshot(self, driver):
        return driver.execute_script("return window.marths.snapshot")

    def test_operate_from_the_page(self):
        controller = lib.design(self.tmp, "--weights", WEIGHTS)
        out = os.path.join(self.tmp, "run")
        port = free_port()
        run = subprocess.Popen(
            [MARTHS, "run", PAPER_EXAMPLE, "--out", out, "--mode", "lockstep", "--no-progress",
             "--dashboard", str(port),
             "--set", f"test.domain_id={DOMAIN}", "--set", "test.duration=15 s", "--set", "qos.lease=5s",
             "--set", "controller.compensation=ff+fb", "--set", f"controller.model={controller}"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        driver = None
        try:
            driver = browser()
            end = time.monotonic() + 30
            while True:
                try:
                    driver.get(f"http://127.0.0.1:{port}/")
                    break
                except Exception:
                    if time.monotonic() > end:
                        raise
                    time.sleep(0.3)
            self.wait(driver, "the first update", "return window.marths.updates > 0 && "
                      "window.marths.snapshot.test.phase === 'running' && window.marths.points.x_x > 0")
            first = driver.execute_script("return [window.marths.points.x_x, window.marths.snapshot.test.step,"
                                          " window.marths.updates]")
            time.sleep(1.5)
            later = driver.execute_script("return [window.marths.points.x_x, window.marths.snapshot.test.step,"
                                          " window.marths.updates]")
            self.assertGreater(later[0], first[0], "the plot's points")
            self.assertGreater(later[1], first[1], "the step")
            self.assertGreaterEqual(later[2] - first[2], 5, "at least 5 updates a second")
            self.assertIn(f"of {self.snapshot(driver)['test']['steps']}", driver.find_element("id", "progress").text)

            a = self.answer_after(driver, "hold")
            self.assertIn("hold: test held", a)
            self.wait(driver, "HELD", "return window.marths.snapshot.test.phase === 'held'", 20)
            a = self.answer_after(driver, "resume")
            self.assertIn("resume: test running", a)
            self.wait(driver, "RUNNING", "return window.marths.snapshot.test.phase === 'running'", 20)

            a = self.set_param(driver, "controller.feedback_gain_scale", "1.5")
            self.assertIn("refused: controller.feedback_gain_scale: value 1.5 1 outside its bounds [0, 1]", a)
            a = self.set_param(driver, "controller.velocity_limit", "0.7")
            self.assertIn("refused: controller.velocity_limit = 0.7 m/s refused: may be raised only at rest", a)
            a = self.set_param(driver, "controller.feedback_gain_scale", "0.5")
            self.assertIn("controller.feedback_gain_scale 1 -> 0.5 1 at step", a)
            self.wait(driver, "the published value", "return window.marths.snapshot.parameters.find("
                      "(p) => p.name === 'controller.feedback_gain_scale').value === 0.5", 10)
            self.wait(driver, "the Event", "return window.marths.snapshot.events.some("
                      "(e) => e.code === 'parameter')", 10)
            os.makedirs(ARTIFACTS, exist_ok=True)
            shot = os.path.join(ARTIFACTS, "dashboard.png")
            self.assertTrue(driver.save_screenshot(shot))
            print(f"screenshot {os.path.abspath(shot)}", file=sys.stderr)
            stdout, stderr = run.communicate(timeout=400)
        finally:
            if driver:
                driver.quit()
            if run.poll() is None:
                run.kill()
                run.communicate()
        self.assertEqual(run.returncode, 0, stdout[-2000:] + stderr[-2000:])
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        self.assertEqual(s["steps_completed"], s["steps_planned"])
        self.assertEqual([(c["name"], c["old"], c["new"]) for c in s["parameter_changes"]],
                         [("controller.feedback_gain_scale", 1.0, 0.5)])
        import h5py
        with h5py.File(os.path.join(out, "record.mat"), "r") as f:
            p = f["Parameter"]
            names = [bytes(n).rstrip(b"\0").decode() for n in np.asarray(p["name"])]
            seq = np.asarray(p["change_seq"]).ravel()
            rows = [i for i, n in enumerate(names) if n == "controller.feedback_gain_scale" and seq[i] != 0]
            self.assertEqual(len(rows), 1)
            self.assertEqual(float(np.asarray(p["value"]).ravel()[rows[0]]), 0.5)
            self.assertEqual(int(np.asarray(p["step"]).ravel()[rows[0]]), s["parameter_changes"][0]["step"])

    def open_page(self, driver, url):
        end = time.monotonic() + 30
        while True:
            try:
                driver.get(url)
                return
            except Exception:
                if time.monotonic() > end:
                    raise
                time.sleep(0.3)

    def start_dashboard(self, test_yaml, *args):
        """`marths dashboard` of the run's test.yaml; its first line (the
        address, with the token when there is one) is returned with it."""
        p = subprocess.Popen([MARTHS, "dashboard", "--test", test_yaml, *args],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = p.stdout.readline()
        self.assertIn("marths dashboard: test", line, p.stderr.read() if p.poll() is not None else "")
        return p, line.split(" at ", 1)[1].strip()

    def test_token_on_another_address(self):
        """Bound to 127.0.0.2 the dashboard prints an address with a token:
        without it (or with another) the page, its data and its buttons are
        refused with the reason and the test goes on untouched; opened with
        it, the page's plots fill and its buttons hold and resume."""
        out = os.path.join(self.tmp, "run")
        run = subprocess.Popen(
            [MARTHS, "run", PAPER_EXAMPLE, "--out", out, "--mode", "lockstep", "--no-progress",
             "--set", "test.domain_id=201", "--set", "test.duration=15 s", "--set", "qos.lease=5s"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        dash = driver = None
        try:
            test_yaml = os.path.join(out, "test.yaml")
            until(self, "test.yaml", lambda: os.path.exists(test_yaml))
            port = free_port()
            dash, url = self.start_dashboard(test_yaml, "--bind", "127.0.0.2", "--port", str(port))
            base = f"http://127.0.0.2:{port}"
            self.assertTrue(url.startswith(base + "/?token="), url)
            token = url.split("?token=", 1)[1]
            self.assertRegex(token, "^[0-9a-f]{32}$")
            wrong = ("0" if token[0] != "0" else "1") + token[1:]
            # The page and its data without the token: refused, saying why.
            code, body = call(base + "/")
            self.assertEqual(code, 403)
            self.assertIn("127.0.0.2 needs the access token printed at the start", body)
            for path in ["/uPlot.iife.min.js", "/events", f"/events?token={wrong}"]:
                code, body = call(base + path)
                self.assertEqual(code, 403, path)
            self.assertIn("the token given is not this dashboard's", body)
            code, body = call(base + "/api/snapshot")
            self.assertEqual(code, 403)
            self.assertIn("needs the access token", json.loads(body)["message"])
            s = until(self, "the run in the snapshot", lambda: (lambda r: (lambda j: j if j["test"]["phase"] ==
                      "running" else None)(json.loads(r[1])) if r[0] == 200 else None)(
                          call(f"{base}/api/snapshot?token={token}")))
            step = s["test"]["step"]
            # Commands and changes without the token: refused, nothing sent.
            for path in ["/api/control/hold", f"/api/control/abort?token={wrong}",
                         "/api/param?name=controller.ramp_hold&value=0.3",
                         f"/api/param?name=controller.ramp_hold&value=0.3&token={wrong}"]:
                code, body = call(base + path, post=True)
                self.assertEqual(code, 403, path)
                j = json.loads(body)
                self.assertFalse(j["ok"])
                self.assertIn("token", j["message"])
            # In a browser: refused without it, and the reason on the page.
            driver = browser()
            self.open_page(driver, base + "/")
            self.assertIn("needs the access token printed at the start",
                          driver.find_element("tag name", "body").text)
            self.open_page(driver, url)
            self.wait(driver, "the page's first update with data", "return window.marths.updates > 0 && "
                      "window.marths.snapshot.test.phase === 'running' && window.marths.points.x_x > 0")
            s = self.snapshot(driver)
            self.assertGreater(s["test"]["step"], step, "the test went on")
            self.assertEqual(s["test"]["commands"], True)
            self.assertNotIn("held", [e["code"] for e in s["events"]])
            self.assertNotIn("aborted", [e["code"] for e in s["events"]])
            ramp_hold = [p for p in s["parameters"] if p["name"] == "controller.ramp_hold"][0]
            self.assertEqual(ramp_hold["change_seq"], 0)
            # The page's buttons work with the token (its cookie).
            a = self.answer_after(driver, "hold")
            self.assertIn("hold: test held", a)
            self.wait(driver, "HELD", "return window.marths.snapshot.test.phase === 'held'", 20)
            a = self.answer_after(driver, "resume")
            self.assertIn("resume: test running", a)
            stdout, stderr = run.communicate(timeout=300)
        finally:
            if driver:
                driver.quit()
            for p in (dash, run):
                if p and p.poll() is None:
                    p.kill()
                    p.communicate()
        self.assertEqual(run.returncode, 0, stdout[-2000:] + stderr[-2000:])
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        self.assertEqual(s["steps_completed"], s["steps_planned"])
        self.assertEqual(s["parameter_changes"], [])
        codes = [e["code"] for e in s["events"]]
        self.assertEqual(codes.count("held"), 1)
        self.assertNotIn("aborted", codes)

    def test_security_identities(self):
        """DDS Security on (domain 195): the launcher's identity (marths run
        --dashboard) holds and resumes; the monitor's page (in the browser)
        shows the test and its plots, and its buttons and parameters are
        refused with the reason."""
        sec = os.path.join(self.tmp, "security")
        r = subprocess.run(["bash", os.path.join(SRC, "scripts/make_security.sh"), sec, "--services",
                            "numsub,controller,plant,recorder,monitor,launcher"], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        out = os.path.join(self.tmp, "run")
        port, monitor_port = free_port(), free_port()
        run = subprocess.Popen(
            [MARTHS, "run", PAPER_EXAMPLE, "--out", out, "--mode", "lockstep", "--no-progress", "--security", sec,
             "--dashboard", str(port), "--set", "test.domain_id=195", "--set", "test.duration=15 s",
             "--set", "qos.lease=5s"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        monitor = driver = None
        try:
            test_yaml = os.path.join(out, "test.yaml")
            until(self, "test.yaml", lambda: os.path.exists(test_yaml))
            monitor, url = self.start_dashboard(test_yaml, "--port", str(monitor_port), "--security", sec,
                                                "--identity", "monitor")
            driver = browser()
            self.open_page(driver, url)
            self.wait(driver, "the monitor's page sees the run", "return window.marths.updates > 0 && "
                      "window.marths.snapshot.test.phase === 'running' && window.marths.points.x_x > 0 && "
                      "window.marths.snapshot.parameters.length > 0")
            self.assertIn("read only: identity 'monitor' may not send commands or parameters",
                          driver.find_element("id", "readonly").text)
            self.assertIn("controller.velocity_limit", [p["name"] for p in self.snapshot(driver)["parameters"]])
            for button in ["hold", "resume"]:
                a = self.answer_after(driver, button)
                self.assertIn("refused: identity 'monitor' may not send commands or parameters", a)
                self.assertIn("Not Allowed By Security", a)
            driver.execute_script("document.getElementById('answer').textContent = ''")
            driver.find_element("id", "abort").click()
            driver.switch_to.alert.accept()
            a = self.wait(driver, "an answer to abort", "const t = document.getElementById('answer').textContent;"
                          "return t && t !== '...' ? t : null;", 20)
            self.assertIn("Not Allowed By Security", a)
            a = self.set_param(driver, "controller.ramp_hold", "0.3")
            self.assertIn("refused: identity 'monitor' may not send commands or parameters", a)
            self.assertEqual(driver.find_element("id", "answer").get_attribute("class"), "refused")
            self.assertEqual(self.snapshot(driver)["test"]["phase"], "running")
            a = until(self, "a hold from the launcher's page", lambda: (lambda r: r if json.loads(r[1])["ok"] else None)(
                call(f"http://127.0.0.1:{port}/api/control/hold", post=True)))
            self.assertIn("hold: test held", json.loads(a[1])["message"])
            code, body = call(f"http://127.0.0.1:{port}/api/control/resume", post=True)
            self.assertTrue(json.loads(body)["ok"], body)
            stdout, stderr = run.communicate(timeout=300)
        finally:
            if driver:
                driver.quit()
            for p in (monitor, run):
                if p and p.poll() is None:
                    p.kill()
                    p.communicate()
        self.assertEqual(run.returncode, 0, stdout[-2000:] + stderr[-2000:])
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        self.assertEqual(s["steps_completed"], s["steps_planned"])
        self.assertEqual(s["parameter_changes"], [])
        codes = [e["code"] for e in s["events"]]
        self.assertEqual(codes.count("held"), 1)
        self.assertIn("resumed", codes)
        self.assertNotIn("aborted", codes)


if __name__ == "__main__":
    unittest.main(verbosity=2)
