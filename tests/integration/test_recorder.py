"""marths-recorder end to end: the record, read back by h5py, has every sample
of every topic; a crash of a service (or of the recorder) leaves a readable
record; `marths report` makes the plots from it. One DDS domain per test."""
import os
import signal
import subprocess
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import recorder_testlib as lib  # noqa: E402


class Recorder(unittest.TestCase):
    def test_complete_record(self):
        out = lib.fresh_dir("rec_complete")
        r = subprocess.run(lib.run_args(out, 61), capture_output=True, text=True, timeout=120)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        path = os.path.join(out, "record.mat")
        with open(path, "rb") as f:
            header = f.read(128)
        # MAT v7.3: the text header and the "IM" endian mark in the user block.
        self.assertTrue(header.startswith(b"MATLAB 7.3 MAT-file"), header)
        self.assertEqual(header[126:128], b"IM")
        rec = lib.load_record(path)
        s = lib.summary(out)
        self.assertEqual(s["recorder"]["exit_code"], 0)
        for topic, index in lib.LOOP_TOPICS.items():
            n = len(rec[topic][index])
            published = s["recorder"]["topics"][topic]["published"]
            self.assertEqual(n, published, topic)
            self.assertEqual(n, s["samples_lost"][topic]["samples_written"], topic)
            self.assertEqual(int(rec["counts_published"][topic][0]), published, topic)
            self.assertEqual(int(rec["counts_recorded"][topic][0]), n, topic)
            self.assertTrue(lib.contiguous(rec[topic][index]), f"{topic}.{index} not contiguous")
            # Every field of the topic has one row per sample.
            for field, values in rec[topic].items():
                self.assertEqual(len(values), n, f"{topic}/{field}")
            self.assertTrue((rec[topic]["recv_time_ns"] >= rec[topic]["send_time_ns"] - 10**9).all())
        self.assertEqual(rec["Target"]["x"].shape, (s["steps_planned"], 6))
        self.assertEqual(int(rec["Target"]["step"][0]), 0)
        self.assertEqual(int(rec["Target"]["step"][-1]), s["steps_planned"] - 1)
        # The state-like topics are there too.
        self.assertGreater(len(rec["ServiceStatus"]["pid"]), 0)
        self.assertGreater(len(rec["TestState"]["phase"]), 0)
        self.assertIn("message", rec["Event"])

    def test_plant_killed_mid_test(self):
        out = lib.fresh_dir("rec_plant_killed")
        run = lib.start_run(out, 62)
        plant = lib.wait_for_child(run, "marths-plant")
        # Mid-test, however fast lockstep runs: numsub has answered step
        # 1000 of the 5121.
        lib.wait_for_step(out, run, 1000)
        os.kill(plant, signal.SIGKILL)
        output, _ = run.communicate(timeout=120)
        self.assertNotEqual(run.returncode, 0, output)
        rec = lib.load_record(os.path.join(out, "record.mat"))
        n_target = len(rec["Target"]["step"])
        self.assertGreater(n_target, 100, output)
        self.assertLess(n_target, lib.summary(out)["steps_planned"], "the kill came after the end")
        for topic, index in lib.LOOP_TOPICS.items():
            idx = rec[topic][index]
            self.assertGreater(len(idx), 0, topic)
            self.assertTrue(lib.contiguous(idx), f"{topic}.{index} not contiguous up to the kill")
        # The recorder itself survived and closed the file.
        self.assertEqual(lib.summary(out)["recorder"]["exit_code"], 0, output)

    def test_recorder_killed_keeps_flushed_rows(self):
        out = lib.fresh_dir("rec_recorder_killed")
        run = lib.start_run(out, 63)
        recorder = lib.wait_for_child(run, "marths-recorder")
        # After a flush (every 0.5 s) and before the end: numsub has
        # answered step 2500 of the 5121.
        lib.wait_for_step(out, run, 2500)
        os.kill(recorder, signal.SIGKILL)
        run.communicate(timeout=120)
        # SIGKILL: no close, so only what the last 0.5 s flush put on disk.
        rec = lib.load_record(os.path.join(out, "record.mat"))
        for topic, index in lib.LOOP_TOPICS.items():
            self.assertGreater(len(rec[topic][index]), 0, topic)
            self.assertTrue(lib.contiguous(rec[topic][index]), topic)

    def test_report_makes_plots(self):
        out = lib.fresh_dir("rec_report")
        r = subprocess.run(lib.run_args(out, 64, duration=3), capture_output=True, text=True, timeout=120)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        r = subprocess.run([lib.MARTHS, "report", out], capture_output=True, text=True, timeout=120)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        for png in ("target_vs_measured.png", "tracking_error.png", "sync_subspace.png", "restoring_force.png",
                    "loop_timing.png"):
            p = os.path.join(out, png)
            self.assertTrue(os.path.exists(p), p)
            self.assertGreater(os.path.getsize(p), 1000, p)
            with open(p, "rb") as f:
                self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n", p)
        with open(os.path.join(out, "report.md")) as f:
            md = f.read()
        self.assertIn("RMS error % (Eq. 5)", md)
        self.assertIn("| x |", md)

    def test_report_fails_clearly_without_record(self):
        out = lib.fresh_dir("rec_report_empty")
        os.makedirs(out)
        r = subprocess.run([lib.MARTHS, "report", out], capture_output=True, text=True, timeout=60)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("record.mat not found", r.stderr)


if __name__ == "__main__":
    unittest.main()
