"""The ground station's video pane on a real stream, and bad input.

The real :class:`gcs.app.MainWindow` with its real :class:`video.receiver.VideoReceiver`,
listening for video on a free UDP port given as ``GcsOptions.video`` (as ``rov gcs --video
udp:PORT``); a :class:`video.stream.H264RtpSender` streams a picture rendered by
:class:`sitl.camera.Camera`, paced by a Qt timer; a FakeVehicle (conftest) streams telemetry at
50 Hz.  Every wait is ``qtbot.waitUntil`` on a condition.
"""

from __future__ import annotations

import random
import socket
import time

import numpy as np
import pytest
from PySide6 import QtCore

pytest.importorskip("av")

from rovtest.ports import free_port_pair

from video.stream import H264RtpSender  # noqa: E402

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

W, H, FPS = 320, 240, 15.0


@pytest.fixture(scope="module")
def pool_picture() -> np.ndarray:
    """What the bow camera sees in the open pool, lamps on (rendered once)."""
    from rovcore.world import World
    from sitl.camera import Camera

    return Camera(World.load(), width=W, height=H).render((0.0, 0.0, 2.0, 0.0, -0.1, 0.3),
                                                         (True, True))


class PacedCamera:
    """An H264RtpSender to ``port`` sending ``rgb`` at FPS from a Qt timer (start/stop)."""

    def __init__(self, port: int, rgb: np.ndarray) -> None:
        self.port, self.rgb = port, rgb
        self.sender: H264RtpSender | None = None
        self.timer = QtCore.QTimer()
        self.timer.timeout.connect(self._send)

    def start(self, new_session: bool = False) -> None:
        """Start sending; ``new_session``: a new sender (a restarted camera process)."""
        if self.sender is None or new_session:
            self.close_sender()
            self.sender = H264RtpSender("127.0.0.1", self.port, W, H, FPS)
        self.timer.start(int(1000 / FPS))

    def stop(self) -> None:
        self.timer.stop()

    def _send(self) -> None:
        self.sender.send(self.rgb, time.time())

    def close_sender(self) -> None:
        if self.sender is not None:
            self.sender.close()
            self.sender = None

    def close(self) -> None:
        self.stop()
        self.close_sender()


@pytest.fixture
def video_port() -> int:
    return free_port_pair()


@pytest.fixture
def station(qtbot, video_port):
    """A MainWindow with the real receiver on ``video_port`` (vehicle 1's video)."""
    from gcs.app import GcsOptions, MainWindow
    from rovlink.links import UdpTransport

    listener = UdpTransport("127.0.0.1", 0, listen=True)
    w = MainWindow(GcsOptions(gamepad=False, video={1: f"udp:{video_port}"},
                              video_discovery=False), transports=[listener])
    w.port = listener.local_address[1]
    qtbot.addWidget(w)
    w.resize(1280, 800)
    w.show()
    yield w
    w.shutdown()


@pytest.fixture
def camera(video_port, pool_picture):
    c = PacedCamera(video_port, pool_picture)
    yield c
    c.close()


def painted_live(pane) -> bool:
    """The pane shows live video (its view has a picture and says nothing over it)."""
    return (pane.status.kind == "live" and pane.view.status.kind == "live"
            and pane.view.image is not None)


def video_lines(state, words: str) -> list[str]:
    return [line.text for line in state.log if words in line.text]


def test_a_stream_cut_shows_no_video_and_the_picture_comes_back(station, camera, make_vehicle,
                                                               wait_for):
    """Real frames decoded by the station's receiver; the sender stops: NO VIDEO is painted;
    it resumes: live again.  Then the camera restarts (a new RTP session): live again."""
    make_vehicle(station.port)
    wait_for(lambda: station.tab(1) is not None)
    pane = station.tab(1).video
    camera.start()
    wait_for(lambda: painted_live(pane), 8000)
    assert pane.receiver.latest().t_render_s is not None, "the render stamp was lost"

    for new_session in (False, True):
        camera.stop()
        wait_for(lambda: pane.view.status.kind == "stopped", 3000)  # NO VIDEO, painted
        painted_index = pane.view.index
        camera.start(new_session=new_session)
        wait_for(lambda i=painted_index: painted_live(pane) and pane.view.index != i, 8000)


def capture_rtp(rgb: np.ndarray, frames: int = 20) -> list[bytes]:
    """Real RTP datagrams of ``frames`` frames (a sender to a socket of ours): the raw
    material for truncated packets."""
    cap = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cap.bind(("127.0.0.1", 0))
    cap.settimeout(0.05)
    out: list[bytes] = []
    noise = np.random.default_rng(0)
    try:
        with H264RtpSender("127.0.0.1", cap.getsockname()[1], W, H, FPS) as sender:
            for _ in range(frames):  # noise on top: every frame new, so every packet new
                sender.send(rgb ^ noise.integers(0, 16, rgb.shape, dtype=np.uint8), time.time())
                try:
                    while True:
                        out.append(cap.recv(65536))
                except TimeoutError:
                    pass
    finally:
        cap.close()
    return out


class Blaster:
    """Random datagrams, RTP headers with random payloads, and real RTP packets cut short,
    sent to ``port`` from a Qt timer, 20 every 5 ms (4000 datagrams/s)."""

    def __init__(self, port: int, real_packets: list[bytes], seed: int = 16) -> None:
        self.port, self.real = port, real_packets
        self.rng = random.Random(seed)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sent = 0
        self.timer = QtCore.QTimer()
        self.timer.timeout.connect(self._burst)

    def _datagram(self) -> bytes:
        rng = self.rng
        kind = rng.random()
        if kind < 0.4:  # a real packet truncated anywhere, header included
            p = rng.choice(self.real)
            return p[:rng.randint(1, len(p) - 1)]
        if kind < 0.7:  # a real RTP header, then junk (FU-A fragments of nothing)
            return rng.choice(self.real)[:12] + rng.randbytes(rng.randint(0, 1200))
        return rng.randbytes(rng.randint(1, 1400))  # anything

    def _burst(self) -> None:
        for _ in range(20):
            self.sock.sendto(self._datagram(), ("127.0.0.1", self.port))
            self.sent += 1

    def start(self) -> None:
        self.timer.start(5)

    def stop(self) -> None:
        self.timer.stop()

    def close(self) -> None:
        self.timer.stop()
        self.sock.close()


def test_garbage_on_the_video_port_never_stops_the_station_or_its_telemetry(
        station, camera, make_vehicle, wait_for, video_port, pool_picture):
    """Random and truncated RTP packets on the video port, with and without the real stream:
    the station keeps taking telemetry (the numbers follow the vehicle), the decoder lives,
    the corrupt stream is one status-log line, and the picture comes back after."""
    vehicle = make_vehicle(station.port)
    wait_for(lambda: station.tab(1) is not None)
    tab = station.tab(1)
    pane = tab.video
    camera.start()
    wait_for(lambda: painted_live(pane), 8000)
    blaster = Blaster(video_port, capture_rtp(pool_picture))
    try:
        # Garbage over the live stream, then garbage alone (the camera stops).
        blaster.start()
        for depth_m, camera_on in ((2.5, True), (3.75, False), (1.5, False)):
            if not camera_on:
                camera.stop()
            vehicle.depth = depth_m
            received = tab.state.link.received
            wait_for(lambda d=depth_m, n=received: tab.numbers.text("depth m").strip()
                     == f"{d:.2f}" and tab.state.link.received > n + 50, 3000)
            assert not tab.stale and "link" not in tab.state.alarm_conditions(
                station.link.now()), "garbage video froze the telemetry"
        wait_for(lambda: video_lines(tab.state, "corrupt video"), 5000)
        assert blaster.sent > 1000 and pane.receiver.running, "the decoder died on garbage"
        assert pane.receiver.errors > 0, "garbage went uncounted"
        sent = blaster.sent
        wait_for(lambda: blaster.sent > sent + 2000, 5000)  # more garbage: still one line
        assert len(video_lines(tab.state, "corrupt video")) == 1, video_lines(tab.state, "video")
    finally:
        blaster.close()
    painted_index = pane.view.index
    camera.start(new_session=True)
    wait_for(lambda: painted_live(pane) and pane.view.index != painted_index, 8000)
    assert tab.numbers.text("depth m").strip() == "1.50"


def test_a_video_port_in_use_is_one_line_and_telemetry_goes_on(qtbot, video_port, make_vehicle,
                                                               wait_for, camera):
    """Someone else holds the station's video port: one clear line in the status log, the
    telemetry untouched; once the port is freed the picture comes."""
    from gcs.app import GcsOptions, MainWindow
    from rovlink.links import UdpTransport

    squatter = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    squatter.bind(("0.0.0.0", video_port))
    listener = UdpTransport("127.0.0.1", 0, listen=True)
    w = MainWindow(GcsOptions(gamepad=False, video={1: f"udp:{video_port}"},
                              video_discovery=False), transports=[listener])
    qtbot.addWidget(w)
    w.show()
    try:
        vehicle = make_vehicle(listener.local_address[1])
        wait_for(lambda: w.tab(1) is not None)
        tab = w.tab(1)
        wait_for(lambda: video_lines(tab.state, "in use"), 4000)
        # The receiver tries again every second: three more tries, still one line.
        received, t_vehicle = tab.state.link.received, vehicle.t_s
        wait_for(lambda: vehicle.t_s > t_vehicle + 3.0, 8000)
        lines = video_lines(tab.state, "in use")
        assert len(lines) == 1 and str(video_port) in lines[0] and "\n" not in lines[0], lines
        assert tab.state.link.received > received + 100 and not tab.stale
        assert "link" not in tab.state.alarm_conditions(w.link.now())
        assert "in use" in tab.video.status.text  # and the pane says it too
        squatter.close()
        camera.start()
        wait_for(lambda: painted_live(tab.video), 8000)
    finally:
        squatter.close()
        w.shutdown()
