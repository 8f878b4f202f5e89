"""An OpenFresco client of the test suite's own, written from the protocols
(OpenSees' GenericClient and OpenFresco's ShadowExpSite, TCP_Socket):

- SimApp (`element genericClient`): no handshake; 11 int32 (control sizes
  disp vel accel force time, DAQ sizes likewise, dataSize), then messages of
  dataSize float64, action code in [0].
- Actor (`expSite ShadowSite`): int32 1 each way, open [1, tag, version] in
  256 float64 answered [0, tag, version], setup [2, dataSize] in 256 float64
  then 5 + 5 int32, then dataSize-float64 messages; die answered [4, tag].

Every value little-endian. Every read has a timeout, so a test never hangs
on a site that does not answer.

It also integrates the paper's SDOF on the client side (explicit Newmark,
gamma 1/2, beta 0, as OpenSees' `integrator ExplicitDifference`/`Newmark 0.5
0.0` would) with the physical column's force from the site."""
import math
import socket
import struct

SET_TRIAL, COMMIT, GET_DAQ, GET_DISP, GET_FORCE = 3, 5, 6, 7, 10
GET_INITIAL_STIFF, GET_TANGENT_STIFF, GET_DAMP, GET_MASS, DIE = 12, 13, 14, 15, 99
G = 9.80665


class Closed(Exception):
    """The site closed the connection (or refused it)."""


def recv_exact(sock, n):
    buf = b""
    while len(buf) < n:
        try:
            chunk = sock.recv(n - len(buf))
        except (ConnectionResetError, BrokenPipeError) as e:
            raise Closed(f"connection reset after {len(buf)} of {n} bytes") from e
        if not chunk:
            raise Closed(f"connection closed after {len(buf)} of {n} bytes")
        buf += chunk
    return buf


def expect_closed(sock, payload=b""):
    """Sends `payload` (if the site still reads) and returns once the site has
    closed the connection; raises AssertionError if it answers instead."""
    try:
        if payload:
            sock.sendall(payload)
        recv_exact(sock, 1)
    except (Closed, ConnectionResetError, BrokenPipeError):
        sock.close()
        return
    raise AssertionError("the site answered instead of closing the connection")


def connect(port, host="127.0.0.1", source=None, timeout=60.0, attempts=600):
    """Connects, retrying while the site is not yet listening."""
    last = None
    for _ in range(attempts):
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.settimeout(timeout)
        if source:
            s.bind((source, 0))
        try:
            s.connect((host, port))
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            return s
        except OSError as e:
            last = e
            s.close()
            import time
            time.sleep(0.1)
    raise AssertionError(f"cannot connect to {host}:{port}: {last}")


class Client:
    """One site connection; n basic DOFs with disp, vel, accel and time in
    the trial, force (and, for the actor, disp) in the response."""

    def __init__(self, sock, protocol, n=1, data_size=256, tag=1, version=2.8):
        self.sock, self.protocol, self.n = sock, protocol, n
        self.tag = tag
        if protocol == "simapp":
            self.data_size = max(data_size, 1 + 3 * n + 1, n * n)
            self.ctrl = [n, n, n, 0, 1]
            self.daq = [0, 0, 0, n, 0]
            sock.sendall(struct.pack("<11i", *self.ctrl, *self.daq, self.data_size))
        else:
            self.data_size = max(data_size, 1 + 3 * n + 1, 2 * n)
            self.ctrl = [n, n, n, 0, 1]
            self.daq = [n, 0, 0, n, 0]
            sock.sendall(struct.pack("<i", 1))
            (one,) = struct.unpack("<i", recv_exact(sock, 4))
            assert one == 1, one
            sock.sendall(self.pack([1, tag, version], 256))
            reply = struct.unpack("<256d", recv_exact(sock, 8 * 256))
            self.site_version = reply[2]
            sock.sendall(self.pack([2, self.data_size], 256))
            sock.sendall(struct.pack("<10i", *self.ctrl, *self.daq))

    @staticmethod
    def pack(values, n):
        values = list(values) + [0.0] * (n - len(values))
        return struct.pack(f"<{n}d", *values)

    def send(self, values):
        self.sock.sendall(self.pack(values, self.data_size))

    def recv(self):
        return struct.unpack(f"<{self.data_size}d", recv_exact(self.sock, 8 * self.data_size))

    def trial(self, d, v, a, t):
        self.send([SET_TRIAL, *d, *v, *a, t])

    def force(self):
        """The measured resisting force (getForce, or the force part of getDaqResponse)."""
        if self.protocol == "simapp":
            self.send([GET_FORCE])
            return list(self.recv()[: self.n])
        self.send([GET_DAQ])
        r = self.recv()
        return list(r[self.n: 2 * self.n])

    def disp(self):
        if self.protocol == "simapp":
            self.send([GET_DISP])
            return list(self.recv()[: self.n])
        self.send([GET_DAQ])
        return list(self.recv()[: self.n])

    def matrix(self, code):
        self.send([code])
        r = self.recv()
        n = self.n
        return [[r[j * n + i] for j in range(n)] for i in range(n)]  # column-major on the wire

    def commit(self, t):
        self.send([COMMIT, *([0.0] * (3 * self.n)), t])

    def shutdown(self):
        """SimApp shutdown; actor die, answered [4, tag]."""
        self.send([DIE, self.tag])
        if self.protocol == "actor":
            r = self.recv()
            assert r[0] == 4.0, r[:2]
        self.sock.close()


def read_at2(path, scale):
    """A PEER AT2 record in m/s^2, scaled."""
    with open(path) as f:
        lines = f.read().splitlines()
    head = lines[3].upper().replace(",", " ")
    parts = head.split()
    npts = int(parts[parts.index("NPTS=") + 1]) if "NPTS=" in parts else int(head.split("NPTS=")[1].split()[0])
    dt = float(head.split("DT=")[1].split()[0])
    acc = [float(x) * G * scale for line in lines[4:] for x in line.split()][:npts]
    return acc, dt


def at(acc, dt, t):
    """Linear interpolation, zero outside the record (as marths' ground motion)."""
    if t < 0 or t > dt * (len(acc) - 1):
        return 0.0
    pos = t / dt
    i = int(pos)
    if i >= len(acc) - 1:
        return acc[-1]
    f = pos - i
    return acc[i] + f * (acc[i + 1] - acc[i])


def run_sdof(client, record, scale, k_num, k_phys, freq=1.0, zeta=0.05, rate=1024.0, duration=5.0,
             length=1.0, force=1.0, commit=True, method="newmark"):
    """The paper's SDOF on the client side: m u'' + c u' + k_num u + R = -m a_g,
    R from the site; in the client's units (length, force: SI per unit).
    The site's force at rest (getForce before the first trial) starts it.

    method "newmark": explicit Newmark (gamma 1/2, beta 0, the central
    difference): trial u(n+1) from step n, then R(n+1), then a(n+1).
    method "rk4": classical Runge-Kutta over each step with R(n) held and the
    ground linear across it, the discretisation of numsub's sdof (erk4): the
    two runs then see the same structure step for step, and any difference
    is the site's. Returns the number of trials."""
    acc, rdt = read_at2(record, scale)
    omega = 2 * math.pi * freq
    m_si = (k_num + k_phys) / omega ** 2
    # Client units: mass in force / (length / s^2), stiffness force / length.
    m = m_si * length / force
    c = 2 * zeta * omega * m
    k = k_num * length / force
    dt = 1.0 / rate
    n_steps = int(math.floor(duration * rate + 1e-9))
    r = client.force()[0]

    def p(t):
        return -m * at(acc, rdt, t) / length

    u = v = 0.0
    a = (p(0.0) - r) / m
    for n in range(n_steps):
        t0, t1 = n * dt, (n + 1) * dt
        if method == "newmark":
            u1 = u + dt * v + 0.5 * dt * dt * a
            v1 = v + 0.5 * dt * a
            client.trial([u1], [v1], [a], t1)
            r = client.force()[0]
            a1 = (p(t1) - k * u1 - r - c * v1) / (m + 0.5 * dt * c)
            v = v + 0.5 * dt * (a + a1)
            u, a = u1, a1
        else:
            p0, p1 = p(t0), p(t1)

            def f(tau, uu, vv):
                return vv, (p0 + (p1 - p0) * tau / dt - k * uu - c * vv - r) / m

            k1u, k1v = f(0.0, u, v)
            k2u, k2v = f(0.5 * dt, u + 0.5 * dt * k1u, v + 0.5 * dt * k1v)
            k3u, k3v = f(0.5 * dt, u + 0.5 * dt * k2u, v + 0.5 * dt * k2v)
            k4u, k4v = f(dt, u + dt * k3u, v + dt * k3v)
            u = u + dt / 6 * (k1u + 2 * k2u + 2 * k3u + k4u)
            v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            a = f(dt, u, v)[1]
            client.trial([u], [v], [a], t1)
            r = client.force()[0]
        if commit:
            client.commit(t1)
    return n_steps
