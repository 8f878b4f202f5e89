"""Feedforward-feedback (LQG/LTR) compensation end to end, lockstep, DDS
domains 110-113.

`marths design` with the checked-in weights (data/models/paper-sdof-lqg.yaml)
on the checked-in model of the paper rig, then the paper example with
controller.compensation=ff+fb, on the nominal emulator and on five plants
drawn by plant.uncertainty.seed, each over the whole record. The bounds are
the issue's goals (the figures are in the README's ff+fb section):
  nominal:    RMS (Eq. 5) < 0.5 % (measured 0.491 %), |J1| < 1 ms (0.00);
  perturbed, seeds 1-5: stable (the run completes, no interlock) and
              RMS < 1.5 % (measured 0.45-0.57 %).
The sensors are the paper rig's A/D (plant.*.snr 80 dB, paper-sdof.yaml), and
they, not the compensation, make most of the 0.491 %: with no noise the same
run gives 0.085 %. The perturbed runs go two at a time (domains 111 and 113):
lockstep, so the figures do not depend on the machine's load.
"""
import json
import os
import re
import subprocess
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import compensation_testlib as lib  # noqa: E402
from compensation_testlib import SRC, PAPER_EXAMPLE as EXAMPLE  # noqa: E402

WEIGHTS = os.path.join(SRC, "data/models/paper-sdof-lqg.yaml")
RMS_NOMINAL = 0.5         # the goal; measured 0.491 % (feedforward alone 0.492 %)
SEEDS = [1, 2, 3, 4, 5]


def design(tmp, weights=True):
    return lib.design(tmp, *(["--weights", WEIGHTS] if weights else []))


def run(tmp, name, domain, sets):
    out = os.path.join(tmp, name)
    t0 = time.monotonic()
    # qos.lease 5 s: a loaded machine must not end a run by a liveliness
    # timeout (lockstep: the figures do not depend on it).
    r = lib.run_lockstep(EXAMPLE, out, domain, ["qos.lease=5s"] + sets, timeout=280)  # 112 s loaded, 180 s very
    return r, out, time.monotonic() - t0


def run_pairs(tmp, cases, domains):
    """run() for each (name, sets) of `cases`, len(domains) at a time, one
    domain each: [(name, (r, out, secs))] in the order of `cases`."""
    from concurrent.futures import ThreadPoolExecutor
    results = []
    with ThreadPoolExecutor(len(domains)) as pool:
        for i in range(0, len(cases), len(domains)):
            batch = cases[i:i + len(domains)]
            futures = [pool.submit(run, tmp, name, dom, sets) for (name, sets), dom in zip(batch, domains)]
            results += [(name, f.result()) for (name, _), f in zip(batch, futures)]
    return results


class FeedforwardFeedback(lib.TmpDirTest):
    tmp_name = "marths_ffb"

    def test_ff_fb_paper_example(self):
        ctl = design(self.tmp)
        with open(ctl) as f:
            c = json.load(f)
        fb, mg = c["feedback"], c["margins"]
        self.assertEqual(fb["control_rate_hz"], 4096)
        self.assertLess(fb["riccati"]["max_closed_loop_pole"], 1.0)
        self.assertEqual(len(mg["phase_margin_deg"]), 6)
        self.assertGreater(mg["disk_alpha"], 0.4)
        r, out, secs = run(self.tmp, "ffb", 110, ["controller.compensation=ff+fb", f"controller.model={ctl}"])
        self.assertEqual(r.returncode, 0, r.stdout[-2000:] + r.stderr[-2000:])
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        self.assertEqual(s["steps_completed"], s["steps_planned"])
        low = lib.low_band_error_pct(out)
        print(f"ff+fb: RMS {s['rms_error_pct']:.3f} %, peak {s['peak_error_pct']:.2f} %, J1 {s['j1_delay_ms']:.3f} ms, "
              f"error below 20 Hz {low:.3f} % ({secs:.0f} s wall, lockstep)", file=sys.stderr)
        self.assertLess(s["rms_error_pct"], RMS_NOMINAL)
        self.assertLess(abs(s["j1_delay_ms"]), 1.0)
        self.assertEqual(subprocess.run(["/usr/bin/python3", os.path.join(SRC, "tests/integration/check_run.py"),
                                         out]).returncode, 0)
        with open(os.path.join(out, "controller.log")) as f:
            log = f.read()
        self.assertIn("feedback (LQG, 24 states)", log)

    def test_perturbed_plants(self):
        ctl = design(self.tmp)
        draws = set()
        cases = [(f"seed{seed}", ["controller.compensation=ff+fb", f"controller.model={ctl}",
                                  f"plant.uncertainty.seed={seed}"]) for seed in SEEDS]
        for seed, (name, (r, out, secs)) in zip(SEEDS, run_pairs(self.tmp, cases, [111, 113])):
            self.assertEqual(r.returncode, 0, f"seed {seed}: " + r.stdout[-2000:] + r.stderr[-2000:])
            with open(os.path.join(out, "summary.json")) as f:
                s = json.load(f)
            self.assertEqual(s["steps_completed"], s["steps_planned"], f"seed {seed}")
            with open(os.path.join(out, "plant.log")) as f:
                m = re.search(r"plant\.uncertainty\.seed (\d+): (.*)", f.read())
            self.assertIsNotNone(m, f"seed {seed}: the plant does not say what it drew")
            self.assertEqual(int(m.group(1)), seed)
            draws.add(m.group(2))
            print(f"seed {seed}: RMS {s['rms_error_pct']:.3f} %, peak {s['peak_error_pct']:.2f} %, "
                  f"J1 {s['j1_delay_ms']:.3f} ms ({secs:.0f} s wall, two at a time); {m.group(2)}", file=sys.stderr)
            self.assertLess(s["rms_error_pct"], 1.5, f"seed {seed}")
        self.assertEqual(len(draws), len(SEEDS))  # five different plants

    def test_bad_settings_are_named(self):
        ff_only = design(self.tmp, weights=False)
        r, _, _ = run(self.tmp, "bad1", 112, ["controller.compensation=ff+fb", f"controller.model={ff_only}"])
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("no 'feedback' section", r.stdout + r.stderr)
        r, _, _ = run(self.tmp, "bad2", 112, ["controller.compensation=ff+fb"])
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("controller.model", r.stdout + r.stderr)
        ctl = design(self.tmp)
        r, _, _ = run(self.tmp, "bad3", 112, ["controller.compensation=ff+fb", f"controller.model={ctl}",
                                              "rates.control=2048 Hz"])
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("design it again at rates.control", r.stdout + r.stderr)


if __name__ == "__main__":
    unittest.main(verbosity=2)
