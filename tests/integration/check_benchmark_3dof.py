#!/usr/bin/python3
"""Independent check of a `marths run` of deploy/examples/benchmark-3dof.yaml.

Rebuilds the model here (scipy: modal damping from its own eigen-analysis),
reads the AT2 record with its own parser and integrates exactly (matrix
exponential of the step with the ground acceleration linear and the restoring
force held over the step, as numsub's inputs are), then compares with the
Targets in timeseries.csv (x_target_0 = floor 1):

  1. numerics: the numerical model driven by the measured r_meas_0, which is
     what numsub integrates. (a) classical RK4 written here at numsub's step:
     only round-off and the csv's 9 significant digits separate it from
     numsub's ERK4. Bound: max |x - x_rk4| <= 1e-7 of the peak (measured
     1.5e-9). (b) the exact solution: ERK4's truncation error at
     |lambda dt| <= 0.23. Bound: max |x - x_exact| <= 1e-6 of the peak
     (measured 3e-8).
  2. physics: the whole hybrid structure with an ideal actuator (the
     specimen's m, c, k added at DOF 0, ground forcing on the numerical mass
     only, since the lab floor does not shake). The emulated actuator lags
     (J1 ~ 14 ms, uncompensated), which shifts the specimen's force in phase,
     so the hybrid run differs from the ideal one by that delay's effect.
     Bound: normalised RMS difference (Eq. 5 form) <= 10 % (measured 6.6 %
     over 25 s with ke = 119 kN/m). And the check must see the specimen: the
     run differs from the structure without it by >= 12 % (measured 19 %).
  3. With EXACT_BOUND (optional, tighter than 1e-6; for the offline CVODE
     mode, integrator.method cvode): max |x - x_exact| <= EXACT_BOUND of the
     peak as well.
Usage: check_benchmark_3dof.py DIR MASS_MTX STIFF_MTX AT2 SCALE ZETA ME CE KE [EXACT_BOUND]
"""
import json
import sys

import numpy as np
import scipy.io
import scipy.linalg as sl


def read_at2(path):
    with open(path) as f:
        lines = f.read().splitlines()
    for i, line in enumerate(lines):
        u = line.upper()
        if "NPTS" in u and "DT" in u:
            parts = u.replace(",", " ").replace("=", " ").split()
            npts = int(parts[parts.index("NPTS") + 1])
            dt = float(parts[parts.index("DT") + 1])
            vals = np.array(" ".join(lines[i + 1:]).split(), dtype=float)
            assert len(vals) == npts, (len(vals), npts)
            return dt, vals * 9.80665
    raise ValueError(f"{path}: no NPTS/DT header")


def step_matrix(M, C, K, b, g, dt):
    """exp(Z dt) for z = [u, v, r, w, da]: v' = M^-1(-C v - K u - b r - g w), w' = da."""
    n = M.shape[0]
    Mi = np.linalg.inv(M)
    Z = np.zeros((2 * n + 3, 2 * n + 3))
    Z[:n, n:2 * n] = np.eye(n)
    Z[n:2 * n, :n] = -Mi @ K
    Z[n:2 * n, n:2 * n] = -Mi @ C
    Z[n:2 * n, 2 * n] = -Mi @ b
    Z[n:2 * n, 2 * n + 1] = -Mi @ g
    Z[2 * n + 1, 2 * n + 2] = 1.0
    return sl.expm(Z * dt)


def simulate(Phi, n, ag, r, dt):
    y = np.zeros(2 * n)
    out = np.zeros(len(ag))
    for k in range(len(ag) - 1):
        z = np.concatenate([y, [r[k], ag[k], (ag[k + 1] - ag[k]) / dt]])
        y = (Phi @ z)[:2 * n]
        out[k + 1] = y[0]
    return out


def simulate_rk4(M, C, K, b, g, n, ag, r, dt):
    """Classical RK4 on y = [u, v]; a_g linear and r held within the step."""
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])
    fb = np.concatenate([np.zeros(n), -Mi @ b])
    fg = np.concatenate([np.zeros(n), -Mi @ g])
    y = np.zeros(2 * n)
    out = np.zeros(len(ag))
    for k in range(len(ag) - 1):
        def f(s, y):
            return A @ y + fb * r[k] + fg * (ag[k] + (ag[k + 1] - ag[k]) * s / dt)
        k1 = f(0.0, y)
        k2 = f(dt / 2, y + dt / 2 * k1)
        k3 = f(dt / 2, y + dt / 2 * k2)
        k4 = f(dt, y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[k + 1] = y[0]
    return out


def main(out, mass, stiff, at2, scale, zeta, me, ce, ke, exact_bound=None):
    M = scipy.io.mmread(mass).toarray()
    K = scipy.io.mmread(stiff).toarray()
    n = M.shape[0]
    w2, phi = sl.eigh(K, M)
    phi = phi / np.sqrt(np.diag(phi.T @ M @ phi))
    C = M @ phi @ np.diag(2 * zeta * np.sqrt(w2)) @ phi.T @ M
    data = np.genfromtxt(f"{out}/timeseries.csv", delimiter=",", names=True)
    x = data["x_target_0"]
    r = data["r_meas_0"]
    # The csv's t has 6 decimals; the step is the simulation rate's.
    with open(f"{out}/summary.json") as f:
        dt = 1.0 / json.load(f)["sim_rate_hz"]
    t = np.arange(len(x)) * dt
    gdt, acc = read_at2(at2)
    ag = np.interp(t, np.arange(len(acc)) * gdt, acc * scale)
    e1 = np.zeros(n)
    e1[0] = 1.0
    g = M @ np.ones(n)
    errors = []

    rk4 = simulate_rk4(M, C, K, e1, g, n, ag, r, dt)
    rk4_err = np.max(np.abs(x - rk4)) / np.max(np.abs(rk4))
    if not rk4_err <= 1e-7:
        errors.append(f"numerics: max difference from RK4 {rk4_err:.3e} of the peak > 1e-7")
    ref = simulate(step_matrix(M, C, K, e1, g, dt), n, ag, r, dt)
    num_err = np.max(np.abs(x - ref)) / np.max(np.abs(ref))
    if not num_err <= 1e-6:
        errors.append(f"numerics: max error from the exact solution {num_err:.3e} of the peak > 1e-6")
    if exact_bound is not None and not num_err <= exact_bound:
        errors.append(f"numerics: max error from the exact solution {num_err:.3e} of the peak > {exact_bound:g}")

    Mh, Ch, Kh = M.copy(), C.copy(), K.copy()
    Mh[0, 0] += me
    Ch[0, 0] += ce
    Kh[0, 0] += ke
    hyb = simulate(step_matrix(Mh, Ch, Kh, np.zeros(n), g, dt), n, ag, np.zeros(len(t)), dt)
    phys = np.sqrt(np.sum((x - hyb) ** 2) / np.sum(hyb ** 2)) * 100
    if not phys <= 10.0:
        errors.append(f"physics: RMS difference {phys:.3f} % > 10 %")
    bare = simulate(step_matrix(M, C, K, np.zeros(n), g, dt), n, ag, np.zeros(len(t)), dt)
    seen = np.sqrt(np.sum((x - bare) ** 2) / np.sum(bare ** 2)) * 100
    if not seen >= 12.0:
        errors.append(f"physics: the run is within {seen:.3f} % (< 12 %) of the structure without the specimen")
    for e in errors:
        print("check_benchmark_3dof:", e)
    print(f"check_benchmark_3dof: {len(t)} steps, peak floor-1 drift {np.max(np.abs(x)) * 1e3:.3f} mm; numerics "
          f"{rk4_err:.2e} (RK4), {num_err:.2e} (exact) of the peak; physics RMS {phys:.3f} % (without the specimen {seen:.2f} %): {'ok' if not errors else 'MISMATCH'}")
    return 1 if errors else 0


if __name__ == "__main__":
    a = sys.argv[1:]
    sys.exit(main(a[0], a[1], a[2], a[3], *map(float, a[4:10])))
