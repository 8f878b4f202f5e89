#!/usr/bin/python3
"""The paper example with feedforward (designed on the nominal rig's model)
on perturbed emulated plants: per actuator, one draw of the RTHS
benchmark's uncertainty (one sigma: beta1 +-3.3, beta2 +-3.3e3, a3 +-1.3,
a3 kept >= 0.1) and the specimen stiffness +-20 %, numpy's default_rng(seed).
Prints RMS (Eq. 5), peak error and J1 per seed. Not a test (about 40 s a
run in lockstep); the draws are made here with --set, not by the plant.
Usage: compensation_perturbed.py CONTROLLER.json [--seeds 1 2 3 4 5] [--domain N] [--mode feedforward|none]
"""
import argparse
import json
import os
import subprocess
import sys

import numpy as np

ap = argparse.ArgumentParser()
ap.add_argument("controller")
ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
ap.add_argument("--domain", type=int, default=0)
ap.add_argument("--mode", default="feedforward")
ap.add_argument("--bin", default="build/bin")
ap.add_argument("--out", default="runs/perturbed")
a = ap.parse_args()
example = os.path.join(os.path.dirname(os.path.abspath(__file__)), "../deploy/examples/paper-sdof.yaml")
print(f"| seed | beta1 | beta2 | a3 | specimen k (N/mm) | RMS % | peak % | J1 ms |")
print("|---|---|---|---|---|---|---|---|")
for seed in a.seeds:
    rng = np.random.default_rng(seed)
    b1 = 425 + 3.3 * rng.standard_normal(6)
    b2 = 9.9976e4 + 3.3e3 * rng.standard_normal(6)
    a3 = np.maximum(0.1, 3.3 + 1.3 * rng.standard_normal(6))
    k = 19.9026 * (1 + 0.2 * rng.standard_normal())
    lst = lambda v: "[" + ", ".join(f"{x:.6g}" for x in v) + "]"
    out = os.path.join(a.out, f"{a.mode}_seed{seed}")
    cmd = [os.path.join(a.bin, "marths"), "run", example, "--out", out, "--mode", "lockstep", "--no-progress",
           "--set", f"test.domain_id={a.domain}", "--set", f"controller.compensation={a.mode}",
           "--set", f"plant.actuator.beta1={lst(b1)}", "--set", f"plant.actuator.beta2={lst(b2)}",
           "--set", f"plant.actuator.a3={lst(a3)}", "--set", f"plant.column.lateral_stiffness={k:.6g} N/mm"]
    if a.mode != "none":
        cmd += ["--set", f"controller.model={a.controller}"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        print(f"| {seed} | run failed (exit {r.returncode}): {r.stdout[-300:]} {r.stderr[-300:]} |")
        continue
    with open(os.path.join(out, "summary.json")) as f:
        s = json.load(f)
    print(f"| {seed} | {b1.min():.1f}-{b1.max():.1f} | {b2.min():.4g}-{b2.max():.4g} | {a3.min():.2f}-{a3.max():.2f} "
          f"| {k:.2f} | {s['rms_error_pct']:.3f} | {s['peak_error_pct']:.2f} | {s['j1_delay_ms']:.2f} |", flush=True)
