"""An independent Zenoh peer of tether's wire schema v1 (transport/ZENOH.md), with eclipse-zenoh.

Usage:
  zenoh_peer.py fly ENDPOINT VEHICLE SECONDS X Y Z K M N
      declare a console token, read telemetry, arm and command the normalised wrench for
      SECONDS at 100 Hz; print JSON {"start": telemetry, "end": telemetry, "received": n}
  zenoh_peer.py listen ENDPOINT VEHICLE SECONDS [CONFIG.json5]
      read telemetry only (optionally with a zenoh config file, e.g. credentials); print JSON
      {"received": n, "last": telemetry or null}
  zenoh_peer.py router ENDPOINT
      run a zenoh router (zenoh's own router mode) listening on ENDPOINT until killed
  zenoh_peer.py sensors ENDPOINT VEHICLE SECONDS
      read tether/<id>/sensors (schema v1 addition) for SECONDS; print JSON {"messages": n,
      "per_sensor": {name: count}, "monotonic": bool (taken_s never decreases per sensor),
      "last": {name: sample}}
  zenoh_peer.py rtt ENDPOINT VEHICLE N
      N disarmed commands, each waiting for its echo in telemetry; print JSON
      {"rtt_us": [..]} (the Python round trip beside tether bench link)
"""
import json
import sys
import threading
import time

import zenoh


def session(endpoint, mode="peer", config=None, listen=False):
    conf = zenoh.Config.from_file(config) if config else zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    key = "listen/endpoints" if listen else "connect/endpoints"
    conf.insert_json5(key, json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


class Telemetry:
    def __init__(self, s, vehicle):
        self.lock = threading.Condition()
        self.latest = None
        self.n = 0
        self.sub = s.declare_subscriber(f"tether/{vehicle}/telemetry", self.on)

    def on(self, sample):
        t = json.loads(sample.payload.to_bytes())
        with self.lock:
            self.latest = t
            self.n += 1
            self.lock.notify_all()

    def wait(self, pred, timeout):
        end = time.time() + timeout
        with self.lock:
            while not (self.latest is not None and pred(self.latest)):
                left = end - time.time()
                if left <= 0:
                    return None
                self.lock.wait(left)
            return self.latest


def command(s, vehicle, seq, armed, wrench):
    msg = {"v": 1, "vehicle": vehicle, "console": "py", "seq": seq,
           "sent_unix_s": time.time(), "armed": armed}
    if wrench is not None:
        msg["wrench"] = wrench
    s.put(f"tether/{vehicle}/command", json.dumps(msg))


def fly(endpoint, vehicle, seconds, wrench):
    s = session(endpoint)
    token = s.liveliness().declare_token(f"tether/{vehicle}/console/py")
    tel = Telemetry(s, vehicle)
    start = tel.wait(lambda t: True, 10.0)
    if start is None:
        raise SystemExit("no telemetry")
    seq = 0
    t0 = time.time()
    while time.time() - t0 < seconds:
        seq += 1
        command(s, vehicle, seq, True, wrench)
        time.sleep(0.01)
    end = tel.wait(lambda t: t.get("command_seq") == seq, 2.0) or tel.latest
    seq += 1
    command(s, vehicle, seq, False, None)
    print(json.dumps({"start": start, "end": end, "received": tel.n}))
    token.undeclare()
    s.close()


def listen(endpoint, vehicle, seconds, config):
    try:
        s = session(endpoint, config=config)
    except Exception as e:  # a refused session reads nothing
        print(json.dumps({"received": 0, "last": None, "error": str(e)}))
        return
    tel = Telemetry(s, vehicle)
    time.sleep(seconds)
    print(json.dumps({"received": tel.n, "last": tel.latest}))
    s.close()


def router(endpoint):
    s = session(endpoint, mode="router", listen=True)
    print("router up", flush=True)
    try:
        while True:
            time.sleep(1)
    finally:
        s.close()


def rtt(endpoint, vehicle, n):
    s = session(endpoint)
    token = s.liveliness().declare_token(f"tether/{vehicle}/console/py")
    tel = Telemetry(s, vehicle)
    tel.wait(lambda t: True, 10.0)
    out = []
    for seq in range(1, n + 1):
        t0 = time.perf_counter()
        command(s, vehicle, seq, False, None)
        if tel.wait(lambda t: t.get("command_seq") == seq, 1.0) is not None:
            out.append((time.perf_counter() - t0) * 1e6)
    print(json.dumps({"rtt_us": out}))
    token.undeclare()
    s.close()


def sensors(endpoint, vehicle, seconds):
    s = session(endpoint)
    lock = threading.Lock()
    out = {"messages": 0, "per_sensor": {}, "monotonic": True, "last": {}}

    def on(sample):
        m = json.loads(bytes(sample.payload))
        with lock:
            out["messages"] += 1
            assert m["v"] == 1 and m["vehicle"] == vehicle
            for x in m["samples"]:
                name = x["sensor"]
                out["per_sensor"][name] = out["per_sensor"].get(name, 0) + 1
                prev = out["last"].get(name)
                if prev is not None and x["taken_s"] < prev["taken_s"]:
                    out["monotonic"] = False
                out["last"][name] = x

    sub = s.declare_subscriber(f"tether/{vehicle}/sensors", on)
    time.sleep(seconds)
    sub.undeclare()
    with lock:
        print(json.dumps(out))
    s.close()


def main():
    what = sys.argv[1]
    if what == "fly":
        fly(sys.argv[2], sys.argv[3], float(sys.argv[4]), [float(x) for x in sys.argv[5:11]])
    elif what == "listen":
        listen(sys.argv[2], sys.argv[3], float(sys.argv[4]), sys.argv[5] if len(sys.argv) > 5 else None)
    elif what == "router":
        router(sys.argv[2])
    elif what == "sensors":
        sensors(sys.argv[2], sys.argv[3], float(sys.argv[4]))
    elif what == "rtt":
        rtt(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main()
