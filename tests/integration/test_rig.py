"""The physical end over UDP end to end: controller -> plant (plant.model udp)
-> UDP on loopback -> marths-rig, with real Cyclone DDS between the services
and real sockets below the plant, driven by `marths run`, the record read
back by h5py. Lockstep throughout, so that the figures do not depend on the
machine's load. Domains 180..185, UDP ports 25420..25439.

Nothing here asserts a time: bounds are on the recorded values, the
commands the plant sent to a (dead) target, the Events and the exit codes."""
import os
import signal
import socket
import struct
import subprocess
import sys
import time
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import recorder_testlib as lib  # noqa: E402

UDP_EXAMPLE = os.path.join(lib.SRC, "deploy", "examples", "paper-sdof-udp.yaml")
RIG = os.path.join(lib.BIN, "marths-rig")
DT = 1.0 / 4096
RAMP_V, RAMP_A, RAMP_HOLD = 0.005, 0.05, 0.25  # controller.ramp_* defaults


def ports(base):
    return [f"plant.udp.target=127.0.0.1:{base}", f"plant.udp.local_port={base + 1}"]


def udp_args(out, domain, base, *sets, duration=5):
    args = [lib.MARTHS, "run", UDP_EXAMPLE, "--out", out, "--mode", "lockstep", "--no-progress",
            "--set", f"test.duration={duration}", "--set", f"test.domain_id={domain}"]
    for s in list(ports(base)) + list(sets):
        args += ["--set", s]
    return args


def run(args, timeout=300):
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout)


def events(s, code=None, source=None):
    return [e for e in s["events"] if (code is None or e["code"] == code) and (source is None or e["source"] == source)]


def phases(rec):
    names = {0: "idle", 1: "armed", 2: "running", 3: "held", 4: "ramp-down", 5: "done", 6: "aborted"}
    return [names[int(p)] for p in rec["TestState"]["phase"]]


def assert_contiguous(tc, rec):
    for topic, index in lib.LOOP_TOPICS.items():
        tc.assertTrue(lib.contiguous(rec[topic][index]), topic)


class Rig(unittest.TestCase):
    def test_udp_matches_the_in_process_emulator(self):
        ref = lib.fresh_dir("rig_reference")
        r = run(lib.run_args(ref, 180))
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        out = lib.fresh_dir("rig_udp")
        u = run(udp_args(out, 181, 25420))
        self.assertEqual(u.returncode, 0, u.stdout + u.stderr)
        sr, su = lib.summary(ref), lib.summary(out)
        self.assertEqual(su["steps_completed"], su["steps_planned"])
        self.assertEqual(su["steps_planned"], sr["steps_planned"])
        # The same box behind UDP: the rig adds one step at rest (the start
        # command) and announces its rest scan, nothing else.
        self.assertLess(abs(su["rms_error_pct"] - sr["rms_error_pct"]), 0.05, (su["rms_error_pct"], sr["rms_error_pct"]))
        self.assertLess(abs(su["j1_delay_ms"] - sr["j1_delay_ms"]), 0.05, (su["j1_delay_ms"], sr["j1_delay_ms"]))
        self.assertGreater(sr["rms_error_pct"], 1.0)  # a real figure, not an empty run
        # Nothing refused on a clean link, and the rig saw only the plant.
        self.assertFalse([e for e in su["events"] if e["code"] in ("scan_refused", "intruder", "watchdog")],
                         su["events"])
        with open(os.path.join(out, "rig.log")) as f:
            log = f.read()
        self.assertIn("0 refused, 0 datagram(s) from other addresses", log)
        rec = lib.load_record(os.path.join(out, "record.mat"))
        assert_contiguous(self, rec)
        # Lockstep: every scan echoes the command it answers.
        echo, sent = rec["DaqSample"]["command_tick"], rec["ActuatorCommand"]["tick"]
        n = min(len(echo) - 1, len(sent))
        self.assertGreater(n, 20000)
        self.assertEqual(int(echo[0]), 0)  # the rest scan, before any command
        self.assertTrue(np.array_equal(echo[1:n + 1], sent[:n]))

    def test_rig_killed_holds_and_ramps(self):
        base = 25424
        out = lib.fresh_dir("rig_killed")
        proc = subprocess.Popen(udp_args(out, 182, base, duration=8), stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        pid = lib.wait_for_child(proc, "marths-rig")
        lib.wait_for_step(out, proc, 3000)  # moving by then (about 2.5 mm)
        os.kill(pid, signal.SIGKILL)
        # Stand where the target was (its port is free once it is dead) and
        # take what the plant sends: the hold and the ramp.
        listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for _ in range(200):
            try:
                listener.bind(("127.0.0.1", base))
                break
            except OSError:
                time.sleep(0.005)
        listener.settimeout(5.0)
        got = []
        try:
            while True:
                data, sender = listener.recvfrom(4096)
                self.assertEqual(sender, ("127.0.0.1", base + 1))
                self.assertEqual(len(data), 56)
                got.append(struct.unpack("<7d", data))
                if all(v == 0.0 for v in got[-1][1:]) and len(got) > 2:
                    break
        except socket.timeout:
            pass
        listener.close()
        output, _ = proc.communicate(timeout=150)
        self.assertNotEqual(proc.returncode, 0, output)
        s = lib.summary(out)
        watchdog = events(s, "watchdog", "plant")
        self.assertTrue(watchdog, output)
        self.assertIn(f"127.0.0.1:{base}", watchdog[0]["message"])
        self.assertIn("plant.udp.timeout", watchdog[0]["message"])
        self.assertTrue(events(s, "rig_at_rest", "plant"), output)
        lost = events(s, "peer_lost", "controller")
        self.assertTrue(lost, output)
        self.assertIn("the plant", lost[0]["message"])
        self.assertEqual(s["services"]["plant"]["exit_code"], 3, output)
        rec = lib.load_record(os.path.join(out, "record.mat"))
        self.assertEqual(phases(rec)[-1], "aborted")
        assert_contiguous(self, rec)
        # What the plant sent after the fault: ticks going on, never a step,
        # at most the ramp's velocity and acceleration, ending at rest.
        self.assertGreater(len(got), 100, "no hold and ramp reached the target's port")
        c = np.array(got)
        ticks, strokes = c[:, 0], c[:, 1:]
        self.assertTrue(np.all(np.diff(ticks) == 1), "ticks go on by one")
        self.assertGreater(ticks[0], rec["ActuatorCommand"]["tick"][-1] - 1)
        v = np.abs(np.diff(strokes, axis=0)).max() / DT
        a = np.abs(np.diff(strokes, n=2, axis=0)).max() / DT ** 2
        self.assertLessEqual(v, RAMP_V * (1 + 1e-6), v)
        self.assertLessEqual(a, RAMP_A * (1 + 1e-3) + 1e-9, a)
        self.assertEqual(np.abs(strokes[-1]).max(), 0.0)
        # It started from the last command the controller gave (a hold, then the ramp).
        last_cmd = rec["ActuatorCommand"]["stroke_cmd"][-1]
        self.assertLess(np.abs(strokes[0] - last_cmd).max(), RAMP_V * DT * len(got))
        self.assertGreater(np.abs(last_cmd).max(), 5e-4, "the rig was away from rest when it died")

    def test_foreign_sender_is_refused_and_moves_nothing(self):
        base = 25428
        plain = lib.fresh_dir("rig_plain")
        r = run(udp_args(plain, 183, base))
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        out = lib.fresh_dir("rig_foreign")
        proc = subprocess.Popen(udp_args(out, 184, base + 2), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)
        lib.wait_for_step(out, proc, 500)
        # A well-formed scan far from where the rig is (40 mm on every
        # stroke), echoing the next commands, from a port that is not the target's.
        intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        intruder.bind(("127.0.0.1", 0))
        sender = intruder.getsockname()
        for k in range(200):
            scan = struct.pack("<20d", 2000 + k, *([0.04] * 6), *([5000.0] * 6), *([0.04] * 6), 0.0)
            intruder.sendto(scan, ("127.0.0.1", base + 3))
            time.sleep(0.002)
        intruder.close()
        output, _ = proc.communicate(timeout=300)
        self.assertEqual(proc.returncode, 0, output)
        s, sp = lib.summary(out), lib.summary(plain)
        found = events(s, "intruder", "plant")
        self.assertTrue(found, output)
        self.assertIn(f"{sender[0]}:{sender[1]}", found[-1]["message"])
        self.assertIn("none was applied", found[-1]["message"])
        # Moves nothing: the same deterministic run as without it.
        self.assertEqual(s["rms_error_pct"], sp["rms_error_pct"])
        ra = lib.load_record(os.path.join(out, "record.mat"))
        rb = lib.load_record(os.path.join(plain, "record.mat"))
        self.assertTrue(np.array_equal(ra["DaqSample"]["stroke"], rb["DaqSample"]["stroke"]))
        self.assertLess(np.abs(ra["DaqSample"]["stroke"]).max(), 0.01)

    def test_target_status_stops_the_test(self):
        base = 25432
        out = lib.fresh_dir("rig_status")
        sets = ports(base) + ["plant.udp.start_rig=false", "test.duration=5", "test.domain_id=185"]
        rig_args = [RIG, "--test", UDP_EXAMPLE, "--mode", "lockstep", "--drill-status", "7", "--drill-at", "4000"]
        for x in sets:
            rig_args += ["--set", x]
        rig_dir = lib.fresh_dir("rig_status_rig")
        os.makedirs(rig_dir)
        with open(os.path.join(rig_dir, "rig.log"), "w") as log:
            rig = subprocess.Popen(rig_args, stdout=log, stderr=subprocess.STDOUT)
            try:
                r = run(udp_args(out, 185, base, "plant.udp.start_rig=false"))
            finally:
                rig.send_signal(signal.SIGTERM)
                rig.wait(timeout=30)
        self.assertNotEqual(r.returncode, 0, r.stdout + r.stderr)
        s = lib.summary(out)
        found = events(s, "target_interlock", "plant")
        self.assertTrue(found, r.stdout)
        self.assertIn("status 7", found[0]["message"])
        self.assertEqual(s["services"]["plant"]["exit_code"], 3, r.stdout)
        rec = lib.load_record(os.path.join(out, "record.mat"))
        self.assertEqual(phases(rec)[-1], "aborted")
        assert_contiguous(self, rec)
        # The scan with the status was never published: the last DaqSample
        # answers a command before the drill's tick.
        self.assertLess(int(rec["DaqSample"]["command_tick"][-1]), 4000)
        self.assertGreater(int(rec["DaqSample"]["command_tick"][-1]), 3000)


if __name__ == "__main__":
    unittest.main()
