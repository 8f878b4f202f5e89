#!/usr/bin/python3
"""Compensation modes compared on the same runs: the paper example
and the multi-axial case, each run in lockstep once per mode given with
--modes (any value of controller.compensation: none, feedforward,
extrapolation, ff+fb, ...), with the same controller file for every mode but
none. Writes into --out:
  CASE/MODE/           each run (marths run's record, summary.json, timeseries.csv)
  table.md             per case, mode and DOF: RMS error (Eq. 5), peak error, J1
  results.json         the same numbers
  CASE_tracking.png    paper Fig. 9: target against measured (a window of the
                       strong motion) and the tracking error, per DOF and mode
  CASE_sync.png        paper Fig. 10: the synchronization subspace, measured
                       against target per DOF (the diagonal is perfect tracking)
A DOF is counted for the issue's multi-axial goal when its target peak
exceeds 100 times its sensor resolution: one step of the 16-bit string pots
(range +-ext range) carried to that DOF through the nominal string-pot
kinematics at rest (`marths kinematics ik`, finite differences).

Usage:
  compare_compensation.py [--modes none feedforward extrapolation] [--cases paper multiaxial]
      [--model MODEL.json | --controller CONTROLLER.json]
      [--out runs/compare] [--domain N] [--bin build/bin] [--set KEY=VALUE ...] [--plots-only]
Without --model or --controller each case's feedforward is designed from its
own identified box (CASE_MODELS), with the case's LQG weights (CASE_WEIGHTS)
for ff+fb: the paper example runs the uncalibrated box
(data/models/paper-sdof-model.json), the multi-axial case the calibrated one
(its controller.calibration; data/models/paper-sdof-calibrated-model.json).
Needs python3-numpy and python3-matplotlib (Debian).
"""
import argparse
import json
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.normpath(os.path.join(HERE, ".."))
CASES = {
    "paper": os.path.join(SRC, "deploy/examples/paper-sdof.yaml"),
    "multiaxial": os.path.join(SRC, "deploy/examples/multiaxial-3d.yaml"),
}
# The model of the box as each case runs it (calibrated or not).
CASE_MODELS = {
    "paper": os.path.join(SRC, "data/models/paper-sdof-model.json"),
    "multiaxial": os.path.join(SRC, "data/models/paper-sdof-calibrated-model.json"),
}
# The LQG weights of each case's ff+fb (the multi-axial one adds a roll-off:
# README, ff+fb section); the feedforward half does not depend on them.
CASE_WEIGHTS = {
    "paper": os.path.join(SRC, "data/models/paper-sdof-lqg.yaml"),
    "multiaxial": os.path.join(SRC, "data/models/multiaxial-3d-lqg.yaml"),
}
DOF = ["x", "y", "z", "rx", "ry", "rz"]
# Display units: mm for translations, mrad for rotations.
UNIT = [1e3, 1e3, 1e3, 1e3, 1e3, 1e3]
UNIT_NAME = ["mm", "mm", "mm", "mrad", "mrad", "mrad"]
EXT_RANGE = 0.0508  # plant.ext.range of the examples (m), 16 bit over +-range
EXT_BITS = 16


def run(cmd, may_fail=False, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if r.returncode != 0 and not may_fail:
        sys.exit(f"compare_compensation: {' '.join(cmd)} failed (exit {r.returncode}):\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
    return r.stdout if not may_fail else r


def stop_reason(run_dir):
    """The controller's or the plant's first fatal line, for a run that stopped early."""
    for word in ("fatal", "error"):  # an interlock first: a peer lost is its consequence
        for name in ("controller.log", "plant.log", "numsub.log"):
            try:
                with open(os.path.join(run_dir, name)) as f:
                    for line in f:
                        if word in line:
                            return line.strip()
            except OSError:
                pass
    return "stopped early"


def resolution(bin_dir):
    """Per DOF, the largest change one string-pot LSB makes in it (m, rad)."""
    def pots(pose):
        out = run([os.path.join(bin_dir, "marths"), "kinematics", "ik", *[f"{v:.12g}" for v in pose], "--json"])
        return np.array(json.loads(out)["string_pots"])
    h = 1e-6
    base = pots([0.0] * 6)
    jac = np.zeros((6, 6))
    for d in range(6):
        p = [0.0] * 6
        p[d] = h
        jac[:, d] = (pots(p) - base) / h
    lsb = 2 * EXT_RANGE / 2 ** EXT_BITS
    return np.abs(np.linalg.inv(jac)).max(axis=1) * lsb


def delay_s(meas, target, dt, max_lag=0.1):
    """J1 as marths computes it: lag of the cross-correlation peak, parabola-refined."""
    n = len(target)
    lags = np.arange(0, int(round(max_lag / dt)) + 1)
    c = np.array([np.dot(meas[l:], target[:n - l]) for l in lags])
    i = int(np.argmax(c))
    if 0 < i < len(c) - 1:
        den = c[i - 1] - 2 * c[i] + c[i + 1]
        frac = 0.5 * (c[i - 1] - c[i + 1]) / den if den != 0 else 0.0
        return (i + frac) * dt
    return i * dt


def load(run_dir):
    d = np.genfromtxt(os.path.join(run_dir, "timeseries.csv"), delimiter=",", names=True)
    t = d["t"] if "t" in d.dtype.names else np.arange(len(d)) / 1024.0
    tgt = np.stack([d[f"x_target_{i}"] for i in range(6)], 1)
    meas = np.stack([d[f"x_meas_{i}"] for i in range(6)], 1)
    return t, tgt, meas


def metrics(t, tgt, meas):
    dt = float(np.median(np.diff(t)))
    out = []
    for i in range(6):
        x, y = tgt[:, i], meas[:, i]
        peak = np.abs(x).max()
        if peak == 0:
            out.append(None)
            continue
        out.append({
            "target_peak": float(peak),
            "rms_error_pct": float(100 * np.sqrt(np.sum((y - x) ** 2) / np.sum(x ** 2))),
            "peak_error_pct": float(100 * np.abs(y - x).max() / peak),
            "j1_delay_ms": float(1e3 * delay_s(y, x, dt)),
        })
    return out


def plots(case, modes, data, counted, out_dir, ref, stopped):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    dofs = [i for i in range(6) if counted[i]]
    colors = {m: c for m, c in zip(modes, ["tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown"])}
    # Fig. 9: tracking (a window around the target's largest excursion) and error.
    fig, ax = plt.subplots(len(dofs), 2, figsize=(13, 2.3 * len(dofs) + 0.8), squeeze=False)
    t0 = data[ref][0]
    label = {m: (f"{m} (stopped at {stopped[m][0]:.1f} s)" if m in stopped else m) for m in modes}
    for r, i in enumerate(dofs):
        tgt = data[ref][1][:, i]
        c = t0[int(np.argmax(np.abs(tgt)))]
        w = (t0 >= c - 1.0) & (t0 <= c + 1.0)
        a = ax[r][0]
        # Each mode's own target (the hybrid response differs by mode): dashed, measured solid.
        for m in modes:
            t, tg, me = data[m]
            ww = (t >= c - 1.0) & (t <= c + 1.0)
            a.plot(t[ww], UNIT[i] * tg[ww, i], "--", color="k" if m == ref else colors[m], lw=2.0 if m == ref else 1.2,
                   label=f"target, {label[m]}")
            a.plot(t[ww], UNIT[i] * me[ww, i], "-", color=colors[m], lw=1.0, label=f"measured, {label[m]}")
        a.set_ylabel(f"{DOF[i]} ({UNIT_NAME[i]})")
        a.grid(alpha=0.3)
        b = ax[r][1]
        for m in modes:
            t, tg, me = data[m]
            b.plot(t, UNIT[i] * (me[:, i] - tg[:, i]), "-", color=colors[m], lw=0.6, label=label[m])
        b.set_ylabel(f"error {DOF[i]} ({UNIT_NAME[i]})")
        b.grid(alpha=0.3)
        if r == 0:
            a.set_title("tracking: target (dashed) and measured, 2 s around the largest target")
            b.set_title("tracking error, measured - target")
            a.legend(fontsize=7, loc="best")
            b.legend(fontsize=7, loc="best")
    ax[-1][0].set_xlabel("time (s)")
    ax[-1][1].set_xlabel("time (s)")
    fig.suptitle(f"{case}: tracking per compensation mode (paper Fig. 9)")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, f"{case}_tracking.png"), dpi=110)
    plt.close(fig)
    # Fig. 10: synchronization subspace.
    cols = min(3, len(dofs))
    rows = (len(dofs) + cols - 1) // cols
    fig, ax = plt.subplots(rows, cols, figsize=(4.3 * cols, 4.1 * rows), squeeze=False)
    for k, i in enumerate(dofs):
        a = ax[k // cols][k % cols]
        lim = 0.0
        for m in modes:
            t, tg, me = data[m]
            a.plot(UNIT[i] * tg[:, i], UNIT[i] * me[:, i], "-", color=colors[m], lw=0.5, label=label[m])
            lim = max(lim, UNIT[i] * np.abs(tg[:, i]).max(), UNIT[i] * np.abs(me[:, i]).max())
        a.plot([-lim, lim], [-lim, lim], "k--", lw=0.8)
        a.set_xlim(-lim, lim)
        a.set_ylim(-lim, lim)
        a.set_aspect("equal")
        a.set_xlabel(f"target {DOF[i]} ({UNIT_NAME[i]})")
        a.set_ylabel(f"measured {DOF[i]} ({UNIT_NAME[i]})")
        a.grid(alpha=0.3)
        if k == 0:
            a.legend(fontsize=7, loc="upper left")
    for k in range(len(dofs), rows * cols):
        ax[k // cols][k % cols].axis("off")
    fig.suptitle(f"{case}: synchronization subspace (paper Fig. 10)")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, f"{case}_sync.png"), dpi=110)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--modes", nargs="+", default=["none", "feedforward", "extrapolation"])
    ap.add_argument("--cases", nargs="+", default=["paper", "multiaxial"], choices=sorted(CASES))
    ap.add_argument("--model", help="marths sysid's model.json for every case (designed here with marths design); "
                    "default: each case's own (CASE_MODELS)")
    ap.add_argument("--controller", help="a controller file for controller.model instead of designing one")
    ap.add_argument("--out", default="runs/compare")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--bin", default=os.path.join(SRC, "build/bin"))
    ap.add_argument("--set", action="append", default=[], help="more --set KEY=VALUE for every run")
    ap.add_argument("--plots-only", action="store_true", help="use the runs already in --out")
    ap.add_argument("--no-recorder", action="store_true", help="runs without marths-recorder (timeseries.csv is enough here)")
    ap.add_argument("--reuse", action="store_true", help="run only the cases and modes that have no summary.json yet")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    controllers = {}
    for case in a.cases:
        if a.controller:
            controllers[case] = a.controller
            continue
        model = a.model or CASE_MODELS[case]
        controllers[case] = os.path.join(a.out, f"controller_{case}.json")
        if not a.plots_only:
            run([os.path.join(a.bin, "marths"), "design", model, "--out", controllers[case],
                 "--weights", CASE_WEIGHTS[case]])
    res = resolution(a.bin)
    results = {"resolution": dict(zip(DOF, res.tolist())),
               "controllers": {c: os.path.abspath(p) for c, p in controllers.items()}, "cases": {}}
    lines = ["| case | mode | DOF | target peak | RMS error (Eq. 5) | peak error | J1 |", "|---|---|---|---|---|---|---|"]
    for case in a.cases:
        data, stopped = {}, {}
        for m in a.modes:
            rd = os.path.join(a.out, case, m)
            if not a.plots_only and not (a.reuse and os.path.exists(os.path.join(rd, "summary.json"))):
                cmd = [os.path.join(a.bin, "marths"), "run", CASES[case], "--out", rd, "--mode", "lockstep",
                       "--no-progress", "--set", f"test.domain_id={a.domain}", "--set", f"controller.compensation={m}"]
                if a.no_recorder:
                    cmd.append("--no-recorder")
                if m != "none":
                    cmd += ["--set", f"controller.model={os.path.abspath(controllers[case])}"]
                for s in a.set:
                    cmd += ["--set", s]
                print(f"compare_compensation: {case} / {m} ...", file=sys.stderr, flush=True)
                run(cmd, may_fail=True)
            with open(os.path.join(rd, "summary.json")) as f:
                s = json.load(f)
            if s["steps_completed"] != s["steps_planned"]:
                # Not a failure of the comparison: an unstable mode is a result. Its rows say so.
                stopped[m] = (s["steps_completed"] / s["sim_rate_hz"], stop_reason(rd))
            data[m] = load(rd)
        full = [m for m in a.modes if m not in stopped] or a.modes
        tgt = data[full[0]][1]
        peaks = np.abs(tgt).max(axis=0)
        counted = peaks > 100 * res
        results["cases"][case] = {"counted_dofs": [DOF[i] for i in range(6) if counted[i]], "modes": {},
                                  "stopped": {m: {"at_s": t, "reason": why} for m, (t, why) in stopped.items()}}
        for m in a.modes:
            if m in stopped:
                t, why = stopped[m]
                lines.append(f"| {case} | {m} | all | | stopped at t = {t:.2f} s: {why} | | |")
                continue
            mm = metrics(*data[m])
            results["cases"][case]["modes"][m] = dict(zip(DOF, mm))
            for i in range(6):
                if not counted[i] or mm[i] is None:
                    continue
                e = mm[i]
                lines.append(f"| {case} | {m} | {DOF[i]} | {UNIT[i] * e['target_peak']:.3f} {UNIT_NAME[i]} | "
                             f"{e['rms_error_pct']:.3f} % | {e['peak_error_pct']:.2f} % | {e['j1_delay_ms']:.2f} ms |")
        skipped = [f"{DOF[i]} (peak {UNIT[i] * peaks[i]:.4f} {UNIT_NAME[i]}, 100 x resolution "
                   f"{UNIT[i] * 100 * res[i]:.4f})" for i in range(6) if not counted[i] and peaks[i] > 0]
        if skipped:
            results["cases"][case]["below_threshold"] = skipped
        plots(case, a.modes, data, counted, a.out, full[0], stopped)
    text = "\n".join(lines) + "\n"
    with open(os.path.join(a.out, "table.md"), "w") as f:
        f.write(text)
    with open(os.path.join(a.out, "results.json"), "w") as f:
        json.dump(results, f, indent=1)
    print(text)
    print("resolution (one string-pot LSB): " +
          ", ".join(f"{DOF[i]} {UNIT[i] * res[i]:.5f} {UNIT_NAME[i]}" for i in range(6)))
    for case in a.cases:
        if "below_threshold" in results["cases"][case]:
            print(f"{case}: not counted: " + "; ".join(results["cases"][case]["below_threshold"]))


if __name__ == "__main__":
    main()
