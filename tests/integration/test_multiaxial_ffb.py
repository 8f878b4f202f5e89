"""The multi-axial case with feedforward-feedback (ff+fb), end to end
(lockstep, DDS domain 170).

deploy/examples/multiaxial-3d.yaml (20 s of record), run calibrated as the
case is (data/lbcb/small_lbcb_calibration.yaml, given with --set so that the
test does not depend on the example's default), with marths design's
controller from the calibrated box's model (data/models/paper-sdof-calibrated-
model.json) and the case's feedback weights (data/models/multiaxial-3d-lqg.yaml:
the paper example's weights with a 3 Hz roll-off).

Why the roll-off (README, ff+fb): the box has a y-rx mode at 58.7 Hz that
the identified 0.5-25 Hz model does not hold, and in this case the loop also
closes through numsub (load cells -> numsub -> target). On the uncalibrated
case the paper weights without a roll-off took that mode's damping and the
velocity interlock stopped the run at 1.6 s; calibrated they complete, with
a disk margin of 0.534 on the emulator's equations (1.454 with the roll-off).
Asserted here:
  - the design, closed on the emulator's linearised equations of the case
    (marths design --check), is stable and keeps a disk margin above DISK_MIN
    (measured 1.454; 0.534 without the roll-off);
  - the run completes, no interlock, the feedback has its 42 + 6 states;
  - no growing oscillation: the rx error above 20 Hz in the last 2 s window
    is below GROWTH_MAX (1.5) times that of the 2-4 s window (measured
    1.01: 20.2 and 20.4 urad rms);
  - per DOF RMS error (Eq. 5, scripts/compare_compensation.py's metrics,
    checked against marths' summary.json) below the measured value plus
    0.1 percentage points: measured x 0.247, y 0.188, z 0.323, rx 0.685,
    ry 0.715, rz 0.870 % (feedforward alone on the same calibrated case:
    0.282, 0.210, 0.358, 0.727, 0.778, 0.939 %, test_multiaxial.py).
qos.lease 5 s: a loaded machine must not end the run by a liveliness timeout
(lockstep: the figures do not depend on it).
"""
import json
import os
import sys
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compensation_testlib import (CALIBRATED_MODEL as MODEL, CALIBRATION, DOF, SRC,  # noqa: E402
                                  MULTIAXIAL_EXAMPLE as EXAMPLE, TmpDirTest, compare_module, design, run_lockstep)

DOMAIN = 170
WEIGHTS = os.path.join(SRC, "data/models/multiaxial-3d-lqg.yaml")
# Measured (README, ff+fb section), lockstep, this machine:
MEASURED_PCT = {"x": 0.247, "y": 0.188, "z": 0.323, "rx": 0.685, "ry": 0.715, "rz": 0.870}
MARGIN_PCT = 0.1  # percentage points; every bound stays under the 1.5 %
DISK_MEASURED, DISK_MIN = 1.454, 1.0
GROWTH_MEASURED, GROWTH_MAX = 1.01, 1.5  # 20.2 -> 20.4 urad; 0.37 1/s growth (10 Hz roll-off) would be 19x

compare = compare_module()


def high_band_rms(e, fs=1024.0, f_min=20.0):
    ef = np.fft.rfft(e - np.mean(e))
    ef[np.fft.rfftfreq(len(e), 1 / fs) < f_min] = 0
    return float(np.sqrt(np.mean(np.fft.irfft(ef, len(e)) ** 2)))


class MultiaxialFeedback(TmpDirTest):
    tmp_name = "marths_multiaxial_ffb"

    def test_ff_fb_stable_every_dof(self):
        ctl = design(self.tmp, "--weights", WEIGHTS, "--check", EXAMPLE, "--check-set",
                     f"controller.calibration={CALIBRATION}", model=MODEL)
        with open(ctl) as f:
            c = json.load(f)
        chk = c["emulator_check"]
        self.assertLess(chk["max_closed_loop_pole"], 1.0)
        self.assertGreater(chk["disk_alpha"], DISK_MIN)
        self.assertEqual(c["feedback"]["filter_states"], 12)

        out = os.path.join(self.tmp, "ffb")
        r = run_lockstep(EXAMPLE, out, DOMAIN, ["controller.compensation=ff+fb", f"controller.model={ctl}",
                                                f"controller.calibration={CALIBRATION}", "qos.lease=5s"],
                         timeout=170)
        self.assertEqual(r.returncode, 0, r.stdout[-3000:] + r.stderr[-3000:])
        self.assertNotIn("interlock", r.stdout + r.stderr)
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        self.assertEqual(s["steps_completed"], s["steps_planned"])
        self.assertEqual(s["steps_planned"], 20 * 1024 + 1)
        with open(os.path.join(out, "controller.log")) as f:
            self.assertIn("feedback (LQG, 42 states)", f.read())

        t, tgt, meas = compare.load(out)
        # No growing oscillation (the 58.7 Hz mode): rx above 20 Hz, 2 s windows.
        e_rx = meas[:, 3] - tgt[:, 3]
        w = 2048
        first, last = high_band_rms(e_rx[w:2 * w]), high_band_rms(e_rx[-w:])
        print(f"ff+fb rx above 20 Hz: {1e6 * first:.1f} urad rms (2-4 s), {1e6 * last:.1f} urad (last 2 s)",
              file=sys.stderr)
        self.assertLess(last, GROWTH_MAX * first)

        m = compare.metrics(t, tgt, meas)
        for i, d in enumerate(DOF):
            e = m[i]
            self.assertAlmostEqual(e["rms_error_pct"], s["per_dof"][d]["rms_error_pct"], delta=1e-3)
            print(f"ff+fb {d}: RMS {e['rms_error_pct']:.3f} % (bound {MEASURED_PCT[d] + MARGIN_PCT:.3f}), "
                  f"peak {e['peak_error_pct']:.2f} %, J1 {e['j1_delay_ms']:.2f} ms", file=sys.stderr)
            self.assertLess(e["rms_error_pct"], MEASURED_PCT[d] + MARGIN_PCT, d)


if __name__ == "__main__":
    unittest.main(verbosity=2)
