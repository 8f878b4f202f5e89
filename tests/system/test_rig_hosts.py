#!/usr/bin/python3
"""The physical end over UDP with the real-time target on a host of its own:
two network namespaces joined by one veth pair,
  rig  10.212.0.1  marths-rig, the target (and 10.212.0.3: another device on
                   the rig's network: a second address on the
                   rig host's link, the foreign sender)
  lab  10.212.0.2  `marths run`: controller, plant (plant.model udp), numsub,
                   recorder, and the monitor the test watches the run with
so that the plant's commands and the target's scans cross a link between two
hosts' addresses, not loopback. marths-rig is started on the rig host by the
test (plant.udp.start_rig false, as for a rig elsewhere). Lockstep, the
paper example through plant.model udp, the record read back by h5py; the
checks are those of the loopback tests (tests/integration/rig_testlib.py).

- test_rig_killed_holds_and_ramps: marths-rig killed mid-test; what the plant
  then sends reaches the dead target's address: a hold and a bounded ramp to
  rest; the watchdog Event names the target, the test ends ABORTED, the record
  complete up to the fault.
- test_foreign_sender_is_refused_and_moves_nothing: well-formed scans to the
  plant and commands to the rig from 10.212.0.3 with the target's own port
  number: both refuse and count them (Event intruder naming the sender; the
  rig's log), and the record equals that of the run without them.
- test_target_status_stops_the_test: the target reports status 7 from
  command 4000 on: Event target_interlock naming it, the test stops.

Nothing here asserts a time. Domains 216..219, UDP ports 25440/25441 (inside
the namespaces). Needs root and `ip netns`; otherwise exit 77 (ctest:
skipped) with the reason. The namespaces and every process in them are
removed afterwards, also on failure or SIGTERM; the output is kept unless
the test passed. Usage: test_rig_hosts.py TEST_NAME.
MARTHS_SYSTEM_NS_PREFIX (default mh) starts the namespaces' names."""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "integration"))
sys.path.insert(0, HERE)
import recorder_testlib as lib  # noqa: E402
import rig_testlib as rig  # noqa: E402
from test_hosts import NS_PREFIX, SKIP, skip_reason  # noqa: E402

RIG_ADDR, LAB_ADDR, FOREIGN_ADDR = "10.212.0.1", "10.212.0.2", "10.212.0.3"
RIG_PORT, PLANT_PORT = 25440, 25441
TARGET = f"{RIG_ADDR}:{RIG_PORT}"
TESTLIB = os.path.join(os.path.dirname(HERE), "integration", "rig_testlib.py")


class RigHosts:
    """The rig and lab hosts, removed on exit whatever happens."""

    def __init__(self, tag):
        self.prefix = f"{NS_PREFIX}{tag}"
        self.rig_ns, self.lab_ns = f"{self.prefix}-rig", f"{self.prefix}-lab"
        self.dir = tempfile.mkdtemp(prefix=f"marths_rig_{tag}_")
        self.ok = False  # the output is kept for a look unless the test passed

    def __enter__(self):
        self._sigterm = signal.signal(signal.SIGTERM, self._on_term)
        self._down()
        try:
            for ns in (self.rig_ns, self.lab_ns):
                self._ip("netns", "add", ns)
                self._ip("-n", ns, "link", "set", "lo", "up")
            self._ip("-n", self.rig_ns, "link", "add", "eth0", "type", "veth", "peer", "name", "eth0", "netns",
                     self.lab_ns)
            for ns, addrs in ((self.rig_ns, (RIG_ADDR, FOREIGN_ADDR)), (self.lab_ns, (LAB_ADDR,))):
                for a in addrs:
                    self._ip("-n", ns, "addr", "add", f"{a}/24", "dev", "eth0")
                self._ip("-n", ns, "link", "set", "eth0", "up")
        except BaseException:
            self._down()
            raise
        return self

    def _on_term(self, *_):
        raise SystemExit("terminated")

    @staticmethod
    def _ip(*args):
        r = subprocess.run(["ip"] + list(args), capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"ip {' '.join(args)}: {r.stderr.strip()}")

    def _down(self):
        for ns in (self.rig_ns, self.lab_ns):
            subprocess.run(f"ip netns pids {ns} 2>/dev/null | xargs -r kill -9", shell=True)
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)

    def __exit__(self, *exc):
        self._down()
        left = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        signal.signal(signal.SIGTERM, self._sigterm)
        assert self.prefix + "-" not in left, f"namespaces left behind: {left}"
        if self.ok and not exc[0]:
            shutil.rmtree(self.dir, ignore_errors=True)
        else:
            print(f"output kept in {self.dir}")
        return False

    def on(self, host):
        return ["ip", "netns", "exec", self.rig_ns if host == "rig" else self.lab_ns]

    def path(self, name):
        return os.path.join(self.dir, name)

    def start_rig(self, name, *extra):
        """marths-rig on the rig host, listening on TARGET for the lab's plant
        (`ip netns exec` execs it: the process is marths-rig itself)."""
        log = open(self.path(f"{name}.rig.log"), "w")
        p = subprocess.Popen(self.on("rig") + rig.rig_args(TARGET, PLANT_PORT, "--peer", LAB_ADDR, *extra),
                             stdout=log, stderr=subprocess.STDOUT)
        log.close()
        return p

    def stop_rig(self, p, name):
        """SIGTERM (it then prints its counts); returns its log."""
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
        p.wait(timeout=30)
        with open(self.path(f"{name}.rig.log")) as f:
            return f.read()

    def run_args(self, out, domain, duration):
        return self.on("lab") + rig.udp_args(out, domain, TARGET, PLANT_PORT, f"plant.udp.local_host={LAB_ADDR}",
                                             "plant.udp.start_rig=false", duration=duration)

    def run(self, name, domain, duration=5, *rig_extra):
        """A whole run against a fresh rig: (exit code, output, folder, rig log)."""
        out = self.path(name)
        target = self.start_rig(name, *rig_extra)
        try:
            r = subprocess.run(self.run_args(out, domain, duration), capture_output=True, text=True, timeout=300)
        finally:
            log = self.stop_rig(target, name)
        print(f"--- {name}: exit {r.returncode}\n{r.stdout}{r.stderr}--- rig\n{log}", flush=True)
        return r.returncode, r.stdout + r.stderr, out, log

    def start_run(self, name, domain, duration, *rig_extra):
        out = self.path(name)
        target = self.start_rig(name, *rig_extra)
        proc = subprocess.Popen(self.run_args(out, domain, duration), stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        return out, target, proc


class RigHostsTest(unittest.TestCase):
    def test_rig_killed_holds_and_ramps(self):
        with RigHosts("rk") as h:
            # The rig dies (SIGKILL) at the command of tick 12000, step
            # 3000: between two zero crossings of the response (steps 2750
            # and 3280), about 2.5 mm from rest, whatever the machine's load.
            out, target, proc = h.start_run("killed", 216, 8, "--drill-die-at", str(rig.DIE_AT_TICK))
            # Ready to stand where the target was, on the rig host, as soon
            # as its port is free.
            got_file = h.path("after_the_fault.json")
            listener = subprocess.Popen(h.on("rig") + ["/usr/bin/python3", TESTLIB, "listen", RIG_ADDR, str(RIG_PORT),
                                                      got_file], stdout=subprocess.PIPE, text=True)
            try:
                self.assertEqual(listener.stdout.readline().strip(), "ready")
                self.assertEqual(target.wait(timeout=150), -signal.SIGKILL, "marths-rig died of its drill")
                self.assertEqual(listener.wait(timeout=60), 0)
                output, _ = proc.communicate(timeout=150)
            finally:
                rig.kill_left(proc, listener)
                listener.stdout.close()
            print(output)
            with open(got_file) as f:
                got = [((host, port), n, tuple(v)) for host, port, n, v in json.load(f)]
            if got:
                print(f"after the fault, {len(got)} commands reached {TARGET} from {got[0][0]}: ticks "
                      f"{got[0][2][0]:.0f}..{got[-1][2][0]:.0f}, the last at {got[-1][2][1:]}")
            rig.check_rig_killed(self, out, proc.returncode, output, got, TARGET, (LAB_ADDR, PLANT_PORT))
            # Ready before the kill: every command after the fault reached the
            # dead target's address, from the hold's first tick on (or from the
            # command left unanswered, when the plant sent it after the kill).
            self.assertIn(got[0][2][0] - rig.fault_tick(lib.summary(out)), (0, 1))
            h.ok = True

    def test_foreign_sender_is_refused_and_moves_nothing(self):
        with RigHosts("rf") as h:
            rc, output, plain, _ = h.run("plain", 217, 3)
            self.assertEqual(rc, 0, output)
            out, target, proc = h.start_run("foreign", 218, duration=3)
            try:
                lib.wait_for_step(out, proc, 500, prefix=h.on("lab"))
                # Another device on the rig's network, using the target's own
                # port number: to the plant as the target, to the rig as the plant.
                send = subprocess.run(h.on("rig") + ["/usr/bin/python3", TESTLIB, "send", FOREIGN_ADDR, str(RIG_PORT),
                                                     f"{LAB_ADDR}:{PLANT_PORT}", TARGET],
                                      capture_output=True, text=True, timeout=60)
                self.assertEqual(send.returncode, 0, send.stderr)
                output, _ = proc.communicate(timeout=300)
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
                log = h.stop_rig(target, "foreign")
            print(f"{output}--- rig\n{log}")
            sender = send.stdout.strip()
            self.assertEqual(sender, f"{FOREIGN_ADDR}:{RIG_PORT}")
            rig.check_foreign_refused(self, out, plain, proc.returncode, output, sender)
            # The rig refused the foreign commands too, and took every one of the plant's.
            m = re.search(r"(\d+) commands applied .*, 0 refused, (\d+) datagram\(s\) from other addresses "
                          r"\(the last from ([\d.:]+)\)", log)
            self.assertTrue(m, log)
            self.assertGreater(int(m.group(2)), 0)
            self.assertEqual(m.group(3), sender)
            h.ok = True

    def test_target_status_stops_the_test(self):
        with RigHosts("rt") as h:
            rc, output, out, _ = h.run("status", 219, 5, "--drill-status", "7", "--drill-at", "4000")
            rig.check_status_stop(self, out, rc, output, 7, 4000)
            self.assertIn(TARGET, rig.events(lib.summary(out), "target_interlock", "plant")[0]["message"])
            h.ok = True


def main():
    reason = skip_reason(tools=("ip",))
    if reason:
        print(f"skipped: {reason}")
        return SKIP
    names = [a if a.startswith("RigHostsTest.") else f"RigHostsTest.{a.split('.')[-1]}" for a in sys.argv[1:]]
    result = unittest.main(argv=[sys.argv[0]] + names, exit=False).result
    return 0 if result.wasSuccessful() else 1


if __name__ == "__main__":
    sys.exit(main())
