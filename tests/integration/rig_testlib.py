"""Shared by the tests of the physical end over UDP (plant.model udp and
marths-rig): on loopback (tests/integration/test_rig.py) and with the rig on a
host of its own (tests/system/test_rig_hosts.py). The runs, the stand-ins
for a dead target and for a foreign sender, and the checks of each fault on
the record, the summary's Events and the exit codes; nothing here asserts a
time.

Run as a program it is one of those stand-ins, for a test that needs it on
another host (a network namespace):
  rig_testlib.py listen HOST PORT OUT.json    bind HOST:PORT once it is free
      (the target is dead), take what the plant sends there (the hold and
      the ramp) and write [[sender host, sender port, 7 values]...] to OUT.json
  rig_testlib.py send HOST LOCAL_PORT PLANT_HOST:PORT RIG_HOST:PORT
      well-formed scans to the plant and commands to the rig, from HOST:LOCAL_PORT"""
import json
import os
import re
import socket
import struct
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import recorder_testlib as lib  # noqa: E402
from compensation_testlib import kill_left  # noqa: E402,F401  (the tests' cleanup, shared)

UDP_EXAMPLE = os.path.join(lib.SRC, "deploy", "examples", "paper-sdof-udp.yaml")
RIG = os.path.join(lib.BIN, "marths-rig")
DT = 1.0 / 4096
RAMP_V, RAMP_A, RAMP_HOLD = 0.005, 0.05, 0.25  # controller.ramp_* defaults
COMMAND_BYTES = 56  # the default layout: [tick, stroke_cmd_0..5], float64


# The killed-rig tests: marths-rig --drill-die-at this command tick (step
# 3000 at 4 ticks a step, between the response's zero crossings at steps
# 2750 and 3280, about 2.5 mm from rest).
DIE_AT_TICK = 12000


def udp_args(out, domain, target, local_port, *sets, duration=5):
    """`marths run` of the UDP example in lockstep, the target at `target`
    (HOST:PORT), the plant on `local_port`."""
    args = [lib.MARTHS, "run", UDP_EXAMPLE, "--out", out, "--mode", "lockstep", "--no-progress",
            "--set", f"test.duration={duration}", "--set", f"test.domain_id={domain}",
            "--set", f"plant.udp.target={target}", "--set", f"plant.udp.local_port={local_port}"]
    for s in sets:
        args += ["--set", s]
    return args


def rig_args(target, local_port, *extra, sets=()):
    """marths-rig in lockstep for the same definition (started by the test,
    not by marths run: plant.udp.start_rig=false on both sides)."""
    args = [RIG, "--test", UDP_EXAMPLE, "--mode", "lockstep", "--set", f"plant.udp.target={target}",
            "--set", f"plant.udp.local_port={local_port}", "--set", "plant.udp.start_rig=false"]
    for s in sets:
        args += ["--set", s]
    return args + list(extra)


def fault_tick(s):
    """The command the watchdog left unanswered, from its Event."""
    message = events(s, "watchdog", "plant")[0]["message"]
    return int(message.split("after command ")[1].split()[0].rstrip(":,"))


def events(s, code=None, source=None):
    return [e for e in s["events"] if (code is None or e["code"] == code) and (source is None or e["source"] == source)]


def phases(rec):
    names = {0: "idle", 1: "armed", 2: "running", 3: "held", 4: "ramp-down", 5: "done", 6: "aborted"}
    return [names[int(p)] for p in rec["TestState"]["phase"]]


def assert_contiguous(tc, rec):
    for topic, index in lib.LOOP_TOPICS.items():
        tc.assertTrue(lib.contiguous(rec[topic][index]), topic)


def bind_when_free(host, port, tries):
    """A socket on the dead target's address: free once its process is gone."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for _ in range(tries):
        try:
            s.bind((host, port))
            return s
        except OSError:
            time.sleep(0.005)
    s.close()
    raise RuntimeError(f"{host}:{port} still taken after {tries} tries")


def take_commands(sock, silence=5.0):
    """What the plant sends to the dead target until the ramp reaches rest
    (a command at zero after the first few) or `silence` s without one:
    [(sender, 7 values)]."""
    sock.settimeout(silence)
    got = []
    try:
        while True:
            data, sender = sock.recvfrom(4096)
            values = struct.unpack("<7d", data) if len(data) == COMMAND_BYTES else ()
            got.append((sender, len(data), values))
            if values and all(v == 0.0 for v in values[1:]) and len(got) > 2:
                break
    except socket.timeout:
        pass
    sock.close()
    return got


def check_rig_killed(tc, out, returncode, output, got, target, plant):
    """The rig died mid-test (SIGKILL): the watchdog names the target, the
    plant holds the last command and ramps to rest (what reached the target's address, from
    the plant's), ends with exit code 3, the controller sees it gone and the
    test ends ABORTED with a record readable and complete up to the fault."""
    tc.assertNotEqual(returncode, 0, output)
    s = lib.summary(out)
    watchdog = events(s, "watchdog", "plant")
    tc.assertTrue(watchdog, output)
    tc.assertIn(target, watchdog[0]["message"])
    tc.assertIn("plant.udp.timeout", watchdog[0]["message"])
    tc.assertTrue(events(s, "rig_at_rest", "plant"), output)
    lost = events(s, "peer_lost", "controller")
    tc.assertTrue(lost, output)
    tc.assertIn("the plant", lost[0]["message"])
    at = re.search(r"at step (\d+)", lost[0]["message"])
    if at:  # a lease that expired names the step the test was at
        tc.assertGreater(int(at.group(1)), 0, lost[0]["message"])
    tc.assertEqual(s["services"]["plant"]["exit_code"], 3, output)
    rec = lib.load_record(os.path.join(out, "record.mat"))
    tc.assertEqual(phases(rec)[-1], "aborted")
    assert_contiguous(tc, rec)
    # Complete up to the fault: every scan the plant accepted was recorded,
    # the last one answering the command before the one left unanswered.
    fault = fault_tick(s)
    tc.assertEqual(int(rec["DaqSample"]["command_tick"][-1]), fault - 1, watchdog[0]["message"])
    tc.assertEqual(int(rec["ActuatorCommand"]["tick"][-1]), fault, watchdog[0]["message"])
    # What the plant sent after the fault: from the plant's address only,
    # ticks going on, never a step, at most the ramp's velocity and
    # acceleration, ending at rest.
    tc.assertGreater(len(got), 100, "no hold and ramp reached the target's address")
    tc.assertEqual({(sender, n) for sender, n, _ in got}, {(plant, COMMAND_BYTES)})
    c = np.array([v for _, _, v in got])
    ticks, strokes = c[:, 0], c[:, 1:]
    tc.assertTrue(np.all(np.diff(ticks) == 1), "ticks go on by one")
    # From the command left unanswered (when it came after the target died)
    # or the hold's first tick.
    tc.assertGreaterEqual(ticks[0], fault)
    # The hold: the last command, unchanged, for controller.ramp_hold.
    last_cmd = rec["ActuatorCommand"]["stroke_cmd"][-1]
    held = ticks <= fault + round(RAMP_HOLD / DT)
    tc.assertTrue(np.all(strokes[held] == last_cmd), "the hold is the last command")
    tc.assertFalse(np.all(held), "the ramp after the hold reached the target's address")
    v = np.abs(np.diff(strokes, axis=0)).max() / DT
    a = np.abs(np.diff(strokes, n=2, axis=0)).max() / DT ** 2
    tc.assertLessEqual(v, RAMP_V * (1 + 1e-6), v)
    tc.assertLessEqual(a, RAMP_A * (1 + 1e-3) + 1e-9, a)
    tc.assertEqual(np.abs(strokes[-1]).max(), 0.0)
    # It started from the last command the controller gave.
    tc.assertLess(np.abs(strokes[0] - last_cmd).max(), RAMP_V * DT * len(got))
    tc.assertGreater(np.abs(last_cmd).max(), 5e-4, "the rig was away from rest when it died")


def send_foreign(host, port, plant, rig, count=200):
    """From HOST:PORT (not the target's address), well-formed scans far from
    where the rig is (40 mm on every stroke), echoing the next commands, to
    the plant at `plant`; and, to the rig at `rig` when given, commands that
    would move it 40 mm. Returns the sender's address as "HOST:PORT"."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((host, port))
    sender = s.getsockname()
    for k in range(count):
        s.sendto(struct.pack("<20d", 2000 + k, *([0.04] * 6), *([5000.0] * 6), *([0.04] * 6), 0.0), plant)
        if rig:
            s.sendto(struct.pack("<7d", 2000 + k, *([0.04] * 6)), rig)
        time.sleep(0.002)
    s.close()
    return f"{sender[0]}:{sender[1]}"


def check_foreign_refused(tc, out, plain, returncode, output, sender):
    """A foreign sender during the run: refused and named (Event intruder),
    and the run is the same as the one without it (lockstep is
    deterministic), the rig far from where the foreign scans said."""
    tc.assertEqual(returncode, 0, output)
    s, sp = lib.summary(out), lib.summary(plain)
    found = events(s, "intruder", "plant")
    tc.assertTrue(found, output)
    tc.assertIn(sender, found[-1]["message"])
    tc.assertIn("none was applied", found[-1]["message"])
    tc.assertEqual(s["steps_completed"], s["steps_planned"])
    # Moves nothing: the same deterministic run as without it.
    tc.assertEqual(s["rms_error_pct"], sp["rms_error_pct"])
    ra = lib.load_record(os.path.join(out, "record.mat"))
    rb = lib.load_record(os.path.join(plain, "record.mat"))
    tc.assertTrue(np.array_equal(ra["DaqSample"]["stroke"], rb["DaqSample"]["stroke"]))
    tc.assertTrue(np.array_equal(ra["ActuatorCommand"]["stroke_cmd"], rb["ActuatorCommand"]["stroke_cmd"]))
    tc.assertLess(np.abs(ra["DaqSample"]["stroke"]).max(), 0.01)


def check_status_stop(tc, out, returncode, output, status, drill_at):
    """The target reported `status` from command `drill_at` on: the test
    stops with a FATAL target_interlock naming the status, the plant exits
    with code 3, ABORTED, and the scan with the status never reached the
    record."""
    tc.assertNotEqual(returncode, 0, output)
    s = lib.summary(out)
    found = events(s, "target_interlock", "plant")
    tc.assertTrue(found, output)
    tc.assertIn(f"status {status}", found[0]["message"])
    tc.assertEqual(s["services"]["plant"]["exit_code"], 3, output)
    rec = lib.load_record(os.path.join(out, "record.mat"))
    tc.assertEqual(phases(rec)[-1], "aborted")
    assert_contiguous(tc, rec)
    # The scan with the status was never published: the last DaqSample
    # answers a command before the drill's tick.
    tc.assertLess(int(rec["DaqSample"]["command_tick"][-1]), drill_at)
    tc.assertGreater(int(rec["DaqSample"]["command_tick"][-1]), drill_at - 1000)


def main(argv):
    if len(argv) == 5 and argv[1] == "listen":
        print("ready", flush=True)
        got = take_commands(bind_when_free(argv[2], int(argv[3]), tries=20000))
        with open(argv[4], "w") as f:
            json.dump([[sender[0], sender[1], n, list(v)] for sender, n, v in got], f)
        return 0
    if len(argv) == 6 and argv[1] == "send":
        def endpoint(text):
            host, port = text.rsplit(":", 1)
            return host, int(port)
        print(send_foreign(argv[2], int(argv[3]), endpoint(argv[4]), endpoint(argv[5])))
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
