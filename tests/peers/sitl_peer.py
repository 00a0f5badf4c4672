"""pymavlink as the ground station of real ArduSub SITL firmware (whose physics is tether's plant,
`tether sim --ardupilot-json`). Prints what it saw as JSON on stdout.

    sitl_peer.py fly PORT        heartbeat, arm, z = 250 (descend) 4 s, x = 500 (forward) 1 s,
                                 disarm; SERVO_OUTPUT_RAW of each, depth samples throughout
    sitl_peer.py althold PORT S  arm, ALT_HOLD, S seconds with neutral sticks: depth samples
    sitl_peer.py depthstep PORT  arm, down a little, ALT_HOLD; 10 s later a target depth 1 m
                                 deeper (SET_POSITION_TARGET_GLOBAL_INT, as Blue Robotics'
                                 examples set it in depth hold), 30 s more: the step's time
    sitl_peer.py watch PORT      a passive observer (system 254, sends nothing): one JSON line
                                 per arming change and STATUSTEXT, with the wall clock, until
                                 killed

PORT is SITL's MAVLink TCP port (5760 + 10 per instance), MAVLink 2.
"""
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
RHO_G = 1024 * 9.80665  # SITL's water pressure per metre (libraries/SITL, ArduSub)


class Gcs:
    def __init__(self, port):
        self.m = mavutil.mavlink_connection(
            f"tcp:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self.hb = self.m.wait_heartbeat(timeout=60)
        if self.hb is None:
            raise SystemExit("no heartbeat")
        self.m.mav.request_data_stream_send(
            self.m.target_system, self.m.target_component, M.MAV_DATA_STREAM_ALL, 10, 1
        )
        self.last = {}
        self.texts = []
        self.depth = []  # (time_boot_ms, depth from SCALED_PRESSURE2, depth from relative_alt)
        self.stick = [0, 0, 500, 0]
        self.next_hb = 0.0

    def send(self):
        x, y, z, r = self.stick
        self.m.mav.manual_control_send(self.m.target_system, x, y, z, r, 0)
        if time.time() >= self.next_hb:
            self.m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self.next_hb = time.time() + 1.0

    def pump(self, seconds):
        end = time.time() + seconds
        nxt = 0.0
        while time.time() < end:
            if time.time() >= nxt:
                self.send()
                nxt = time.time() + 0.04
            msg = self.m.recv_match(blocking=True, timeout=0.005)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            t = msg.get_type()
            self.last[t] = msg
            if t == "STATUSTEXT":
                self.texts.append(msg.text)
            if t == "GLOBAL_POSITION_INT" and "SCALED_PRESSURE2" in self.last:
                sp2 = self.last["SCALED_PRESSURE2"]
                self.depth.append(
                    (msg.time_boot_ms, (sp2.press_abs * 100 - 101325) / RHO_G, -msg.relative_alt / 1000)
                )

    def boot_s(self):
        a = self.last.get("SYSTEM_TIME") or self.last.get("ATTITUDE")
        return a.time_boot_ms / 1000 if a else 0.0

    def pump_sim(self, seconds):
        """Pumps until SITL's clock (the physics clock) has advanced by `seconds`."""
        self.pump(0.05)
        end = self.boot_s() + seconds
        while self.boot_s() < end:
            self.pump(0.05)

    def servo(self):
        s = self.last.get("SERVO_OUTPUT_RAW")
        return [getattr(s, f"servo{i}_raw") for i in range(1, 9)] if s else None

    def arm(self):
        for _ in range(20):
            self.m.arducopter_arm()
            self.pump(1.0)
            if self.m.motors_armed():
                return True
        return False

    def mode(self, name):
        self.m.set_mode(name)
        want = self.m.mode_mapping()[name]
        for _ in range(50):
            self.pump(0.1)
            hb = self.last.get("HEARTBEAT")
            if hb is not None and hb.custom_mode == want:
                return True
        return False


def fly(port):
    g = Gcs(port)
    out = {"heartbeat": {"type": g.hb.type, "autopilot": g.hb.autopilot, "mode": g.m.flightmode}}
    g.pump(4.0)  # EKF start
    out["armed"] = g.arm()
    g.stick = [0, 0, 250, 0]
    g.pump(4.0)
    out["descend_pwm"] = g.servo()
    g.stick = [0, 0, 500, 0]
    g.pump(1.0)
    g.stick = [500, 0, 500, 0]
    g.pump(1.0)
    out["forward_pwm"] = g.servo()
    g.stick = [0, 0, 500, 0]
    g.pump(0.5)
    g.m.arducopter_disarm()
    g.pump(1.0)
    out["depth"] = g.depth
    out["texts"] = g.texts
    print(json.dumps(out))


def althold(port, seconds):
    g = Gcs(port)
    g.pump(4.0)
    out = {"armed": g.arm()}
    g.stick = [0, 0, 250, 0]
    g.pump(3.0)  # down a little first
    g.stick = [0, 0, 500, 0]
    out["alt_hold"] = g.mode("ALT_HOLD")
    g.pump_sim(5.0)  # the hold brakes the descent and settles (2 s left 0.1009 m once)
    g.depth.clear()
    g.pump_sim(seconds)
    out["depth"] = g.depth
    out["texts"] = g.texts
    print(json.dumps(out))


def depthstep(port):
    g = Gcs(port)
    g.pump(4.0)
    out = {"armed": g.arm()}
    g.stick = [0, 0, 250, 0]
    g.pump(3.0)
    g.stick = [0, 0, 500, 0]
    # The EKF's vertical origin moves when it is set (GPS lock, ~20 s after boot): step after.
    while not any("origin set" in t for t in g.texts):
        g.pump(0.2)
    out["alt_hold"] = g.mode("ALT_HOLD")
    g.pump_sim(10.0)
    # ArduSub's ALT_HOLD takes the position target's alt as its depth target (the EKF's
    # vertical frame; after the origin is set, relative_alt is in it).
    gp = g.last["GLOBAL_POSITION_INT"]
    z = -gp.relative_alt / 1000
    out["step_boot_ms"] = gp.time_boot_ms
    out["target_depth_m"] = z + 1.0
    yaw = g.last["ATTITUDE"].yaw
    for _ in range(3):
        g.m.mav.set_position_target_global_int_send(
            0, g.m.target_system, g.m.target_component,
            int(os.environ.get("SITL_PEER_FRAME", M.MAV_FRAME_GLOBAL_INT)),
            0b110111111000,  # position only
            0, 0, -(z + 1.0), 0, 0, 0, 0, 0, 0, yaw, 0,
        )
        g.pump(0.05)
    g.depth.clear()
    g.pump_sim(30.0)
    out["end_boot_ms"] = g.last["ATTITUDE"].time_boot_ms
    out["depth"] = g.depth
    out["texts"] = g.texts
    print(json.dumps(out))


def watch(port):
    m = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=254, source_component=1)
    armed = None
    while True:
        msg = m.recv_match(blocking=True, timeout=0.2)
        if msg is None or msg.get_srcSystem() != 1:
            continue
        t = msg.get_type()
        line = None
        if t == "HEARTBEAT":
            a = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            if a != armed:
                armed = a
                line = {"wall_s": time.time(), "armed": a, "mode": msg.custom_mode}
        elif t == "STATUSTEXT":
            line = {"wall_s": time.time(), "text": msg.text, "severity": msg.severity}
        if line is not None:
            print(json.dumps(line), flush=True)


if __name__ == "__main__":
    if sys.argv[1] == "fly":
        fly(int(sys.argv[2]))
    elif sys.argv[1] == "althold":
        althold(int(sys.argv[2]), float(sys.argv[3]))
    elif sys.argv[1] == "depthstep":
        depthstep(int(sys.argv[2]))
    elif sys.argv[1] == "watch":
        watch(int(sys.argv[2]))
    else:
        raise SystemExit(f"unknown command {sys.argv[1]}")
