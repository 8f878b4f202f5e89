#!/usr/bin/python3
"""marths report DIR: the plots and the summary table of a recorded run.

Reads DIR/record.mat (MAT v7.3, i.e. HDF5, written by marths-recorder) and
writes into DIR:
  target_vs_measured.png  x_target and x_meas per excited DOF
  tracking_error.png      x_meas - x_target per excited DOF
  sync_subspace.png       x_meas against x_target (synchronization subspace, paper Fig. 10)
  restoring_force.png     r_meas against x_meas (hysteresis of the physical substructure)
  loop_timing.png         one-way latency of the loop topics (recv - send) and the
                          services' loop period statistics
  report.md               Eq. 5 RMS error, peak error, J1 delay, J2 and J3 per DOF,
                          Eq. 5 per DOF in 1 s windows (summary.json's windows),
                          samples recorded per topic, index gaps
"""
import os
import sys

DOF = ["x", "y", "z", "rx", "ry", "rz"]
UNIT = ["mm", "mm", "mm", "mrad", "mrad", "mrad"]
FORCE_UNIT = ["N", "N", "N", "N m", "N m", "N m"]


def fail(msg):
    print(f"marths report: error: {msg}", file=sys.stderr)
    sys.exit(2)


try:
    import numpy as np
except ImportError:
    fail("numpy is missing (apt-get install python3-numpy)")
try:
    import matplotlib
    matplotlib.use("Agg")  # no display: files only
    import matplotlib.pyplot as plt
except ImportError:
    fail("matplotlib is missing (apt-get install python3-matplotlib)")
try:
    import h5py
except ImportError:
    fail("h5py is missing (apt-get install python3-h5py)")


def read_group(f, name, path):
    if name not in f:
        fail(f"{path}: no /{name} in the record")
    return {k: f[name][k][()] for k in f[name]}


def align(target, restoring):
    """Rows of both topics by step, over the contiguous run from step 0."""
    ts, rs = target["step"].astype(np.int64), restoring["step"].astype(np.int64)
    common, it, ir = np.intersect1d(ts, rs, return_indices=True)
    n = 0
    while n < len(common) and common[n] == n:
        n += 1
    return common[:n], it[:n], ir[:n]


def delay_s(meas, target, dt):
    """J1: lag of the maximum cross-correlation of meas against target, refined by a parabola."""
    n = len(target)
    if n < 3:
        return float("nan")
    m = meas - meas.mean()
    t = target - target.mean()
    maxlag = min(n - 1, int(0.5 / dt))  # delays beyond 0.5 s are not tracking
    lags = np.arange(0, maxlag + 1)
    c = np.array([np.dot(m[k:], t[: n - k]) for k in lags])
    k = int(np.argmax(c))
    frac = 0.0
    if 0 < k < len(c) - 1:
        den = c[k - 1] - 2 * c[k] + c[k + 1]
        if den != 0:
            frac = 0.5 * (c[k - 1] - c[k + 1]) / den
    return (k + frac) * dt


def metrics(meas, target, dt):
    e = meas - target
    rms = np.sqrt(np.sum(e**2) / np.sum(target**2)) * 100.0  # Eq. 5
    peak = np.max(np.abs(e)) / np.max(np.abs(target)) * 100.0
    j2 = np.std(e) / np.std(target) * 100.0  # benchmark J2: std-normalised RMS (F4_evaluation.m)
    j3 = peak  # benchmark J3: peak error / peak target
    return {"rms": rms, "peak": peak, "j1_ms": delay_s(meas, target, dt) * 1e3, "j2": j2, "j3": j3}


def benchmark_lines(out):
    """The RTHS benchmark's J1..J9 of the run (summary.json's benchmark_j,
    evaluation.benchmark_j), beside Eq. 5; nothing when it was not asked."""
    path = os.path.join(out, "summary.json")
    if not os.path.exists(path):
        return []
    import json
    with open(path) as fh:
        b = json.load(fh).get("benchmark_j")
    if not b:
        return []
    if "error" in b:
        return [f"RTHS benchmark criteria not computed: {b['error']}"]
    c = b["criteria"]
    fmt = lambda v: "n/a" if v is None else f"{v:.3f}"  # noqa: E731
    return [f"RTHS benchmark criteria over {b['steps']} steps ({'whole record' if b['complete'] else 'stopped early'}; "
            f"reference: {b['reference']})", "",
            "| J1 ms | J2 % | J3 % | J4 % | J5 % | J6 % | J7 % | J8 % | J9 % |", "|---|---|---|---|---|---|---|---|---|",
            "| " + " | ".join(f"{c['J1']:.1f}" if k == "J1" and c[k] is not None else fmt(c[k])
                             for k in [f"J{i}" for i in range(1, 10)]) + " |",
            "", "J1 delay of x_m against x_t; J2/J3 tracking (std-normalised RMS, peak); J4/J5 floor 1, J6/J7 RMS and "
            "J8/J9 peak of floors 2 and 3, against the whole structure (docs/benchmark.md)."]


def window_lines(out):
    """Eq. 5 per DOF in consecutive windows of the record (summary.json's
    windows, as marths run computed them); a quiet window (its target RMS
    below quiet_below of the record's) in parentheses. Nothing for a summary
    without them."""
    path = os.path.join(out, "summary.json")
    if not os.path.exists(path):
        return []
    import json
    with open(path) as fh:
        w = json.load(fh).get("windows")
    if not w or not w.get("start_s"):
        return []
    dofs = [d for d in DOF if w["per_dof"].get(d)]
    if not dofs:
        return []
    lines = [f"Eq. 5 in {w['window_s']:g} s windows, % (in parentheses: quiet, the window's target RMS below "
             f"{w['quiet_below']:g} of the record's, where the sensors' noise dominates the ratio)", "",
             "| window s | " + " | ".join(dofs) + " |", "|---|" + "---|" * len(dofs)]
    for i, (b, e) in enumerate(zip(w["start_s"], w["end_s"])):
        cells = []
        for d in dofs:
            x = w["per_dof"][d]
            v = x["rms_error_pct"][i]
            txt = "n/a" if v is None else f"{v:.3f}"
            cells.append(f"({txt})" if x["quiet"][i] else txt)
        lines.append(f"| {b:g}-{e:g} | " + " | ".join(cells) + " |")
    return lines


def scale(d):
    return 1e3  # m -> mm, rad -> mrad


def main():
    if len(sys.argv) != 2:
        print("usage: report.py DIR", file=sys.stderr)
        sys.exit(2)
    out = sys.argv[1]
    path = os.path.join(out, "record.mat")
    if not os.path.exists(path):
        fail(f"{path} not found (was the run made with --no-recorder?)")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        fail(f"{path}: cannot open as HDF5: {e}")
    with f:
        target = read_group(f, "Target", path)
        restoring = read_group(f, "Restoring", path)
        daq = read_group(f, "DaqSample", path)
        cmd = read_group(f, "ActuatorCommand", path)
        status = read_group(f, "ServiceStatus", path)
        counts = {g: {k: int(f[g][k][0]) for k in f[g]} for g in ("counts_recorded", "counts_published") if g in f}
        sizes = {g: len(f[g]["send_time_ns"]) for g in f if "send_time_ns" in f[g]}

    steps, it, ir = align(target, restoring)
    if len(steps) < 3:
        fail(f"{path}: fewer than 3 steps with both Target and Restoring")
    t = target["t"][it]
    xt = target["x"][it]
    xm = restoring["x_meas"][ir]
    rm = restoring["r_meas"][ir]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    excited = [d for d in range(6) if np.max(np.abs(xt[:, d])) > 0]
    if not excited:
        fail(f"{path}: the target is zero in every DOF")
    written = []

    def save(fig, name):
        p = os.path.join(out, name)
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)

    n = len(excited)
    fig, axes = plt.subplots(n, 1, figsize=(10, 3 * n), squeeze=False)
    for ax, d in zip(axes[:, 0], excited):
        ax.plot(t, xt[:, d] * scale(d), label="target", lw=1.0)
        ax.plot(t, xm[:, d] * scale(d), label="measured", lw=0.8)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"{DOF[d]} ({UNIT[d]})")
        ax.legend(loc="upper right")
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_title("Target against measured displacement")
    save(fig, "target_vs_measured.png")

    fig, axes = plt.subplots(n, 1, figsize=(10, 3 * n), squeeze=False)
    for ax, d in zip(axes[:, 0], excited):
        ax.plot(t, (xm[:, d] - xt[:, d]) * scale(d), lw=0.8, color="tab:red")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"error {DOF[d]} ({UNIT[d]})")
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_title("Tracking error x_meas - x_target")
    save(fig, "tracking_error.png")

    fig, axes = plt.subplots(1, n, figsize=(5 * n, 5), squeeze=False)
    for ax, d in zip(axes[0, :], excited):
        lim = np.max(np.abs(np.concatenate([xt[:, d], xm[:, d]]))) * scale(d) * 1.05
        ax.plot(xt[:, d] * scale(d), xm[:, d] * scale(d), lw=0.6)
        ax.plot([-lim, lim], [-lim, lim], "k--", lw=0.8, label="perfect synchronization")
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_xlabel(f"x_target {DOF[d]} ({UNIT[d]})")
        ax.set_ylabel(f"x_meas {DOF[d]} ({UNIT[d]})")
        ax.legend(loc="upper left")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"Synchronization subspace, {DOF[d]}")
    save(fig, "sync_subspace.png")

    fig, axes = plt.subplots(1, n, figsize=(5 * n, 4.5), squeeze=False)
    for ax, d in zip(axes[0, :], excited):
        ax.plot(xm[:, d] * scale(d), rm[:, d], lw=0.6, color="tab:green")
        ax.set_xlabel(f"x_meas {DOF[d]} ({UNIT[d]})")
        ax.set_ylabel(f"r_meas {DOF[d]} ({FORCE_UNIT[d]})")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"Restoring force against displacement, {DOF[d]}")
    save(fig, "restoring_force.png")

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    ax = axes[0]
    for name, g in (("Target", target), ("Restoring", restoring), ("ActuatorCommand", cmd), ("DaqSample", daq)):
        lat = (g["recv_time_ns"].astype(np.int64) - g["send_time_ns"].astype(np.int64)) / 1e3
        if len(lat):
            # Log-spaced bins over the whole range: the tail (the maxima the
            # summary reports) is in the plot, not clipped into its last bin.
            lo, hi = max(1.0, float(np.min(lat))), max(2.0, float(np.max(lat)))
            bins = np.geomspace(lo, hi * 1.001, 120)
            ax.hist(np.clip(lat, lo, None), bins=bins, histtype="step",
                    label=f"{name} (p99 {np.percentile(lat, 99):.0f} us, max {np.max(lat):.0f} us)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("recorder receive - send time (us)")
    ax.set_ylabel("samples")
    ax.set_title("One-way latency to the recorder")
    ax.legend(fontsize=8)
    ax = axes[1]
    names = [bytes(s).rstrip(b"\0").decode() for s in status["service"]] if len(status["service"]) else []
    last = {}
    for i, s in enumerate(names):
        if status["loop_cycles"][i] > 0:
            last[s] = i
    if last:
        labels = sorted(last)
        keys = [("loop_period_min_ns", "min"), ("loop_period_p50_ns", "p50"), ("loop_period_p99_ns", "p99"),
                ("loop_period_max_ns", "max")]
        w = 0.8 / len(keys)
        for j, (k, lab) in enumerate(keys):
            vals = [status[k][last[s]] / 1e3 for s in labels]
            ax.bar(np.arange(len(labels)) + j * w, vals, w, label=lab)
        ax.set_xticks(np.arange(len(labels)) + 0.4 - w / 2)
        ax.set_xticklabels(labels)
        # A service that runs on its inputs (numsub answers each Restoring)
        # has cycles but no timer period: say so instead of an empty column.
        for i, s in enumerate(labels):
            if all(status[k][last[s]] == 0 for k, _ in keys):
                ax.text(i + 0.4 - w / 2, 0.5, "no timer:\nruns on its inputs", ha="center", va="bottom", fontsize=8,
                        transform=ax.get_xaxis_transform())
        ax.set_yscale("log")
        ax.set_ylabel("loop period (us)")
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no loop statistics in ServiceStatus", ha="center", va="center")
    ax.set_title("Loop period (final ServiceStatus)")
    save(fig, "loop_timing.png")

    lines = [f"# marths report: {out}", "", f"{len(steps)} contiguous steps (0..{steps[-1]}), dt = {dt * 1e3:.4g} ms", "",
             "| DOF | RMS error % (Eq. 5) | peak error % | J1 delay ms | J2 % | J3 % |",
             "|---|---|---|---|---|---|"]
    for d in excited:
        m = metrics(xm[:, d], xt[:, d], dt)
        lines.append(f"| {DOF[d]} | {m['rms']:.3f} | {m['peak']:.2f} | {m['j1_ms']:.2f} | {m['j2']:.2f} | {m['j3']:.3f} |")
    lines += ["", "J2 = std(x_meas - x_target) / std(x_target), J3 = max|x_meas - x_target| / max|x_target| "
              "(RTHS benchmark); J1 = lag of the maximum cross-correlation.", ""]
    lines += benchmark_lines(out)
    lines += [""] + window_lines(out)
    lines += ["",
              "| topic | recorded | published |", "|---|---|---|"]
    rec = counts.get("counts_recorded", sizes)
    pub = counts.get("counts_published", {})
    for k in sorted(rec):
        lines.append(f"| {k} | {rec[k]} | {pub.get(k, 'n/a')} |")
    lines += ["", "Plots: " + ", ".join(os.path.basename(p) for p in written), ""]
    with open(os.path.join(out, "report.md"), "w") as fh:
        fh.write("\n".join(lines))
    print("\n".join(lines))
    for p in written:
        print(f"wrote {p}")


if __name__ == "__main__":
    main()
