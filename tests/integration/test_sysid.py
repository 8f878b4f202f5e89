"""marths sysid end to end on the emulated LBCB (lockstep, DDS domain 75):
the identified 6x6 H(f) against the emulator's linearised equations (not
from the data), the fitted model against the measured H, and marths' H1
against scipy.signal's csd on the same recorded data (run/timeseries.csv).

Bounds, over the fitted band (0.5-25 Hz), on lines where the output's
multiple coherence exceeds 0.9, with entries normalised by the excitation
rms (H~_ij = H_ij rms_j / rms_i, dimensionless, so translations and
rotations compare alike):
  identified vs linearised: diagonal |dH|/|H| < 5 %, off-diagonal |dH~| < 0.05
  fitted vs measured:       diagonal |dH|/|H| < 5 %, off-diagonal |dH~| < 0.05
(measured on a 24 s run: at most 2.5 % and 0.029, random error of the
estimate at coherence 0.997 with 23 averages; the test runs 16 s, 15 averages)
  marths vs scipy:          |dH~| < 1e-9, coherence within 1e-9
and the result the paper describes: diagonal DC gain 1 within 7 %
(uncalibrated pins), phase lag growing with frequency, off-diagonal coupling
small but not zero."""
import json
import os
import subprocess
import sys
import time
import unittest

import numpy as np
from scipy import signal

BIN = os.environ.get("MARTHS_BIN_DIR", "build/bin")
SRC = os.environ.get("MARTHS_SOURCE_DIR", ".")
DOMAIN = 75
# Short enough for CI (16 s of lockstep), long enough for 15 averages.
DURATION_S = 16


def load_frf(d):
    with open(os.path.join(d, "frf.json")) as f:
        j = json.load(f)

    def cplx(key):
        return np.array(j[key]["re"], dtype=float) + 1j * np.array(j[key]["im"], dtype=float)

    return j, np.array(j["f_hz"]), cplx("measured"), cplx("fitted"), cplx("emulator_linearised"), np.array(
        j["coherence"], dtype=float)


def normalised(h, rms):
    return h * rms[None, None, :] / rms[None, :, None]


def scipy_h1(csv, fs, nperseg, noverlap):
    data = np.genfromtxt(csv, delimiter=",", names=True)
    u = np.stack([data[f"x_target_{d}"] for d in range(6)], axis=1)
    y = np.stack([data[f"x_meas_{d}"] for d in range(6)], axis=1)
    kw = dict(fs=fs, window="hann", nperseg=nperseg, noverlap=noverlap, detrend="constant", scaling="density")
    f, _ = signal.csd(u[:, 0], u[:, 0], **kw)
    guu = np.zeros((len(f), 6, 6), complex)
    gyu = np.zeros((len(f), 6, 6), complex)
    gyy = np.zeros((len(f), 6), float)
    for j in range(6):
        for k in range(6):
            guu[:, j, k] = signal.csd(u[:, k], u[:, j], **kw)[1]
        for i in range(6):
            gyu[:, i, j] = signal.csd(u[:, j], y[:, i], **kw)[1]
    for i in range(6):
        gyy[:, i] = signal.welch(y[:, i], **kw)[1]
    h = gyu @ np.linalg.inv(guu)
    explained = np.einsum("fij,fkj->fik", h, gyu.conj())
    coh = np.real(np.einsum("fii->fi", explained)) / gyy
    return f, h, coh


class Sysid(unittest.TestCase):
    def test_end_to_end(self):
        out = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"marths_sysid_e2e_{os.getpid()}")
        t0 = time.monotonic()
        r = subprocess.run(
            [os.path.join(BIN, "marths"), "sysid", os.path.join(SRC, "deploy/examples/paper-sdof.yaml"), "--out", out,
             "--set", f"test.domain_id={DOMAIN}", "--set", "test.name=sysid-e2e", "--set",
             f"sysid.duration={DURATION_S}", "--no-recorder", "--no-progress"],
            capture_output=True, text=True, timeout=200)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        print(f"marths sysid took {time.monotonic() - t0:.1f} s", file=sys.stderr)
        j, f, hm, hf, hl, coh = load_frf(out)
        rms = np.array(j["excitation_rms"])
        lo, hi = j["band_hz"]
        band = (f >= lo) & (f <= hi)
        good = band[:, None] & (coh > 0.9)  # per line and output
        self.assertGreater(good.sum(), 0.9 * band.sum() * 6, "coherence below 0.9 on more than 10 % of the band")
        diag = np.arange(6)
        off = ~np.eye(6, dtype=bool)

        def check(name, a, b, diag_rel, off_abs):
            for i in range(6):
                sel = good[:, i]
                rel = np.abs(a[sel, i, i] - b[sel, i, i]) / np.abs(b[sel, i, i])
                self.assertLess(rel.max(), diag_rel, f"{name}: diagonal {i} at {f[sel][rel.argmax()]} Hz")
                dn = np.abs(normalised(a - b, rms)[sel][:, i, :])
                dn[:, i] = 0.0
                self.assertLess(dn.max(), off_abs, f"{name}: row {i} off-diagonal")
            return

        # (b) identified against the emulator's linearised equations.
        check("identified vs linearised", hm, hl, 0.05, 0.05)
        # (c) the fitted model reproduces the measured response.
        check("fitted vs measured", hf, hm, 0.05, 0.05)

        # (d) scipy on the same recorded data.
        fs = j["fs_hz"]
        fsp, hs, cs = scipy_h1(j["timeseries"], fs, j["segment"], j["overlap"])
        idx = np.searchsorted(fsp, f)
        np.testing.assert_allclose(fsp[idx], f, rtol=0, atol=1e-9)
        dn = np.abs(normalised(hs[idx] - hm, rms))
        self.assertLess(dn[band].max(), 1e-9)
        np.testing.assert_allclose(cs[idx][band], coh[band], rtol=0, atol=1e-9)

        # What the paper says the result must show.
        with open(os.path.join(out, "summary.json")) as fh:
            s = json.load(fh)
        for d in s["diagonal"]:
            self.assertAlmostEqual(d["dc_gain"], 1.0, delta=0.07, msg=d["dof"])
            ph = [d["phase_deg"][k] for k in ("1", "5", "10", "20")]
            self.assertTrue(all(a > b for a, b in zip(ph, ph[1:])) and ph[0] < 0, f"{d['dof']}: {ph}")
            self.assertGreater(d["equivalent_delay_ms"], 5.0, d["dof"])
            self.assertLess(d["equivalent_delay_ms"], 30.0, d["dof"])
        peak = s["peak_off_diagonal_normalised"]["value"]
        self.assertGreater(peak, 1e-3)
        self.assertLess(peak, 0.2)
        with open(os.path.join(out, "model.json")) as fh:
            m = json.load(fh)
        a = np.array(m["A"])
        self.assertEqual(a.shape, (6 * m["order_per_output"],) * 2)
        self.assertTrue((np.linalg.eigvals(a).real < 0).all(), "the fitted model is unstable")
        # The state space is the fitted transfer matrix: C (jwI - A)^-1 B = H_fit.
        b_, c_, d_ = np.array(m["B"]), np.array(m["C"]), np.array(m["D"])
        for k in (3, 20, 40):
            s_ = 2j * np.pi * f[k]
            hss = c_ @ np.linalg.solve(s_ * np.eye(a.shape[0]) - a, b_) + d_
            np.testing.assert_allclose(normalised(hss[None], rms)[0], normalised(hf[k][None], rms)[0], atol=1e-7)
        for png in ("bode_magnitude.png", "bode_phase.png", "coherence.png"):
            self.assertGreater(os.path.getsize(os.path.join(out, png)), 10000, png)


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0]] + sys.argv[1:])
