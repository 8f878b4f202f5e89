"""The physical end over UDP end to end: controller -> plant (plant.model udp)
-> UDP on loopback -> marths-rig, with real Cyclone DDS between the services
and real sockets below the plant, driven by `marths run`, the record read
back by h5py. Lockstep throughout, so that the figures do not depend on the
machine's load. Domains 180..185, UDP ports 25420..25439.

Nothing here asserts a time: bounds are on the recorded values, the
commands the plant sent to a (dead) target, the Events and the exit codes."""
import os
import signal
import subprocess
import sys
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import recorder_testlib as lib  # noqa: E402
import rig_testlib as rig  # noqa: E402


def udp_args(out, domain, base, *sets, duration=5):
    return rig.udp_args(out, domain, f"127.0.0.1:{base}", base + 1, *sets, duration=duration)


def run(args, timeout=300):
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout)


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
        rig.assert_contiguous(self, rec)
        # Lockstep: every scan echoes the command it answers.
        echo, sent = rec["DaqSample"]["command_tick"], rec["ActuatorCommand"]["tick"]
        n = min(len(echo) - 1, len(sent))
        self.assertGreater(n, 20000)
        self.assertEqual(int(echo[0]), 0)  # the rest scan, before any command
        self.assertTrue(np.array_equal(echo[1:n + 1], sent[:n]))

    def test_rig_killed_holds_and_ramps(self):
        base = 25424
        out = lib.fresh_dir("rig_killed")
        # The rig dies (SIGKILL) at the command of tick 12000, step 3000,
        # about 2.5 mm from rest, whatever the machine's load.
        target = subprocess.Popen(rig.rig_args(f"127.0.0.1:{base}", base + 1, "--drill-die-at", str(rig.DIE_AT_TICK),
                                               sets=["test.duration=8", "test.domain_id=182"]),
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        proc = subprocess.Popen(udp_args(out, 182, base, "plant.udp.start_rig=false", duration=8),
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            self.assertEqual(target.wait(timeout=150), -signal.SIGKILL, "marths-rig died of its drill")
            # Stand where the target was (its port is free once it is dead)
            # and take what the plant sends: the hold and the ramp.
            got = rig.take_commands(rig.bind_when_free("127.0.0.1", base, tries=200))
            output, _ = proc.communicate(timeout=150)
        finally:
            rig.kill_left(target, proc)
        rig.check_rig_killed(self, out, proc.returncode, output, got, f"127.0.0.1:{base}", ("127.0.0.1", base + 1))

    def test_foreign_sender_is_refused_and_moves_nothing(self):
        base = 25428
        plain = lib.fresh_dir("rig_plain")
        r = run(udp_args(plain, 183, base))
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        out = lib.fresh_dir("rig_foreign")
        proc = subprocess.Popen(udp_args(out, 184, base + 2), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)
        lib.wait_for_step(out, proc, 500)
        # From a port that is not the target's.
        sender = rig.send_foreign("127.0.0.1", 0, ("127.0.0.1", base + 3), None)
        output, _ = proc.communicate(timeout=300)
        rig.check_foreign_refused(self, out, plain, proc.returncode, output, sender)

    def test_target_status_stops_the_test(self):
        base = 25432
        out = lib.fresh_dir("rig_status")
        args = rig.rig_args(f"127.0.0.1:{base}", base + 1, "--drill-status", "7", "--drill-at", "4000",
                            sets=["test.duration=5", "test.domain_id=185"])
        rig_dir = lib.fresh_dir("rig_status_rig")
        os.makedirs(rig_dir)
        with open(os.path.join(rig_dir, "rig.log"), "w") as log:
            target = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT)
            try:
                r = run(udp_args(out, 185, base, "plant.udp.start_rig=false"))
            finally:
                target.send_signal(signal.SIGTERM)
                target.wait(timeout=30)
        rig.check_status_stop(self, out, r.returncode, r.stdout, 7, 4000)

if __name__ == "__main__":
    unittest.main()
