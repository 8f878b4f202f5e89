"""The RTHS benchmark as distributed, case 1 under El Centro at 40 %, end to
end in lockstep (deploy/examples/rths-benchmark-case1.yaml; DDS domains
180-183, and 180-181 for the perturbed plant: the two tests hold a CTest
RESOURCE_LOCK), once with each compensation, on the nominal plant:

  none              the transfer system's lag destabilises the stiff
                    specimen: an interlock stops the run, safely (the
                    controller's interlock Event, the ramp to rest, no
                    other failure);
  benchmark_sample  the benchmark's own sample controller: completes, no
                    interlock;
  feedforward       marths' feedforward, and
  ff+fb             marths' feedforward-feedback, both designed here by
                    `marths design` from the checked-in model of the
                    benchmark plant (data/rths_benchmark/plant-model.json,
                    marths sysid of the example; its README) with the paper
                    rig's LQG weights: complete, no interlock.

Asserted on the criteria J1-J9 of summary.json (benchmark_j, computed by
marths run against the whole structure integrated by CVODE): the goals of
the benchmark comparison, ff+fb lower J2 and J4 than the sample controller,
and J1 of ff+fb under 1 ms; the hybrid result rebuilt offline from the
recorded forces agrees with numsub's targets (reconstruction_error, numsub's
ERK4 against CVODE: measured about 1e-8 of the peak, bound 1e-6); and J4/J5
agree with an independent reference computed here (scipy: the distributed
M, K, C, exact step with a_g linear over it) to 1e-4 of their value
(measured 1.2e-6).

Each run once more with `marths simulate` (the same blocks in one process,
in lockstep's order): the same record, byte for byte, and the same criteria.

On a perturbed plant (plant.uncertainty.seed 1), ff+fb and ff+fb+adaptive
(the actuator-space adaptation beneath ff+fb, docs/compensation.md): both
complete without an interlock; the adaptive mode has lower J2, J4 under half
of ff+fb's, J1 under 1 ms, and the record shows it adapting and what it
learned.
"""
import json
import os
import sys
import time
import unittest
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import scipy.io
import scipy.linalg as sl

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import compensation_testlib as lib  # noqa: E402
from compensation_testlib import SRC  # noqa: E402

EXAMPLE = os.path.join(SRC, "deploy/examples/rths-benchmark-case1.yaml")
MODEL = os.path.join(SRC, "data/rths_benchmark/plant-model.json")
WEIGHTS = os.path.join(SRC, "data/models/paper-sdof-lqg.yaml")
PERTURBED_SEED = 1
# ff+fb+adaptive's J4 on the perturbed plant under this fraction of ff+fb's
# (measured 0.29).
PERTURBED_J4_FRACTION = 0.5


def independent_j4_j5(out, case=1):
    """J4, J5 of a run against the whole structure integrated here, from the
    distributed matrices (not numsub's) and the csv record."""
    d = os.path.join(SRC, "data/rths_benchmark")
    mat = {m: scipy.io.mmread(os.path.join(d, f"case{case}_{m}.mtx")) for m in "MKC"}
    M, K, C = (np.asarray(mat[m].toarray() if hasattr(mat[m], "toarray") else mat[m]) for m in "MKC")
    ts = np.genfromtxt(os.path.join(out, "timeseries.csv"), delimiter=",", names=True)
    with open(os.path.join(out, "summary.json")) as f:
        dt = 1.0 / json.load(f)["sim_rate_hz"]
    xt = ts["x_target_0"]
    t = np.arange(len(xt)) * dt
    rec = np.genfromtxt(os.path.join(d, "elcentro_unscaled.csv"), delimiter=",", skip_header=1)
    ag = np.interp(t, rec[:, 0], 0.4 * rec[:, 1], right=0.0)
    n = 3
    Z = np.zeros((2 * n + 2, 2 * n + 2))
    Z[:n, n:2 * n] = np.eye(n)
    Z[n:2 * n, :n] = -np.linalg.solve(M, K)
    Z[n:2 * n, n:2 * n] = -np.linalg.solve(M, C)
    Z[n:2 * n, 2 * n] = -1.0  # -iota a_g, iota = 1 on every floor
    Z[2 * n, 2 * n + 1] = 1.0
    Phi = sl.expm(Z * dt)
    y = np.zeros(2 * n)
    ref = np.zeros(len(xt))
    for k in range(len(xt) - 1):
        y = (Phi @ np.concatenate([y, [ag[k], (ag[k + 1] - ag[k]) / dt]]))[:2 * n]
        ref[k + 1] = y[0]
    e = xt - ref
    return np.std(e) / np.std(ref) * 100, np.max(np.abs(e)) / np.max(np.abs(ref)) * 100


def run(tmp, mode, domain, controller, seed=0):
    out = os.path.join(tmp, mode if not seed else f"{mode}_seed{seed}")
    sets = ["qos.lease=5s", f"controller.compensation={mode}"]
    if mode in ("feedforward", "ff+fb", "ff+fb+adaptive"):
        sets.append(f"controller.model={controller}")
    if seed:
        sets.append(f"plant.uncertainty.seed={seed}")
    t0 = time.monotonic()
    r = lib.run_lockstep(EXAMPLE, out, domain, sets, timeout=900)
    secs = time.monotonic() - t0
    sim = lib.simulate(EXAMPLE, out + "_simulate", sets)
    with open(os.path.join(out, "summary.json")) as f:
        s = json.load(f)
    return r, s, secs, sim


class RthsBenchmark(lib.TmpDirTest):
    tmp_name = "marths_rths_benchmark"

    def test_case1_elcentro_every_mode(self):
        modes = ["none", "benchmark_sample", "feedforward", "ff+fb"]
        ctl = lib.design(self.tmp, "--weights", WEIGHTS, model=MODEL)
        with ThreadPoolExecutor(2) as pool:
            futures = {m: pool.submit(run, self.tmp, m, 180 + i, ctl) for i, m in enumerate(modes)}
            res = {m: f.result() for m, f in futures.items()}
        j = {}
        for m in modes:
            r, s, secs, sim = res[m]
            self.assertEqual(sim.returncode, r.returncode, f"{m}: " + sim.stdout[-2000:] + sim.stderr[-2000:])
            lib.assert_same_record(self, os.path.join(self.tmp, m), os.path.join(self.tmp, m + "_simulate"))
            b = s["benchmark_j"]
            self.assertIsNotNone(b, m)
            self.assertNotIn("error", b, f"{m}: {b}")
            c = b["criteria"]
            j[m] = c
            print(f"{m}: {s['result']} {s['steps_completed']}/{s['steps_planned']} "
                  f"steps; " + ", ".join(f"{k} {c[k]:.3f}" for k in c if c[k] is not None) +
                  f"; reconstruction {b['reconstruction_error']:.1e} ({secs:.0f} s wall)", file=sys.stderr)
            self.assertLess(b["reconstruction_error"], 1e-6, m)
            interlocks = [e for e in s["events"] if e["code"] == "interlock" and e["source"] == "controller"]
            if m == "none":
                self.assertNotEqual(r.returncode, 0)
                self.assertEqual(s["result"], "failed")
                self.assertLess(s["steps_completed"], s["steps_planned"])
                self.assertTrue(interlocks, r.stdout[-2000:])
                # Stopped by the pose interlock, before the stroke's end, and
                # nothing else failed: every service ended with 3 (the test
                # stopped before its end, docs/running-a-test.md).
                self.assertIn("Cartesian command past its limit", interlocks[0]["message"])
                for name in ("controller", "numsub", "plant"):
                    self.assertEqual(s["services"][name]["exit_code"], 3, s["services"])
                self.assertLess(b["reconstruction_error"], 1e-6)
            else:
                self.assertEqual(r.returncode, 0, f"{m}: " + r.stdout[-2000:] + r.stderr[-2000:])
                self.assertEqual(s["result"], "completed", m)
                self.assertEqual(interlocks, [], m)
                self.assertTrue(b["complete"], m)
        j4, j5 = independent_j4_j5(os.path.join(self.tmp, "benchmark_sample"))
        print(f"benchmark_sample, independent reference: J4 {j4:.4f} %, J5 {j5:.4f} %", file=sys.stderr)
        self.assertAlmostEqual(j["benchmark_sample"]["J4"] / j4, 1.0, delta=1e-4)
        self.assertAlmostEqual(j["benchmark_sample"]["J5"] / j5, 1.0, delta=1e-4)
        self.assertLess(j["ff+fb"]["J2"], j["benchmark_sample"]["J2"])
        self.assertLess(j["ff+fb"]["J4"], j["benchmark_sample"]["J4"])
        self.assertLess(j["ff+fb"]["J1"], 1.0)

    def test_case1_perturbed_plant_ff_fb_adaptive(self):
        # A perturbed plant (plant.uncertainty.seed 1: the x actuator's a3,
        # beta1, beta2 and the specimen's stiffness drawn from the benchmark's
        # sigmas) under ff+fb and under ff+fb+adaptive, both designed from the
        # nominal model: the adaptation learns the actuator the design did not
        # know, so J2 and J4 come down towards the nominal plant's (measured:
        # J2 3.183 -> 2.541 %, J4 6.375 -> 1.838 %, J1 1.0 -> 0.0 ms).
        ctl = lib.design(self.tmp, "--weights", WEIGHTS, model=MODEL)
        with ThreadPoolExecutor(2) as pool:
            futures = {m: pool.submit(run, self.tmp, m, 180 + i, ctl, PERTURBED_SEED)
                       for i, m in enumerate(["ff+fb", "ff+fb+adaptive"])}
            res = {m: f.result() for m, f in futures.items()}
        j = {}
        for m, (r, s, secs, sim) in res.items():
            self.assertEqual(r.returncode, 0, f"{m}: " + r.stdout[-2000:] + r.stderr[-2000:])
            self.assertEqual(sim.returncode, 0, f"{m}: " + sim.stdout[-2000:] + sim.stderr[-2000:])
            lib.assert_same_record(self, os.path.join(self.tmp, f"{m}_seed{PERTURBED_SEED}"),
                                   os.path.join(self.tmp, f"{m}_seed{PERTURBED_SEED}_simulate"))
            self.assertEqual(s["result"], "completed", m)
            self.assertEqual([e for e in s["events"] if e["code"] == "interlock"], [], m)
            drawn = [e for e in s["events"] if e["code"] == "plant_uncertainty"]
            self.assertTrue(drawn and drawn[0]["message"].startswith(f"plant.uncertainty.seed {PERTURBED_SEED}:"), m)
            b = s["benchmark_j"]
            self.assertNotIn("error", b, f"{m}: {b}")
            self.assertTrue(b["complete"], m)
            j[m] = b["criteria"]
            print(f"{m}, seed {PERTURBED_SEED}: " + ", ".join(f"{k} {v:.3f}" for k, v in j[m].items() if v is not None) +
                  f" ({secs:.0f} s wall)", file=sys.stderr)
        fb, ad = j["ff+fb"], j["ff+fb+adaptive"]
        self.assertLess(ad["J2"], fb["J2"])
        self.assertLess(ad["J4"], PERTURBED_J4_FRACTION * fb["J4"])
        self.assertLess(ad["J1"], 1.0)
        ev = [e for e in res["ff+fb+adaptive"][1]["events"] if e["code"] == "adaptation"]
        self.assertTrue(ev and ev[0]["message"].startswith("adapting at step"), ev)
        self.assertTrue(ev[-1]["message"].startswith("frozen: the test stopped"), ev)
        self.assertNotIn("gain [0.00 ", ev[-1]["message"], "x's actuator learned nothing")


if __name__ == "__main__":
    unittest.main(verbosity=2)
