"""Late Targets in realtime: numsub is stopped (SIGSTOP) for 0.5 s
mid-test, so that no Target comes; the controller slows the test's time to
rest on the predicted path (controller.slow_down), waits, and speeds back up
when numsub answers again. Real services over real Cyclone DDS on loopback,
driven by `marths run`, the record read back by h5py. Domains 140 and 141.

The definition: the paper example at sim 64 Hz, control 2048 Hz (32 ticks,
15.6 ms per step), controller.slow_down_time 20 ms (|rate'| <= 75 /s),
controller.target_late_hold 2 s (longer than the pause: the test must not
halt). Asserted (no timing of the machine, only what the pause causes):
- the test completes every step, with exit code 0;
- summary.json's slow_down counts the event and at least 0.4 s at rest
  (0.5 s of pause less at most about two steps of Targets already sent),
  and so do the record's commands (their send times);
- ActuatorCommand never jumps: the largest change per tick is at most 2x
  that of smooth interpolation of the lockstep run's targets (the check of
  the delayed-link system test), and around the pause the change of that
  change (the command's acceleration per tick^2) stays within what the
  bounded rate change allows, |d rate| s + the path's own (its slope change
  at a step's end, the targets' second difference / N), where holding
  at once would change it by a whole tick's motion;
- the RMS error is within 1.5x of the same definition in lockstep.
"""
import os
import signal
import subprocess
import sys
import time
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import recorder_testlib as lib  # noqa: E402

SIM_HZ, CONTROL_HZ = 64, 2048
N = CONTROL_HZ // SIM_HZ
DT = 1.0 / CONTROL_HZ
SLOW_T = 0.02
SETS = [f"rates.simulation={SIM_HZ} Hz", f"rates.control={CONTROL_HZ} Hz", f"controller.slow_down_time={SLOW_T} s",
        "controller.target_late_hold=2 s",
        # Patient liveliness on the shared machine: a loaded VM stalls DDS for
        # more than the default 1 s at times; the pause itself is 0.5 s.
        "qos.lease=5 s"]
PAUSE_S = 0.5


class LateTargets(unittest.TestCase):
    def test_numsub_paused_slows_down_and_completes(self):
        ref_out = lib.fresh_dir("late_ref")
        # Without the recorder: only the summary and the targets are needed.
        ref = subprocess.run(lib.run_args(ref_out, 141, *SETS, duration=8) + ["--no-recorder"], capture_output=True,
                             text=True, timeout=150)
        self.assertEqual(ref.returncode, 0, ref.stdout + ref.stderr)
        ref_s = lib.summary(ref_out)
        tgt = np.genfromtxt(os.path.join(ref_out, "timeseries.csv"), delimiter=",", names=True)["x_target_0"]
        smooth = float(np.max(np.abs(np.diff(tgt)))) / N      # per tick at rate 1
        # The path's own change of it: linear interpolation changes its slope
        # at each step's end by the targets' second difference / N.
        curve = float(np.max(np.abs(np.diff(tgt, n=2)))) / N

        out = lib.fresh_dir("late_paused")
        run = lib.start_run(out, 140, *SETS, mode="realtime", duration=8)
        numsub = lib.wait_for_child(run, "marths-numsub")
        lib.wait_for_step(out, run, 200)  # about 3 s into the record
        os.kill(numsub, signal.SIGSTOP)
        try:
            time.sleep(PAUSE_S)
        finally:
            os.kill(numsub, signal.SIGCONT)
        output, _ = run.communicate(timeout=150)
        print(output)
        self.assertEqual(run.returncode, 0, output)
        s = lib.summary(out)
        self.assertEqual(s["steps_completed"], s["steps_planned"], output)
        sd = s["slow_down"]
        self.assertIsNotNone(sd, "no slow_down in summary.json")
        self.assertGreaterEqual(sd["events"], 1)
        self.assertGreaterEqual(sd["stopped_s"], PAUSE_S - 0.1, sd)
        self.assertGreaterEqual(sd["stretch_s"], sd["stopped_s"], sd)
        self.assertEqual(sd["min_rate"], 0.0, sd)
        self.assertTrue([e for e in s["events"] if e["code"] == "slow_down" and e["source"] == "controller"])
        self.assertFalse([e for e in s["events"] if e["code"] == "late_hold"], "halted on the late Target")

        rec = lib.load_record(os.path.join(out, "record.mat"))
        tick, c = lib.record.commands(rec)
        self.assertTrue(np.all(np.diff(tick) == 1), "ActuatorCommand ticks are not contiguous in the record")
        inc = float(np.max(np.abs(np.diff(c, axis=0))))
        self.assertLessEqual(inc, 2.0 * smooth, f"largest increment {inc * 1e6:.3f} um/tick, smooth {smooth * 1e6:.3f}")
        # The pause: the longest run of ticks at rest (x is the excited DOF),
        # as long in wall time as the pause less about two steps. Its length
        # is the commands' own send times: a loop that overruns skips periods
        # without counting them as ticks, so ticks x DT falls short of the
        # wall time on a loaded machine (once 0.385 s for 0.434 s at rest).
        d = np.diff(c[:, 0])
        still = np.flatnonzero(np.abs(d) < 1e-12)
        runs = np.split(still, np.flatnonzero(np.diff(still) != 1) + 1)
        rest = max(runs, key=len)
        order = np.argsort(rec["ActuatorCommand"]["tick"].astype(np.int64), kind="stable")
        sent = rec["ActuatorCommand"]["send_time_ns"][order].astype(np.int64)
        rest_s = (sent[rest[-1] + 1] - sent[rest[0]]) / 1e9  # the commands rest[0] .. rest[-1] + 1 are equal
        self.assertGreaterEqual(rest_s, PAUSE_S - 0.1,
                                f"the actuators did not rest on the path: {rest_s:.3f} s at rest, "
                                f"{len(rest)} ticks")
        lo, hi = max(0, rest[0] - 4 * N), min(len(d) - 1, rest[-1] + 4 * N)
        accel = float(np.max(np.abs(np.diff(d[lo:hi]))))
        bound = 1.5 / SLOW_T * DT * smooth + curve
        self.assertLessEqual(accel, bound, f"command acceleration around the pause {accel * 1e6:.4f} um/tick^2, "
                                           f"bound {bound * 1e6:.4f} (holding at once: {np.abs(d[lo:hi]).max() * 1e6:.3f})")
        ratio = s["rms_error_pct"] / ref_s["rms_error_pct"]
        self.assertLessEqual(ratio, 1.5, f"RMS {s['rms_error_pct']} % realtime with the pause, "
                                         f"{ref_s['rms_error_pct']} % lockstep")
        print(f"paused numsub {PAUSE_S} s: {s['steps_completed']} steps, slow_down {sd}, largest increment "
              f"{inc * 1e6:.3f} um/tick (smooth {smooth * 1e6:.3f}), acceleration around the pause "
              f"{accel * 1e6:.4f} um/tick^2 (bound {bound * 1e6:.4f}), at rest {len(rest)} ticks, RMS "
              f"{s['rms_error_pct']:.4f} % (lockstep {ref_s['rms_error_pct']:.4f} %, {ratio:.3f}x)")


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0]] + sys.argv[1:], verbosity=2)
