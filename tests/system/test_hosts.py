#!/usr/bin/python3
"""The paper example across three hosts, each a network namespace
joined by veth links to a bridge (tests/system/netns.sh): numsub on `site`,
controller and plant on `lab`, the supervisor (`marths run --hosts`), the
recorder and the monitor on `ops`, every host with the WAN DDS profile
(unicast peers, no multicast).

- test_three_hosts_like_loopback: lockstep, the first 10 s of the record
  (numsub reached through an ssh-like prefix: a remote shell parses its
  command line);
  the RMS error equals the same run on loopback (same seeds; lockstep is
  deterministic: tolerance 1e-9 % on the summary's RMS, and every value of
  timeseries.csv identical).
- test_delayed_lossy_site_link: 20 ms +- 5 ms (FIFO) each way and 1 % loss on
  the site's link; realtime in expanded time (sim 64 Hz, control 2048 Hz,
  time_scale 4: a step lasts 62.5 ms of wall time, more than the 40 ms round
  trip), the first 10 s of the record (about 40 s of wall time). It completes,
  the deadline misses of the cross-site topics are reported, the RMS error is
  within 1.5x of the same definition on loopback (lockstep), and the recorded
  ActuatorCommand never jumps.
- test_delayed_link_slows_down: the same link at time_scale 2 (a step
  lasts 31.25 ms of wall time, less than the round trip): every Target is
  late, so the controller slows the test's time (controller.slow_down, its
  default bounds) instead of stopping at each interval's end; it completes
  every step, reports the slow-downs (summary.json slow_down), the RMS error
  is within 1.5x of loopback and the largest command change per tick within
  2x of smooth interpolation, as above; and the largest change of that
  change is below a quarter of smooth interpolation's per-tick motion (a stop
  at once, the old hold at the interval's end, is a whole tick's motion).

Needs root, `ip netns` and iptables; otherwise exit 77 (ctest: skipped) with
the reason. Namespaces, iptables rules (they live in the namespaces) and
every process in them are removed afterwards, also on failure or SIGTERM.
Usage: test_hosts.py TEST_NAME. MARTHS_SYSTEM_NS_PREFIX (default mh) starts
the namespaces' names, for runs beside others on the same machine.
"""
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import record  # noqa: E402  (tests/record.py: the one reader of record.mat)

BIN = os.environ.get("MARTHS_BIN_DIR", "")
SRC = os.environ.get("MARTHS_SOURCE_DIR", "")
NETDELAY = os.environ.get("MARTHS_NETDELAY", "")
MARTHS = os.path.join(BIN, "marths")
EXAMPLE = os.path.join(SRC, "deploy", "examples", "paper-sdof.yaml")
NETNS = os.path.join(SRC, "tests", "system", "netns.sh")
SKIP = 77
NS_PREFIX = os.environ.get("MARTHS_SYSTEM_NS_PREFIX", "mh")

# The delayed-link run: expanded time so that a step (62.5 ms) outlasts the
# round trip (40 ms +- 10 ms) and the loop keeps its rate.
SIM_HZ, CONTROL_HZ, TIME_SCALE = 64, 2048, 4
TICKS_PER_STEP = CONTROL_HZ // SIM_HZ * TIME_SCALE
DELAYED_SETS = [f"rates.simulation={SIM_HZ} Hz", f"rates.control={CONTROL_HZ} Hz", f"rates.time_scale={TIME_SCALE}",
                # Over a lossy WAN a lost Target is repaired by DDS a round
                # trip later or more: hold up to 1 s before giving up.
                "controller.target_late_hold=1 s"]


def skip_reason(tools=("ip", "iptables")):
    if os.geteuid() != 0:
        return f"needs root (network namespaces{', iptables' if 'iptables' in tools else ''})"
    for tool in tools:
        if shutil.which(tool) is None:
            return f"'{tool}' is not installed"
    probe = f"{NS_PREFIX}-probe-{os.getpid()}"
    r = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if r.returncode != 0:
        return f"cannot create a network namespace: {r.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


class Hosts:
    """Three namespace hosts (and a loopback-only one for the reference run),
    removed on exit whatever happens."""

    def __init__(self, tag):
        self.prefix = f"{NS_PREFIX}{tag}"
        self.dir = tempfile.mkdtemp(prefix=f"marths_{tag}_")
        self.env = dict(os.environ, MARTHS_NETNS_PREFIX=self.prefix)
        self.ref_ns = f"{self.prefix}-ref"
        self.ok = False  # the output is kept for a look unless the test passed

    def __enter__(self):
        self._sigterm = signal.signal(signal.SIGTERM, self._on_term)
        subprocess.run([NETNS, "up", os.path.join(self.dir, "dds")], env=self.env, check=True)
        subprocess.run(["ip", "netns", "add", self.ref_ns], check=True)
        subprocess.run(["ip", "-n", self.ref_ns, "link", "set", "lo", "up"], check=True)
        return self

    def _on_term(self, *_):
        raise SystemExit("terminated")

    def __exit__(self, *exc):
        subprocess.run([NETNS, "down"], env=self.env)
        subprocess.run(f"ip netns pids {self.ref_ns} | xargs -r kill -9", shell=True)
        subprocess.run(["ip", "netns", "del", self.ref_ns], capture_output=True)
        left = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        assert self.prefix + "-" not in left, f"namespaces left behind: {left}"
        signal.signal(signal.SIGTERM, self._sigterm)
        if self.ok and not exc[0]:
            shutil.rmtree(self.dir, ignore_errors=True)
        else:
            print(f"output kept in {self.dir}")
        return False

    def ssh_like_site(self):
        """A prefix that treats its arguments as ssh does: joined by blanks
        into one command line for a shell on the other side; with
        remote_shell the launcher quotes for it (environment, inline XML)."""
        return ["ip", "netns", "exec", f"{self.prefix}-site", "sh", "-c", 'eval "$*"', "ssh-like"], ", remote_shell: true"

    def security_dir(self):
        """Certificates and signed permissions for every service
        (scripts/make_security.sh), for a run with DDS Security on."""
        d = os.path.join(self.dir, "security")
        r = subprocess.run([os.path.join(SRC, "scripts", "make_security.sh"), d], capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"make_security.sh failed:\n{r.stdout}{r.stderr}")
        return d

    def hosts_file(self, link_latency="0 ms", site_exec=None, extra="", site_extra="", security_dir=None):
        path = os.path.join(self.dir, "hosts.yaml")
        p = self.prefix
        site_exec = json.dumps(site_exec or ["ip", "netns", "exec", f"{p}-site"])
        security = f"security_dir: {security_dir}" if security_dir else "security: off"
        with open(path, "w") as f:
            f.write(f"""deployment:
  name: system-test
  supervisor: ops
  link_latency: {link_latency}
  {security}
hosts:
  site: {{address: 10.211.0.1, exec: {site_exec}, dds: wan, services: [numsub]{extra}{site_extra}}}
  lab: {{address: 10.211.0.2, exec: ip netns exec {p}-lab, dds: wan, services: [controller, plant]{extra}}}
  ops: {{address: 10.211.0.3, exec: ip netns exec {p}-ops, dds: wan, services: [recorder, monitor]{extra}}}
""")
        return path

    def run(self, name, sets, mode="lockstep", hosts=None, timeout=200, recorder=True):
        """`marths run` on loopback in the reference namespace, or on ops
        with --hosts; returns (exit code, summary, output folder)."""
        out = os.path.join(self.dir, name)
        args = [MARTHS, "run", EXAMPLE, "--out", out, "--mode", mode, "--no-progress"]
        if not recorder:
            args.append("--no-recorder")
        for s in sets:
            args += ["--set", s]
        ns = self.ref_ns
        if hosts:
            args += ["--hosts", hosts]
            ns = f"{self.prefix}-ops"
        t0 = time.monotonic()
        r = subprocess.run(["ip", "netns", "exec", ns] + args, capture_output=True, text=True, timeout=timeout)
        wall = time.monotonic() - t0
        print(f"--- {name}: exit {r.returncode} after {wall:.1f} s\n{r.stdout}{r.stderr}", flush=True)
        s = None
        if os.path.exists(os.path.join(out, "summary.json")):
            with open(os.path.join(out, "summary.json")) as f:
                s = json.load(f)
        return r.returncode, s, out, wall


def commands(out):
    """The recorded actuator commands, in tick order (N x 6)."""
    return record.commands(record.load(out))


def max_increment(out):
    import numpy as np
    tick, cmd = commands(out)
    assert np.all(np.diff(tick.astype(np.int64)) == 1), "ActuatorCommand ticks are not contiguous in the record"
    return float(np.max(np.abs(np.diff(cmd, axis=0)))), len(tick)


def smooth_increment(ref_out, ticks_per_step=TICKS_PER_STEP):
    """The largest change of x_target from one step to the next, spread over
    the step's control ticks: what linear interpolation commands per tick."""
    import numpy as np
    d = np.genfromtxt(os.path.join(ref_out, "timeseries.csv"), delimiter=",", names=True)
    return float(np.max(np.abs(np.diff(d["x_target_0"])))) / ticks_per_step


def link_figures(out):
    """Latencies over the site link from the record (one machine, one clock,
    so one-way times are valid here): Target site -> ops, and the loop's round
    trip Restoring(k) sent at lab -> Target(k+1) received at ops, in ms."""
    import numpy as np
    rec = record.load(out)

    def col(g, k):
        return rec[g][k].astype(np.int64)
    t_step, t_send, t_recv = col("Target", "step"), col("Target", "send_time_ns"), col("Target", "recv_time_ns")
    r_step, r_send = col("Restoring", "step"), col("Restoring", "send_time_ns")
    q = lambda v: {"p50": round(float(np.percentile(v, 50)), 1), "p99": round(float(np.percentile(v, 99)), 1),
                   "max": round(float(np.max(v)), 1)}
    recv_of = dict(zip(t_step.tolist(), t_recv.tolist()))
    rtt = [recv_of[k + 1] - sent for k, sent in zip(r_step.tolist(), r_send.tolist()) if k + 1 in recv_of]
    return {"target_one_way_ms": q((t_recv - t_send) / 1e6), "round_trip_ms": q(np.array(rtt) / 1e6)}


def cross_site_misses(s):
    dm = s.get("deadline_missed", {})
    return {t: dm.get(t, {}) for t in ("Target", "Restoring")}


def check(cond, message, failures):
    print(("ok: " if cond else "FAIL: ") + message, flush=True)
    if not cond:
        failures.append(message)


def test_three_hosts_like_loopback():
    failures = []
    sets = ["test.duration=10", "test.domain_id=80"]
    with Hosts("a") as h:
        rc_ref, ref, ref_out, _ = h.run("loopback", sets)
        check(rc_ref == 0 and ref is not None, "the loopback run completes", failures)
        if failures:
            return 1
        # numsub through an ssh-like prefix: its command line, environment
        # and inline DDS profile go through a remote shell's parsing.
        site_exec, site_extra = h.ssh_like_site()
        # With DDS Security on, as a deployment across hosts has it by default.
        hosts = h.hosts_file(site_exec=site_exec, site_extra=site_extra, security_dir=h.security_dir())
        rc, s, out, wall = h.run("three_hosts", sets, hosts=hosts)
        check(rc == 0 and s is not None, "the run across three namespace hosts, with DDS Security, completes", failures)
        if s is None:
            return 1
        check(s["steps_completed"] == s["steps_planned"] == ref["steps_planned"],
              f"every step: {s['steps_completed']} of {s['steps_planned']} (loopback {ref['steps_planned']})", failures)
        d = abs(s["rms_error_pct"] - ref["rms_error_pct"])
        check(d <= 1e-9, f"RMS {s['rms_error_pct']:.9f} % across hosts, {ref['rms_error_pct']:.9f} % on loopback "
                         f"(difference {d:.2e}, tolerance 1e-9)", failures)
        import numpy as np
        a = np.genfromtxt(os.path.join(ref_out, "timeseries.csv"), delimiter=",", names=True)
        b = np.genfromtxt(os.path.join(out, "timeseries.csv"), delimiter=",", names=True)
        worst = max(float(np.max(np.abs(a[c] - b[c]))) for c in a.dtype.names)
        check(a.shape == b.shape and worst == 0.0,
              f"timeseries.csv (target, x_meas, r_meas per step) identical to loopback's: largest difference {worst:g}",
              failures)
        hosts_seen = set()
        with open(os.path.join(out, "monitor.log")) as f:
            for line in f:
                if line.startswith("{"):
                    hosts_seen |= {sv for sv in json.loads(line).get("services", {})}
        check({"numsub", "controller", "plant"} <= hosts_seen,
              f"the monitor on ops saw the services of the other hosts: {sorted(hosts_seen)}", failures)
        print(f"three hosts: {s['steps_completed']} steps in {wall:.1f} s, RMS {s['rms_error_pct']:.4f} %, "
              f"cross-site deadline misses {cross_site_misses(s)}")
        h.ok = not failures
    return 1 if failures else 0


def test_delayed_lossy_site_link():
    if not NETDELAY or not os.path.exists(NETDELAY):
        print("skipped: netdelay was not built (libnetfilter-queue-dev missing)")
        return SKIP
    failures = []
    sets = ["test.duration=10", "test.domain_id=81"] + DELAYED_SETS
    with Hosts("b") as h:
        # Without the recorder: lockstep produces commands faster than the
        # nominal 2048 Hz, past the writers' one-second history on a loaded
        # machine; only the summary and the timeseries are needed here.
        rc_ref, ref, ref_out, _ = h.run("loopback", sets, recorder=False)
        check(rc_ref == 0 and ref is not None, "the loopback run (lockstep) completes", failures)
        if failures:
            return 1
        subprocess.run([NETNS, "delay", "20", "5", "1", NETDELAY], env=h.env, check=True)
        # 25 ms: the expected one-way latency, with its jitter.
        rc, s, out, wall = h.run("delayed", sets, mode="realtime", hosts=h.hosts_file("25 ms"))
        check(rc == 0 and s is not None, "the realtime run over the delayed, lossy link completes", failures)
        if s is None:
            return 1
        check(s["steps_completed"] == s["steps_planned"], f"every step: {s['steps_completed']} of {s['steps_planned']}",
              failures)
        misses = cross_site_misses(s)
        check(all("requested" in m and "offered" in m for m in misses.values()),
              f"deadline misses on the cross-site topics are counted: {misses}", failures)
        ratio = s["rms_error_pct"] / ref["rms_error_pct"]
        check(ratio <= 1.5, f"RMS {s['rms_error_pct']:.4f} % over the delayed link, {ref['rms_error_pct']:.4f} % on "
                            f"loopback: {ratio:.3f}x (bound 1.5x)", failures)
        inc, n = max_increment(out)
        smooth = smooth_increment(ref_out)
        # Only x is excited: the strokes move at most as much as x does (unit
        # actuator directions), so smooth interpolation of the loopback run's
        # targets bounds a tick's stroke change by `smooth`. A jump (a late
        # target taken at once) would be a step's worth of motion in one tick.
        check(inc <= 2.0 * smooth, f"largest command increment {inc * 1e6:.3f} um per tick over {n} recorded "
                                   f"ticks; smooth interpolation of the loopback targets {smooth * 1e6:.3f} um "
                                   f"(bound 2x)", failures)
        print(f"site link from the record: {link_figures(out)}")
        late = [e for e in s.get("events", []) if e.get("code") == "late_samples"]
        print(f"delayed link: {s['steps_completed']} steps in {wall:.1f} s, RMS {s['rms_error_pct']:.4f} % "
              f"(loopback {ref['rms_error_pct']:.4f} %), J1 {s['j1_delay_ms']:.2f} ms (loopback "
              f"{ref['j1_delay_ms']:.2f} ms), cross-site deadline misses {misses}, latency "
              f"{json.dumps({k: v for k, v in s.get('latency', {}).items() if k.split('/')[-1] in ('Target', 'Restoring')})}, "
              f"{late[0]['message'] if late else 'no late samples'}")
        h.ok = not failures
    return 1 if failures else 0


def largest_acceleration(out):
    """The largest change of the per-tick command change (m / tick^2): a stop
    at once (the interval's end held) is a whole tick's motion here."""
    import numpy as np
    _, cmd = commands(out)
    return float(np.max(np.abs(np.diff(cmd, n=2, axis=0))))


def test_delayed_link_slows_down(scale=2, extra=()):
    if not NETDELAY or not os.path.exists(NETDELAY):
        print("skipped: netdelay was not built (libnetfilter-queue-dev missing)")
        return SKIP
    failures = []
    ticks = CONTROL_HZ // SIM_HZ * scale
    sets = ["test.duration=10", "test.domain_id=142", f"rates.simulation={SIM_HZ} Hz", f"rates.control={CONTROL_HZ} Hz",
            # At rest on the path a long wait is safe; a loaded machine has
            # delayed one Target over this link by 3.8 s (repair of a loss
            # while netdelay was starved).
            f"rates.time_scale={scale}", "controller.target_late_hold=5 s", "qos.lease=5 s"] + list(extra)
    with Hosts("s") as h:
        rc_ref, ref, ref_out, _ = h.run("loopback", sets, recorder=False)
        check(rc_ref == 0 and ref is not None, "the loopback run (lockstep) completes", failures)
        if failures:
            return 1
        subprocess.run([NETNS, "delay", "20", "5", "1", NETDELAY], env=h.env, check=True)
        rc, s, out, wall = h.run("delayed", sets, mode="realtime", hosts=h.hosts_file("25 ms"))
        check(rc == 0 and s is not None, f"the realtime run at time_scale {scale} over the delayed link completes",
              failures)
        if s is None:
            return 1
        check(s["steps_completed"] == s["steps_planned"], f"every step: {s['steps_completed']} of {s['steps_planned']}",
              failures)
        sd = s.get("slow_down")
        check(sd is not None and sd["events"] > 0 and sd["stretch_s"] > 0,
              f"the slow-downs for late Targets are reported: {sd}", failures)
        ratio = s["rms_error_pct"] / ref["rms_error_pct"]
        check(ratio <= 1.5, f"RMS {s['rms_error_pct']:.4f} % over the delayed link, {ref['rms_error_pct']:.4f} % on "
                            f"loopback: {ratio:.3f}x (bound 1.5x)", failures)
        inc, n = max_increment(out)
        smooth = smooth_increment(ref_out, ticks)
        check(inc <= 2.0 * smooth, f"largest command increment {inc * 1e6:.3f} um per tick over {n} recorded "
                                   f"ticks; smooth interpolation of the loopback targets {smooth * 1e6:.3f} um "
                                   f"(bound 2x)", failures)
        acc = largest_acceleration(out)
        # Stopping at an interval's end at once changes the per-tick change by
        # a whole tick's motion (up to `smooth`; 1.6x smooth measured with
        # controller.slow_down=false); the slow-down's bounded rate change
        # (|d rate| <= 0.043 per tick here) and the corrector's kinks stay far
        # below: a quarter of it is the line between the two.
        check(acc <= 0.25 * smooth, f"largest change of the command increment {acc * 1e6:.3f} um/tick^2: no stop at "
                                    f"once (bound 0.25 x {smooth * 1e6:.3f} um)", failures)
        nominal = (s["steps_planned"] - 1) * ticks / CONTROL_HZ
        print(f"site link from the record: {link_figures(out)}")
        print(f"delayed link, time_scale {scale}{' ' + ' '.join(extra) if extra else ''}: {s['steps_completed']} "
              f"steps in {wall:.1f} s (nominal {nominal:.1f} s), RMS {s['rms_error_pct']:.4f} % (loopback "
              f"{ref['rms_error_pct']:.4f} %, {ratio:.3f}x), largest increment {inc * 1e6:.3f} um/tick (smooth "
              f"{smooth * 1e6:.3f}), largest change of it {acc * 1e6:.3f} um/tick^2, slow_down {sd}, "
              f"cross-site deadline misses {cross_site_misses(s)}")
        h.ok = not failures
    return 1 if failures else 0


def test_other_record_on_one_host_does_not_start():
    """The site host holds another ground-motion file at the same path (a
    private bind mount for numsub only): the hashes differ, nothing moves, and
    the failure names numsub and its host."""
    failures = []
    with Hosts("c") as h:
        other = os.path.join(h.dir, "other.AT2")
        gm = os.path.join(SRC, "data", "ground_motions", "RSN6_IMPVALL.I_I-ELC180-hor1.AT2")
        with open(gm) as f, open(other, "w") as g:
            g.write(f.read() + "\n")  # the same record but for one byte: another test
        # A mount namespace of its own: only this numsub sees the other file.
        site_exec = ["ip", "netns", "exec", f"{h.prefix}-site", "unshare", "-m", "sh", "-c",
                     f'mount --bind {other} {gm} && exec "$0" "$@"']
        rc, s, out, wall = h.run("mismatch", ["test.duration=2", "test.domain_id=82"], hosts=h.hosts_file(site_exec=site_exec),
                                 timeout=90)
        check(rc != 0 and s is not None, f"the run does not complete (exit {rc})", failures)
        if s is None:
            return 1
        check(s["steps_completed"] == 0, f"nothing moved: {s['steps_completed']} steps", failures)
        why = s.get("failure") or ""
        check("numsub" in why and "site" in why, f"the failure names numsub and its host: {why}", failures)
        written = {t: v.get("samples_written") for t, v in s.get("samples_lost", {}).items()}
        check(not written.get("ActuatorCommand"), f"no actuator command was sent: {written}", failures)
        h.ok = not failures
    return 1 if failures else 0


def test_deploy_up_start_status_down():
    """`marths deploy` starts each host's services there (through its exec
    prefix, as over ssh), reports them, starts the test once all are READY
    with the same definition, and stops them."""
    failures = []
    with Hosts("d") as h:
        run_dir = os.path.join(h.dir, "deploy")
        site_exec, site_extra = h.ssh_like_site()
        hosts = h.hosts_file(extra=f", run_dir: {run_dir}", site_exec=site_exec, site_extra=site_extra)
        sets = ["--set", "test.duration=2", "--set", "test.domain_id=83"]

        def deploy(action, *extra, timeout=60):
            r = subprocess.run(["ip", "netns", "exec", f"{h.prefix}-ops", MARTHS, "deploy", action, hosts,
                                "--test", EXAMPLE] + sets + list(extra), capture_output=True, text=True, timeout=timeout)
            print(f"--- deploy {action}: exit {r.returncode}\n{r.stdout}{r.stderr}", flush=True)
            return r

        r = deploy("up")
        check(r.returncode == 0 and r.stdout.count(" up ok") == 4, "deploy up starts the four services", failures)
        r = deploy("status", "--wait", "10")
        check(r.returncode == 0 and r.stdout.count(" running") == 4, "deploy status: four running", failures)
        check("not discovered" not in r.stdout and "DIFFERS" not in r.stdout,
              "deploy status: all discovered on DDS with the same definition", failures)
        r = deploy("start", "--wait", "20")
        check(r.returncode == 0, "deploy start: every service READY, START sent", failures)
        end = time.monotonic() + 60
        while time.monotonic() < end:
            r = deploy("status", "--wait", "0")
            if r.stdout.count("not running") == 4:
                break
            time.sleep(1)
        check(r.stdout.count("not running") == 4, "the services end with their test", failures)
        with open(os.path.join(run_dir, "recorder.log")) as f:
            log = f.read()
        check("Target 2049/2049" in log and "record_incomplete" not in log,
              "the recorder on ops recorded every Target of the 2 s test", failures)
        with open(os.path.join(run_dir, "controller.log")) as f:
            log = f.read()
        check("done after 2049 of 2049" in log, "the controller on lab finished the test", failures)
        r = deploy("down")
        check(r.returncode == 0, "deploy down", failures)
        h.ok = not failures
    return 1 if failures else 0


def main():
    name = sys.argv[1] if len(sys.argv) > 1 else ""
    tests = {"test_three_hosts_like_loopback": test_three_hosts_like_loopback,
             "test_delayed_lossy_site_link": test_delayed_lossy_site_link,
             "test_delayed_link_slows_down": test_delayed_link_slows_down,
             "test_other_record_on_one_host_does_not_start": test_other_record_on_one_host_does_not_start,
             "test_deploy_up_start_status_down": test_deploy_up_start_status_down}
    if name not in tests:
        print(f"usage: {sys.argv[0]} {'|'.join(tests)}", file=sys.stderr)
        return 2
    reason = skip_reason()
    if reason:
        print(f"skipped: {reason}")
        return SKIP
    return tests[name]()


if __name__ == "__main__":
    sys.exit(main())
