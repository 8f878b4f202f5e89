"""Checks a realtime run's per-tick breakdown in record.mat against its
summary.json: the LoopBreakdown table has rows of the controller and the
plant, and the last of each carries the counts and figures the summary
reports (the summary and the record hold the same last sample).
Usage: check_breakdown.py RUN_DIR (exit code 0 when it holds)."""
import json
import os
import sys

import h5py
import numpy as np


def text(rows):
    return [bytes(r).split(b"\0", 1)[0].decode() for r in np.asarray(rows)]


def main(run):
    s = json.load(open(os.path.join(run, "summary.json")))
    with h5py.File(os.path.join(run, "record.mat"), "r") as f:
        b = f["LoopBreakdown"]
        services = text(b["service"])
        topics = np.asarray(b["delivery_topic"])
        problems = []
        for loop, received in (("controller", ["DaqSample", "Target"]), ("plant", ["ActuatorCommand"])):
            rows = [i for i, n in enumerate(services) if n == loop]
            if not rows:
                problems.append(f"{loop}: no LoopBreakdown row in the record")
                continue
            last = rows[-1]
            want = s["loops"][loop]["breakdown"]
            names = [t for t in text(topics[last].reshape(2, -1)) if t]
            if names != received:
                problems.append(f"{loop}: delivery topics {names}, expected {received}")
            for phase in ("wake_late", "read", "compute", "write"):
                n = int(np.asarray(b[f"{phase}_count"]).ravel()[last])
                p99 = float(np.asarray(b[f"{phase}_p99_ns"]).ravel()[last]) / 1e3
                if n != want[f"{phase}_us"]["count"] or abs(p99 - want[f"{phase}_us"]["p99"]) > 1e-6:
                    problems.append(f"{loop} {phase}: record {n} ticks p99 {p99} us, summary {want[phase + '_us']}")
            if int(np.asarray(b["cycles"]).ravel()[last]) != s["loops"][loop]["cycles"]:
                problems.append(f"{loop}: record's last cycles differ from the summary's {s['loops'][loop]['cycles']}")
            if int(np.asarray(b["overran_ticks"]).ravel()[last]) != want["overran_ticks"]:
                problems.append(f"{loop}: record's last overran_ticks differ from the summary's {want['overran_ticks']}")
            d = np.asarray(b["delivery_count"])[last]
            for k, t in enumerate(received):
                if int(d[k]) != want["delivery_us"][t]["count"]:
                    problems.append(f"{loop} {t} delivery: record {int(d[k])}, summary {want['delivery_us'][t]}")
    for p in problems:
        print("check_breakdown:", p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
