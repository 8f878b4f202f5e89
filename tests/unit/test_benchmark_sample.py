"""The benchmark's sample controller (controller.compensation
benchmark_sample) against scipy: the same transfer functions,
G_T(s) = (50.8316 s + 8570.397) / (s + 8570.397) on the target and
PI(s) = 2 + 95 / s on G_T x_t - x_m, discretised by scipy's Tustin
(scipy.signal.cont2discrete, method bilinear) and run by lfilter, on a random
input pair; the controller's filter (services/controller/benchmark_sample.hpp,
run by tests/unit/benchmark_sample_response.cpp) must agree to round-off.
"""
import os
import subprocess
import unittest

import numpy as np
import scipy.signal as sig

TOOL = os.environ.get("MARTHS_SAMPLE_TOOL", "build/tests/benchmark_sample_response")


def scipy_response(xt, xm, fs):
    dt = 1.0 / fs
    nl, dl, _ = sig.cont2discrete(([50.8316, 8570.397], [1.0, 8570.397]), dt, method="bilinear")
    npi, dpi, _ = sig.cont2discrete(([2.0, 95.0], [1.0, 0.0]), dt, method="bilinear")
    r = sig.lfilter(np.ravel(nl), dl, xt)
    return sig.lfilter(np.ravel(npi), dpi, r - xm), (np.ravel(nl), dl, np.ravel(npi), dpi)


class BenchmarkSample(unittest.TestCase):
    def check(self, fs):
        rng = np.random.default_rng(7)
        n = 4000
        t = np.arange(n) / fs
        xt = 2e-3 * np.sin(2 * np.pi * 3.6 * t) + 1e-4 * rng.standard_normal(n)
        xm = 1.9e-3 * np.sin(2 * np.pi * 3.6 * (t - 0.02)) + 1e-5 * rng.standard_normal(n)
        text = "".join(f"{a!r} {b!r}\n" for a, b in zip(xt, xm))
        r = subprocess.run([TOOL, str(fs)], input=text, capture_output=True, text=True, timeout=60)
        self.assertEqual(r.returncode, 0, r.stderr)
        got = np.array(r.stdout.split(), dtype=float)
        want, (nl, dl, npi, dpi) = scipy_response(xt, xm, fs)
        self.assertEqual(len(got), n)
        err = np.max(np.abs(got - want)) / np.max(np.abs(want))
        print(f"{fs:g} Hz: lead {nl} / {dl}, PI {npi} / {dpi}; max difference {err:.2e} of the peak")
        self.assertLess(err, 1e-11)
        # The lead's high-frequency gain is 50.8, its DC gain 1: a step of the
        # target gives the PI's input 50.8316 at once, not 1.
        step = subprocess.run([TOOL, str(fs)], input="1 0\n" * 3, capture_output=True, text=True, timeout=60)
        first = float(step.stdout.split()[0])
        self.assertAlmostEqual(first, scipy_response(np.ones(3), np.zeros(3), fs)[0][0], places=10)

    def test_matches_scipy_tustin(self):
        self.check(4096.0)   # the benchmark's rate
        self.check(1024.0)   # another rate: the coefficients follow it


if __name__ == "__main__":
    unittest.main(verbosity=2)
