"""The operator station in a real browser (Debian's headless Chromium through
chromium-driver and python3-selenium), during a lockstep run of the paper
example with ff+fb started with `marths run --dashboard PORT`, DDS domain 193;
and, over HTTP, the identities with DDS Security on (domain 195).

- the page loads, its plots receive data (their point counts grow) and the
  step counter advances;
- hold and resume from the buttons give HELD and RUNNING, and the run
  completes;
- an out-of-bounds value and a raise of the velocity limit while running are
  refused, and the page shows the reason;
- a change of the feedback's gain scale from the page shows in the
  controller's published parameter, in an Event, in record.mat and in
  summary.json.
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

    def test_security_identities(self):
        """DDS Security on (domain 195): the launcher's identity (marths run
        --dashboard) holds and resumes; the monitor's sees the test and its
        plots and every command and change is refused with the reason."""
        import urllib.error
        import urllib.request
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
        monitor = None

        def call(p, path, post=False):
            req = urllib.request.Request(f"http://127.0.0.1:{p}{path}", data=b"" if post else None,
                                         method="POST" if post else "GET")
            try:
                with urllib.request.urlopen(req, timeout=20) as f:
                    return json.load(f)
            except urllib.error.HTTPError as e:
                return json.load(e)

        def until(what, fn, seconds=60):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                try:
                    v = fn()
                    if v:
                        return v
                except (urllib.error.URLError, ConnectionError):
                    pass
                time.sleep(0.2)
            self.fail(f"not within {seconds} s: {what}")

        try:
            test_yaml = os.path.join(out, "test.yaml")
            until("test.yaml", lambda: os.path.exists(test_yaml))
            monitor = subprocess.Popen([MARTHS, "dashboard", "--test", test_yaml, "--port", str(monitor_port),
                                        "--security", sec, "--identity", "monitor"],
                                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            s = until("the monitor's page sees the run", lambda: (lambda j: j if j["test"]["phase"] == "running"
                      and j["plots"]["t"] else None)(call(monitor_port, "/api/snapshot")))
            self.assertIn("identity 'monitor' may not send commands or parameters", s["test"]["commands"])
            self.assertIn("controller.velocity_limit", [p["name"] for p in s["parameters"]])
            for path in ["/api/control/hold", "/api/control/abort", "/api/param?name=controller.ramp_hold&value=0.3"]:
                a = call(monitor_port, path, post=True)
                self.assertFalse(a["ok"], path)
                self.assertIn("Not Allowed By Security", a["message"])
            a = until("a hold from the launcher's page", lambda: (lambda j: j if j["ok"] else None)(
                call(port, "/api/control/hold", post=True)))
            self.assertIn("hold: test held", a["message"])
            a = call(port, "/api/control/resume", post=True)
            self.assertTrue(a["ok"], a)
            stdout, stderr = run.communicate(timeout=300)
        finally:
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
        self.assertIn("held", codes)
        self.assertIn("resumed", codes)


if __name__ == "__main__":
    unittest.main(verbosity=2)
