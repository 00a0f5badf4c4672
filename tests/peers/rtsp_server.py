"""An RTSP camera for tether's tests: GStreamer's own RTSP server (gst-rtsp-server, through
PyGObject: Debian's python3-gi and gir1.2-gst-rtsp-server-1.0, so it runs on the system
python3, not the venv), serving rtsp://127.0.0.1:PORT/video_1 as mavlink-camera-manager does:
a live test pattern, x264 (zerolatency, a keyframe every 30), rtph264pay.

  rtsp_server.py PORT N W H     serves N frames of W×H at 30 fps to each client; prints "ready"
"""
import sys

import gi

gi.require_version("Gst", "1.0")
gi.require_version("GstRtspServer", "1.0")
from gi.repository import GLib, Gst, GstRtspServer  # noqa: E402


def main():
    port, n, w, h = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    Gst.init(None)
    server = GstRtspServer.RTSPServer()
    server.set_address("127.0.0.1")
    server.set_service(port)
    factory = GstRtspServer.RTSPMediaFactory()
    factory.set_launch(
        f"( videotestsrc num-buffers={n} is-live=true pattern=ball ! "
        f"video/x-raw,width={w},height={h},framerate=30/1 ! "
        "x264enc tune=zerolatency key-int-max=30 speed-preset=ultrafast ! "
        "rtph264pay name=pay0 pt=96 config-interval=-1 )"
    )
    factory.set_shared(False)
    server.get_mount_points().add_factory("/video_1", factory)
    server.attach(None)
    print("ready", flush=True)
    GLib.MainLoop().run()


if __name__ == "__main__":
    main()
