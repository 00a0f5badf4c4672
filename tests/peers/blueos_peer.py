"""Independent peers of tether's BlueOS link (`blueos:<zenoh-endpoint>`), written with pymavlink
and eclipse-zenoh, to sit on either side of Blue Robotics' real mavlink-server:

    blueos_peer.py vehicle PORT SECONDS
        a pymavlink vehicle (system 1, component 1, an ArduSub submarine in MANUAL) connected
        to mavlink-server's UDP server endpoint (udpout:127.0.0.1:PORT): HEARTBEAT at 1 Hz,
        ATTITUDE at 20 Hz, COMMAND_LONG answered ACCEPTED; for SECONDS it counts what the
        ground stations (system 255) send it and prints JSON {"manual_control": n,
        "manual_control_hz", "heartbeats": n, "heartbeat_hz", "from": [[sys, comp], ...]}
        (rates over the span from the first to the last of each).
    blueos_peer.py publish ENDPOINT N
        a Zenoh client of the router at ENDPOINT publishing on mavlink/out, as if it were
        mavlink-server gone wrong, N messages of each bad kind (not JSON, no envelope, a header
        without a sequence, an unknown message type, a HEARTBEAT without custom_mode, one with
        a string custom_mode, an ATTITUDE with a null roll), and N camera samples on
        video/cam0/stream; prints JSON {"sent": {kind: n}}.
"""
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink


def vehicle(port, seconds):
    m = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=1, source_component=1
    )
    t0 = time.time()
    next_hb, next_att = t0, t0
    mc, hb, senders = [], [], set()
    while time.time() - t0 < seconds:
        now = time.time()
        if now >= next_hb:
            next_hb += 1.0
            m.mav.heartbeat_send(
                M.MAV_TYPE_SUBMARINE,
                M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                19,
                M.MAV_STATE_STANDBY,
            )
        if now >= next_att:
            next_att += 0.05
            m.mav.attitude_send(int((now - t0) * 1000), 0.0, 0.0, 0.1, 0.0, 0.0, 0.0)
        msg = m.recv_match(blocking=True, timeout=0.01)
        if msg is None or msg.get_srcSystem() != 255:
            continue
        senders.add((msg.get_srcSystem(), msg.get_srcComponent()))
        kind = msg.get_type()
        if kind == "MANUAL_CONTROL":
            mc.append(time.time())
        elif kind == "HEARTBEAT":
            hb.append(time.time())
        elif kind == "COMMAND_LONG":
            m.mav.command_ack_send(
                msg.command, M.MAV_RESULT_ACCEPTED, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )

    def rate(ts):
        return (len(ts) - 1) / (ts[-1] - ts[0]) if len(ts) > 1 else None

    print(
        json.dumps(
            {
                "manual_control": len(mc),
                "manual_control_hz": rate(mc),
                "heartbeats": len(hb),
                "heartbeat_hz": rate(hb),
                "from": sorted(senders),
            }
        ),
        flush=True,
    )


HEARTBEAT = {
    "header": {"system_id": 1, "component_id": 1, "sequence": 0, "message_id": 0},
    "message": {
        "type": "HEARTBEAT",
        "custom_mode": 19,
        "mavtype": {"type": "MAV_TYPE_SUBMARINE"},
        "autopilot": {"type": "MAV_AUTOPILOT_ARDUPILOTMEGA"},
        "base_mode": "MAV_MODE_FLAG_CUSTOM_MODE_ENABLED",
        "system_status": {"type": "MAV_STATE_ACTIVE"},
        "mavlink_version": 3,
    },
}


def bad_messages():
    no_seq = json.loads(json.dumps(HEARTBEAT))
    del no_seq["header"]["sequence"]
    unknown = json.loads(json.dumps(HEARTBEAT))
    unknown["message"] = {"type": "WARP_DRIVE_STATUS", "warp": 9}
    missing = json.loads(json.dumps(HEARTBEAT))
    del missing["message"]["custom_mode"]
    wrong = json.loads(json.dumps(HEARTBEAT))
    wrong["message"]["custom_mode"] = "nineteen"
    null_roll = {
        "header": {"system_id": 1, "component_id": 1, "sequence": 0},
        "message": {
            "type": "ATTITUDE",
            "time_boot_ms": 1,
            "roll": None,
            "pitch": 0.0,
            "yaw": 0.0,
            "rollspeed": 0.0,
            "pitchspeed": 0.0,
            "yawspeed": 0.0,
        },
    }
    return {
        "not_json": b"{this is not json",
        "no_envelope": json.dumps({"message": HEARTBEAT["message"]}).encode(),
        "bad_header": json.dumps(no_seq).encode(),
        "unknown_type": json.dumps(unknown).encode(),
        "missing_field": json.dumps(missing).encode(),
        "bad_field": json.dumps(wrong).encode(),
        "null_number": json.dumps(null_roll).encode(),
    }


def publish(endpoint, n):
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    s = zenoh.open(conf)
    out = s.declare_publisher("mavlink/out")
    cam = s.declare_publisher("video/cam0/stream")
    sent = {}
    time.sleep(0.5)  # let the router propagate the subscriptions
    for _ in range(n):
        for kind, payload in bad_messages().items():
            out.put(payload)
            sent[kind] = sent.get(kind, 0) + 1
            time.sleep(0.002)
        cam.put(b"\x00\x01\x00\x00" + bytes(1000))
        sent["camera"] = sent.get("camera", 0) + 1
    time.sleep(0.5)  # delivered before the session closes
    s.close()
    print(json.dumps({"sent": sent}), flush=True)


if __name__ == "__main__":
    cmd = sys.argv[1]
    if cmd == "vehicle":
        vehicle(int(sys.argv[2]), float(sys.argv[3]))
    elif cmd == "publish":
        publish(sys.argv[2], int(sys.argv[3]))
    else:
        sys.exit(f"unknown command {cmd}")
