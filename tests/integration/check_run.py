#!/usr/bin/python3
"""Independent check of a `marths run` output folder with numpy.

Recomputes Eq. 5 and the J1 delay from timeseries.csv and compares them with
summary.json; checks that every step is there. Exit 0 when all agree.
Usage: check_run.py DIR
"""
import json
import sys

import numpy as np


def main(out):
    with open(f"{out}/summary.json") as f:
        s = json.load(f)
    data = np.genfromtxt(f"{out}/timeseries.csv", delimiter=",", names=True)
    errors = []
    if len(data) != s["steps_planned"] or s["steps_completed"] != s["steps_planned"]:
        errors.append(f"rows {len(data)}, planned {s['steps_planned']}, completed {s['steps_completed']}")
    dof = ["x", "y", "z", "rx", "ry", "rz"].index(s["excited_dof"])
    tgt, meas = data[f"x_target_{dof}"], data[f"x_meas_{dof}"]
    rms = np.sqrt(np.sum((meas - tgt) ** 2) / np.sum(tgt ** 2)) * 100
    if abs(rms - s["rms_error_pct"]) > 1e-3 * max(1.0, rms):
        errors.append(f"RMS: numpy {rms:.5f} %, summary {s['rms_error_pct']:.5f} %")
    dt = 1.0 / s["sim_rate_hz"]
    lags = np.arange(0, int(0.1 / dt) + 1)
    corr = np.array([np.dot(meas[l:], tgt[: len(tgt) - l]) for l in lags])
    i = int(np.argmax(corr))
    frac = 0.0
    if 0 < i < len(lags) - 1:
        cm, c0, cp = corr[i - 1], corr[i], corr[i + 1]
        frac = 0.5 * (cm - cp) / (cm - 2 * c0 + cp)
    j1 = (i + frac) * dt * 1e3
    if abs(j1 - s["j1_delay_ms"]) > 0.01:
        errors.append(f"J1: numpy {j1:.4f} ms, summary {s['j1_delay_ms']:.4f} ms")
    t = data["t"]
    if not np.allclose(np.diff(t), dt, atol=2e-6):
        errors.append("time column is not uniform at the simulation step")
    for e in errors:
        print("check_run:", e)
    print(f"check_run: {len(data)} rows, RMS {rms:.4f} %, J1 {j1:.3f} ms: {'ok' if not errors else 'MISMATCH'}")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
