"""Shared by the compensation tests (test_compensation.py, test_ffb.py,
test_multiaxial.py) and others: a fresh folder per test, `marths design` of
the identified box, a lockstep `marths run` with settings, `marths simulate`
and the check that it gave lockstep's record, and the cleanup of processes a
test started."""
import json
import os
import shutil
import subprocess
import sys
import unittest

BIN = os.environ.get("MARTHS_BIN_DIR", "build/bin")
SRC = os.environ.get("MARTHS_SOURCE_DIR", ".")
MARTHS = os.path.join(BIN, "marths")
PAPER_EXAMPLE = os.path.join(SRC, "deploy/examples/paper-sdof.yaml")
MODEL = os.path.join(SRC, "data/models/paper-sdof-model.json")
# The multi-axial case runs the calibrated box, designed from its own model.
MULTIAXIAL_EXAMPLE = os.path.join(SRC, "deploy/examples/multiaxial-3d.yaml")
CALIBRATION = os.path.join(SRC, "data/lbcb/small_lbcb_calibration.yaml")
CALIBRATED_MODEL = os.path.join(SRC, "data/models/paper-sdof-calibrated-model.json")
DOF = ["x", "y", "z", "rx", "ry", "rz"]


def compare_module():
    """scripts/compare_compensation.py as a module: the per-DOF metrics
    (Eq. 5, peak, J1), the record loader and the sensor resolution that the
    comparison uses, so the tests measure what the README's table does."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("compare_compensation",
                                                  os.path.join(SRC, "scripts/compare_compensation.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class TmpDirTest(unittest.TestCase):
    """self.tmp: a fresh folder for each test (TMPDIR, this process), removed afterwards."""
    tmp_name = "marths_test"

    def setUp(self):
        self.tmp = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"{self.tmp_name}_{os.getpid()}")
        shutil.rmtree(self.tmp, ignore_errors=True)
        os.makedirs(self.tmp)

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)


def design(tmp, *extra, model=MODEL, timeout=120):
    """`marths design MODEL --out TMP/controller.json [extra]`; its report goes
    to stderr (the test's log). Returns the controller file."""
    ctl = os.path.join(tmp, "controller.json")
    r = subprocess.run([MARTHS, "design", model, "--out", ctl, *extra], capture_output=True, text=True,
                       timeout=timeout)
    if r.returncode != 0:
        raise AssertionError(r.stdout + r.stderr)
    print(r.stdout, file=sys.stderr)
    return ctl


def run_lockstep(example, out, domain, sets, timeout):
    """`marths run EXAMPLE --mode lockstep` with `--set` for each of `sets`."""
    return subprocess.run([MARTHS, "run", example, "--out", out, "--mode", "lockstep", "--no-progress",
                           "--set", f"test.domain_id={domain}"] + [a for s in sets for a in ("--set", s)],
                          capture_output=True, text=True, timeout=timeout)


def kill_left(*procs):
    """Kills and reaps whichever of `procs` still runs (a test's cleanup)."""
    for p in procs:
        if p.poll() is None:
            p.kill()
            p.wait()


def simulate(example, out, sets, timeout=300):
    """`marths simulate EXAMPLE` (one process, lockstep's order) with `--set`
    for each of `sets`."""
    return subprocess.run([MARTHS, "simulate", example, "--out", out] + [a for s in sets for a in ("--set", s)],
                          capture_output=True, text=True, timeout=timeout)


def assert_same_record(test, lockstep_out, simulate_out):
    """marths simulate gave lockstep's record, byte for byte, and its summary
    the same steps, result and criteria."""
    def read(d, f):
        with open(os.path.join(d, f), "rb") as fh:
            return fh.read()
    a, b = read(lockstep_out, "timeseries.csv"), read(simulate_out, "timeseries.csv")
    test.assertGreater(len(a), 0)
    test.assertTrue(a == b, f"{simulate_out}/timeseries.csv differs from {lockstep_out}'s")
    sa, sb = (json.loads(read(d, "summary.json")) for d in (lockstep_out, simulate_out))
    test.assertEqual(sb["mode"], "simulate")
    for k in ("result", "steps_planned", "steps_completed", "rms_error_pct", "peak_error_pct", "benchmark_j"):
        if k == "benchmark_j" and sa.get(k):
            test.assertEqual(sa[k]["criteria"], sb[k]["criteria"], k)
        else:
            test.assertEqual(sa.get(k), sb.get(k), k)
    interlocks = [[e["message"] for e in s["events"] if e["code"] == "interlock"] for s in (sa, sb)]
    test.assertEqual(interlocks[0], interlocks[1])


def low_band_error_pct(out, f_max=20.0, fs=1024.0):
    """The x tracking error of a run below `f_max`, in % of the target (Eq. 5's
    normalisation), from its timeseries.csv: where the noise does not reach."""
    import numpy as np
    d = np.genfromtxt(os.path.join(out, "timeseries.csv"), delimiter=",", names=True)
    t, e = d["x_target_0"], d["x_meas_0"] - d["x_target_0"]
    ef = np.fft.rfft(e)
    ef[np.fft.rfftfreq(len(e), 1 / fs) >= f_max] = 0
    low = np.fft.irfft(ef, len(e))
    return 100 * np.sqrt(np.sum(low ** 2) / np.sum(t ** 2))
