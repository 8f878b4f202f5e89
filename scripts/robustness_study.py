#!/usr/bin/python3
"""Tracking on perturbed plants: the multi-axial case
(deploy/examples/multiaxial-3d.yaml, calibrated box, 20 s) and the paper
example (deploy/examples/paper-sdof.yaml), lockstep, on the nominal plant and
on plant.uncertainty.seed 1..10, under every compensation mode given:
Eq. 5 per DOF (scripts/compare_compensation.py's metrics), worst DOF per run
over the DOFs whose target exceeds 100 x their sensor resolution, and for
the adaptive modes the error in windows as marths run reports it
(summary.json's windows: Eq. 5 per 1 s window, quiet windows marked) with
the largest non-quiet window of any counted DOF from 5 s on (the
adaptation's convergence). Prints Markdown tables (BENCHMARKS.md) and writes every
figure to OUT/results.json. Accuracy only (lockstep is deterministic): fine
on a loaded machine; run it niced.

Usage: nice -n 10 scripts/robustness_study.py [--cases multiaxial paper]
         [--modes feedforward ff+fb ff+fb+adaptive] [--seeds 0 1 .. 10] [--jobs 2]
         [--out runs/robustness] [--bin build/bin] [--domain 60] [--set KEY=VALUE ...]
seed 0 is the nominal plant. The controllers are designed here by the
README's commands (marths design MODEL --weights W).
"""
import argparse
import concurrent.futures as cf
import importlib.util
import json
import os
import subprocess
import sys

SRC = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
CASES = {
    "multiaxial": {
        "example": "deploy/examples/multiaxial-3d.yaml",
        "model": "data/models/paper-sdof-calibrated-model.json",
        "weights": "data/models/multiaxial-3d-lqg.yaml",
        "sets": ["controller.calibration=" + os.path.join(SRC, "data/lbcb/small_lbcb_calibration.yaml")],
        "goal": 1.5,
    },
    "paper": {
        "example": "deploy/examples/paper-sdof.yaml",
        "model": "data/models/paper-sdof-model.json",
        "weights": "data/models/paper-sdof-lqg.yaml",
        "sets": [],
        "goal": 0.6,
    },
}

ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
ap.add_argument("--cases", nargs="+", default=["multiaxial", "paper"], choices=sorted(CASES))
ap.add_argument("--modes", nargs="+", default=["feedforward", "ff+fb", "ff+fb+adaptive"])
ap.add_argument("--seeds", type=int, nargs="+", default=list(range(0, 11)))
ap.add_argument("--jobs", type=int, default=2, help="lockstep runs at a time")
ap.add_argument("--out", default="runs/robustness")
ap.add_argument("--bin", default=os.path.join(SRC, "build/bin"))
ap.add_argument("--domain", type=int, default=60, help="first DDS domain (one per concurrent run)")
ap.add_argument("--set", nargs="*", default=[], dest="sets", help="more --set for every run")
ap.add_argument("--reuse", action="store_true", help="take a run already in OUT (its summary.json) instead of running it")
ap.add_argument("--only-reuse", action="store_true", help="tables of the runs already in OUT only: run nothing")
a = ap.parse_args()

spec = importlib.util.spec_from_file_location("compare_compensation", os.path.join(SRC, "scripts/compare_compensation.py"))
compare = importlib.util.module_from_spec(spec)
spec.loader.exec_module(compare)
DOF = ["x", "y", "z", "rx", "ry", "rz"]
# The adaptation's goal: converged within the first 5 s of the record.
CONVERGED_S = 5.0
os.makedirs(a.out, exist_ok=True)
marths = os.path.join(a.bin, "marths")


def design(case):
    c = CASES[case]
    out = os.path.abspath(os.path.join(a.out, f"{case}-controller.json"))
    r = subprocess.run([marths, "design", os.path.join(SRC, c["model"]), "--weights", os.path.join(SRC, c["weights"]),
                        "--out", out], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"marths design for {case} failed:\n{r.stdout}{r.stderr}")
    return out


def run(job):
    case, mode, seed, ctl, slot = job
    c = CASES[case]
    out = os.path.abspath(os.path.join(a.out, f"{case}_{mode.replace('+', '_')}_seed{seed}"))
    sets = [f"test.domain_id={a.domain + slot}", f"controller.compensation={mode}", f"controller.model={ctl}",
            "qos.lease=5s"] + c["sets"] + a.sets
    if seed > 0:
        sets.append(f"plant.uncertainty.seed={seed}")
    cmd = [marths, "run", os.path.join(SRC, c["example"]), "--out", out, "--mode", "lockstep", "--no-progress"]
    for s in sets:
        cmd += ["--set", s]
    have = os.path.exists(os.path.join(out, "summary.json")) and os.path.exists(os.path.join(out, "timeseries.csv"))
    if (a.reuse or a.only_reuse) and have:
        r = subprocess.CompletedProcess(cmd, 0, "", "")
    elif a.only_reuse:
        return None
    else:
        r = subprocess.run(cmd, capture_output=True, text=True)
    res = {"case": case, "mode": mode, "seed": seed, "out": out, "exit": r.returncode}
    if r.returncode != 0:
        res["error"] = (r.stdout + r.stderr)[-400:]
        try:
            with open(os.path.join(out, "summary.json")) as f:
                res["stop"] = json.load(f).get("stop_reason", "")
        except OSError:
            pass
        return res
    t, tgt, meas = compare.load(out)
    m = compare.metrics(t, tgt, meas)
    per = {}
    for i, d in enumerate(DOF):
        if m[i] is not None and m[i]["target_peak"] > 100 * RES[i]:
            per[d] = m[i]["rms_error_pct"]
    worst = max(per, key=per.get)
    res["per_dof"] = per
    res["worst"] = [worst, per[worst]]
    # Eq. 5 in windows, as marths run reports them (summary.json's windows,
    # each window normalised by its own target, quiet ones marked): of the
    # counted DOFs, and the largest non-quiet window from CONVERGED_S on.
    with open(os.path.join(out, "summary.json")) as f:
        w = json.load(f).get("windows")
    if not w:
        res["windows_error"] = "summary.json has no windows (a run by an older marths): run it again"
        return res
    res["windows"] = {"window_s": w["window_s"], "start_s": w["start_s"], "per_dof": {d: w["per_dof"][d] for d in per}}
    late = {}
    for d in per:
        x = w["per_dof"][d]
        v = [p for p, q, b in zip(x["rms_error_pct"], x["quiet"], w["start_s"]) if not q and b >= CONVERGED_S]
        if v:
            late[d] = float("inf") if None in v else max(v)
    if late:
        d = max(late, key=late.get)
        res["after_converged"] = [d, late[d]]
    return res


RES = compare.resolution(a.bin)
controllers = {case: design(case) for case in a.cases}
jobs = [(case, mode, seed, controllers[case]) for case in a.cases for seed in a.seeds for mode in a.modes]
results = []
with cf.ThreadPoolExecutor(max_workers=a.jobs) as ex:
    # Each concurrent run has its own DDS domain: slot = index modulo jobs
    # would collide when runs finish out of order, so slots are handed out.
    free = list(range(a.jobs))
    pending = {}
    it = iter(jobs)
    def submit():
        job = next(it, None)
        if job is None:
            return False
        slot = free.pop()
        pending[ex.submit(run, (*job, slot))] = slot
        return True
    for _ in range(a.jobs):
        submit()
    while pending:
        done, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
        for fut in done:
            free.append(pending.pop(fut))
            r = fut.result()
            if r is None:  # --only-reuse: not run
                submit()
                continue
            results.append(r)
            tag = f"{r['worst'][1]:.3f} % ({r['worst'][0]})" if "worst" in r else f"failed: {r.get('stop', r.get('error', ''))[:120]}"
            print(f"{r['case']} seed {r['seed']} {r['mode']}: {tag}", file=sys.stderr, flush=True)
            submit()
with open(os.path.join(a.out, "results.json"), "w") as f:
    json.dump(results, f, indent=1)

for case in a.cases:
    goal = CASES[case]["goal"]
    print(f"\n{case}: worst DOF per seed, Eq. 5 % (goal < {goal} % on seeds 1-10; seed 0: nominal)\n")
    print("| seed | " + " | ".join(a.modes) + " |")
    print("|---|" + "---|" * len(a.modes))
    worst_of = {m: 0.0 for m in a.modes}
    for seed in a.seeds:
        cells = []
        for mode in a.modes:
            r = next((r for r in results if r["case"] == case and r["mode"] == mode and r["seed"] == seed), None)
            if r is None:
                cells.append("not run")
                continue
            if "worst" not in r:
                cells.append(f"failed ({r.get('stop', '')})")
                worst_of[mode] = float("inf")
                continue
            w = r["worst"]
            if seed > 0:
                worst_of[mode] = max(worst_of[mode], w[1])
            cells.append(f"{w[1]:.3f} ({w[0]})")
        label = "nominal" if seed == 0 else str(seed)
        print(f"| {label} | " + " | ".join(cells) + " |")
    print("| worst of seeds | " + " | ".join(f"{worst_of[m]:.3f}" for m in a.modes) + " |")
    for mode in a.modes:
        if "adaptive" not in mode:
            continue
        print(f"\n{case}, {mode}: the error in windows (summary.json's windows; quiet ones in parentheses), "
              f"and the largest non-quiet window of any counted DOF from {CONVERGED_S:g} s on (%)\n")
        for seed in a.seeds:
            r = next((r for r in results if r["case"] == case and r["mode"] == mode and r["seed"] == seed), None)
            if not r or "worst" not in r:
                continue
            if "windows" not in r:
                print(f"- seed {seed}: {r.get('windows_error', 'no windows')}")
                continue
            w, d = r["windows"], r["worst"][0]
            x = w["per_dof"][d]
            cells = ", ".join("n/a" if v is None else (f"({v:.3f})" if q else f"{v:.3f}")
                              for v, q in zip(x["rms_error_pct"], x["quiet"]))
            late = r.get("after_converged")
            tail = f"{late[1]:.3f} ({late[0]})" if late else "no non-quiet window"
            print(f"- seed {seed}: from {CONVERGED_S:g} s on at most {tail}; {d} in {w['window_s']:g} s windows: {cells}")
