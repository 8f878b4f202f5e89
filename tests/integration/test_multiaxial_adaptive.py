"""The multi-axial case on perturbed plants with the actuator-space adaptation
beneath ff+fb (controller.compensation ff+fb+adaptive), end to end
(lockstep, DDS domains 171-174 and 230).

deploy/examples/multiaxial-3d.yaml (20 s of record), calibrated, with marths
design's feedforward and feedback from the calibrated box's model and the
case's weights, as test_multiaxial_ffb.py runs it. plant.uncertainty.seed 1
and 2 draw each actuator's servo-valve and leakage (beta1, beta2, a3) and
the specimen's stiffness: with ff+fb alone ry reaches 2.17 % on seed 1 and
rz 3.91 % on seed 2 (the differential lag of X1/X2 and of the Z actuators
becomes a rotation error). Asserted here:
  - seeds 1 and 2: the run completes without an interlock, and every DOF
    whose target exceeds 100 x its sensor resolution is under 1.5 % (Eq. 5,
    scripts/compare_compensation.py's metrics, checked against marths'
    summary); no DOF's error grows over the record (its RMS in the last 5 s
    against 5-10 s, and above 20 Hz in the last 2 s against 2-4 s);
  - seeds 1, 2 and nominal, Eq. 5 in the record's 1 s windows (summary.json's
    windows, checked against numpy): the adaptation, which starts from the
    nominal design, has converged within the first 5 s (every counted window
    from 5 s on under 1.5 %; counted: the windows that are not quiet, i.e.
    whose target RMS is at least half the record's, since in a quiet one the
    sensors' noise over a small target dominates the ratio), and no DOF's
    error grows (the error's own RMS per window, fitted log-linearly over
    5-20 s, grows by less than 1.25x: check_windows says why not the
    windowed Eq. 5's trend);
  - nominal: every DOF at or under today's ff+fb figures
    (test_multiaxial_ffb.py's measured values);
  - the record shows the adaptation: an Event when it starts adapting, one
    when it freezes at the end of the record (the test stopped), and its
    coefficients and counts at the end (adaptation_end);
  - an interlock (the pose limit, 2-3 s into seed 2's record) freezes it: the
    record's Event says so at the interlock's step, and the coefficients at
    the end are those of the freeze;
  - a hold (marths ctl hold 1.5 s into seed 2's record, at rest a while,
    then resume) freezes it: the record's Event at the hold's step, the next
    one (adapting again) after the resumption and the filters' settling,
    both with the same coefficients, and adaptation_end counts the hold.
The freezing on a late Target (realtime) is asserted on the loop itself
(tests/unit/test_adaptive_stroke.cpp: AdaptiveStrokeInTheLoop.ALateTargetFreezesIt),
as are the hold and the interlock.
qos.lease 5 s: a loaded machine must not end the run by a liveliness timeout.
"""
import json
import os
import re
import subprocess
import sys
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compensation_testlib import (BIN, CALIBRATED_MODEL as MODEL, CALIBRATION, DOF, SRC,  # noqa: E402
                                  MULTIAXIAL_EXAMPLE as EXAMPLE, TmpDirTest, compare_module, design, run_lockstep)
import recorder_testlib as rec  # noqa: E402  (watching a run: marths monitor)

WEIGHTS = os.path.join(SRC, "data/models/multiaxial-3d-lqg.yaml")
GOAL_PCT = 1.5
# ff+fb on the nominal plant (test_multiaxial_ffb.py, README): the adaptive
# mode must be no worse on any DOF.
FFB_NOMINAL_PCT = {"x": 0.247, "y": 0.188, "z": 0.323, "rx": 0.685, "ry": 0.715, "rz": 0.870}

GROWTH_MAX = 1.25
# The adaptation starts from the nominal design (zero correction) and must
# have converged within the first 5 s of the record.
CONVERGED_S = 5.0

compare = compare_module()
# The hold comes after numsub has answered this step (1.5 s), while it adapts.
HOLD_AFTER_STEP = 1536


def rec_ctl(out, command):
    return subprocess.run([rec.MARTHS, "ctl", command, "--test", os.path.join(out, "test.yaml")],
                          capture_output=True, text=True, timeout=60)


def high_band_rms(e, fs=1024.0, f_min=20.0):
    ef = np.fft.rfft(e - np.mean(e))
    ef[np.fft.rfftfreq(len(e), 1 / fs) < f_min] = 0
    return float(np.sqrt(np.mean(np.fft.irfft(ef, len(e)) ** 2)))


class MultiaxialAdaptive(TmpDirTest):
    tmp_name = "marths_multiaxial_adaptive"

    def run_case(self, domain, seed):
        ctl = design(self.tmp, "--weights", WEIGHTS, model=MODEL)
        out = os.path.join(self.tmp, "run")
        sets = ["controller.compensation=ff+fb+adaptive", f"controller.model={ctl}",
                f"controller.calibration={CALIBRATION}", "qos.lease=5s"]
        if seed:
            sets.append(f"plant.uncertainty.seed={seed}")
        r = run_lockstep(EXAMPLE, out, domain, sets, timeout=240)
        self.assertEqual(r.returncode, 0, r.stdout[-3000:] + r.stderr[-3000:])
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        self.assertEqual([e for e in s["events"] if e["severity"] in ("error", "fatal")], [])
        self.assertEqual(s["steps_completed"], s["steps_planned"])
        self.assertEqual(s["steps_planned"], 20 * 1024 + 1)

        # The record: the adaptation's Events.
        ev = [e for e in s["events"] if e["code"] in ("adaptation", "adaptation_end")]
        texts = [e["code"] + ": " + e["message"] for e in ev]
        print("\n".join(texts), file=sys.stderr)
        self.assertTrue(any("adapting at step" in t for t in texts), texts)
        self.assertTrue(any("frozen: the test stopped" in t for t in texts), texts)
        end = [t for t in texts if t.startswith("adaptation_end")]
        self.assertEqual(len(end), 1, texts)
        self.assertIn("ticks estimated", end[0])
        self.assertIn("interlock 0, hold 0, late Target 0, feedforward 0", end[0])
        with open(os.path.join(out, "controller.log")) as f:
            self.assertIn("actuator-space adaptation at the end: gain [", f.read())

        res = compare.resolution(BIN)
        t, tgt, meas = compare.load(out)
        m = compare.metrics(t, tgt, meas)
        pct = {}
        for i, d in enumerate(DOF):
            e = m[i]
            self.assertAlmostEqual(e["rms_error_pct"], s["per_dof"][d]["rms_error_pct"], delta=1e-3)
            if e["target_peak"] > 100 * res[i]:
                pct[d] = e["rms_error_pct"]
            # No growth: the error's own RMS (not relative: the motion decays
            # after the strong part) in the last 5 s against 5-10 s (measured
            # ratios 0.81-1.05 on seeds 1 and 2), and above 20 Hz (the box's
            # 59 Hz loop, as test_multiaxial_ffb.py checks it) in the last 2 s
            # against 2-4 s (measured 0.98-1.04).
            n, err = 5 * 1024, meas[:, i] - tgt[:, i]
            w = [float(np.sqrt(np.mean(err[k:k + n] ** 2))) for k in (n, len(t) - n)]
            hb = [high_band_rms(err[2048:4096]), high_band_rms(err[-2048:])]
            print(f"seed {seed} {d}: RMS {e['rms_error_pct']:.3f} %; error rms 5-10 s {w[0]:.3g}, last 5 s {w[1]:.3g}; "
                  f"above 20 Hz 2-4 s {hb[0]:.3g}, last 2 s {hb[1]:.3g} (m, rad)", file=sys.stderr)
            self.assertLess(w[1], GROWTH_MAX * w[0], d)
            self.assertLess(hb[1], GROWTH_MAX * hb[0], d)
        self.assertEqual(sorted(pct), sorted(DOF), "the boundary should move in all six DOF")
        self.check_windows(s, t, tgt, meas, seed)
        return pct

    def check_windows(self, s, t, tgt, meas, seed):
        """Eq. 5 in the record's windows (summary.json's windows, 1 s).
        Converged: the adaptation, started from the nominal design, has the
        error at the goal in every counted window from 5 s on; counted are
        the windows that are not quiet (target RMS at least half the
        record's), since in a quiet one the sensors' noise over a small
        target dominates the ratio. No growth: the error's own RMS per window
        (Eq. 5 x the window's target RMS, not normalised, so every window
        counts), fitted log-linearly over the windows from 5 s to the end,
        grows by at most GROWTH_MAX over that span. Not the windowed Eq. 5's
        trend: the rotations' error is mostly the string pots' noise, so
        their Eq. 5 rises as the motion decays (rx, ry by 1.7-2.1x over
        5-20 s on seeds 1 and 2, counted windows only) while the error
        itself does not; and a fit, not the largest window: a burst of the motion's
        content (ry at 14-15 s, 1.2x) is not growth."""
        w = s["windows"]
        self.assertEqual(w["window_s"], 1.0)
        start, end = np.array(w["start_s"]), np.array(w["end_s"])
        self.assertEqual(len(start), 20)
        self.assertEqual(end[-1], len(t) / 1024.0)
        late = start >= CONVERGED_S
        for i, d in enumerate(DOF):
            x = w["per_dof"][d]
            pct, quiet = np.array(x["rms_error_pct"], dtype=float), np.array(x["quiet"])
            trms = np.array(x["target_rms"], dtype=float)
            # What marths run computed, against numpy on the csv record.
            for k, (b, e) in enumerate(zip(start, end)):
                sl = slice(int(round(b * 1024)), int(round(e * 1024)))
                ref = 100 * np.sqrt(np.sum((meas[sl, i] - tgt[sl, i]) ** 2) / np.sum(tgt[sl, i] ** 2))
                self.assertAlmostEqual(pct[k], ref, delta=1e-3 * max(1.0, ref), msg=f"{d} window {k}")
                self.assertAlmostEqual(trms[k], np.sqrt(np.mean(tgt[sl, i] ** 2)), delta=1e-6 * trms[k])
            conv = ~quiet & late
            err = pct * trms / 100
            mid = (start + end) / 2
            slope = np.polyfit(mid[late], np.log(err[late]), 1)[0]
            growth = float(np.exp(slope * (mid[late][-1] - mid[late][0])))
            print(f"seed {seed} {d}: Eq. 5 in 1 s windows " +
                  " ".join(f"({v:.3f})" if q else f"{v:.3f}" for v, q in zip(pct, quiet)) +
                  f"; the error's RMS grows {growth:.2f}x over 5-20 s", file=sys.stderr)
            self.assertGreaterEqual(conv.sum(), 8, f"{d}: too few counted windows from {CONVERGED_S} s on")
            self.assertLess(pct[conv].max(), GOAL_PCT, f"{d}: not converged to the goal from {CONVERGED_S} s on")
            self.assertLess(growth, GROWTH_MAX, f"{d}: its error grows")

    def test_seed_1_every_dof_under_1_5_pct(self):
        for d, v in self.run_case(171, 1).items():
            self.assertLess(v, GOAL_PCT, d)

    def test_seed_2_every_dof_under_1_5_pct(self):
        for d, v in self.run_case(172, 2).items():
            self.assertLess(v, GOAL_PCT, d)

    def test_nominal_no_worse_than_ff_fb(self):
        for d, v in self.run_case(173, 0).items():
            self.assertLessEqual(v, FFB_NOMINAL_PCT[d], d)

    def test_an_interlock_freezes_it_and_the_record_shows_it(self):
        # x's target passes 10 mm between 2 and 3 s of the record: the pose
        # limit trips there, after the adaptation has started.
        ctl = design(self.tmp, "--weights", WEIGHTS, model=MODEL)
        out = os.path.join(self.tmp, "run")
        r = run_lockstep(EXAMPLE, out, 174, ["controller.compensation=ff+fb+adaptive", f"controller.model={ctl}",
                                             f"controller.calibration={CALIBRATION}", "qos.lease=5s",
                                             "plant.uncertainty.seed=2", "test.duration=4 s",
                                             "controller.pose_limit=[10 mm, 25.4 mm, 25.4 mm, 16 deg, 12 deg, 12 deg]"],
                         timeout=120)
        self.assertNotEqual(r.returncode, 0, r.stdout[-2000:] + r.stderr[-2000:])
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        inter = [e for e in s["events"] if e["code"] == "interlock"]
        self.assertEqual(len(inter), 1, s["events"])
        self.assertIn("Cartesian command past its limit", inter[0]["message"])
        ev = [e for e in s["events"] if e["code"] == "adaptation"]
        print("\n".join(f"{e['step']}: {e['message']}" for e in ev), file=sys.stderr)
        self.assertTrue(ev[0]["message"].startswith("adapting at step"), ev)
        frozen = [e for e in ev if e["message"].startswith("frozen: interlock")]
        self.assertEqual(len(frozen), 1, ev)
        self.assertGreater(frozen[0]["step"], 2 * 1024)
        self.assertLessEqual(abs(frozen[0]["step"] - inter[0]["step"]), 2)
        end = [e for e in s["events"] if e["code"] == "adaptation_end"]
        self.assertEqual(len(end), 1, s["events"])
        self.assertTrue(end[0]["message"].startswith("frozen: interlock"), end[0]["message"])
        self.assertNotIn("first frozen at tick: interlock 0,", end[0]["message"])
        # The coefficients of the freeze are those at the end: frozen after it.
        coeffs = frozen[0]["message"].split("; ", 1)[1]
        with open(os.path.join(out, "controller.log")) as f:
            last = [l for l in f if "actuator-space adaptation at the end" in l]
        self.assertEqual(len(last), 1)
        self.assertIn(coeffs, last[0])
        self.assertNotIn("gain [0.00 0.00 0.00 0.00 0.00 0.00]", coeffs)

    def test_a_hold_freezes_it_and_the_record_shows_it(self):
        # The operator holds the test 1.5 s into seed 2's record, while it
        # adapts, and resumes it after a while at rest. The loop freezes the
        # adaptation from the hold to the end of the resumption (the test's
        # time rate is not one) and its filters settle 0.25 s before it
        # estimates again; the record's Events, latched at the ticks of the
        # changes, carry the coefficients of both: the same.
        ctl = design(self.tmp, "--weights", WEIGHTS, model=MODEL)
        out = os.path.join(self.tmp, "run")
        sets = ["controller.compensation=ff+fb+adaptive", f"controller.model={ctl}",
                f"controller.calibration={CALIBRATION}", "qos.lease=5s", "plant.uncertainty.seed=2",
                "test.duration=5 s", "test.domain_id=230"]
        run = subprocess.Popen([rec.MARTHS, "run", EXAMPLE, "--out", out, "--mode", "lockstep", "--no-progress"] +
                               [a for x in sets for a in ("--set", x)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            rec.wait_for_step(out, run, HOLD_AFTER_STEP)
            h = rec_ctl(out, "hold")
            self.assertEqual(h.returncode, 0, h.stdout + h.stderr)
            rec.wait_for_rest(out, run, 2048)  # 0.5 s of the plant's ticks at rest
            r = rec_ctl(out, "resume")
            self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
            output, _ = run.communicate(timeout=240)
        finally:
            if run.poll() is None:
                run.kill()
                run.communicate()
        self.assertEqual(run.returncode, 0, output[-3000:])
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        self.assertEqual(s["steps_completed"], s["steps_planned"])
        self.assertEqual([e for e in s["events"] if e["severity"] in ("error", "fatal")], [])
        held = [e for e in s["events"] if e["code"] == "held"]
        resumed = [e for e in s["events"] if e["code"] == "resumed"]
        self.assertEqual((len(held), len(resumed)), (1, 1), s["events"])
        ev = [e for e in s["events"] if e["code"] == "adaptation"]
        print("\n".join(f"{e['step']}: {e['message']}" for e in ev), file=sys.stderr)
        self.assertTrue(ev[0]["message"].startswith("adapting at step"), ev)
        i = next((k for k, e in enumerate(ev) if e["message"].startswith("frozen: hold or resume")), None)
        self.assertIsNotNone(i, ev)
        frozen, after = ev[i], ev[i + 1]
        # Frozen at the hold's step (the next tick), adapting again only after
        # the resumption and the filters' settling (0.25 s: 256 steps).
        self.assertGreaterEqual(frozen["step"], HOLD_AFTER_STEP)
        self.assertLessEqual(abs(frozen["step"] - held[0]["step"]), 1, (frozen, held))
        self.assertTrue(after["message"].startswith("adapting at step"), ev)
        self.assertGreaterEqual(after["step"], resumed[0]["step"] + 256, (after, resumed))
        self.assertEqual(frozen["message"].split("; ", 1)[1], after["message"].split("; ", 1)[1],
                         "the coefficients moved during the hold")
        self.assertNotIn("gain [0.00 0.00 0.00 0.00 0.00 0.00]", frozen["message"])
        end = [e for e in s["events"] if e["code"] == "adaptation_end"]
        self.assertEqual(len(end), 1, s["events"])
        m = re.search(r"interlock (\d+), hold (\d+), late Target (\d+)", end[0]["message"])
        self.assertIsNotNone(m, end[0]["message"])
        self.assertEqual(m.group(1), "0")
        self.assertGreater(int(m.group(2)), 0)


if __name__ == "__main__":
    unittest.main(verbosity=2)
