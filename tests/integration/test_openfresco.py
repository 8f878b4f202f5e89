"""OpenFresco clients drive marths: the test suite's own client
(openfresco_client.py, written from the protocols) steps the paper's SDOF
through marths-openfresco over real TCP, with real services over real
Cyclone DDS on loopback, in lockstep. Domains 175..199.

The accuracy cases compare with numsub's lockstep run of the same SDOF
(RMS error and J1 within 0.1 point / 0.1 ms). The fault cases each assert
the Event, the message and that no command moved."""
import os
import socket
import subprocess
import sys
import time
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import openfresco_client as ofc  # noqa: E402
import recorder_testlib as lib  # noqa: E402

EXAMPLE = os.path.join(lib.SRC, "deploy", "examples", "openfresco-sdof.yaml")
RECORD = os.path.join(lib.SRC, "data", "ground_motions", "RSN6_IMPVALL.I_I-ELC180-hor1.AT2")
K = 19902.6  # N/m, both columns
DURATION = 5.0


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_site(name, domain, *sets):
    """`marths run` of the OpenFresco example on a free port; returns the
    folder, the process and the port."""
    out = lib.fresh_dir(name)
    port = free_port()
    args = [lib.MARTHS, "run", EXAMPLE, "--out", out, "--no-progress", "--set", f"test.domain_id={domain}",
            "--set", f"numerical.port={port}"]
    for s in sets:
        args += ["--set", s]
    run = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return out, run, port


def finish(run, timeout=150):
    output, _ = run.communicate(timeout=timeout)
    return run.returncode, output


def events(out, code):
    return [e for e in lib.summary(out)["events"] if e["code"] == code]


def site_log(out):
    with open(os.path.join(out, "openfresco.log")) as f:
        return f.read()


def numsub_reference(domain):
    """numsub's lockstep run of the same SDOF (paper-sdof.yaml)."""
    out = lib.fresh_dir(f"openfresco_numsub_{domain}")
    r = subprocess.run(lib.run_args(out, domain, duration=DURATION), capture_output=True, text=True, timeout=200)
    assert r.returncode == 0, r.stdout + r.stderr
    return lib.summary(out)


class OpenFresco(unittest.TestCase):
    def drive(self, name, domain, ref_domain, protocol, length, force, *sets, method="rk4"):
        out, run, port = start_site(name, domain, f"numerical.protocol={protocol}",
                                    f"numerical.units.length={length[0]}", f"numerical.units.force={force[0]}",
                                    f"numerical.initial_stiffness={K * length[1] / force[1]}", *sets)
        c = ofc.Client(ofc.connect(port), protocol)
        if protocol == "actor":
            self.assertEqual(c.site_version, 2.8)
        else:
            k0 = c.matrix(ofc.GET_INITIAL_STIFF)
            self.assertAlmostEqual(k0[0][0], K * length[1] / force[1], places=9)
            self.assertEqual(c.matrix(ofc.GET_MASS), [[0.0]])
        n = ofc.run_sdof(c, RECORD, 0.03, K, K, duration=DURATION, length=length[1], force=force[1], method=method)
        # The measured displacement comes back in the client's units.
        d = c.disp()[0]
        c.shutdown()
        code, output = finish(run)
        self.assertEqual(code, 0, output)
        s = lib.summary(out)
        ref = numsub_reference(ref_domain)
        print(f"{name}: RMS {s['rms_error_pct']:.4f} % (numsub {ref['rms_error_pct']:.4f} %), J1 "
              f"{s['j1_delay_ms']:.4f} ms (numsub {ref['j1_delay_ms']:.4f} ms)", file=sys.stderr)
        self.assertEqual(s["steps_completed"], n + 2)  # rest, the trials, the rest at the end
        self.assertLess(abs(s["rms_error_pct"] - ref["rms_error_pct"]), 0.1)
        if method == "rk4":
            # numsub's discretisation on the client side: the same structure
            # step for step, so the delay of the box's response is the same.
            self.assertLess(abs(s["j1_delay_ms"] - ref["j1_delay_ms"]), 0.1)
        rec = lib.load_record(os.path.join(out, "record.mat"))
        x_meas = rec["Restoring"]["x_meas"][:, 0]
        self.assertAlmostEqual(d * length[1], x_meas[n], delta=1e-12 + 1e-9 * abs(x_meas[n]))
        self.assertTrue(events(out, "client_done"), output)
        self.assertIn("OpenFresco", output)
        return s

    def test_simapp_si_matches_numsub(self):
        self.drive("of_simapp_si", 181, 196, "simapp", ("m", 1.0), ("N", 1.0))

    def test_simapp_explicit_newmark_matches_numsub_rms(self):
        """As an OpenSees model would integrate (explicit Newmark): the RMS
        error within 0.1 point of numsub's. Its J1 differs by about 0.14 ms:
        Newmark's force enters the step half a step earlier than numsub's
        held one, which shifts the hybrid system's response, not the box's."""
        self.drive("of_simapp_newmark", 185, 175, "simapp", ("m", 1.0), ("N", 1.0), method="newmark")

    def test_simapp_n_mm_matches_numsub(self):
        self.drive("of_simapp_nmm", 182, 197, "simapp", ("mm", 1e-3), ("N", 1.0))

    def test_actor_si_matches_numsub(self):
        self.drive("of_actor_si", 183, 198, "actor", ("m", 1.0), ("N", 1.0))

    def test_actor_n_mm_matches_numsub(self):
        self.drive("of_actor_nmm", 184, 199, "actor", ("mm", 1e-3), ("N", 1.0))

    # ---- faults: each names itself in an Event, and nothing moves ----
    def assert_nothing_moved(self, out):
        rec = lib.load_record(os.path.join(out, "record.mat"))
        self.assertEqual(np.abs(rec["Target"]["x"]).max(), 0.0)
        self.assertLess(np.abs(rec["ActuatorCommand"]["stroke_cmd"]).max(), 1e-9)

    def bad_first_message(self, name, domain, payload, code, text, protocol="simapp"):
        out, run, port = start_site(name, domain, f"numerical.protocol={protocol}")
        c = ofc.Client(ofc.connect(port), protocol)
        c.sock.sendall(payload(c))
        c.sock.shutdown(socket.SHUT_WR)
        ofc.expect_closed(c.sock)  # the site closes its end, answering nothing
        rc, output = finish(run)
        self.assertNotEqual(rc, 0, output)
        ev = events(out, code)
        self.assertTrue(ev, output)
        self.assertIn(text, ev[0]["message"])
        self.assertIn("nothing moved", ev[0]["message"])
        self.assertIn(text, site_log(out))
        self.assertIn("ramped to rest", open(os.path.join(out, "controller.log")).read())
        self.assert_nothing_moved(out)

    def test_unknown_action_refused(self):
        self.bad_first_message("of_unknown", 186, lambda c: c.pack([42], c.data_size), "unknown_action",
                               "unknown action code 42")

    def test_wrong_size_refused(self):
        self.bad_first_message("of_size", 187, lambda c: c.pack([3, 0.01], 17), "wrong_size",
                               "a message of 136 bytes, expected 2048")

    def test_non_finite_trial_refused(self):
        self.bad_first_message("of_nan", 188, lambda c: c.pack([3, float("nan"), 0, 0, 0], c.data_size), "non_finite",
                               "value [1] is nan")

    def test_trial_past_pose_limit_refused(self):
        self.bad_first_message("of_limit", 189, lambda c: c.pack([3, 0.06, 0, 0, 0.001], c.data_size), "limit",
                               "x at 60 mm, beyond controller.pose_limit 50.8 mm")

    def test_actor_unexpected_action_refused(self):
        self.bad_first_message("of_actor_bad", 190, lambda c: c.pack([10], c.data_size), "unknown_action",
                               "action 10 (getForce) is not valid here", protocol="actor")

    def test_absurd_setup_and_other_version_refused(self):
        out, run, port = start_site("of_setup", 191, "numerical.protocol=actor", "numerical.connect_timeout=60")
        # An OpenFresco 2.6 ShadowSite: answered with the site's version, then refused.
        s = ofc.connect(port)
        s.sendall(ofc.struct.pack("<i", 1))
        ofc.recv_exact(s, 4)
        s.sendall(ofc.Client.pack([1, 7, 2.6], 256))
        reply = ofc.struct.unpack("<256d", ofc.recv_exact(s, 8 * 256))
        self.assertEqual(reply[2], 2.8)  # the site's own version: a ShadowSite then reports the mismatch
        ofc.expect_closed(s)
        # Absurd sizes: refused, the site waits for another client.
        s = ofc.connect(port)
        s.sendall(ofc.struct.pack("<i", 1))
        ofc.recv_exact(s, 4)
        s.sendall(ofc.Client.pack([1, 7, 2.7], 256))
        ofc.recv_exact(s, 8 * 256)
        s.sendall(ofc.Client.pack([2, 8], 256))
        ofc.expect_closed(s, ofc.struct.pack("<10i", 1, 1, 1, 0, 0, 1, 0, 0, 5000, 0))
        # A good client then steps the test and ends it.
        c = ofc.Client(ofc.connect(port), "actor", version=2.7)
        for i in range(1, 50):
            c.trial([0.0], [0.0], [0.0], i / 1024)
            c.force()
        c.shutdown()
        rc, output = finish(run)
        self.assertEqual(rc, 0, output)
        v = events(out, "version")
        self.assertTrue(v, output)
        self.assertIn("version 2.6; this site speaks 2.7 and 2.8", v[0]["message"])
        b = events(out, "bad_setup")
        self.assertTrue(b, output)
        self.assertIn("sizeDaq force = 5000 is outside", b[0]["message"])

    def test_silent_client_is_lost_and_ramped_to_rest(self):
        out, run, port = start_site("of_silent", 192, "numerical.timeout=1 s")
        c = ofc.Client(ofc.connect(port), "simapp")
        ofc.run_sdof(c, RECORD, 0.03, K, K, duration=1.0)
        # Silent from here on, the connection open.
        rc, output = finish(run)
        self.assertNotEqual(rc, 0, output)
        ev = events(out, "client_lost")
        self.assertTrue(ev, output)
        self.assertIn("silent for 1 s (numerical.timeout) after step 1024", ev[0]["message"])
        rec = lib.load_record(os.path.join(out, "record.mat"))
        c_last = rec["ActuatorCommand"]["stroke_cmd"][-1]
        self.assertLess(np.abs(c_last).max(), 1e-12, "not ramped to rest")
        self.assertIn("ramped to rest", open(os.path.join(out, "controller.log")).read())
        c.sock.close()

    def test_closed_connection_ends_the_test(self):
        out, run, port = start_site("of_closed", 193)
        c = ofc.Client(ofc.connect(port), "simapp")
        n = ofc.run_sdof(c, RECORD, 0.03, K, K, duration=1.0)
        c.sock.close()
        rc, output = finish(run)
        self.assertEqual(rc, 0, output)
        ev = events(out, "client_closed")
        self.assertTrue(ev, output)
        self.assertIn(f"closed the connection after step {n}", ev[0]["message"])
        s = lib.summary(out)
        self.assertEqual(s["result"], "completed")
        self.assertEqual(s["steps_completed"], n + 2)

    def test_second_client_refused(self):
        out, run, port = start_site("of_second", 194)
        c = ofc.Client(ofc.connect(port), "simapp")
        ofc.run_sdof(c, RECORD, 0.03, K, K, duration=0.2)
        intruder = ofc.connect(port)
        ofc.expect_closed(intruder, ofc.struct.pack("<11i", 1, 1, 1, 0, 1, 0, 0, 0, 1, 0, 256))
        # The first client goes on undisturbed.
        for i in range(20):
            c.trial([0.0], [0.0], [0.0], 1.0)
            c.force()
        c.shutdown()
        rc, output = finish(run)
        self.assertEqual(rc, 0, output)
        ev = events(out, "client_refused")
        self.assertTrue(ev, output)
        self.assertIn("the site is busy with client 127.0.0.1:", ev[0]["message"])

    def test_foreign_address_refused(self):
        out, run, port = start_site("of_foreign", 195, "numerical.allow=[127.0.0.2]")
        s = ofc.connect(port)  # from 127.0.0.1
        ofc.expect_closed(s, ofc.struct.pack("<11i", 1, 1, 1, 0, 1, 0, 0, 0, 1, 0, 256))
        c = ofc.Client(ofc.connect(port, source="127.0.0.2"), "simapp")
        for i in range(1, 20):
            c.trial([0.0], [0.0], [0.0], i / 1024)
            c.force()
        c.shutdown()
        rc, output = finish(run)
        self.assertEqual(rc, 0, output)
        ev = events(out, "client_refused")
        self.assertTrue(ev, output)
        self.assertIn("refused: not in numerical.allow (127.0.0.2)", ev[0]["message"])
        self.assertIn("127.0.0.1:", ev[0]["message"])

    def test_no_client_times_out_cleanly(self):
        out, run, port = start_site("of_noclient", 179, "numerical.connect_timeout=2 s")
        rc, output = finish(run)
        self.assertNotEqual(rc, 0, output)
        self.assertIn("start the client now", output)
        self.assertIn("no OpenFresco client connected", site_log(out))


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0]] + sys.argv[1:])
