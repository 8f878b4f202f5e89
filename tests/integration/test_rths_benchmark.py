"""The RTHS benchmark as distributed, case 1 under El Centro at 40 %, end to
end in lockstep (deploy/examples/rths-benchmark-case1.yaml; DDS domains
180-183), once with each compensation, on the nominal plant:

  none              the transfer system's lag destabilises the stiff
                    specimen: an interlock stops the run, safely (the
                    controller's interlock Event, the ramp to rest, no
                    other failure);
  benchmark_sample  the benchmark's own sample controller: completes, no
                    interlock;
  feedforward       marths' feedforward, and
  ff+fb             marths' feedforward-feedback, both from the checked-in
                    design of the benchmark plant
                    (data/rths_benchmark/controller.json, its README):
                    complete, no interlock.

Asserted on the criteria J1-J9 of summary.json (benchmark_j, computed by
marths run against the whole structure integrated by CVODE): the goals of
the benchmark comparison, ff+fb lower J2 and J4 than the sample controller,
and J1 of ff+fb under 1 ms; the hybrid result rebuilt offline from the
recorded forces agrees with numsub's targets (reconstruction_error, numsub's
ERK4 against CVODE: measured about 1e-8 of the peak, bound 1e-6).
"""
import json
import os
import sys
import time
import unittest
from concurrent.futures import ThreadPoolExecutor

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import compensation_testlib as lib  # noqa: E402
from compensation_testlib import SRC  # noqa: E402

EXAMPLE = os.path.join(SRC, "deploy/examples/rths-benchmark-case1.yaml")
CONTROLLER = os.path.join(SRC, "data/rths_benchmark/controller.json")


def run(tmp, mode, domain):
    out = os.path.join(tmp, mode)
    sets = ["qos.lease=5s", f"controller.compensation={mode}"]
    if mode in ("feedforward", "ff+fb"):
        sets.append(f"controller.model={CONTROLLER}")
    t0 = time.monotonic()
    r = lib.run_lockstep(EXAMPLE, out, domain, sets, timeout=900)
    with open(os.path.join(out, "summary.json")) as f:
        s = json.load(f)
    return r, s, time.monotonic() - t0


class RthsBenchmark(lib.TmpDirTest):
    tmp_name = "marths_rths_benchmark"

    def test_case1_elcentro_every_mode(self):
        modes = ["none", "benchmark_sample", "feedforward", "ff+fb"]
        with ThreadPoolExecutor(2) as pool:
            futures = {m: pool.submit(run, self.tmp, m, 180 + i) for i, m in enumerate(modes)}
            res = {m: f.result() for m, f in futures.items()}
        j = {}
        for m in modes:
            r, s, secs = res[m]
            b = s["benchmark_j"]
            self.assertIsNotNone(b, m)
            self.assertNotIn("error", b, f"{m}: {b}")
            c = b["criteria"]
            j[m] = c
            print(f"{m}: {'completed' if s['completed'] else 'stopped'} {s['steps_completed']}/{s['steps_planned']} "
                  f"steps; " + ", ".join(f"{k} {c[k]:.3f}" for k in c if c[k] is not None) +
                  f"; reconstruction {b['reconstruction_error']:.1e} ({secs:.0f} s wall)", file=sys.stderr)
            self.assertLess(b["reconstruction_error"], 1e-6, m)
            interlocks = [e for e in s["events"] if e["code"] == "interlock" and e["source"] == "controller"]
            if m == "none":
                self.assertNotEqual(r.returncode, 0)
                self.assertFalse(s["completed"])
                self.assertLess(s["steps_completed"], s["steps_planned"])
                self.assertTrue(interlocks, r.stdout[-2000:])
                # Stopped by the interlock, not by a failure elsewhere: every
                # service ended, the plant at rest (its exit code 0).
                self.assertEqual(s["services"]["plant"]["exit_code"], 0, s["services"])
                self.assertEqual(s["services"]["numsub"]["exit_code"], 0, s["services"])
            else:
                self.assertEqual(r.returncode, 0, f"{m}: " + r.stdout[-2000:] + r.stderr[-2000:])
                self.assertTrue(s["completed"], m)
                self.assertEqual(interlocks, [], m)
                self.assertTrue(b["complete"], m)
        self.assertLess(j["ff+fb"]["J2"], j["benchmark_sample"]["J2"])
        self.assertLess(j["ff+fb"]["J4"], j["benchmark_sample"]["J4"])
        self.assertLess(j["ff+fb"]["J1"], 1.0)


if __name__ == "__main__":
    unittest.main(verbosity=2)
