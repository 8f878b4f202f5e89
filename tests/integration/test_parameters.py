"""The controller's tunable parameters over DDS, end to end: a lockstep run of
the paper example with ff+fb (marths design of the checked-in weights),
changed from the terminal while it runs (`marths ctl get|set`), DDS domain
191, beside its twin without the change (domain 220).

- `ctl get` lists every parameter, one a line, with its value, unit, bounds
  and when it may change;
- an out-of-bounds value and a raise of the velocity limit while running
  are refused, with the reason, and `ctl set` exits non-zero;
- a change of the feedback's gain scale while running is answered, shows in
  the published parameter, in an Event, in record.mat (Parameter: the time,
  step, old and new values) and in summary.json;
- the command has no step at that tick: a lockstep run is reproducible, so
  the twin's command is the run's without the change, equal to it up to
  the change's tick; their difference, the change's own part of the
  command, grows along the ramp, by at most 1/10 of what it reaches in
  any one tick (an unramped change would put about all of it into one);
- a hold and a resume after it still let the run complete.
"""
import json
import os
import re
import subprocess
import sys
import threading
import time
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import compensation_testlib as lib  # noqa: E402
from compensation_testlib import MARTHS, SRC, PAPER_EXAMPLE  # noqa: E402

WEIGHTS = os.path.join(SRC, "data/models/paper-sdof-lqg.yaml")
DOMAIN = 191


TWIN_DOMAIN = 220
# The paper example: control 4096 Hz, simulation 1024 Hz; a change that acts
# on the command ramps over 0.5 s.
TICKS_PER_STEP = 4
RAMP_TICKS = 2048
PHASE_HELD = 3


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


def start_run(out, domain, controller, log):
    """The paper example in lockstep with ff+fb, its stdout (the progress
    lines) piped, its stderr to `log` (an open file)."""
    return subprocess.Popen(
        [MARTHS, "run", PAPER_EXAMPLE, "--out", out, "--mode", "lockstep",
         "--set", f"test.domain_id={domain}", "--set", "test.duration=12 s", "--set", "qos.lease=5s",
         "--set", "controller.compensation=ff+fb", "--set", f"controller.model={controller}",
         # Sensors without noise (200 dB) and with 24-bit converters: the
         # command is then smooth (at 16 bits the feedback's answer to the
         # LVDTs' quantisation is in every tick, and it differs between
         # two runs once they differ at all).
         "--set", "plant.stroke.snr=200 dB", "--set", "plant.force.snr=200 dB", "--set", "plant.ext.snr=200 dB",
         "--set", "plant.stroke.bits=24", "--set", "plant.force.bits=24", "--set", "plant.ext.bits=24"],
        stdout=subprocess.PIPE, stderr=log, text=True)


class Progress(threading.Thread):
    """Reads a run's stdout to its end; `step` is the last step its progress
    lines reported (`  step K/N ...`, once a second)."""

    def __init__(self, process):
        super().__init__(daemon=True)
        self.process, self.step, self.lines = process, 0, []
        self.start()

    def run(self):
        for line in self.process.stdout:
            self.lines.append(line)
            m = re.match(r"\s*step (\d+)/(\d+)", line)
            if m:
                self.step = int(m.group(1))


def commands(out):
    """(ticks, stroke commands, the Parameter table, TestState phases and
    steps) of a run's record.mat, the commands in tick order."""
    import h5py
    with h5py.File(os.path.join(out, "record.mat"), "r") as f:
        tick = np.asarray(f["ActuatorCommand"]["tick"]).ravel()
        stroke = np.asarray(f["ActuatorCommand"]["stroke_cmd"])
        p = {k: np.asarray(f["Parameter"][k]) for k in ("name", "change_seq", "value", "previous", "step", "tick",
                                                       "change_time_ns")}
        phase = np.asarray(f["TestState"]["phase"]).ravel()
        step = np.asarray(f["TestState"]["step"]).ravel()
    order = np.argsort(tick, kind="stable")
    return tick[order], stroke[order], p, (phase, step)


class Parameters(lib.TmpDirTest):
    tmp_name = "marths_parameters"

    def test_change_while_running(self):
        controller = lib.design(self.tmp, "--weights", WEIGHTS)
        out, twin_out = os.path.join(self.tmp, "run"), os.path.join(self.tmp, "twin")
        logs = [open(os.path.join(self.tmp, name), "w") for name in ("run.log", "twin.log")]
        self.addCleanup(lambda: [f.close() for f in logs])
        run = start_run(out, DOMAIN, controller, logs[0])
        twin = start_run(twin_out, TWIN_DOMAIN, controller, logs[1])
        progress, twin_progress = Progress(run), Progress(twin)
        try:
            test_yaml = os.path.join(out, "test.yaml")
            until("the run's test.yaml", lambda: os.path.exists(test_yaml), 30)
            # Running: its progress counts steps (nothing is asked of the
            # loop, which would make this run differ from its twin).
            until("the run's first steps", lambda: progress.step > 0, 60)
            got = ctl(test_yaml, "get")
            self.assertEqual(got.returncode, 0, got.stdout + got.stderr)
            lines = {ln.split()[0]: ln for ln in got.stdout.splitlines()}
            for name in ["controller.feedback_gain_scale", "controller.feedback_authority", "controller.feedforward",
                         "controller.velocity_limit", "controller.ramp_hold", "controller.ramp_velocity",
                         "controller.ramp_acceleration", "controller.target_late_hold"]:
                self.assertIn(name, lines, got.stdout)
            self.assertEqual(lines["controller.feedback_gain_scale"],
                             "controller.feedback_gain_scale 1 1 [0, 1] any time, ramped over 0.5 s")
            self.assertEqual(lines["controller.velocity_limit"],
                             "controller.velocity_limit 0.5 m/s (0, 10] lowered any time, raised at rest")

            r = ctl(test_yaml, "set", "controller.feedback_gain_scale", "1.5")
            self.assertNotEqual(r.returncode, 0)
            self.assertIn("value 1.5 1 outside its bounds [0, 1]", r.stderr)
            r = ctl(test_yaml, "set", "controller.velocity_limit", "0.6")
            self.assertNotEqual(r.returncode, 0)
            self.assertIn("may be raised only at rest (lowered at any time); the test is running", r.stderr)
            r = ctl(test_yaml, "set", "controller.nope", "1")
            self.assertNotEqual(r.returncode, 0)
            self.assertIn("controller.nope: no such parameter in this test", r.stderr)

            # To 0: the whole feedback, the largest change there is.
            r = ctl(test_yaml, "set", "controller.feedback_gain_scale", "0")
            self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
            self.assertIn("controller.feedback_gain_scale 1 -> 0 1 at step", r.stdout)
            changed_at = int(re.search(r"at step (\d+)", r.stdout).group(1))
            got = ctl(test_yaml, "get")
            self.assertEqual(got.returncode, 0, got.stderr)
            gain_line = [ln for ln in got.stdout.splitlines() if ln.startswith("controller.feedback_gain_scale ")]
            self.assertEqual(len(gain_line), 1)
            self.assertTrue(gain_line[0].startswith("controller.feedback_gain_scale 0 1 [0, 1]"), gain_line[0])
            self.assertIn("; was 1 until step", gain_line[0])

            # A hold and a resume once the ramp is over, so that the run is
            # its twin's with only the change up to there.
            until("1 s of test after the change", lambda: progress.step > changed_at + 1024, 120)
            r = ctl(test_yaml, "hold")
            self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
            self.assertIn("is held", r.stdout)
            r = ctl(test_yaml, "resume")
            self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
            self.assertIn("is running", r.stdout)
            for p, reader, log in ((run, progress, logs[0]), (twin, twin_progress, logs[1])):
                rc = p.wait(timeout=400)
                log.flush()
                with open(log.name) as f:
                    self.assertEqual(rc, 0, "".join(reader.lines[-20:]) + f.read()[-3000:])
        finally:
            lib.kill_left(run, twin)
            for reader in (progress, twin_progress):
                reader.join(10)
                reader.process.stdout.close()

        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        self.assertEqual(s["steps_completed"], s["steps_planned"])
        changes = s["parameter_changes"]
        self.assertEqual(len(changes), 1, changes)
        c = changes[0]
        self.assertEqual((c["name"], c["old"], c["new"], c["source"]), ("controller.feedback_gain_scale", 1.0, 0.0,
                                                                        "controller"))
        self.assertEqual(c["step"], changed_at)
        self.assertGreater(c["step"], 0)
        self.assertLess(c["step"], s["steps_planned"])
        events = [e for e in s["events"] if e["code"] == "parameter"]
        self.assertEqual(len(events), 1)
        self.assertEqual(events[0]["step"], c["step"])
        refusals = [e for e in s["events"] if e["code"] == "parameter_refused"]
        self.assertEqual(len(refusals), 3, refusals)

        tick, stroke, p, (phase, state_step) = commands(out)
        names = [bytes(n).rstrip(b"\0").decode() for n in p["name"]]
        seq = p["change_seq"].ravel()
        changed = [i for i, n in enumerate(names) if n == "controller.feedback_gain_scale" and seq[i] != 0]
        self.assertEqual(len(changed), 1, names)
        i = changed[0]
        self.assertEqual(float(p["value"].ravel()[i]), 0.0)
        self.assertEqual(float(p["previous"].ravel()[i]), 1.0)
        self.assertEqual(int(p["step"].ravel()[i]), c["step"])
        self.assertGreater(int(p["change_time_ns"].ravel()[i]), 0)
        change_tick = int(p["tick"].ravel()[i])
        self.assertEqual(change_tick, c["tick"])
        held = state_step[phase == PHASE_HELD]
        self.assertGreater(len(held), 0, "a TestState HELD in the record")

        # The change's own part of the command: the run's command less its
        # twin's, over the ramp and a little after, all before the hold.
        at = int(np.searchsorted(tick, change_tick))
        self.assertEqual(int(tick[at]), change_tick)
        end = at + RAMP_TICKS + 400
        self.assertGreater(int(held.min()), c["step"] + (RAMP_TICKS + 400) // TICKS_PER_STEP)
        twin_tick, twin_stroke, twin_p, _ = commands(twin_out)
        self.assertEqual(int((twin_p["change_seq"] != 0).sum()), 0, "the twin changed nothing")
        np.testing.assert_array_equal(twin_tick[:end], tick[:end])
        # Reproducible: equal, to the bit, until the change.
        np.testing.assert_array_equal(twin_stroke[:at], stroke[:at])
        d = stroke[at - 1:end] - twin_stroke[at - 1:end]
        reached = np.abs(d).max(axis=0)
        per_tick = np.abs(np.diff(d, axis=0)).max(axis=0)
        print(f"gain change at step {c['step']} tick {change_tick}: the change's part of the command reaches "
              f"{reached} m over the ramp, by at most {per_tick} m a tick", file=sys.stderr)
        # Once the runs differ, their 24-bit sensors (LSB 3-6 nm) round
        # differently, and the feedback answers each such LSB in the tick:
        # 1.5-3.5 nm a tick, whatever the change. The ramp's own share is
        # 1.5 / 2048 of what it reaches a tick; a step would be most of it.
        for a in range(6):
            self.assertGreater(reached[a], 0.0, f"actuator {a}: the change moved nothing")
            self.assertLessEqual(per_tick[a], reached[a] / 10, f"actuator {a}: a step of {per_tick[a]} m")


if __name__ == "__main__":
    unittest.main(verbosity=2)
