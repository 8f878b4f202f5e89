"""Shared by the Python tests: running `marths`, waiting for a step of it and
reading its record with an independent reader (h5py), as a lab script would."""
import json
import os
import shutil
import signal
import subprocess
import tempfile
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import record  # noqa: E402  (tests/record.py: the one reader of record.mat)

BIN = os.environ.get("MARTHS_BIN_DIR", "")
SRC = os.environ.get("MARTHS_SOURCE_DIR", "")
EXAMPLE = os.path.join(SRC, "deploy", "examples", "paper-sdof.yaml")
MARTHS = os.path.join(BIN, "marths")
LOOP_TOPICS = {"Target": "step", "Restoring": "step", "ActuatorCommand": "tick", "DaqSample": "tick"}


def fresh_dir(name):
    d = os.path.join(tempfile.gettempdir(), f"marths_{name}_{os.getpid()}")
    shutil.rmtree(d, ignore_errors=True)
    return d


def run_args(out, domain, *sets, mode="lockstep", duration=5):
    args = [MARTHS, "run", EXAMPLE, "--out", out, "--mode", mode, "--no-progress",
            "--set", f"test.duration={duration}", "--set", f"test.domain_id={domain}"]
    for s in sets:
        args += ["--set", s]
    return args


def start_run(out, domain, *sets, mode="lockstep", duration=5):
    return subprocess.Popen(run_args(out, domain, *sets, mode=mode, duration=duration),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def children_of(pid):
    """The processes `marths run` spawned: its own children, read from /proc."""
    with open(f"/proc/{pid}/task/{pid}/children") as f:
        kids = [int(p) for p in f.read().split()]
    out = {}
    for k in kids:
        try:
            with open(f"/proc/{k}/cmdline", "rb") as f:
                exe = os.path.basename(f.read().split(b"\0")[0].decode())
            out[exe] = k
        except OSError:
            pass
    return out


def wait_for_child(run, exe, timeout=20.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        kids = children_of(run.pid)
        if exe in kids:
            return kids[exe]
        time.sleep(0.05)
    raise AssertionError(f"{exe} not started by marths run within {timeout} s")


def watch(out, run, until, what, timeout=90.0, prefix=()):
    """Reads the run's `marths monitor --json` (20 lines a second) until
    `until(view)` is true: a fault or a command then comes at an observed
    point of the test, however fast or loaded the machine is. `prefix` runs
    the monitor where the run is (`ip netns exec NS` for a namespace host)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and not os.path.exists(os.path.join(out, "test.yaml")):
        time.sleep(0.05)
    mon = subprocess.Popen(list(prefix) + [MARTHS, "monitor", "--test", os.path.join(out, "test.yaml"), "--json",
                            "--duration", str(int(timeout)), "--rate", "20"], stdout=subprocess.PIPE,
                           stderr=subprocess.DEVNULL, text=True)
    try:
        for line in mon.stdout:
            try:
                view = json.loads(line)
            except ValueError:
                continue
            if until(view):
                return view
            if run.poll() is not None or time.monotonic() > end:
                break
    finally:
        mon.terminate()
        mon.wait()
        mon.stdout.close()
    raise AssertionError(f"{what}: the run ended or stalled first")


def progress(view, service):
    return view["services"].get(service, {}).get("progress", 0)


def wait_for_step(out, run, step, timeout=90.0, prefix=()):
    """Until numsub has answered `step` (its progress in ServiceStatus)."""
    watch(out, run, lambda v: progress(v, "numsub") >= step, f"numsub did not reach step {step}", timeout, prefix)


def wait_for_rest(out, run, ticks, timeout=90.0):
    """Held: until the controller's step has stood still (it has slowed to
    rest along the path) and the plant has then applied `ticks` more
    commands, all at rest."""
    seen = {"step": None, "still": 0, "from": None}

    def at_rest_long_enough(v):
        step, tick = progress(v, "controller"), progress(v, "plant")
        if v["services"].get("controller", {}).get("state") != "held":
            seen["still"], seen["step"] = 0, None
            return False
        if seen["from"] is None:
            seen["still"] = seen["still"] + 1 if step == seen["step"] else 0
            seen["step"] = step
            if seen["still"] >= 5:  # 0.25 s without a step
                seen["from"] = tick
            return False
        return tick >= seen["from"] + ticks

    watch(out, run, at_rest_long_enough, f"not {ticks} ticks at rest", timeout)


def summary(out):
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


load_record = record.load
contiguous = record.contiguous
