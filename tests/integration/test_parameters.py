"""The controller's tunable parameters over DDS, end to end: a lockstep run of
the paper example with ff+fb (marths design of the checked-in weights),
changed from the terminal while it runs (`marths ctl get|set`), DDS domain
191.

- `ctl get` lists every parameter, one a line, with its value, unit, bounds
  and when it may change;
- an out-of-bounds value and a raise of the velocity limit while running
  are refused, with the reason, and `ctl set` exits non-zero;
- a change of the feedback's gain scale while running is answered, shows in
  the published parameter, in an Event, in record.mat (Parameter: the time,
  step, old and new values) and in summary.json, and the command has no
  step at that tick (its per-tick velocity changes no more there than it
  does in the run before it);
- a hold and a resume around it still let the run complete.
"""
import json
import os
import subprocess
import sys
import time
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import compensation_testlib as lib  # noqa: E402
from compensation_testlib import MARTHS, SRC, PAPER_EXAMPLE  # noqa: E402

WEIGHTS = os.path.join(SRC, "data/models/paper-sdof-lqg.yaml")
DOMAIN = 191


def ctl(test_yaml, *args, timeout=30):
    return subprocess.run([MARTHS, "ctl", *args, "--test", test_yaml], capture_output=True, text=True,
                          timeout=timeout)


def until(what, fn, seconds):
    """fn() until it returns something true, for at most `seconds`."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        r = fn()
        if r:
            return r
        time.sleep(0.2)
    raise AssertionError(f"not within {seconds} s: {what}")


class Parameters(lib.TmpDirTest):
    tmp_name = "marths_parameters"

    def test_change_while_running(self):
        controller = lib.design(self.tmp, "--weights", WEIGHTS)
        out = os.path.join(self.tmp, "run")
        run = subprocess.Popen(
            [MARTHS, "run", PAPER_EXAMPLE, "--out", out, "--mode", "lockstep", "--no-progress",
             "--set", f"test.domain_id={DOMAIN}", "--set", "test.duration=12 s", "--set", "qos.lease=5s",
             "--set", "controller.compensation=ff+fb", "--set", f"controller.model={controller}",
             # Sensors without noise (200 dB): the command is then smooth, and
             # a step in it would stand out by orders of magnitude.
             "--set", "plant.stroke.snr=200 dB", "--set", "plant.force.snr=200 dB", "--set", "plant.ext.snr=200 dB"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            test_yaml = os.path.join(out, "test.yaml")
            until("the run's test.yaml", lambda: os.path.exists(test_yaml), 30)
            got = until("ctl get", lambda: (lambda r: r if r.returncode == 0 else None)(ctl(test_yaml, "get")), 60)
            lines = {ln.split()[0]: ln for ln in got.stdout.splitlines()}
            for name in ["controller.feedback_gain_scale", "controller.feedback_authority", "controller.feedforward",
                         "controller.velocity_limit", "controller.ramp_hold", "controller.ramp_velocity",
                         "controller.ramp_acceleration", "controller.target_late_hold"]:
                self.assertIn(name, lines, got.stdout)
            self.assertEqual(lines["controller.feedback_gain_scale"],
                             "controller.feedback_gain_scale 1 1 [0, 1] any time, ramped over 0.5 s")
            self.assertEqual(lines["controller.velocity_limit"],
                             "controller.velocity_limit 0.5 m/s (0, 10] lowered any time, raised at rest")

            # Running: a hold is accepted only then (and says so), so this
            # also tells the test that the loop runs.
            until("a hold accepted", lambda: ctl(test_yaml, "hold").returncode == 0, 60)
            r = ctl(test_yaml, "resume")
            self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
            self.assertIn("is running", r.stdout)

            r = ctl(test_yaml, "set", "controller.feedback_gain_scale", "1.5")
            self.assertNotEqual(r.returncode, 0)
            self.assertIn("value 1.5 1 outside its bounds [0, 1]", r.stderr)
            r = ctl(test_yaml, "set", "controller.velocity_limit", "0.6")
            self.assertNotEqual(r.returncode, 0)
            self.assertIn("may be raised only at rest (lowered at any time); the test is running", r.stderr)
            r = ctl(test_yaml, "set", "controller.nope", "1")
            self.assertNotEqual(r.returncode, 0)
            self.assertIn("controller.nope: no such parameter in this test", r.stderr)

            r = ctl(test_yaml, "set", "controller.feedback_gain_scale", "0.5")
            self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
            self.assertIn("controller.feedback_gain_scale 1 -> 0.5 1 at step", r.stdout)
            got = ctl(test_yaml, "get")
            self.assertEqual(got.returncode, 0, got.stderr)
            gain_line = [ln for ln in got.stdout.splitlines() if ln.startswith("controller.feedback_gain_scale ")]
            self.assertEqual(len(gain_line), 1)
            self.assertTrue(gain_line[0].startswith("controller.feedback_gain_scale 0.5 1 [0, 1]"), gain_line[0])
            self.assertIn("; was 1 until step", gain_line[0])
            stdout, stderr = run.communicate(timeout=400)
        finally:
            if run.poll() is None:
                run.kill()
                run.communicate()
        self.assertEqual(run.returncode, 0, stdout[-2000:] + stderr[-2000:])

        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        self.assertEqual(s["steps_completed"], s["steps_planned"])
        changes = s["parameter_changes"]
        self.assertEqual(len(changes), 1, changes)
        c = changes[0]
        self.assertEqual((c["name"], c["old"], c["new"], c["source"]), ("controller.feedback_gain_scale", 1.0, 0.5,
                                                                        "controller"))
        self.assertGreater(c["step"], 0)
        self.assertLess(c["step"], s["steps_planned"])
        events = [e for e in s["events"] if e["code"] == "parameter"]
        self.assertEqual(len(events), 1)
        self.assertEqual(events[0]["step"], c["step"])
        refusals = [e for e in s["events"] if e["code"] == "parameter_refused"]
        self.assertEqual(len(refusals), 3, refusals)

        import h5py
        with h5py.File(os.path.join(out, "record.mat"), "r") as f:
            p = f["Parameter"]
            names = [bytes(n).rstrip(b"\0").decode() for n in np.asarray(p["name"])]
            seq = np.asarray(p["change_seq"]).ravel()
            changed = [i for i, n in enumerate(names) if n == "controller.feedback_gain_scale" and seq[i] != 0]
            self.assertEqual(len(changed), 1, names)
            i = changed[0]
            self.assertEqual(float(np.asarray(p["value"]).ravel()[i]), 0.5)
            self.assertEqual(float(np.asarray(p["previous"]).ravel()[i]), 1.0)
            self.assertEqual(int(np.asarray(p["step"]).ravel()[i]), c["step"])
            self.assertGreater(int(np.asarray(p["change_time_ns"]).ravel()[i]), 0)
            tick = int(np.asarray(p["tick"]).ravel()[i])
            self.assertEqual(tick, c["tick"])
            cmd_tick = np.asarray(f["ActuatorCommand"]["tick"]).ravel()
            stroke = np.asarray(f["ActuatorCommand"]["stroke_cmd"])
        order = np.argsort(cmd_tick)
        cmd_tick, stroke = cmd_tick[order], stroke[order]
        at = int(np.searchsorted(cmd_tick, tick))
        self.assertEqual(int(cmd_tick[at]), tick)
        # The command's per-tick velocity change (second difference), each
        # actuator, at the change's ticks against the quarter second before.
        d2 = np.abs(np.diff(stroke, n=2, axis=0))
        before = d2[at - 1024:at - 2].max(axis=0)
        during = d2[at - 2:at + 3].max(axis=0)
        ramp = d2[at - 2:at + 2048].max(axis=0)
        print(f"gain change at step {c['step']} tick {tick}: max |d2 stroke| at it {during} m, over the ramp {ramp}, "
              f"over the quarter second before {before} m", file=sys.stderr)
        for a in range(6):
            self.assertLessEqual(during[a], before[a], f"actuator {a}: {during[a]} vs {before[a]}")

if __name__ == "__main__":
    unittest.main(verbosity=2)
