"""Faults, bad input and the test's state machine end to end: real
services over real Cyclone DDS on loopback, driven by `marths run` and
`marths ctl`, the record read back by h5py. Lockstep unless the fault only
shows in realtime (the plant holding on its own clock). Domains 85..92.

Nothing here asserts a time: bounds are on the recorded commands (per tick),
the phases, the Events and the exit codes."""
import os
import signal
import subprocess
import sys
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import recorder_testlib as lib  # noqa: E402

INJECT = os.environ.get("MARTHS_INJECT", "")
TICKS = 4  # control ticks per simulation step in the example (4096 / 1024 Hz)
DT = 1.0 / 4096
RAMP_V, RAMP_A = 0.005, 0.05  # controller.ramp_velocity, ramp_acceleration (example)
PHASE = {0: "idle", 1: "armed", 2: "running", 3: "held", 4: "ramp-down", 5: "done", 6: "aborted"}


def ctl(out, command):
    return subprocess.run([lib.MARTHS, "ctl", command, "--test", os.path.join(out, "test.yaml")],
                          capture_output=True, text=True, timeout=60)


def commands(rec):
    return rec["ActuatorCommand"]["stroke_cmd"]


def phases(rec):
    return [PHASE[int(p)] for p in rec["TestState"]["phase"]]


def events(s, code=None):
    return [e for e in s["events"] if code is None or e["code"] == code]


def assert_at_rest_smoothly(tc, rec, label):
    """From the last Restoring on (the test no longer follows its targets),
    or from the end of the hold at rest where a slow-down along the path came
    first: a stop from the speed v0 of that moment over the ramp hold
    (0.25 s), then the ramp to zero; per tick, velocity <= max(v0, ramp
    velocity) and acceleration <= max(ramp acceleration, v0 / 0.25 s),
    ending at zero."""
    c = commands(rec)
    ticks = rec["ActuatorCommand"]["tick"].astype(np.int64)
    last_restoring = int(rec["Restoring"]["step"][-1])
    tail = np.flatnonzero(ticks > TICKS * last_restoring + TICKS)
    tc.assertGreater(len(tail), 1000, f"{label}: no ramp after the last Restoring")
    start = tail[0] - 1
    # After a slow-down along the path (hold, abort) the actuators come to
    # rest on the path first (the slow-down's own bounds are the caller's to
    # check): the stop and ramp start there, from v0 ~ 0.
    d = np.abs(np.diff(c[start:], axis=0)).max(axis=1) / DT
    rest = np.flatnonzero(d < 1e-6)
    if len(rest):
        start += int(rest[0]) + 1
    seg = c[start:]
    v0 = np.abs(c[start] - c[start - 1]).max() / DT
    v = np.abs(np.diff(seg, axis=0)).max() / DT
    a = np.abs(np.diff(seg, n=2, axis=0)).max() / DT ** 2
    tc.assertLessEqual(v, max(v0, RAMP_V) * (1 + 1e-6), f"{label}: velocity {v} m/s (v0 {v0})")
    tc.assertLessEqual(a, max(RAMP_A, v0 / 0.25) * (1 + 1e-3) + 1e-9, f"{label}: acceleration {a} m/s^2 (v0 {v0})")
    tc.assertLess(np.abs(c[-1]).max(), 1e-12, f"{label}: not at rest: {c[-1]}")


def assert_contiguous(tc, rec):
    """Every sample up to the end (or the fault) is in the record: no gap in
    the index of any loop topic."""
    for topic, index in lib.LOOP_TOPICS.items():
        tc.assertTrue(lib.contiguous(rec[topic][index]), topic)


def kill_mid_test(tc, name, domain, service, *sets, hold=False, **kw):
    """Starts the example, SIGKILLs `service` once numsub has answered step
    1000 (after a hold first, if asked), and returns the summary, the record
    and the launcher's output; the run must fail."""
    out = lib.fresh_dir(name)
    run = lib.start_run(out, domain, *sets, **kw)
    pid = lib.wait_for_child(run, f"marths-{service}")
    lib.wait_for_step(out, run, 1000)
    if hold:
        h = ctl(out, "hold")
        tc.assertEqual(h.returncode, 0, h.stdout + h.stderr)
        lib.wait_for_rest(out, run, 1000)
    os.kill(pid, signal.SIGKILL)
    output, _ = run.communicate(timeout=150)
    tc.assertNotEqual(run.returncode, 0, output)
    return lib.summary(out), lib.load_record(os.path.join(out, "record.mat")), output


class Faults(unittest.TestCase):
    def test_hold_then_resume_keeps_the_result(self):
        plain = lib.fresh_dir("faults_plain")
        r = subprocess.run(lib.run_args(plain, 85), capture_output=True, text=True, timeout=150)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)

        out = lib.fresh_dir("faults_hold")
        run = lib.start_run(out, 86)
        lib.wait_for_step(out, run, 1000)
        # An operator with another definition (one value differs) cannot hold
        # the test: the controller refuses naming both hashes, and ctl says so.
        foreign = subprocess.run([lib.MARTHS, "ctl", "hold", "--test", os.path.join(out, "test.yaml"),
                                  "--set", "controller.velocity_limit=0.4 m/s"], capture_output=True, text=True,
                                 timeout=60)
        self.assertNotEqual(foreign.returncode, 0, foreign.stdout + foreign.stderr)
        self.assertIn("refused: this service loaded", foreign.stderr)
        h = ctl(out, "hold")
        self.assertEqual(h.returncode, 0, h.stdout + h.stderr)
        self.assertIn("is held", h.stdout)
        # At rest on the path for a while: the record shows the rest.
        lib.wait_for_rest(out, run, 2500)
        again = ctl(out, "hold")
        self.assertNotEqual(again.returncode, 0, "a second hold is refused")
        self.assertIn("already held", again.stderr)
        r2 = ctl(out, "resume")
        self.assertEqual(r2.returncode, 0, r2.stdout + r2.stderr)
        self.assertIn("is running", r2.stdout)
        output, _ = run.communicate(timeout=150)
        self.assertEqual(run.returncode, 0, output)

        sp, sh = lib.summary(plain), lib.summary(out)
        self.assertEqual(sh["steps_completed"], sh["steps_planned"])
        # The hold slows the test's time: while it slows down and speeds up
        # again the actuators lag less, so the RMS error differs a little
        # (measured: 8.796 % plain, 8.765 % with a hold at step ~1900).
        self.assertLess(abs(sh["rms_error_pct"] - sp["rms_error_pct"]), 0.25,
                        (sh["rms_error_pct"], sp["rms_error_pct"]))
        self.assertEqual([e["code"] for e in events(sh) if e["code"] in ("config_mismatch", "held", "refused", "resumed")],
                         ["config_mismatch", "held", "refused", "resumed"])
        mismatch = events(sh, "config_mismatch")[0]
        self.assertEqual(mismatch["source"], "controller")
        h = sh["test_hash"] if isinstance(sh["test_hash"], int) else int(sh["test_hash"], 16)
        self.assertIn(f"this service loaded {h:016x}", mismatch["message"])

        rp = lib.load_record(os.path.join(plain, "record.mat"))
        rh = lib.load_record(os.path.join(out, "record.mat"))
        ph = phases(rh)
        self.assertIn("held", ph)
        self.assertEqual(ph[ph.index("held") + 1], "running", ph)
        self.assertEqual(ph[-1], "done", ph)
        assert_contiguous(self, rh)
        cp, ch = commands(rp), commands(rh)
        # Held at rest on the path: a long run of identical commands.
        d = np.abs(np.diff(ch, axis=0)).max(axis=1)
        runs = np.split(d, np.flatnonzero(d != 0.0) + 1)
        self.assertGreater(max(len(x) for x in runs), 2000, "no rest while held")
        # Never a step: the held run moves no faster, and accelerates no
        # harder, than the plain run does plus what the slow-down adds
        # (|rate'| v <= ramp_acceleration, see TimeRate).
        vp = np.abs(np.diff(cp, axis=0)).max() / DT
        vh = np.abs(np.diff(ch, axis=0)).max() / DT
        ap = np.abs(np.diff(cp, n=2, axis=0)).max() / DT ** 2
        ah = np.abs(np.diff(ch, n=2, axis=0)).max() / DT ** 2
        self.assertLessEqual(vh, vp * 1.05, (vh, vp))
        self.assertLessEqual(ah, ap + RAMP_A, (ah, ap))

    def test_abort_ramps_down_bounded(self):
        out = lib.fresh_dir("faults_abort")
        run = lib.start_run(out, 87, duration=8)
        lib.wait_for_step(out, run, 1500)
        a = ctl(out, "abort")
        self.assertEqual(a.returncode, 0, a.stdout + a.stderr)
        output, _ = run.communicate(timeout=150)
        self.assertNotEqual(run.returncode, 0, output)
        s = lib.summary(out)
        self.assertEqual(s["services"]["controller"]["exit_code"], 3, output)
        self.assertEqual(s["services"]["numsub"]["exit_code"], 3, output)  # stopped on the controller's ABORTED
        self.assertEqual(s["recorder"]["exit_code"], 0, output)
        self.assertTrue(events(s, "aborted"), output)
        rec = lib.load_record(os.path.join(out, "record.mat"))
        ph = phases(rec)
        self.assertEqual(ph[-2:], ["ramp-down", "aborted"], ph)
        c = commands(rec)
        # Slow-down along the path: no faster than the test itself moved.
        v = np.abs(np.diff(c, axis=0)).max() / DT
        self.assertLess(v, 0.2, v)
        assert_at_rest_smoothly(self, rec, "abort")
        assert_contiguous(self, rec)

    def test_numsub_killed(self):
        s, rec, output = kill_mid_test(self, "faults_numsub_killed", 88, "numsub")
        lost = [e for e in events(s, "peer_lost") if e["source"] == "controller"]
        self.assertTrue(lost, output)
        self.assertIn("numsub gone", lost[0]["message"])
        self.assertIn("liveliness", lost[0]["message"])
        # Held at once: the controller followed every Target it had to its
        # end (lockstep: it then waits, commanding nothing, the plant still)
        # and from there stops and ramps; nothing past the last target.
        # The killed writer's last Target may have reached the controller and
        # not yet the recorder (its history died with it): one step either way.
        last_target = int(rec["Target"]["step"][-1])
        last_restoring = int(rec["Restoring"]["step"][-1])
        self.assertIn(last_restoring, (last_target - 1, last_target, last_target + 1), (last_restoring, last_target))
        reached = max(last_target, last_restoring)
        ticks = rec["ActuatorCommand"]["tick"].astype(np.int64)
        on_path = ticks[ticks <= TICKS * reached]
        self.assertEqual(int(on_path[-1]), TICKS * reached, "the last target was reached")
        assert_at_rest_smoothly(self, rec, "numsub killed")
        self.assertEqual(phases(rec)[-1], "aborted")
        # Every sample up to the fault is in the record.
        assert_contiguous(self, rec)
        self.assertEqual(s["recorder"]["exit_code"], 0, output)

    def test_controller_killed(self):
        # Realtime: the plant runs its own clock and must hold position by
        # itself when the commands stop.
        s, rec, output = kill_mid_test(self, "faults_controller_killed", 89, "controller", "rates.control=2048",
                                       "controller.target_late_hold=60s", "qos.step_timeout=2s", mode="realtime",
                                       duration=4)
        plant_lost = [e for e in events(s, "peer_lost") if e["source"] == "plant"]
        self.assertTrue(plant_lost, output)
        self.assertIn("controller is gone", plant_lost[0]["message"])
        numsub_lost = [e for e in events(s, "peer_lost") if e["source"] == "numsub"]
        self.assertTrue(numsub_lost, output)
        last_cmd_tick = int(rec["ActuatorCommand"]["tick"][-1])
        last_cmd = commands(rec)[-1]
        daq = rec["DaqSample"]
        stroke = daq["stroke"]
        after = daq["command_tick"] == last_cmd_tick
        self.assertGreater(after.sum(), 2048, "the plant went on scanning while it held")
        # Held: after settling (0.25 s), every scan is at the last command,
        # within the LVDT noise and quantisation and the frame's compliance.
        held = stroke[np.flatnonzero(after)[512:]]
        self.assertLess(np.abs(held - last_cmd).max(), 2e-4, np.abs(held - last_cmd).max())
        self.assertLess(np.ptp(held, axis=0).max(), 1e-4)
        assert_contiguous(self, rec)

    def test_plant_killed(self):
        s, rec, output = kill_mid_test(self, "faults_plant_killed", 90, "plant")
        lost = [e for e in events(s, "peer_lost") if e["source"] == "controller"]
        self.assertTrue(lost, output)
        self.assertIn("the plant gone", lost[0]["message"])
        # numsub stops on the controller's ABORTED, not on a timeout of its own.
        self.assertEqual(s["services"]["numsub"]["exit_code"], 3, output)
        self.assertTrue([e for e in events(s, "aborted") if e["source"] == "numsub"], output)
        self.assertEqual(phases(rec)[-1], "aborted")
        assert_contiguous(self, rec)

    def test_numsub_killed_while_held(self):
        # No restart into a running test: a service lost while held aborts
        # it cleanly, from rest, with the ramp's bounds.
        s, rec, output = kill_mid_test(self, "faults_killed_held", 91, "numsub", hold=True, duration=8)
        ph = phases(rec)
        self.assertIn("held", ph)
        self.assertEqual(ph[-2:], ["ramp-down", "aborted"], ph)
        self.assertTrue(events(s, "held"))
        self.assertTrue([e for e in s["events"] if e["source"] == "controller" and e["code"] in
                         ("aborted", "peer_lost")], output)
        assert_at_rest_smoothly(self, rec, "killed while held")
        assert_contiguous(self, rec)

    def test_bad_samples_are_refused(self):
        # First a command past the velocity limit (3 mm/s; the example moves
        # at up to about 6 mm/s): an interlock naming actuator, value and
        # limit, then the hold and the ramp, never the fast command.
        out = lib.fresh_dir("faults_velocity_limit")
        r = subprocess.run(lib.run_args(out, 92, "controller.velocity_limit=3 mm/s", "controller.ramp_velocity=2 mm/s",
                                        duration=3), capture_output=True, text=True, timeout=150)
        self.assertNotEqual(r.returncode, 0, r.stdout + r.stderr)
        s = lib.summary(out)
        ev = [e for e in events(s, "interlock") if e["source"] == "controller"]
        self.assertTrue(ev, r.stdout)
        self.assertIn("faster than its limit", ev[0]["message"])
        self.assertIn("limit 0.003 m/s", ev[0]["message"])
        rec = lib.load_record(os.path.join(out, "record.mat"))
        v = np.abs(np.diff(commands(rec), axis=0)).max() / DT
        self.assertLessEqual(v, 0.003, "no command faster than the limit was sent")
        assert_at_rest_smoothly(self, rec, "velocity limit")

        self.assertTrue(os.path.exists(INJECT), INJECT)
        # (topic, bad, who refuses, Event code, interlock: the test stops)
        cases = [("Target", "nan", "controller", "non_finite", True),
                 ("Target", "hash", "controller", "foreign_sample", True),
                 ("DaqSample", "inf", "controller", "non_finite", True),
                 ("DaqSample", "hash", "controller", "foreign_sample", True),
                 ("Restoring", "nan", "numsub", "non_finite", True),
                 ("Restoring", "hash", "numsub", "foreign_sample", True),
                 ("ActuatorCommand", "nan", "plant", "non_finite", False),
                 ("ActuatorCommand", "hash", "plant", "foreign_sample", False)]
        for topic, bad, who, code, stops in cases:
            with self.subTest(topic=topic, bad=bad):
                out = lib.fresh_dir(f"faults_bad_{topic}_{bad}")
                run = lib.start_run(out, 92, duration=3)
                lib.wait_for_step(out, run, 500)
                inj = subprocess.run([INJECT, "--test", os.path.join(out, "test.yaml"), "--topic", topic,
                                      "--bad", bad], capture_output=True, text=True, timeout=60)
                self.assertEqual(inj.returncode, 0, inj.stdout + inj.stderr)
                output, _ = run.communicate(timeout=150)
                s = lib.summary(out)
                ev = [e for e in events(s, code) if e["source"] == who]
                self.assertTrue(ev, f"no {code} Event from {who}:\n{output}")
                if bad == "hash":
                    h = s["test_hash"] if isinstance(s["test_hash"], int) else int(s["test_hash"], 16)
                    self.assertIn(f"{h:016x}", ev[0]["message"])
                    self.assertIn(f"{h ^ 1:016x}", ev[0]["message"])
                rec = lib.load_record(os.path.join(out, "record.mat"))
                # The recorder keeps the injected sample too (tick 0, which no
                # genuine command has, and a second DaqSample tick 0): leave it out.
                if topic in ("ActuatorCommand", "DaqSample"):
                    t = rec[topic]["tick"]
                    keep = t != 0
                    if topic == "DaqSample":
                        keep[np.flatnonzero(t == 0)[0]] = True  # the plant's rest scan
                    self.assertLessEqual(int((~keep).sum()), 1, "at most the injected sample")
                    rec[topic] = {k: v[keep] if len(v) == len(t) else v for k, v in rec[topic].items()}
                c = commands(rec)
                self.assertTrue(np.isfinite(c).all())
                # The plant never applied the injected command (tick 0): the
                # command it answers never goes back.
                self.assertTrue((np.diff(rec["DaqSample"]["command_tick"].astype(np.int64)) >= 0).all())
                if stops:
                    self.assertNotEqual(run.returncode, 0, output)
                    if who == "controller":
                        self.assertEqual(phases(rec)[-2:], ["ramp-down", "aborted"])
                        assert_at_rest_smoothly(self, rec, f"{topic} {bad}")
                else:
                    # Refused, and the test goes on to its end.
                    self.assertEqual(s["steps_completed"], s["steps_planned"], output)


if __name__ == "__main__":
    unittest.main()
