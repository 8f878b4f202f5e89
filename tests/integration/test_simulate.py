"""`marths simulate`: a test in one process, in lockstep's order, gives
lockstep's record byte for byte. Here the paper example (the six-actuator
LBCB, numsub's SDOF, feedforward compensation) for 2 s, lockstep on DDS
domain 221 against simulate; the RTHS benchmark's four compensations and a
perturbed plant are compared in test_rths_benchmark.py. And what simulate
cannot run is refused before anything runs, naming the field.
"""
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import compensation_testlib as lib  # noqa: E402
from compensation_testlib import SRC  # noqa: E402

PAPER = os.path.join(SRC, "deploy/examples/paper-sdof.yaml")
PAPER_UDP = os.path.join(SRC, "deploy/examples/paper-sdof-udp.yaml")  # a real-time target behind the plant


class Simulate(lib.TmpDirTest):
    tmp_name = "marths_simulate"

    def test_paper_example_same_record_as_lockstep(self):
        sets = ["test.duration=2s", "qos.lease=5s"]
        a, b = os.path.join(self.tmp, "lockstep"), os.path.join(self.tmp, "simulate")
        r = lib.run_lockstep(PAPER, a, 221, sets, timeout=300)
        self.assertEqual(r.returncode, 0, r.stdout[-2000:] + r.stderr[-2000:])
        s = lib.simulate(PAPER, b, sets)
        self.assertEqual(s.returncode, 0, s.stdout[-2000:] + s.stderr[-2000:])
        lib.assert_same_record(self, a, b)
        self.assertIn("simulate mode", s.stdout)

    def test_refuses_what_it_cannot_run(self):
        for example, field, sets in ((PAPER_UDP, "plant.model", []),
                                     (PAPER, "numerical.source", ["numerical.source=openfresco"])):
            out = os.path.join(self.tmp, field)
            r = lib.simulate(example, out, sets)
            self.assertEqual(r.returncode, 2, r.stdout + r.stderr)
            self.assertIn(field, r.stderr)
            self.assertFalse(os.path.exists(os.path.join(out, "summary.json")))


if __name__ == "__main__":
    unittest.main(verbosity=2)
