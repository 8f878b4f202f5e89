"""`marths monitor` against real runs: pausing a service (SIGSTOP for 100 ms)
in a realtime run is counted as deadline misses by the monitor and by the
summary; a steady lockstep run with generous deadlines counts none."""
import json
import os
import signal
import subprocess
import sys
import threading
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import recorder_testlib as lib  # noqa: E402


def start_monitor(domain, *extra, stdout=subprocess.PIPE):
    args = [lib.MARTHS, "monitor", "--test", lib.EXAMPLE, "--set", f"test.domain_id={domain}", "--rate", "5"]
    return subprocess.Popen(args + list(extra), stdout=stdout, stderr=subprocess.PIPE, text=True)


def stop(proc):
    """SIGTERM (the monitor exits cleanly on it); returns its stderr."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=10)
    return err


class Lines:
    """Collects a monitor's JSON lines on a thread, so the test can act meanwhile."""

    def __init__(self, proc):
        self.lines = []
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self.thread.start()

    def _read(self, proc):
        for line in proc.stdout:
            obj = json.loads(line)
            with self.lock:
                self.lines.append(obj)

    def last(self):
        with self.lock:
            return self.lines[-1] if self.lines else None


def requested(view, topic):
    t = view["topics"].get(topic)
    return t["deadline_missed"]["requested"] + t["deadline_missed"]["offered"] if t else 0


class Monitor(unittest.TestCase):
    def test_paused_service_counts_deadline_misses(self):
        out = lib.fresh_dir("mon_paused")
        domain = 66
        # A 100 ms pause must not stop the test: the controller may hold longer.
        run = lib.start_run(out, domain, "controller.target_late_hold=2 s", mode="realtime", duration=6)
        mon = start_monitor(domain, "--json", "--duration", "60")
        failer = start_monitor(domain, "--json", "--fail-on-miss", "--duration", "60", stdout=subprocess.DEVNULL)
        lines = Lines(mon)
        try:
            # Wait until numsub is running well into the test.
            end = time.monotonic() + 40
            numsub = None
            while time.monotonic() < end:
                v = lines.last()
                s = v and v["services"].get("numsub")
                if s and s["state"] == "running" and s["progress"] > 1500:
                    numsub = s["pid"]
                    break
                time.sleep(0.05)
            self.assertIsNotNone(numsub, "numsub never ran")
            time.sleep(0.3)
            before = requested(lines.last(), "Target")
            os.kill(numsub, signal.SIGSTOP)
            time.sleep(0.1)
            os.kill(numsub, signal.SIGCONT)
            time.sleep(1.5)
            after_view = lines.last()
            after = requested(after_view, "Target")
            print(f"Target deadline misses around the pause: {before} -> {after}", file=sys.stderr)
            # Deadline 4 sample periods (3.9 ms): a 100 ms pause misses ~25.
            self.assertGreaterEqual(after - before, 12, f"Target misses {before} -> {after}")
            self.assertGreater(after_view["deadline_missed_recent"], 0)
            output, _ = run.communicate(timeout=120)
        finally:
            stop(mon)
            failer_err = stop(failer)
            if run.poll() is None:
                run.kill()
                run.communicate()
        self.assertEqual(failer.returncode, 3, "--fail-on-miss did not fail")
        self.assertIn("deadline miss", failer_err)
        s = lib.summary(out)
        dm = s["deadline_missed"]["Target"]
        self.assertGreaterEqual(dm["requested"] + dm["offered"], 5, s["deadline_missed"])
        # The record still has every sample despite the pause.
        self.assertEqual(s["recorder"]["exit_code"], 0, output)

    def test_steady_lockstep_counts_none(self):
        out = lib.fresh_dir("mon_steady")
        domain = 67
        run = lib.start_run(out, domain, "qos.deadline_factor=10000")
        mon = start_monitor(domain, "--json", "--fail-on-miss", "--duration", "60")
        lines = Lines(mon)
        output, _ = run.communicate(timeout=120)
        time.sleep(1.0)
        err = stop(mon)
        self.assertEqual(run.returncode, 0, output)
        self.assertEqual(mon.returncode, 0, err)
        v = lines.last()
        self.assertIsNotNone(v)
        self.assertEqual(v["deadline_missed_total"], 0)
        for name in ("numsub", "controller", "plant", "recorder"):
            self.assertIn(name, v["services"])
            self.assertEqual(v["services"][name]["state"], "done", name)
        self.assertEqual(v["topics"]["Target"]["written"], lib.summary(out)["steps_planned"])
        s = lib.summary(out)
        for topic, dm in s["deadline_missed"].items():
            self.assertEqual(dm, {"offered": 0, "requested": 0}, topic)


if __name__ == "__main__":
    unittest.main()
