"""Video, end to end: the simulated camera's cost, render-to-glass latency in the ground
station, the station's CPU with video on, and how fast a stopped stream says NO VIDEO.

    python bench/video.py [--seconds 10] [--trials 3]

Prints one ``key=value`` line per figure (docs/architecture.md, "Tests"):

``camera_render_ms``, ``camera_fps``
    CPU time of one :meth:`sitl.camera.Camera.render` at 320×240 in the default pool world,
    lamps on, median over 60 frames at bench/camera.py's poses, and 1000 / that: frames/s one
    core can render.  Goal ``camera_fps`` ≥ 15.
``video_latency_ms``, ``video_latency_p95_ms``
    Median and 95th percentile, over ``--seconds``, of the time from a frame's render stamp
    (``t_render_s``, ``time.time()`` right after :meth:`Camera.render` returned, carried in
    the stream's SEI) to the end of the first ``paintEvent`` of the real
    :class:`gcs.app.MainWindow`'s video view that drew that frame (``time.time()`` again; both
    ends on one machine, one clock).  The camera is a child process (this file with
    ``--camera``) that renders a slowly turning pose at 15 frames/s and streams it with
    :class:`video.stream.H264RtpSender` to a free UDP port, as ``rov camera --sim`` does; the
    station receives it with its own :class:`video.receiver.VideoReceiver`
    (``GcsOptions.video``) and shows it offscreen at 1280×800.  Goals: median ≤ 80 ms, p95 ≤ 120 ms.
``gcs_video_fps``, ``video_decoded_fps``
    Frames painted, and frames decoded by the station's receiver, per second over the same
    window (the camera sends 15; decoded below 15 means the camera or the link fell behind,
    painted below decoded means the station did).
``gcs_cpu_pct_video``
    CPU of the station's process (decoding thread included), % of one core, over the same
    window, measured as bench/gcs_load.py measures ``gcs_cpu_pct``: ``time.process_time``
    over wall time after a 3 s warm-up, with the real vehicle's telemetry (SITL + autopilot in
    real time in a child process: bench/gcs_load.py ``--vehicle``, ATTITUDE at 50 Hz) and the
    video on the vehicle tab's Video page.  Goal ≤ 40 %.
``no_video_s``
    Median over ``--trials`` of: the camera stops sending (told on its stdin) → the end of the
    first paint that shows NO VIDEO.  Goal ≤ 1 s (the pane's threshold is
    ``gcs.widgets.video.NO_VIDEO_S``, 0.5 s).

Every process shares the machine's cores (the camera renders about one core's worth); the
figures are what a pilot would see with the whole stack on one PC.
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from camera import POSES  # noqa: E402  bench/camera.py's: both benches see the same scenes

WIDTH, HEIGHT, FPS = 320, 240, 15.0


def free_video_port() -> int:
    """An even UDP port with its odd neighbour (RTCP) free, never QGC's 5600."""
    while True:
        a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        a.bind(("127.0.0.1", 0))
        port = a.getsockname()[1] & ~1
        a.close()
        if port in (5600, 14550):
            continue
        try:
            socks = []
            for p in (port, port + 1):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("0.0.0.0", p))
            return port
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()


# ---- the camera's cost -------------------------------------------------------------------

def camera_render_ms(frames: int = 60) -> float:
    """Median CPU ms of one 320×240 render, lamps on (bench/camera.py's measurement)."""
    from rovcore.world import World
    from sitl.camera import Camera

    cam = Camera(World.load(), width=WIDTH, height=HEIGHT)
    for eta in POSES:  # warm up: first-touch memory, numpy's caches
        cam.render(eta, (True, True))
    cpu = []
    for i in range(frames):
        c0 = time.process_time()
        cam.render(POSES[i % len(POSES)], (True, True))
        cpu.append(time.process_time() - c0)
    return statistics.median(cpu) * 1e3


# ---- the camera (child process) ----------------------------------------------------------

def run_camera(port: int) -> None:
    """Render a slowly turning pose at FPS and stream it to ``port``, as ``rov camera
    --sim`` does (stamp after the render).  Stdin: ``stop`` pauses, ``go`` resumes, EOF ends.
    """
    from rovcore.world import World
    from sitl.camera import Camera
    from video.stream import H264RtpSender

    cam = Camera(World.load(), width=WIDTH, height=HEIGHT)
    sender = H264RtpSender("127.0.0.1", port, WIDTH, HEIGHT, FPS)
    sending = threading.Event()
    sending.set()
    ended = threading.Event()

    def read_stdin() -> None:
        for line in sys.stdin:
            if line.strip() == "stop":
                sending.clear()
            elif line.strip() == "go":
                sending.set()
        ended.set()

    threading.Thread(target=read_stdin, daemon=True).start()
    period, next_s, k = 1.0 / FPS, time.monotonic(), 0
    try:
        while not ended.is_set():
            ended.wait(max(0.0, next_s - time.monotonic()))
            next_s = max(next_s + period, time.monotonic() - period)  # behind: skip, no burst
            if not sending.is_set():
                continue
            k += 1
            eta = (0.0, 0.0, 2.0, 0.0, -0.1, 0.02 * k)  # turning 0.3 rad/s: every frame new
            rgb = cam.render(eta, (True, True))
            sender.send(rgb, t_render_s=time.time())
    finally:
        sender.close()


# ---- the station (this process) ----------------------------------------------------------

def spin(condition, timeout_s: float) -> bool:
    """Run Qt's loop until ``condition()`` or the timeout; return whether it held."""
    from PySide6 import QtCore

    if condition():
        return True
    loop = QtCore.QEventLoop()
    poll = QtCore.QTimer()
    poll.timeout.connect(lambda: condition() and loop.quit())
    poll.start(1)
    QtCore.QTimer.singleShot(int(timeout_s * 1000), loop.quit)
    loop.exec()
    poll.stop()
    return bool(condition())


class PaintClock:
    """Watches one VideoView: when each frame was first painted, and when NO VIDEO was.

    It wraps the view's ``_wrap`` (which takes a new VideoFrame: its render stamp is noted by
    frame index) and ``paintEvent`` (after the painter ends: ``time.time()`` for the frame
    index drawn, once per index).  The view's code is unchanged; only this instance is hooked.
    """

    def __init__(self, view) -> None:
        self.view = view
        self.stamps: dict[int, float | None] = {}  #: frame index → t_render_s
        self.painted: dict[int, float] = {}  #: frame index → time.time() after its first paint
        self.stopped_painted_s: float | None = None  #: first paint showing NO VIDEO
        wrap, paint = view._wrap, view.paintEvent

        def hooked_wrap(frame) -> None:
            self.stamps[frame.index] = frame.t_render_s
            wrap(frame)

        def hooked_paint(event) -> None:
            paint(event)
            now = time.time()
            if view.index is not None and view.index not in self.painted:
                self.painted[view.index] = now
            if view.status.kind == "stopped" and self.stopped_painted_s is None:
                self.stopped_painted_s = now

        view._wrap, view.paintEvent = hooked_wrap, hooked_paint

    def latencies_ms(self, since_index: int = -1) -> list[float]:
        """Render → first paint of every frame after ``since_index``, ms."""
        return [1e3 * (t - self.stamps[i]) for i, t in self.painted.items()
                if i > since_index and self.stamps.get(i) is not None]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=10.0, help="measurement window, s")
    p.add_argument("--trials", type=int, default=3, help="NO VIDEO trials")
    p.add_argument("--camera", type=int, metavar="PORT", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.camera:
        run_camera(args.camera)
        return 0

    ms = camera_render_ms()
    print(f"camera_render_ms={ms:.1f}")
    print(f"camera_fps={1000.0 / ms:.1f}")
    sys.stdout.flush()

    os.environ["QT_QPA_PLATFORM"] = "offscreen"
    os.environ["SDL_VIDEODRIVER"] = "dummy"
    from PySide6 import QtWidgets

    from gcs.app import GcsOptions, MainWindow, quiet_qt_messages
    from rovlink.links import UdpTransport

    quiet_qt_messages()
    app = QtWidgets.QApplication(["video_bench"])  # noqa: F841 - Qt needs it alive
    listener = UdpTransport("127.0.0.1", 0, listen=True)
    video_port = free_video_port()
    window = MainWindow(GcsOptions(gamepad=False, video={1: f"udp:{video_port}"},
                                   video_discovery=False), transports=[listener])
    window.resize(1280, 800)
    window.show()
    duration = args.seconds + 30 + 5 * args.trials
    events = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # gcs_load's child wants one
    events.bind(("127.0.0.1", 0))
    vehicle = subprocess.Popen(
        [sys.executable, str(ROOT / "bench" / "gcs_load.py"), "--vehicle", "--gcs-port",
         str(listener.local_address[1]), "--events-port", str(events.getsockname()[1]),
         "--duration", str(duration)], cwd=ROOT)
    camera = subprocess.Popen([sys.executable, __file__, "--camera", str(video_port)],
                              cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                              text=True)
    try:
        if not spin(lambda: window.tab(1) is not None, 20):
            print("video bench: no vehicle heard", file=sys.stderr)
            return 1
        tab = window.tab(1)
        window.tab_widget.setCurrentWidget(tab)
        pane = tab.video
        clock = PaintClock(pane.view)
        if not spin(lambda: pane.status.kind == "live" and clock.painted, 20):
            print(f"video bench: no video painted ({pane.status.text})", file=sys.stderr)
            return 1
        spin(lambda: False, 3.0)  # warm-up: the decoder, the plots, the parameters

        first = max(clock.painted)
        decoded0 = pane.receiver.frames
        cpu0, wall0 = time.process_time(), time.perf_counter()
        spin(lambda: False, args.seconds)
        cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
        decoded = pane.receiver.frames - decoded0
        lat = sorted(clock.latencies_ms(first))
        if not lat:
            print("video bench: no stamped frame painted", file=sys.stderr)
            return 1
        p95 = lat[min(len(lat) - 1, int(round(0.95 * (len(lat) - 1))))]
        print(f"video_latency_ms={statistics.median(lat):.1f}")
        print(f"video_latency_p95_ms={p95:.1f}")
        print(f"gcs_video_fps={len(lat) / wall:.1f}")
        print(f"video_decoded_fps={decoded / wall:.1f}")
        print(f"gcs_cpu_pct_video={100 * cpu / wall:.1f}")
        sys.stdout.flush()

        gaps = []
        for _ in range(args.trials):
            clock.stopped_painted_s = None
            camera.stdin.write("stop\n")
            camera.stdin.flush()
            t_stop = time.time()
            if spin(lambda: clock.stopped_painted_s is not None, 5.0):
                gaps.append(clock.stopped_painted_s - t_stop)
            camera.stdin.write("go\n")
            camera.stdin.flush()
            if not spin(lambda: pane.status.kind == "live", 10.0):
                print("video bench: the video did not come back", file=sys.stderr)
                break
            spin(lambda: False, 1.0)
        print(f"no_video_s={statistics.median(gaps):.2f}" if gaps else "no_video_s=nan")
        return 0
    finally:
        try:
            camera.stdin.close()
        except OSError:
            pass
        camera.wait(10)
        vehicle.terminate()
        vehicle.wait(10)
        window.shutdown()


if __name__ == "__main__":
    sys.exit(main())
