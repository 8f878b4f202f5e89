"""The multi-axial case with feedforward, end to end (lockstep, DDS domain 120).

deploy/examples/multiaxial-3d.yaml: a one-story 3D frame with an eccentric
floor mass under x and y ground motion, its corner node's six DOF on the
emulated LBCB (20 s of record). The case runs the paper's procedure in full:
the box calibrated (the example's controller.calibration,
data/lbcb/small_lbcb_calibration.yaml), identified with that calibration
(data/models/paper-sdof-calibrated-model.json, 60 s, order 5), and the
feedforward marths design's inverse of that model (both files from the
commands in the README, "Multi-axial case"; the model depends on the plant,
not on the numerical substructure, so it is identified on paper-sdof.yaml).

The issue's goal, asserted as stated: every DOF whose target peak exceeds 100
times its sensor resolution (one LSB of the 16-bit string pots carried to the
DOF through the nominal string-pot kinematics) has RMS error (Eq. 5, on the
measured x_meas) under 1.5 % with feedforward, and the boundary moves in all
six DOF (all six pass that threshold). Measured x 0.282, y 0.210, z 0.358,
rx 0.727, ry 0.778, rz 0.939 % with the sensors at the paper DAQ's 80 dB
(with the earlier 5 um string-pot noise: x 0.287 ... rz 1.146 %); rz's margin
is the smallest because much of it is the string pots' noise above 20 Hz (rz
is read from the two x pots 0.24 m apart), which no compensator removes. Per-DOF figures from
timeseries.csv with numpy, checked against marths' own summary.json.
qos.lease 5 s: a loaded machine must not end the run by a liveliness timeout
(lockstep: the figures do not depend on it).
"""
import json
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compensation_testlib import (BIN, CALIBRATED_MODEL, DOF, MULTIAXIAL_EXAMPLE as EXAMPLE,  # noqa: E402
                                  TmpDirTest, compare_module, design, run_lockstep)

DOMAIN = 120
compare = compare_module()


class Multiaxial(TmpDirTest):
    tmp_name = "marths_multiaxial"

    def test_feedforward_every_dof_under_1_5_pct(self):
        ctl = design(self.tmp, model=CALIBRATED_MODEL)
        out = os.path.join(self.tmp, "ff")
        r = run_lockstep(EXAMPLE, out, DOMAIN, ["controller.compensation=feedforward", f"controller.model={ctl}",
                                                "qos.lease=5s"], timeout=170)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        self.assertEqual(s["steps_completed"], s["steps_planned"])
        self.assertEqual(s["steps_planned"], 20 * 1024 + 1)

        res = compare.resolution(BIN)
        t, tgt, meas = compare.load(out)
        m = compare.metrics(t, tgt, meas)
        counted = []
        for i in range(6):
            e = m[i]
            self.assertIsNotNone(e, DOF[i])
            # numpy against marths' summary (Eq. 5 and peak, per DOF)
            self.assertAlmostEqual(e["rms_error_pct"], s["per_dof"][DOF[i]]["rms_error_pct"], delta=1e-3)
            self.assertAlmostEqual(e["peak_error_pct"], s["per_dof"][DOF[i]]["peak_error_pct"], delta=1e-2)
            print(f"feedforward {DOF[i]}: target peak {e['target_peak']:.4g} (100 x resolution {100 * res[i]:.3g}), "
                  f"RMS {e['rms_error_pct']:.3f} %, peak {e['peak_error_pct']:.2f} %, J1 {e['j1_delay_ms']:.2f} ms",
                  file=sys.stderr)
            if e["target_peak"] > 100 * res[i]:
                counted.append(DOF[i])
                self.assertLess(e["rms_error_pct"], 1.5, DOF[i])
        self.assertEqual(counted, DOF, "the boundary should move in all six DOF")


if __name__ == "__main__":
    unittest.main(verbosity=2)
