#!/usr/bin/python3
"""The RTHS benchmark study: every compensation over the benchmark's cases,
records and plants, in lockstep, and its table and box plots.

For each case (deploy/examples/rths-benchmark-caseN.yaml), record (El Centro,
Kobe, Morgan Hill, each at the example's 40 %), plant (the nominal one and
--perturbed N drawn by plant.uncertainty.seed 1..N, the benchmark's sigmas)
and mode (none, benchmark_sample, feedforward, ff+fb, ff+fb+adaptive), one run:
`marths simulate` by default (the services' blocks in one process, in
lockstep's order: lockstep's record byte for byte, tests/integration/
test_simulate.py, in seconds rather than half a minute), or with --runner
lockstep `marths run --mode lockstep` over DDS. Its summary.json's
benchmark_j (J1-J9 against the whole structure) goes into OUT/results.json.
Then:

  DOCS/table.md          J1-J9 per case, record and mode: nominal; median and
                         worst over the perturbed plants; runs an interlock
                         stopped are marked, with when
  DOCS/box_J2_caseN.png  J2 and J4 over the perturbed plants, per record and
  DOCS/box_J4_caseN.png  mode (the nominal plant as a marker)

feedforward, ff+fb and ff+fb+adaptive use --controller, by default designed into OUT by
`marths design data/rths_benchmark/plant-model.json --weights
data/models/paper-sdof-lqg.yaml` (the checked-in model of the benchmark
plant; the plant is the same in every case, so one design serves all four). Runs already in OUT (a
summary.json there) are not run again: a study can be resumed.

  scripts/benchmark_study.py --out runs/benchmark [--cases 1 2 3 4]
      [--records elcentro kobe morgan_hill] [--perturbed 20]
      [--modes none benchmark_sample feedforward ff+fb ff+fb+adaptive] [--parallel 2]
      [--runner simulate|lockstep] [--domain 190] [--docs docs/benchmark] [--bin build/bin]
      [--per-seed] [--no-run]
"""
import argparse
import json
import os
import queue
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

SRC = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RECORDS = {"elcentro": "elcentro_unscaled.csv", "kobe": "kobe_unscaled.csv", "morgan_hill": "morgan_hill_unscaled.csv"}
MODES = ["none", "benchmark_sample", "feedforward", "ff+fb", "ff+fb+adaptive"]
DESIGNED = ("feedforward", "ff+fb", "ff+fb+adaptive")  # need controller.model
J = [f"J{i}" for i in range(1, 10)]


def one_run(a, case, record, seed, mode, domains):
    domain = domains.get()  # one domain per run in flight
    try:
        return run_in(a, case, record, seed, mode, domain)
    finally:
        domains.put(domain)


def run_in(a, case, record, seed, mode, domain):
    name = f"case{case}_{record}_{'nominal' if seed == 0 else f'seed{seed}'}_{mode.replace('+', '')}"
    out = os.path.join(a.out, name)
    summary = os.path.join(out, "summary.json")
    if not os.path.exists(summary) and not a.no_run:
        sets = ["qos.lease=5s", f"controller.compensation={mode}",
                f"ground_motion.file={os.path.join(SRC, 'data/rths_benchmark', RECORDS[record])}"]
        if seed:
            sets.append(f"plant.uncertainty.seed={seed}")
        if mode in DESIGNED:
            sets.append(f"controller.model={a.controller}")
        example = os.path.join(SRC, f"deploy/examples/rths-benchmark-case{case}.yaml")
        if a.runner == "simulate":
            cmd = [os.path.join(a.bin, "marths"), "simulate", example, "--out", out]
        else:
            cmd = [os.path.join(a.bin, "marths"), "run", example, "--out", out, "--mode", "lockstep", "--no-progress",
                   "--no-recorder", "--set", f"test.domain_id={domain}"]
        cmd += [x for s in sets for x in ("--set", s)]
        subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
    if not os.path.exists(summary):
        return name, {"case": case, "record": record, "seed": seed, "mode": mode,
                      "error": "not run" if a.no_run else "no summary.json"}
    with open(summary) as f:
        s = json.load(f)
    b = s.get("benchmark_j") or {}
    row = {"case": case, "record": record, "seed": seed, "mode": mode, "completed": s["result"] == "completed",
           "stopped_at_s": None if s["result"] == "completed" else s["steps_completed"] / s["sim_rate_hz"],
           "wall_s": s["wall_time_s"], "criteria": b.get("criteria"), "error": b.get("error")}
    if s["result"] != "completed":
        why = [e["message"] for e in s["events"] if e["code"] == "interlock"]
        row["stop"] = why[0] if why else (s.get("failure") or "stopped early")
    return name, row


def fmt(v, k):
    if v is None or not np.isfinite(v):
        return "n/a"
    return f"{v:.1f}" if k == "J1" else f"{v:.2f}"


def table(rows, a):
    lines = ["# RTHS benchmark: J1-J9 per case, record and compensation", "",
             f"Runs of `scripts/benchmark_study.py --runner {a.runner}` "
             f"({'marths simulate: the lockstep record in one process' if a.runner == 'simulate' else 'marths run --mode lockstep'}; "
             "J1 ms, J2-J9 %; nominal plant, then median and worst "
             f"over {a.perturbed} perturbed plants, `plant.uncertainty.seed` 1..{a.perturbed}). A run an interlock "
             "stopped is marked *stopped at T s*: its criteria cover the part before the stop.", ""]
    for case in a.cases:
        lines += [f"## Case {case}", "", "| record | mode | plant | " + " | ".join(J) + " |",
                  "|---|---|---|" + "---|" * len(J)]
        for record in a.records:
            for mode in a.modes:
                sel = [r for r in rows if r["case"] == case and r["record"] == record and r["mode"] == mode]
                nom = [r for r in sel if r["seed"] == 0]
                per = [r for r in sel if r["seed"] != 0 and r.get("criteria")]
                if nom:
                    r = nom[0]
                    c = r.get("criteria") or {}
                    mark = "" if r.get("completed") else f" *stopped at {r['stopped_at_s']:.2f} s*"
                    lines.append(f"| {record} | {mode} | nominal{mark} | " +
                                 " | ".join(fmt(c.get(k), k) for k in J) + " |")
                if per and a.per_seed:
                    for r in sorted(per, key=lambda r: r["seed"]):
                        c = r["criteria"]
                        mark = "" if r.get("completed") else f" *stopped at {r['stopped_at_s']:.2f} s*"
                        lines.append(f"| {record} | {mode} | seed {r['seed']}{mark} | " +
                                     " | ".join(fmt(c.get(k), k) for k in J) + " |")
                if per:
                    stopped = sum(1 for r in per if not r["completed"])
                    note = f" ({stopped} of {len(per)} stopped)" if stopped else ""
                    for label, f in (("median", np.median), ("worst", np.max)):
                        vals = [f([r["criteria"][k] for r in per if r["criteria"][k] is not None] or [np.nan])
                                for k in J]
                        lines.append(f"| {record} | {mode} | {label} of {len(per)}{note} | " +
                                     " | ".join(fmt(v, k) for v, k in zip(vals, J)) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def goals(rows, a):
    """The benchmark comparison's goals, checked over every case and record:
    `none` stopped by an interlock; every compensated run complete; ff+fb (and
    ff+fb+adaptive) below the sample controller in J2 and J4, nominal and at
    the median of the perturbed plants; their J1 under 1 ms on the nominal
    plant. Each line says where a goal holds and lists where it does not."""
    def sel(case, record, mode, nominal):
        return [r for r in rows if r["case"] == case and r["record"] == record and r["mode"] == mode
                and (r["seed"] == 0) == nominal and r.get("criteria")]

    def value(case, record, mode, nominal, k):
        rs = sel(case, record, mode, nominal)
        vals = [r["criteria"][k] for r in rs if r["criteria"][k] is not None]
        return (vals[0] if nominal else float(np.median(vals))) if vals else None

    lines = ["## Goals", ""]
    if "none" in a.modes:
        none = [r for r in rows if r["mode"] == "none"]
        held = [r for r in none if not r["completed"] and (r.get("stop") or "").startswith("Cartesian command past")]
        lines.append(f"- `none` stopped by the pose interlock: {len(held)} of {len(none)} runs.")
    for mode in [m for m in a.modes if m != "none"]:
        runs = [r for r in rows if r["mode"] == mode]
        bad = [r for r in runs if not r["completed"]]
        lines.append(f"- `{mode}` completed without an interlock: {len(runs) - len(bad)} of {len(runs)} runs" +
                     ("" if not bad else ": not " + "; ".join(
                         f"case {r['case']} {r['record']} seed {r['seed']} ({r.get('stop')})" for r in bad[:10])) + ".")
    for mode in [m for m in ("ff+fb", "ff+fb+adaptive") if m in a.modes]:
        if "benchmark_sample" not in a.modes:
            break
        for k in ("J2", "J4"):
            for nominal in (True, False):
                cells, worse = 0, []
                for case in a.cases:
                    for record in a.records:
                        ours, base = value(case, record, mode, nominal, k), value(case, record, "benchmark_sample", nominal, k)
                        if ours is None or base is None:
                            continue
                        cells += 1
                        if not ours < base:
                            worse.append(f"case {case} {record} ({ours:.2f} against {base:.2f})")
                where = "nominal" if nominal else "median of the perturbed plants"
                lines.append(f"- `{mode}` {k} below the sample controller's, {where}: {cells - len(worse)} of {cells}" +
                             (": not in " + "; ".join(worse) if worse else "") + ".")
        over, cells = [], 0
        for case in a.cases:
            for record in a.records:
                j1 = value(case, record, mode, True, "J1")
                if j1 is None:
                    continue
                cells += 1
                if not j1 < 1.0:
                    over.append(f"case {case} {record} ({j1:.1f} ms)")
        lines.append(f"- `{mode}` J1 under 1 ms, nominal: {cells - len(over)} of {cells}" +
                     (": not in " + "; ".join(over) if over else "") + ".")
    return lines + [""]


def box_plots(rows, a):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    written = []
    for case in a.cases:
        for k in ("J2", "J4"):
            fig, ax = plt.subplots(figsize=(10, 4.5))
            pos, labels, data, nominal = [], [], [], []
            x = 0
            for record in a.records:
                for mode in a.modes:
                    sel = [r for r in rows if r["case"] == case and r["record"] == record and r["mode"] == mode]
                    per = [r["criteria"][k] for r in sel if r["seed"] and r.get("criteria") and r["criteria"][k] is not None]
                    nom = [r["criteria"][k] for r in sel if not r["seed"] and r.get("criteria")
                           and r["criteria"][k] is not None]
                    x += 1
                    pos.append(x)
                    labels.append(f"{record}\n{mode}")
                    data.append(per if per else [np.nan])
                    nominal.append(nom[0] if nom else np.nan)
                x += 0.5
            ax.boxplot(data, positions=pos, widths=0.6)
            ax.plot(pos, nominal, "rx", label="nominal plant")
            ax.set_xticks(pos)
            ax.set_xticklabels(labels, fontsize=7, rotation=90)
            vals = [v for d in data for v in d] + nominal
            if any(np.isfinite(v) and v > 0 for v in vals):  # J spans decades across the modes
                ax.set_yscale("log")
            ax.set_ylabel(f"{k} (%)")
            ax.set_title(f"Case {case}: {k} over {a.perturbed} perturbed plants")
            ax.legend(fontsize=8)
            fig.tight_layout()
            path = os.path.join(a.docs, f"box_{k}_case{case}.png")
            fig.savefig(path, dpi=110, bbox_inches="tight")
            plt.close(fig)
            written.append(path)
    return written


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True)
    p.add_argument("--cases", type=int, nargs="+", default=[1, 2, 3, 4], choices=[1, 2, 3, 4])
    p.add_argument("--records", nargs="+", default=list(RECORDS), choices=list(RECORDS))
    p.add_argument("--perturbed", type=int, default=20)
    p.add_argument("--modes", nargs="+", default=MODES, choices=MODES)
    p.add_argument("--controller", default=None)
    p.add_argument("--parallel", type=int, default=2)
    p.add_argument("--runner", default="simulate", choices=["simulate", "lockstep"])
    p.add_argument("--domain", type=int, default=190, help="--runner lockstep: the first DDS domain")
    p.add_argument("--docs", default=os.path.join(SRC, "docs/benchmark"))
    p.add_argument("--bin", default=os.path.join(SRC, "build/bin"))
    p.add_argument("--per-seed", action="store_true", help="a row per perturbed plant too, before the median and worst")
    p.add_argument("--no-run", action="store_true",
                   help="run nothing: the table and plots of the runs already in OUT (the others left out)")
    a = p.parse_args()
    os.makedirs(a.out, exist_ok=True)
    os.makedirs(a.docs, exist_ok=True)
    if a.controller is None and set(a.modes) & set(DESIGNED) and not a.no_run:
        a.controller = os.path.join(a.out, "controller.json")
        subprocess.run([os.path.join(a.bin, "marths"), "design", os.path.join(SRC, "data/rths_benchmark/plant-model.json"),
                        "--weights", os.path.join(SRC, "data/models/paper-sdof-lqg.yaml"), "--out", a.controller],
                       check=True, capture_output=True, text=True)
    jobs = [(c, r, s, m) for c in a.cases for r in a.records for s in range(a.perturbed + 1) for m in a.modes]
    t0 = time.monotonic()
    rows = []  # a run not made (--no-run) is left out of the table and plots
    domains = queue.Queue()
    for d in range(a.parallel):
        domains.put(a.domain + d)
    with ThreadPoolExecutor(a.parallel) as pool:
        futures = [pool.submit(one_run, a, c, r, s, m, domains) for (c, r, s, m) in jobs]
        for f in futures:
            name, row = f.result()
            if row.get("error") == "not run":
                continue
            rows.append(row)
            c = row.get("criteria") or {}
            print(f"{name}: " + (", ".join(f"{k} {fmt(c.get(k), k)}" for k in J) if c else row.get("error", "")),
                  flush=True)
    wall = time.monotonic() - t0
    with open(os.path.join(a.out, "results.json"), "w") as f:
        json.dump({"rows": rows, "wall_s": wall, "args": vars(a)}, f, indent=1)
    with open(os.path.join(a.docs, "table.md"), "w") as f:
        f.write(table(rows, a) + "\n".join(goals(rows, a)))
    written = box_plots(rows, a)
    print(f"benchmark_study: {len(rows)} of {len(jobs)} runs in the table, {wall:.0f} s; wrote {os.path.join(a.docs, 'table.md')}, "
          + ", ".join(written))


if __name__ == "__main__":
    main()
