#!/usr/bin/env python3
"""End to end over MAVLink with an independent implementation (pymavlink, pinned in
scripts/setup.sh): `airside serve --mavlink udpin:...` on loopback, signing on, with the
project's own QUIC station watching the same vehicle (`gcs headless --observe`).

What it checks (issue 20's "done when"): the heartbeat, positions that agree with each other and
with the geodetic origin, the parameters listed, take-off / go-to / land commanded and
acknowledged, EXTENDED_SYS_STATE ending on the ground on the platform; PARAM_SET of flight keys
validated as the TOML file is and taking effect (the take-off climbs at the rate set; one set
mid-landing says it waits for the next landing); unsigned, wrongly signed and replayed commands
change nothing and are counted (SYS_STATUS errors_count1..3); bad parameters are refused; a
malformed-frame fuzz over UDP leaves the vehicle flying.

And MAVLink's positions are the QUIC telemetry's within a sample, in every phase of the flight
(on the ground, take-off, hover, go-to, landing): each LOCAL_POSITION_NED (NED to ENU),
GLOBAL_POSITION_INT (through `[geo]` of assets/airside.toml) and ATTITUDE is compared with the
QUIC telemetry's estimate of the same vehicle time (`time_boot_ms` is telemetry's `time_s` in
milliseconds), within what the MAVLink encoding rounds; a fix whose sample the observer skipped,
with its nearest neighbour, within what the vehicle moves in between. Self-checks show the
comparison failing one sample late and with a wrong sign.

Usage: test_mavlink.py [AIRSIDE_BINARY]  (default: target/debug/airside under the repository;
CARGO_TARGET_DIR is honoured). The `gcs` binary must be beside it, in the same directory (a
`cargo build -p airside -p gcs`, or the workspace's test build, puts both there). Ends with a
line "N passed, N failed".
"""

import bisect
import hashlib
import json
import math
import os
import random
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import tomllib

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mavutil.set_dialect("common")
mav = mavutil.mavlink

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SPEED = float(os.environ.get("MAVLINK_TEST_SPEED", "2"))
# The platform's prior as `gcs --land` sends it (world ENU metres): 13 m east, 5 m north.
PRIOR_EN = (13.0, 5.0)

results = []


def check(name, ok, detail=""):
    results.append((name, bool(ok)))
    print(f"{'ok  ' if ok else 'FAIL'} {name}{': ' + str(detail) if detail else ''}", flush=True)
    return ok


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Station:
    """A pymavlink ground station: a signed (or not) link to the vehicle with its own thread
    reading every message into the latest-by-type table."""

    def __init__(self, port, key, system, heartbeats=True):
        self.m = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=system, source_component=190,
            dialect="common")
        if key is not None:
            self.m.setup_signing(key, sign_outgoing=True)
        self.latest = {}
        self.seen = {}
        self.texts = []
        self.acks = []
        self.params = {}
        # While `phase` names one: every position and attitude message, with the phase.
        self.phase = None
        self.fixes = []
        self.lock = threading.Lock()
        self.stop = False
        self.heartbeats = heartbeats
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()
        self.beater = threading.Thread(target=self._beat, daemon=True)
        self.beater.start()

    def _beat(self):
        while not self.stop:
            if self.heartbeats:
                self.heartbeat()
            time.sleep(1.0)

    def heartbeat(self):
        self.m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def _read(self):
        while not self.stop:
            msg = self.m.recv_match(blocking=True, timeout=0.2)
            if msg is None:
                continue
            t = msg.get_type()
            if t == "BAD_DATA":
                continue
            with self.lock:
                self.latest[t] = msg
                self.seen[t] = self.seen.get(t, 0) + 1
                if t == "STATUSTEXT":
                    self.texts.append(msg.text)
                elif t == "COMMAND_ACK":
                    self.acks.append(msg)
                elif t == "PARAM_VALUE":
                    self.params[msg.param_id] = (msg.param_value, msg.param_count)
                elif t in FIXES and self.phase is not None:
                    self.fixes.append((self.phase, msg))

    def get(self, t):
        with self.lock:
            return self.latest.get(t)

    def wait(self, cond, timeout):
        end = time.time() + timeout
        while time.time() < end:
            with self.lock:
                r = cond(self)
            if r:
                return r
            time.sleep(0.05)
        return None

    def command_long(self, cmd, p):
        with self.lock:
            n = len(self.acks)
        self.m.mav.command_long_send(1, 1, cmd, 0, *p)
        return n

    def ack_after(self, n, cmd, timeout=5.0):
        def find(s):
            for a in s.acks[n:]:
                if a.command == cmd:
                    return a
            return None
        return self.wait(find, timeout)

    def close(self):
        self.stop = True
        self.reader.join(timeout=2)
        self.m.close()


def geo_to_world(lat, lon, lat0, lon0):
    """The vehicle's tangent plane (airside/src/geo.rs), for checking only."""
    a, e2 = 6378137.0, 6.69437999014e-3
    s = math.sin(math.radians(lat0))
    w = 1 - e2 * s * s
    m_lat = a * (1 - e2) / (w * math.sqrt(w))
    m_lon = a / math.sqrt(w) * math.cos(math.radians(lat0))
    return (math.radians(lon - lon0) * m_lon, math.radians(lat - lat0) * m_lat)


def world_to_geo(x, y, lat0, lon0):
    a, e2 = 6378137.0, 6.69437999014e-3
    s = math.sin(math.radians(lat0))
    w = 1 - e2 * s * s
    m_lat = a * (1 - e2) / (w * math.sqrt(w))
    m_lon = a / math.sqrt(w) * math.cos(math.radians(lat0))
    return (lat0 + math.degrees(y / m_lat), lon0 + math.degrees(x / m_lon))


FIXES = ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ATTITUDE")


def wrap_pi(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def geo_origin():
    """`[geo]` as the vehicle flies it: the served vehicle is given no --config, so its defaults,
    assets/airside.toml. (Not the GEO_* parameters: a REAL32 latitude is 14 cm coarse here.)"""
    with open(os.path.join(ROOT, "assets", "airside.toml"), "rb") as f:
        g = tomllib.load(f)["geo"]
    return (g["origin_lat_deg"], g["origin_lon_deg"], g["origin_alt_m"])


def ned_to_enu(n, e, d):
    return (e, n, -d)


def as_world(msg, geo, local=ned_to_enu):
    """A MAVLink fix in the QUIC telemetry's terms: world ENU metres for a position; for ATTITUDE
    the telemetry's `euler_rad`, [roll, pitch, yaw] with pitch positive nose down and yaw
    counter-clockwise from east (MAVLink's is FRD in NED: pitch nose up, yaw clockwise from
    north). `local` converts LOCAL_POSITION_NED (replaced by a wrong one in a self-check)."""
    t = msg.get_type()
    if t == "LOCAL_POSITION_NED":
        return local(msg.x, msg.y, msg.z)
    if t == "GLOBAL_POSITION_INT":
        e, n = geo_to_world(msg.lat / 1e7, msg.lon / 1e7, geo[0], geo[1])
        return (e, n, msg.alt / 1000 - geo[2])
    return (msg.roll, -msg.pitch, wrap_pi(math.pi / 2 - msg.yaw))


# What a MAVLink fix may differ from the QUIC sample of the same vehicle time: only its encoding,
# as (horizontal m, vertical m) or (rad, unused). GLOBAL_POSITION_INT rounds to 1e-7 degrees
# (at most 5.6 mm of latitude, 3.8 mm of longitude at 47.4 degrees) and to whole millimetres of
# altitude; LOCAL_POSITION_NED and ATTITUDE are float32 (micrometres at tens of metres, 1e-7 rad
# at pi). Each is far below what the vehicle moves between two QUIC samples on the go-to or the
# take-off (40 ms of vehicle time at x2: 8 cm at 2 m/s), which the self-check below confirms.
TOLERANCE = {
    "GLOBAL_POSITION_INT": (0.01, 0.002),
    "LOCAL_POSITION_NED": (0.001, 0.001),
    "ATTITUDE": (1e-5, None),
}
# A fix whose own QUIC sample the observer skipped (a slow reader skips, PROTOCOL.md §2) is
# matched with the nearest QUIC sample at most this far in vehicle time (the neighbours of a
# single skipped sample at x2 are 40 ms away), and may be off by what the vehicle can move in
# between: the faster of the two samples' speeds (or Euler rates) times the gap, plus half of
# ACCEL_MAX times the gap squared for a speed changing meanwhile (10 m/s^2 or rad/s^2 is more
# than this helicopter does), on top of the encoding's tolerance.
NEIGHBOUR_S = 0.1
ACCEL_MAX = 10.0
# The self-check holds fixes against the sample after theirs where the vehicle moves at least
# this fast: 2 cm or more in the 40 ms between samples, twice the loosest tolerance above.
SELF_CHECK_MPS = 0.5


def off_by(kind, a, b):
    """(horizontal, vertical) distance of positions, or (largest angle, 0) of Euler angles."""
    if kind == "ATTITUDE":
        return (max(abs(wrap_pi(x - y)) for x, y in zip(a, b)), 0.0)
    return (math.hypot(a[0] - b[0], a[1] - b[1]), abs(a[2] - b[2]))


class Observer:
    """The project's own QUIC station on the same vehicle, `gcs headless --observe` (from the
    directory of the airside binary): it never takes command, so the MAVLink station keeps the
    authority it takes. A thread reads its telemetry lines into samples by vehicle time."""

    def __init__(self, gcs_binary, quic_port, auth, timeout_s):
        self.err = tempfile.TemporaryFile(mode="w+")
        self.proc = subprocess.Popen(
            [gcs_binary, "headless", "--observe", "--connect", f"127.0.0.1:{quic_port}",
             "--auth-dir", auth, "--timeout", str(timeout_s), "--name", "mavlink-test-observer"],
            stdout=subprocess.PIPE, stderr=self.err, text=True, bufsize=1, cwd=ROOT)
        self.lock = threading.Lock()
        self.by_ms = {}
        self.times = []
        self.commander = None
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.proc.stdout:
            try:
                m = json.loads(line)
            except ValueError:
                continue
            if m.get("type") != "telemetry":
                continue
            st = m["state"]
            # Exactly the endpoint's time_boot_ms of the same sample (streams.rs `ms`: the
            # same f64 product, truncated).
            ms = int(max(m["time_s"], 0.0) * 1000.0)
            sample = {
                "time_s": m["time_s"], "LOCAL_POSITION_NED": st["pos_in_world_m"],
                "speed": math.sqrt(sum(v * v for v in st["vel_in_world_mps"])),
                "ATTITUDE": st["euler_rad"],
                "rate": max(abs(r) for r in st["euler_rate_radps"]),
            }
            sample["GLOBAL_POSITION_INT"] = sample["LOCAL_POSITION_NED"]
            with self.lock:
                if ms not in self.by_ms:
                    self.times.append(ms)
                self.by_ms[ms] = sample
                self.commander = m["commander"]

    def count(self):
        with self.lock:
            return len(self.times)

    def sample(self, ms, later=0):
        """The sample of vehicle time `ms` (`later` samples after it), or None."""
        with self.lock:
            if later == 0:
                return self.by_ms.get(ms)
            i = bisect.bisect_left(self.times, ms)
            if i < len(self.times) and self.times[i] == ms and i + later < len(self.times):
                return self.by_ms[self.times[i + later]]
            return None

    def neighbours(self, ms):
        """The QUIC samples just before and just after vehicle time `ms`, when near enough."""
        with self.lock:
            i = bisect.bisect_left(self.times, ms)
            near = [self.by_ms[self.times[j]] for j in (i - 1, i) if 0 <= j < len(self.times)]
        return [q for q in near if abs(q["time_s"] - ms / 1000) <= NEIGHBOUR_S]

    def close(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self.reader.join(timeout=2)
        self.err.seek(0)
        return self.err.read()


def compare(observer, fixes, geo, local=ned_to_enu, later=0):
    """Each MAVLink fix against the QUIC telemetry: {(phase, type): tally}. A fix is compared
    with the sample of its vehicle time (`later` samples after it for the self-check), or else
    with the nearest neighbouring sample, within the tolerances above."""
    out = {}
    for phase, msg in fixes:
        kind = msg.get_type()
        tally = out.setdefault((phase, kind), {"fixes": 0, "exact": 0, "near": 0, "bad": [],
                                               "worst": (0.0, 0.0)})
        tally["fixes"] += 1
        got = as_world(msg, geo, local)
        tol_h, tol_v = TOLERANCE[kind]
        tol_v = tol_v if tol_v is not None else 1.0
        q = observer.sample(msg.time_boot_ms, later)
        if later and (q is None or q["speed"] < SELF_CHECK_MPS):
            tally["fixes"] -= 1
            continue
        if q is not None:
            tally["exact"] += 1
            dh, dv = off_by(kind, got, q[kind])
            ok = dh <= tol_h and dv <= tol_v
        else:
            near = observer.neighbours(msg.time_boot_ms)
            if not near:
                tally["bad"].append(f"{msg.time_boot_ms} ms: no QUIC sample within {NEIGHBOUR_S} s")
                continue
            tally["near"] += 1
            rate = max(n["rate" if kind == "ATTITUDE" else "speed"] for n in near)
            # Either neighbour will do: the fix lies between them in time.
            tries = []
            for n in near:
                dt = abs(n["time_s"] - msg.time_boot_ms / 1000)
                slack = rate * dt + 0.5 * ACCEL_MAX * dt * dt
                dh, dv = off_by(kind, got, n[kind])
                tries.append((not (dh <= tol_h + slack and dv <= tol_v + slack), dh, dv))
            bad, dh, dv = min(tries)
            ok = not bad
        w = tally["worst"]
        tally["worst"] = (max(w[0], dh), max(w[1], dv))
        if not ok:
            tally["bad"].append(f"{msg.time_boot_ms} ms: off by {dh:.4f}, {dv:.4f}")
    return out


PHASES = ("on the ground", "take-off", "hover", "go-to", "landing")
MOVING = ("take-off", "go-to")


def wait_until(cond, timeout):
    end = time.time() + timeout
    while time.time() < end:
        r = cond()
        if r:
            return r
        time.sleep(0.05)
    return None


def station_id(system, component):
    """A MAVLink station's id among the server's stations (airside/src/mavlink/endpoint.rs)."""
    return 0x4D41564C00000000 | (system << 8) | component


def check_against_quic(gcs, observer, geo):
    """Issue 20: MAVLink's positions, and its attitude, are the QUIC telemetry's within a
    sample, in every phase of the flight; and the comparison can fail."""
    with gcs.lock:
        fixes = list(gcs.fixes)
    tallies = compare(observer, fixes, geo)
    for phase in PHASES:
        for kind in FIXES:
            t = tallies.get((phase, kind))
            if t is None:
                check(f"{kind} is the QUIC telemetry's ({phase})", False, "no fixes")
                continue
            # Most at the very same vehicle time: a slow reader skips a sample now and then,
            # not most of them.
            ok = t["fixes"] >= 3 and t["exact"] >= 0.8 * t["fixes"] and not t["bad"]
            check(f"{kind} is the QUIC telemetry's ({phase})", ok,
                  f"{t['fixes']} fixes, {t['exact']} at the same vehicle time, {t['near']} by a "
                  f"neighbour; worst {t['worst'][0]:.2g}, {t['worst'][1]:.2g}"
                  + (f"; {t['bad'][:3]}" if t["bad"] else ""))
    # The tolerances tell one sample from the next while the vehicle moves: the same comparison
    # against the QUIC sample after the right one fails (for nearly all: a sample may come
    # sooner after the last when the vehicle runs behind its speed).
    late = compare(observer, fixes, geo, later=1)
    for phase in MOVING:
        for kind in ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT"):
            t = late.get((phase, kind), {"exact": 0, "bad": []})
            n, failed = t["exact"], len(t["bad"])
            check(f"self-check: {kind} one QUIC sample late is told apart ({phase})",
                  n >= 3 and failed >= 0.9 * n,
                  f"{failed} of the {n} fixes at {SELF_CHECK_MPS} m/s or faster fail")
    # And a sign gone wrong is caught: NED read with down not negated.
    wrong = compare(observer, fixes, geo, local=lambda n, e, d: (e, n, d))
    t = wrong.get(("hover", "LOCAL_POSITION_NED"), {"fixes": 0, "bad": []})
    check("self-check: LOCAL_POSITION_NED's z taken unnegated is told apart (hover)",
          t["fixes"] >= 3 and len(t["bad"]) == t["fixes"], f"{len(t['bad'])} of {t['fixes']} fail")


def main():
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    binary = sys.argv[1] if len(sys.argv) > 1 else os.path.join(target, "debug", "airside")
    gcs_binary = os.path.join(os.path.dirname(os.path.abspath(binary)), "gcs")
    auth = tempfile.mkdtemp(prefix="heliland-mavlink-")
    port = free_udp_port()
    quic = free_udp_port()
    log = open(os.path.join(auth, "serve.log"), "w+")
    proc = subprocess.Popen(
        [binary, "serve", "--listen", f"127.0.0.1:{quic}", "--auth-dir", auth, "--on-ground",
         "--speed", str(SPEED), "--duration", "170", "--mavlink", f"udpin:127.0.0.1:{port}"],
        stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
    stations = []
    observer = None
    started = time.time()
    try:
        key_path = os.path.join(auth, "mavlink.key")
        for _ in range(200):
            if os.path.exists(key_path) and os.path.getsize(key_path) >= 64:
                break
            time.sleep(0.05)
        text = open(key_path).read().strip()
        check("mavlink.key is 64 hex digits, mode 0600",
              len(text) == 64 and int(text, 16) >= 0 and (os.stat(key_path).st_mode & 0o777) == 0o600)
        key = bytes.fromhex(text)
        passphrase = open(os.path.join(auth, "mavlink.passphrase")).read().strip()
        check("the key is the SHA-256 of mavlink.passphrase (MAVProxy's `signing key`)",
              hashlib.sha256(passphrase.encode()).digest() == key)
        log.seek(0)
        printed = log.read()
        check("neither is printed", text not in printed and passphrase not in printed)

        # The QUIC side first, so that it hears every sample the MAVLink station is sent.
        if not check("the gcs binary is beside airside", os.access(gcs_binary, os.X_OK), gcs_binary):
            return
        observer = Observer(gcs_binary, quic, auth, 200)
        seen = wait_until(lambda: observer.count() > 0, 20)
        check("a QUIC observer (gcs headless --observe) hears telemetry", seen,
              f"{observer.count()} samples")
        geo = geo_origin()

        gcs = Station(port, key, 255)
        stations.append(gcs)
        hb = gcs.wait(lambda s: s.latest.get("HEARTBEAT"), 15)
        check("heartbeat seen", hb is not None)
        if hb is None:
            return
        check("helicopter, idle, standby",
              hb.type == mav.MAV_TYPE_HELICOPTER and hb.custom_mode == 0
              and hb.system_status == mav.MAV_STATE_STANDBY, hb)
        check("the vehicle's frames are signed", hb.get_signed())

        # Parameters.
        gcs.m.mav.param_request_list_send(1, 1)
        full = gcs.wait(lambda s: s.params and len(s.params) == next(iter(s.params.values()))[1], 10)
        check("parameters listed", full, f"{len(gcs.params)} parameters")
        lat0 = gcs.params.get("GEO_LAT_DEG", (None,))[0]
        lon0 = gcs.params.get("GEO_LON_DEG", (None,))[0]
        check("TKO_MAX_H_M is [takeoff] max_height_m", gcs.params.get("TKO_MAX_H_M", (0,))[0] == 100.0)
        mass = gcs.params.get("HELI_MASS_KG", (None,))[0]
        check("GEO_* are [geo] of assets/airside.toml, to float32",
              (lat0, lon0, gcs.params.get("GEO_ALT_M", (None,))[0]) == tuple(f32(g) for g in geo),
              (lat0, lon0, geo))
        # From here on the station keeps its position and attitude messages, by phase of the
        # flight, for the comparison with the QUIC telemetry at the end.
        gcs.phase = "on the ground"

        def param_set(name, value):
            """Sends PARAM_SET; the PARAM_VALUE of `name` that answers it and the texts since."""
            with gcs.lock:
                gcs.params.pop(name, None)
                n = len(gcs.texts)
            gcs.m.mav.param_set_send(1, 1, name.encode(), value, mav.MAV_PARAM_TYPE_REAL32)
            got = gcs.wait(lambda s: s.params.get(name), 5)
            time.sleep(0.2)  # the refusal's STATUSTEXT comes with it
            with gcs.lock:
                return (got[0] if got else None), "".join(gcs.texts[n:])

        v, text = param_set("HELI_MASS_KG", 3.0)
        check("PARAM_SET of a read-only key: refused, the old value answered",
              v == mass and "read-only" in text and "heli.mass_kg" in text, (v, text))
        v, text = param_set("TKO_MAX_H_M", 0.1)
        check("PARAM_SET out of the TOML range: refused naming the key, the old value answered",
              v == 100.0 and "takeoff.max_height_m" in text and "within" in text, (v, text))
        v, text = param_set("TKO_CLIMB_MPS", float("nan"))
        check("PARAM_SET of NaN: refused, the old value answered",
              v == 1.0 and "takeoff.climb_mps" in text, (v, text))
        v, text = param_set("TKO_MAX_H_M", 8.0)
        check("PARAM_SET of a flight key: the new value in force", v == 8.0 and "refused" not in text, (v, text))
        # Twice the default climb: the take-off below must climb at it.
        v, _ = param_set("TKO_CLIMB_MPS", 2.0)
        check("PARAM_SET TKO_CLIMB_MPS 2", v == 2.0, v)
        v, _ = param_set("MAV_HB_TMO_S", 3.0)
        check("PARAM_SET of the endpoint's heartbeat timeout", v == 3.0, v)
        gcs.m.mav.param_request_read_send(1, 1, b"TKO_MAX_H_M", -1)
        time.sleep(0.5)
        check("PARAM_REQUEST_READ answers the value in force", gcs.params["TKO_MAX_H_M"][0] == 8.0)

        # Positions: global and local agree with each other and with the origin.
        gp = gcs.wait(lambda s: s.latest.get("GLOBAL_POSITION_INT"), 5)
        lp = gcs.wait(lambda s: s.latest.get("LOCAL_POSITION_NED"), 5)
        ok = gp is not None and lp is not None and lat0 is not None
        if ok:
            e, n = geo_to_world(gp.lat / 1e7, gp.lon / 1e7, lat0, lon0)
            ok = abs(n - lp.x) < 0.5 and abs(e - lp.y) < 0.5 and abs(gp.relative_alt / 1000 + lp.z) < 0.5
            check("GLOBAL_POSITION_INT and LOCAL_POSITION_NED agree", ok,
                  f"global e,n = {e:.2f},{n:.2f}; local n,e = {lp.x:.2f},{lp.y:.2f}")
        else:
            check("positions streamed", False)
        check("GPS_RAW_INT, ATTITUDE, SYS_STATUS, EXTENDED_SYS_STATE, HOME_POSITION streamed",
              gcs.wait(lambda s: all(t in s.latest for t in (
                  "GPS_RAW_INT", "ATTITUDE", "SYS_STATUS", "EXTENDED_SYS_STATE", "HOME_POSITION")), 5))

        # Refused: unsigned, wrongly signed, replayed. None may move the vehicle.
        before = gcs.get("SYS_STATUS")
        unsigned = Station(port, None, 254, heartbeats=False)
        wrong = Station(port, bytes(32), 253, heartbeats=False)
        stations += [unsigned, wrong]
        for s in (unsigned, wrong):
            s.heartbeat()
            s.command_long(mav.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, 5])
        # A replay: the bytes of a signed command sent again (its timestamp is then old).
        msg = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, 0, 0, 0, 0, 0)
        gcs.m.mav.send(msg)
        replay = msg.get_msgbuf()
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for _ in range(3):
            raw.sendto(replay, ("127.0.0.1", port))
        time.sleep(2.0)
        after = gcs.wait(lambda s: s.latest.get("SYS_STATUS")
                         if s.latest["SYS_STATUS"].errors_count3 > before.errors_count3 else None, 5)
        check("unsigned, wrongly signed and replayed frames are counted",
              after is not None and after.errors_count1 >= before.errors_count1 + 2
              and after.errors_count2 >= before.errors_count2 + 2
              and after.errors_count3 >= before.errors_count3 + 3,
              after and (after.errors_count1, after.errors_count2, after.errors_count3))
        check("... and get no answer", not unsigned.acks and not wrong.acks)
        hb = gcs.get("HEARTBEAT")
        check("... and change nothing", hb.custom_mode == 0, hb.custom_mode)
        for s in (unsigned, wrong):
            s.close()

        # Bad parameters.
        for h in (float("nan"), 500.0, 10.0):
            n = gcs.command_long(mav.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, h])
            a = gcs.ack_after(n, mav.MAV_CMD_NAV_TAKEOFF)
            check(f"take-off to {h} m is denied (TKO_MAX_H_M 8)",
                  a is not None and a.result == mav.MAV_RESULT_DENIED, a)
        n = gcs.command_long(mav.MAV_CMD_DO_FLIGHTTERMINATION, [1, 0, 0, 0, 0, 0, 0])
        a = gcs.ack_after(n, mav.MAV_CMD_DO_FLIGHTTERMINATION)
        check("an unsupported command is answered UNSUPPORTED",
              a is not None and a.result == mav.MAV_RESULT_UNSUPPORTED, a)
        n = gcs.command_long(mav.MAV_CMD_REQUEST_MESSAGE, [mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0])
        a = gcs.ack_after(n, mav.MAV_CMD_REQUEST_MESSAGE)
        check("REQUEST_MESSAGE AUTOPILOT_VERSION", a is not None and a.result == mav.MAV_RESULT_ACCEPTED
              and gcs.wait(lambda s: s.latest.get("AUTOPILOT_VERSION"), 3))

        # Take-off.
        n = gcs.command_long(mav.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, float("nan"), 0, 0, 5.0])
        a = gcs.ack_after(n, mav.MAV_CMD_NAV_TAKEOFF)
        check("take-off to 5 m accepted", a is not None and a.result == mav.MAV_RESULT_ACCEPTED, a)
        gcs.phase = "take-off"
        climb = []

        def climbed(s):
            lp = s.latest["LOCAL_POSITION_NED"]
            climb.append(-lp.vz)
            return s.latest["HEARTBEAT"].custom_mode == 2 and lp.z < -4.0
        up = gcs.wait(climbed, 60 / SPEED + 10)
        gcs.phase = "hover"
        check("took off and holds at 5 m (assisted)", up, gcs.get("LOCAL_POSITION_NED"))
        # The shaped reference climbs at TKO_CLIMB_MPS; the default's 1 m/s could not give this.
        check("... climbing at the TKO_CLIMB_MPS set in flight (2 m/s)",
              1.4 < max(climb) < 2.8, f"fastest climb {max(climb):.2f} m/s")
        check("... commanded by the MAVLink station, as the QUIC telemetry says",
              observer.commander == station_id(255, 190), observer.commander)
        ext = gcs.get("EXTENDED_SYS_STATE")
        check("EXTENDED_SYS_STATE in the air", ext.landed_state == mav.MAV_LANDED_STATE_IN_AIR, ext)

        # Fuzz: noise, cut frames, bit flips and unknown ids from a stranger.
        rng = random.Random(20)
        good = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)
        fz = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=77, dialect="common")
        fz.mav.send(good)
        frame = bytearray(good.get_msgbuf())
        before = gcs.get("SYS_STATUS")
        for i in range(600):
            kind = i % 4
            if kind == 0:
                d = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 300)))
            elif kind == 1:
                d = bytes(frame[: rng.randint(1, len(frame) - 1)])
            elif kind == 2:
                f = bytearray(frame)
                f[rng.randrange(len(f))] ^= 1 << rng.randrange(8)
                d = bytes(f)
            else:
                f = bytearray(frame)
                f[0] = 0xFD
                f[7:10] = bytes([rng.getrandbits(8), 0xEE, 0xEE])
                d = bytes(f)
            raw.sendto(d, ("127.0.0.1", port))
        fz.close()
        time.sleep(1.5)
        hb = gcs.get("HEARTBEAT")
        lp = gcs.get("LOCAL_POSITION_NED")
        st = gcs.get("SYS_STATUS")
        check("the fuzz leaves the vehicle flying its hold",
              proc.poll() is None and hb.custom_mode == 2 and lp.z < -4.0, (hb.custom_mode, lp.z))
        check("... and is counted", st.errors_count4 > before.errors_count4 + 100,
              st.errors_count4 - before.errors_count4)

        # Link loss: the commander's heartbeats stop (MAV_HB_TMO_S, set to 3 s above); the vehicle
        # holds (the server's failsafe, as for a QUIC station) and says so. Then they resume.
        gcs.heartbeats = False
        fs = gcs.wait(lambda s: any("failsafe" in t for t in s.texts), 10)
        gcs.heartbeats = True
        gcs.heartbeat()
        check("heartbeats stopped: the link-loss failsafe holds", fs,
              [t for t in gcs.texts if "failsafe" in t])
        check("... and the station is heard again", gcs.wait(
            lambda s: s.latest["HEARTBEAT"].system_status == mav.MAV_STATE_CRITICAL
            or s.latest["HEARTBEAT"].custom_mode == 2, 5))

        # Go-to (COMMAND_INT, relative altitude) above the platform's prior.
        lat, lon = world_to_geo(PRIOR_EN[0], PRIOR_EN[1], lat0, lon0)
        with gcs.lock:
            n = len(gcs.acks)
        gcs.m.mav.command_int_send(1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_DO_REPOSITION,
                                   0, 0, -1, 0, 0, float("nan"), int(lat * 1e7), int(lon * 1e7), 5.0)
        a = gcs.ack_after(n, mav.MAV_CMD_DO_REPOSITION)
        check("go-to accepted", a is not None and a.result == mav.MAV_RESULT_ACCEPTED, a)
        gcs.phase = "go-to"
        there = gcs.wait(lambda s: abs(s.latest["LOCAL_POSITION_NED"].x - PRIOR_EN[1]) < 1.0
                         and abs(s.latest["LOCAL_POSITION_NED"].y - PRIOR_EN[0]) < 1.0, 40 / SPEED + 10)
        gcs.phase = "hover"
        check("flew there", there, gcs.get("LOCAL_POSITION_NED"))

        # Land, with the platform's prior as the command's position.
        n = gcs.command_long(mav.MAV_CMD_NAV_LAND, [0, 0, 0, float("nan"), lat, lon, 0])
        a = gcs.ack_after(n, mav.MAV_CMD_NAV_LAND)
        check("land accepted", a is not None and a.result == mav.MAV_RESULT_ACCEPTED, a)
        gcs.phase = "landing"
        check("landing (EXTENDED_SYS_STATE)", gcs.wait(
            lambda s: s.latest["EXTENDED_SYS_STATE"].landed_state == mav.MAV_LANDED_STATE_LANDING, 5))
        # A flight key the landing copied when it started: in force, for the next landing.
        v, text = param_set("LND_GA_MARGIN_M", 0.35)
        check("PARAM_SET LND_GA_MARGIN_M mid-landing: in force, from the next landing (STATUSTEXT)",
              v is not None and abs(v - 0.35) < 1e-6 and "from the next landing" in text
              and "under way keeps 0.3" in text, (v, text))
        check("LANDING_TARGET from the vision fixes", gcs.wait(
            lambda s: "LANDING_TARGET" in s.latest and s.latest["LANDING_TARGET"].position_valid == 1,
            30 / SPEED + 10), gcs.get("LANDING_TARGET"))
        down = gcs.wait(lambda s: s.latest["EXTENDED_SYS_STATE"].landed_state
                        == mav.MAV_LANDED_STATE_ON_GROUND, 150 / SPEED + 10)
        gcs.phase = None
        check("EXTENDED_SYS_STATE ends on the ground", down)
        touch = [t for t in gcs.texts if "touchdown" in t]
        check("touchdown on the platform (STATUSTEXT)", touch and "on the platform" in touch[-1], touch)
        hb = gcs.get("HEARTBEAT")
        check("idle, standby", hb.custom_mode == 0 and hb.system_status == mav.MAV_STATE_STANDBY, hb)
        check_against_quic(gcs, observer, geo)
    finally:
        if observer is not None:
            err = observer.close()
            if err.strip():
                print("observer:", err.strip()[-2000:])
        for s in stations:
            s.stop = True
        if proc.poll() is None:
            proc.send_signal(2)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
        log.seek(0)
        out = log.read()
        summary = [line for line in out.splitlines() if line.startswith("mavlink:")]
        print("vehicle:", summary[-1] if summary else out[-2000:])
        print(f"wall time {time.time() - started:.1f} s at speed x{SPEED}")
        shutil.rmtree(auth, ignore_errors=True)


if __name__ == "__main__":
    try:
        main()
    except Exception as e:  # a crash of the test is a failure, with its trace
        import traceback
        traceback.print_exc()
        check("the test ran to its end", False, e)
    passed = sum(1 for _, ok in results if ok)
    failed = len(results) - passed
    print(f"{passed} passed, {failed} failed")
    sys.exit(1 if failed or not results else 0)
