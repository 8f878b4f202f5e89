"""Feedforward compensation end to end (lockstep, DDS domain 100).

`marths design` on the checked-in model of the paper rig
(data/models/paper-sdof-model.json: `marths sysid deploy/examples/paper-sdof.yaml
--set sysid.duration=24`, no calibration, as the paper example runs), then
the paper example with controller.compensation=feedforward. Without
compensation the same run gives 8.965 % RMS and J1 14.09 ms (README;
test_end_to_end asserts 7-12 % and 12-17 ms). Bounds:
  RMS error (Eq. 5) < 1.0 % (measured 0.681 %), |J1| < 1 ms (measured 0.00);
  the error below 20 Hz < 0.3 % of the target (measured 0.14 %): what is
  left is the string pots' noise (0.005 mm std) against a 0.56 mm rms target.
"""
import json
import os
import subprocess
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compensation_testlib import MARTHS, SRC, PAPER_EXAMPLE as EXAMPLE, TmpDirTest, design, low_band_error_pct, \
    run_lockstep  # noqa: E402

DOMAIN = 100


class Compensation(TmpDirTest):
    tmp_name = "marths_comp"

    def test_feedforward_paper_example(self):
        ctl = design(self.tmp)
        with open(ctl) as f:
            c = json.load(f)
        self.assertEqual(c["feedforward"]["order"], 3)
        self.assertLess(c["check"]["0_5hz"], 0.01)

        out = os.path.join(self.tmp, "ff")
        r = run_lockstep(EXAMPLE, out, DOMAIN, ["controller.compensation=feedforward", f"controller.model={ctl}"],
                         timeout=170)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        self.assertEqual(s["steps_completed"], s["steps_planned"])
        print(f"feedforward: RMS {s['rms_error_pct']:.3f} %, J1 {s['j1_delay_ms']:.3f} ms", file=sys.stderr)
        self.assertLess(s["rms_error_pct"], 1.0)
        self.assertLess(abs(s["j1_delay_ms"]), 1.0)
        # Independently from the record, and where the error lives.
        self.assertEqual(subprocess.run(["/usr/bin/python3", os.path.join(SRC, "tests/integration/check_run.py"),
                                         out]).returncode, 0)
        low_pct = low_band_error_pct(out)
        print(f"feedforward: error below 20 Hz {low_pct:.3f} %", file=sys.stderr)
        self.assertLess(low_pct, 0.3)

    def test_bad_settings_are_named(self):
        base = [MARTHS, "run", EXAMPLE, "--out", os.path.join(self.tmp, "bad"),
                "--mode", "lockstep", "--no-progress", "--set", f"test.domain_id={DOMAIN}"]
        r = subprocess.run(base + ["--set", "controller.compensation=feedforward"],
                           capture_output=True, text=True, timeout=60)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("controller.model", r.stdout + r.stderr)
        r = subprocess.run(base + ["--set", "controller.compensation=magic"], capture_output=True, text=True, timeout=60)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("magic", r.stdout + r.stderr)
        r = subprocess.run(base + ["--set", "controller.compensation=feedforward",
                                   "--set", "controller.model=/nonexistent/model.json"],
                           capture_output=True, text=True, timeout=60)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("/nonexistent/model.json", r.stdout + r.stderr)


if __name__ == "__main__":
    unittest.main(verbosity=2)
