"""Independent video peers for tether's tests (rerun-sdk, PyAV, eclipse-zenoh, pycdr2).

  rrd FILE ENTITY            the VideoStream samples of ENTITY in a tether .rrd, read with
                             rerun-sdk's RrdReader and decoded with PyAV (FFmpeg's H.264):
                             JSON {"samples", "codec", "keyframes", "decoded", "width",
                             "height", "sim_time": [first, last], "camera_time": [...]}
  relay LISTEN_PORT TO_PORT EVERY SECONDS
                             a UDP relay on 127.0.0.1 that drops every EVERY-th datagram;
                             prints JSON {"forwarded", "dropped"} when SECONDS pass
  publish ENDPOINT KEY N W H a Zenoh peer that publishes N foxglove.CompressedVideo samples
                             (CDR little-endian, H.264 from PyAV's libx264/openh264) at 30 fps
  receive ENDPOINT KEY SECONDS
                             subscribes to KEY, decodes CDR then H.264 with PyAV: JSON
                             {"samples", "decoded", "width", "height", "format", "frame_id"}
  rtp PORT SECONDS           receives RTP/H.264 on 127.0.0.1:PORT with FFmpeg (PyAV, from an
                             SDP), counting for SECONDS from 3 s after the first picture: JSON
                             {"frames", "width", "height", "lower_luma", "upper_luma"}
  sdp PORT                   prints an SDP for RTP/H.264 PT 96 on 127.0.0.1:PORT (for ffprobe)
"""
import json
import socket
import sys
import time
from dataclasses import dataclass

from pycdr2 import IdlStruct
from pycdr2.types import int32, uint32, sequence, uint8


@dataclass
class Time(IdlStruct, typename="builtin_interfaces/Time"):
    sec: int32
    nanosec: uint32


@dataclass
class CompressedVideo(IdlStruct, typename="foxglove_msgs/CompressedVideo"):
    timestamp: Time
    frame_id: str
    data: sequence[uint8]
    format: str


def decode_h264(samples):
    import av

    codec = av.CodecContext.create("h264", "r")
    frames = []
    for s in samples:
        for p in codec.parse(bytes(s)):
            frames.extend(codec.decode(p))
    for p in codec.parse(b""):
        frames.extend(codec.decode(p))
    frames.extend(codec.decode(None))
    return frames


def rrd(path, entity):
    from rerun.experimental import RrdReader

    samples, keys, sim, cam, codec = [], 0, [], [], None
    for chunk in RrdReader(path).stream():
        if str(chunk.entity_path) != entity:
            continue
        rb = chunk.to_record_batch()
        names = rb.schema.names
        if "VideoStream:codec" in names:
            for c in rb.column("VideoStream:codec").to_pylist():
                if c is not None:
                    codec = c[0] if isinstance(c, list) else c
        if "VideoStream:sample" not in names:
            continue
        col = rb.column("VideoStream:sample").to_pylist()
        kf = rb.column("VideoStream:is_keyframe").to_pylist() if "VideoStream:is_keyframe" in names else [None] * len(col)
        # Durations in ns, read as integers (a timedelta keeps µs only).
        seconds = lambda name: ([None if v is None else v * 1e-9 for v in rb.column(name).cast("int64").to_pylist()]
                                if name in names else [None] * len(col))
        st, ct = seconds("sim_time"), seconds("camera_time")
        for v, k, t, c in zip(col, kf, st, ct):
            if v is None:
                continue
            blob = v[0] if isinstance(v, list) and v and isinstance(v[0], (list, bytes)) else v
            samples.append(bytes(blob))
            if k and (k[0] if isinstance(k, list) else k):
                keys += 1
            if t is not None:
                sim.append(t)
            if c is not None:
                cam.append(c)
    frames = decode_h264(samples)
    out = {
        "samples": len(samples),
        "codec": codec,
        "keyframes": keys,
        "decoded": len(frames),
        "width": frames[0].width if frames else None,
        "height": frames[0].height if frames else None,
        "sim_time": [min(sim), max(sim)] if sim else None,
        "camera_time": [min(cam), max(cam)] if cam else None,
    }
    print(json.dumps(out))


def relay(listen_port, to_port, every, seconds):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    rx.bind(("127.0.0.1", listen_port))
    rx.settimeout(0.1)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    print("ready", flush=True)
    end = time.time() + seconds
    n = fwd = dropped = 0
    while time.time() < end:
        try:
            d = rx.recv(65536)
        except socket.timeout:
            continue
        n += 1
        if n % every == 0:
            dropped += 1
            continue
        tx.sendto(d, ("127.0.0.1", to_port))
        fwd += 1
    print(json.dumps({"forwarded": fwd, "dropped": dropped}), flush=True)


def zenoh_session(endpoint):
    """A peer session; ENDPOINT `listen:tcp/…` listens there, else it connects."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    if endpoint.startswith("listen:"):
        conf.insert_json5("listen/endpoints", json.dumps([endpoint[len("listen:"):]]))
    else:
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def encode_frames(n, w, h):
    import av
    import numpy as np

    enc = av.CodecContext.create("libx264", "w")
    enc.width, enc.height, enc.pix_fmt = w, h, "yuv420p"
    enc.options = {"tune": "zerolatency", "preset": "ultrafast", "bf": "0", "g": "15"}
    from fractions import Fraction

    enc.time_base = Fraction(1, 30)
    out = []
    for i in range(n):
        img = np.zeros((h, w, 3), dtype=np.uint8)
        img[:, :, 0] = (np.arange(w)[None, :] + 4 * i) % 256
        img[:, :, 1] = (np.arange(h)[:, None]) % 256
        f = av.VideoFrame.from_ndarray(img, format="rgb24").reformat(format="yuv420p")
        f.pts = i
        for p in enc.encode(f):
            out.append(bytes(p))
    for p in enc.encode(None):
        out.append(bytes(p))
    return out


def publish(endpoint, key, n, w, h):
    frames = encode_frames(n, w, h)
    s = zenoh_session(endpoint)
    pub = s.declare_publisher(key)
    time.sleep(1.0)
    t0 = time.time()
    for i, data in enumerate(frames):
        now = time.time_ns()
        msg = CompressedVideo(Time(now // 10**9, now % 10**9), "camera0", list(data), "h264")
        pub.put(msg.serialize())
        time.sleep(max(0.0, t0 + (i + 1) / 30 - time.time()))
    time.sleep(0.5)
    print(json.dumps({"published": len(frames)}), flush=True)
    s.close()


def receive(endpoint, key, seconds):
    s = zenoh_session(endpoint)
    got = []
    sub = s.declare_subscriber(key, lambda smp: got.append(bytes(smp.payload.to_bytes())))
    print("ready", flush=True)
    time.sleep(seconds)
    sub.undeclare()
    msgs = [CompressedVideo.deserialize(b) for b in got]
    frames = decode_h264([bytes(m.data) for m in msgs])
    print(json.dumps({
        "samples": len(msgs),
        "decoded": len(frames),
        "width": frames[0].width if frames else None,
        "height": frames[0].height if frames else None,
        "format": msgs[0].format if msgs else None,
        "frame_id": msgs[0].frame_id if msgs else None,
    }), flush=True)
    s.close()


def rtp(port, seconds):
    import os
    import tempfile

    import av
    import numpy as np

    path = os.path.join(tempfile.mkdtemp(), "in.sdp")
    with open(path, "w") as f:
        f.write(sdp_text(port))
    c = av.open(path, format="sdp", options={
        "protocol_whitelist": "file,udp,rtp", "timeout": "20000000",
        "analyzeduration": "1000000", "probesize": "200000", "buffer_size": "4194304"})
    print("ready", flush=True)
    frames, first, size, lower, upper = 0, None, None, [], []
    try:
        for frame in c.decode(video=0):
            # FFmpeg decodes what it buffered while probing the stream in a burst: the window
            # of SECONDS opens 3 s after the first picture, on the wall clock.
            now = time.time()
            if first is None:
                first = now
            if now < first + 3.0:
                continue
            if now >= first + 3.0 + seconds:
                break
            frames += 1
            size = (frame.width, frame.height)
            if frames % 10 == 0:
                y = frame.to_ndarray(format="gray")
                h = y.shape[0]
                lower.append(float(y[h // 2:].mean()))
                upper.append(float(y[: h // 2].mean()))
    except av.error.TimeoutError:
        pass  # the sender stopped before SECONDS: what arrived is reported
    c.close()
    print(json.dumps({
        "frames": frames,
        "width": size[0] if size else None,
        "height": size[1] if size else None,
        "lower_luma": sum(lower) / len(lower) if lower else None,
        "upper_luma": sum(upper) / len(upper) if upper else None,
    }), flush=True)


def sdp_text(port):
    return f"""v=0
o=- 0 0 IN IP4 127.0.0.1
s=tether
c=IN IP4 127.0.0.1
t=0 0
m=video {port} RTP/AVP 96
a=rtpmap:96 H264/90000
a=fmtp:96 packetization-mode=1
"""


def sdp(port):
    print(sdp_text(port))


if __name__ == "__main__":
    cmd, args = sys.argv[1], sys.argv[2:]
    if cmd == "rrd":
        rrd(args[0], args[1])
    elif cmd == "relay":
        relay(int(args[0]), int(args[1]), int(args[2]), float(args[3]))
    elif cmd == "publish":
        publish(args[0], args[1], int(args[2]), int(args[3]), int(args[4]))
    elif cmd == "receive":
        receive(args[0], args[1], float(args[2]))
    elif cmd == "rtp":
        rtp(int(args[0]), float(args[1]))
    elif cmd == "sdp":
        sdp(int(args[0]))
    else:
        sys.exit(f"unknown command {cmd}")
