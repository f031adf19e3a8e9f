"""The video pane, its HUD, the pilot view and camera discovery.

The decoder (:class:`video.receiver.VideoReceiver`) is replaced by
:class:`FakeReceiver`, which hands out synthetic frames a test delivers from a Qt timer; the
station gets it through ``GcsOptions.video_receiver`` and the tests read the source string it
was opened with.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import pytest
from PySide6 import QtCore, QtGui

from gcs.camera import CameraFinder, parse_video, source_from_uri
from gcs.widgets.video import NO_VIDEO_S, VideoStatus, hud_state
from rovcore import UserError
from rovlink.endpoint import Endpoint
from rovlink.links import UdpTransport
from rovlink.protocol import mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

RED, BLUE = (255, 0, 0), (0, 0, 255)
FRAME_MS = 66  #: 15 frames/s, the simulated camera's rate


def synthetic_frame(h: int = 240, w: int = 320) -> np.ndarray:
    """Left half red, right half blue (RGB, uint8)."""
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[:, : w // 2] = RED
    rgb[:, w // 2:] = BLUE
    return rgb


class FakeReceiver:
    """The interface of video.receiver.VideoReceiver, fed by the test (module docstring)."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.problem: str | None = None
        self.frames = self.errors = 0
        self.closed = False
        self._latest = None
        self.rgb = synthetic_frame()
        self.timer = QtCore.QTimer()
        self.timer.timeout.connect(self.deliver)

    def deliver(self, received_s: float | None = None) -> None:
        """One decoded frame, received at ``received_s`` (s since the epoch; default now)."""
        self.frames += 1
        self._latest = SimpleNamespace(rgb=self.rgb, index=self.frames,
                                       t_received_s=time.time() if received_s is None
                                       else received_s, t_render_s=None)

    def start(self, ms: int = FRAME_MS) -> None:
        self.timer.start(ms)

    def stop(self) -> None:
        self.timer.stop()

    def latest(self):
        return self._latest

    def close(self) -> None:
        self.timer.stop()
        self.closed = True


@pytest.fixture
def opened():
    """Every FakeReceiver the station opened, in order."""
    made: list[FakeReceiver] = []
    yield made
    for r in made:
        r.timer.stop()


def make_window(qtbot, opened, **options):
    from gcs.app import GcsOptions, MainWindow

    def factory(source: str) -> FakeReceiver:
        r = FakeReceiver(source)
        opened.append(r)
        return r

    listener = UdpTransport("127.0.0.1", 0, listen=True)
    w = MainWindow(GcsOptions(gamepad=False, video_receiver=factory, **options),
                   transports=[listener])
    w.port = listener.local_address[1]
    qtbot.addWidget(w)
    w.resize(1280, 800)
    w.show()
    return w


@pytest.fixture
def video_window(qtbot, opened):
    """A window with ``--video udp:5600`` for vehicle 1 and the fake receiver factory."""
    w = make_window(qtbot, opened, video={1: "udp:5600"})
    yield w
    w.shutdown()


@pytest.fixture
def streaming(video_window, make_vehicle, opened, wait_for):
    """Vehicle 1 heard, its video opened and delivering 15 frames/s."""
    v = make_vehicle(video_window.port)
    wait_for(lambda: video_window.tab(1) is not None and opened)
    opened[0].start()
    return v


def pixel(image: QtGui.QImage, x: float, y: float) -> tuple[int, int, int]:
    c = image.pixelColor(int(x), int(y))
    return c.red(), c.green(), c.blue()


def near(got, want, tol: int = 40) -> bool:
    return all(abs(a - b) <= tol for a, b in zip(got, want, strict=True))


def controls_places(window):
    c = window.tab(1).controls
    watched = [c.arm_button, c.emergency_button, c.lq_form.send_button,
               *c.mode_buttons.values()]
    QtCore.QCoreApplication.processEvents()
    # A control on a page not shown (the other controller's form) has no place yet: only what
    # the pilot can see and click counts.
    return [(w.text(), w.mapTo(window, QtCore.QPoint(0, 0)), w.size()) for w in watched
            if w.isVisible()]


# ---- the pane ----------------------------------------------------------------------------

def test_the_pane_shows_the_frame_scaled_with_its_aspect(video_window, streaming, wait_for):
    """The first frame brings the Video page to the front; the picture is letterboxed (4:3 in
    a wider pane) with red on the left and blue on the right where the HUD leaves it alone."""
    tab = video_window.tab(1)
    assert opened_source(video_window) == "udp:5600"
    wait_for(lambda: tab.view.currentWidget() is tab.video and tab.video.view.paints > 0
             and tab.video.status.kind == "live")
    view = tab.video.view
    wait_for(lambda: view.image is not None)
    image = view.grab().toImage()
    w, h = image.width(), image.height()
    side = min(w / 320, h / 240)
    x0, y0 = (w - 320 * side) / 2, (h - 240 * side) / 2
    assert near(pixel(image, x0 + 0.1 * 320 * side, y0 + 0.6 * 240 * side), RED)
    assert near(pixel(image, x0 + 0.9 * 320 * side, y0 + 0.6 * 240 * side), BLUE)
    if x0 > 4:  # the bars beside the picture stay dark: the aspect is kept, not stretched
        assert sum(pixel(image, x0 / 2, h / 2)) < 60
    if y0 > 4:
        assert sum(pixel(image, w / 2, y0 / 2)) < 60


def opened_source(window) -> str | None:
    r = window.tab(1).video.receiver
    return r.source if r is not None else None


def test_the_hud_says_mode_depth_battery_and_a_leak_in_red(video_window, streaming, wait_for):
    tab = video_window.tab(1)
    streaming.mode = mavlink.ROV_MODE_ALT_HOLD
    streaming.status()
    wait_for(lambda: tab.video.view.hud is not None and "1.25 m" in tab.video.view.hud.texts()
             and tab.video.view.hud.mode.startswith("ALT_HOLD"))
    hud = tab.video.view.hud
    assert hud.mode == tab.state.mode_name  # mode and controller, "ALT_HOLD LQ" or so
    assert "↓ 0.05 m/s" in hud.texts() and "batt 23.8 V" in hud.texts()
    assert "disarmed" in hud.texts() and "LEAK" not in hud.texts()
    image = tab.video.view.grab().toImage()
    reds_before = red_pixels(image)
    streaming.leak = True
    streaming.status()
    wait_for(lambda: tab.video.view.hud.leak)
    wait_for(lambda: red_pixels(tab.video.view.grab().toImage()) > reds_before + 2000)
    assert "LEAK" in tab.video.view.hud.texts()


def red_pixels(image: QtGui.QImage) -> int:
    """Pixels of the leak band's red (the synthetic frame's red is brighter: 255)."""
    ptr = image.convertToFormat(QtGui.QImage.Format.Format_RGB888)
    a = np.frombuffer(ptr.constBits(), np.uint8).reshape(ptr.height(), ptr.bytesPerLine())
    a = a[:, : 3 * ptr.width()].reshape(ptr.height(), ptr.width(), 3).astype(int)
    return int(((a[..., 0] > 150) & (a[..., 0] < 235) & (a[..., 1] < 40) & (a[..., 2] < 40))
               .sum())


def test_hud_state_reads_the_vehicle_state():
    from gcs.vehicle import VehicleState

    s = VehicleState(1)
    s.mode, s.controller, s.armed = mavlink.ROV_MODE_ALT_HOLD, mavlink.ROV_CONTROLLER_LQ, True
    s.depth, s.depth_rate, s.battery_min_v = 3.5, -0.2, 20.0
    s.board_outputs = (0b111, 0b10, 1)
    hud = hud_state(s, 0.0)
    assert hud.mode == "ALT_HOLD LQ" and hud.armed == "ARMED"
    assert (hud.depth, hud.depth_rate, hud.lamps) == ("3.50 m", "↑ 0.20 m/s", "lamps 2")
    assert hud.battery == "batt 20.0 V" and hud.battery_low and not hud.leak
    s.failsafes = mavlink.ROV_FS_LEAK
    assert hud_state(s, 0.0).leak


def test_no_video_within_a_second_of_the_stream_stopping_and_recovery(video_window, streaming,
                                                                      wait_for):
    pane = video_window.tab(1).video
    wait_for(lambda: pane.status.kind == "live")
    paints = pane.view.paints
    opened = pane.receiver
    opened.stop()
    last = opened.latest()  # the last frame that came (FakeReceiver stamps it with time.time)
    # "Within a second" is the pane's rule, NO_VIDEO_S after the last frame, on its own
    # clock (tests below check it on a clock of their own); here: it says so, and not early.
    wait_for(lambda: pane.status.kind == "stopped", timeout_ms=1500)
    assert time.time() - last.t_received_s >= NO_VIDEO_S, "said at the first missing frame"
    wait_for(lambda: pane.view.status.kind == "stopped" and pane.view.paints > paints)
    opened.start()
    wait_for(lambda: pane.status == VideoStatus("live", ""))
    wait_for(lambda: pane.view.status.kind == "live")


def test_no_video_is_said_no_video_s_after_the_last_frame_on_the_panes_clock(qtbot):
    """The rule itself, on a clock of the test's own: live up to NO_VIDEO_S after the last
    frame arrived, "stopped" after it (0.5 s: well within the second the pilot is promised),
    live again at the next frame."""
    from gcs.vehicle import VehicleState
    from gcs.widgets.video import VideoPane

    pane = VideoPane(VehicleState(1))
    qtbot.addWidget(pane)
    receiver = FakeReceiver("udp:5600")
    pane.attach("udp:5600", receiver)
    t = [100.0]
    pane.clock = lambda: t[0]
    frame = SimpleNamespace(rgb=receiver.rgb, index=1, t_received_s=100.0, t_render_s=None)
    assert pane.current_status(frame).kind == "live"
    t[0] = 100.0 + NO_VIDEO_S - 0.01
    assert pane.current_status(frame).kind == "live"
    t[0] = 100.0 + NO_VIDEO_S + 0.01
    assert pane.current_status(frame).kind == "stopped"
    newer = SimpleNamespace(rgb=receiver.rgb, index=2, t_received_s=t[0], t_render_s=None)
    assert pane.current_status(newer).kind == "live"


def test_waiting_for_a_first_frame_says_where_and_the_receiver_s_problem(video_window,
                                                                        make_vehicle, opened,
                                                                        wait_for):
    make_vehicle(video_window.port)
    wait_for(lambda: video_window.tab(1) is not None and opened)
    pane = video_window.tab(1).video
    wait_for(lambda: pane.status.text == "waiting for video on udp:5600")
    opened[0].problem = "udp:5600: port in use"
    wait_for(lambda: pane.status.text == "waiting for video on udp:5600 — udp:5600: port in use")
    wait_for(lambda: any("port in use" in line.text for line in pane.state.log))
    assert pane.view.isVisible() is False  # Plots stay on front until a frame arrives


def test_painting_follows_the_video_not_the_timer(video_window, streaming, wait_for, qtbot):
    """At 15 frames/s and a 33 fps frame timer, the view paints about once per frame."""
    pane = video_window.tab(1).video
    wait_for(lambda: pane.status.kind == "live" and pane.view.isVisible())
    paints, frames = pane.view.paints, pane.receiver.frames
    wait_for(lambda: pane.receiver.frames >= frames + 15, timeout_ms=3000)
    delivered = pane.receiver.frames - frames
    assert pane.view.paints - paints <= delivered + 3


def test_a_missing_decoder_is_one_line_in_the_pane(qtbot, opened, make_vehicle, wait_for):
    from gcs.app import GcsOptions, MainWindow

    def missing(source: str):
        raise ImportError("No module named 'av'")

    listener = UdpTransport("127.0.0.1", 0, listen=True)
    w = MainWindow(GcsOptions(gamepad=False, video={1: "udp:5600"}, video_receiver=missing),
                   transports=[listener])
    qtbot.addWidget(w)
    w.show()
    try:
        make_vehicle(listener.local_address[1])
        wait_for(lambda: w.tab(1) is not None and w.tab(1).video.problem)
        assert w.tab(1).video.status.text == \
            "video unavailable: No module named 'av' (pip install av)"
        assert any("video unavailable" in line.text for line in w.tab(1).state.log)
    finally:
        w.shutdown()


# ---- the pilot view ---------------------------------------------------------------------

def test_f11_shows_the_pilot_view_and_back_without_moving_the_controls(video_window,
                                                                       streaming, qtbot,
                                                                       wait_for):
    window = video_window
    tab = window.tab(1)
    wait_for(lambda: tab.state.t_last_s is not None and tab.video.status.kind == "live")
    before = controls_places(window)
    window.activateWindow()
    qtbot.keyClick(window, QtCore.Qt.Key.Key_F11)
    pilot = window.pilot
    assert pilot.active and pilot.isVisible()
    assert not window.statusBar().isVisible()
    wait_for(lambda: pilot.view.paints > 0 and pilot.view.status.kind == "live")
    assert window.banner.isVisible()  # the alarms stay in sight
    banner_bottom = window.banner.mapTo(window, QtCore.QPoint(0, window.banner.height()))
    assert pilot.mapTo(window, QtCore.QPoint(0, 0)).y() >= banner_bottom.y()
    assert pilot.height() > 0.8 * (window.height() - banner_bottom.y())
    image = pilot.view.grab().toImage()
    w, h = image.width(), image.height()
    side = min(w / 320, h / 240)
    x0, y0 = (w - 320 * side) / 2, (h - 240 * side) / 2
    assert near(pixel(image, x0 + 0.1 * 320 * side, y0 + 0.6 * 240 * side), RED)
    painted = tab.video.view.paints
    wait_for(lambda: pilot.view.paints > 3)
    assert tab.video.view.paints == painted  # only the view on screen paints
    qtbot.keyClick(pilot, QtCore.Qt.Key.Key_F11)
    assert not pilot.active and not pilot.isVisible() and window.statusBar().isVisible()
    assert controls_places(window) == before
    tab.video.pilot_button.click()  # the button, then Esc
    assert pilot.active
    qtbot.keyClick(pilot, QtCore.Qt.Key.Key_Escape)
    assert not pilot.active
    assert controls_places(window) == before


def test_video_that_appears_and_stops_moves_no_control(qtbot, opened, make_vehicle, wait_for):
    """At 1280×800, with alarms up, the controls stay put while the video page comes to the
    front, stops (NO VIDEO) and comes back."""
    window = make_window(qtbot, opened, video={1: "udp:5600"})
    try:
        make_vehicle(window.port)
        wait_for(lambda: window.tab(1) is not None and opened
                 and window.tab(1).state.t_last_s is not None)
        before = controls_places(window)
        window.alarms.update("vehicle 1", {"test:1": "test alarm"}, 1.0)
        window.banner.refresh()
        opened[0].start()
        pane = window.tab(1).video
        wait_for(lambda: window.tab(1).view.currentWidget() is pane
                 and pane.view.status.kind == "live")
        assert controls_places(window) == before
        opened[0].stop()
        wait_for(lambda: pane.view.status.kind == "stopped", timeout_ms=1500)
        assert controls_places(window) == before
    finally:
        window.shutdown()


# ---- where the video comes from ---------------------------------------------------------

def test_video_option_parsing():
    assert parse_video(None) == {}
    assert parse_video(["udp:5600"]) == {1: "udp:5600"}
    assert parse_video(["/dev/video0", "2=udp:5602", "3=/dev/video2"]) == \
        {1: "/dev/video0", 2: "udp:5602", 3: "/dev/video2"}
    for bad, says in (("udp:0", "1..65535"), ("udp:port", "1..65535"), ("rtsp://x", "udp:PORT"),
                      ("0=udp:5600", "SYSID=SOURCE"), ("x=udp:5600", "SYSID=SOURCE"),
                      ("video0", "/dev/videoN")):
        with pytest.raises(UserError, match=says) as e:
            parse_video([bad])
        assert "\n" not in str(e.value)
    with pytest.raises(UserError, match="two sources"):
        parse_video(["udp:5600", "1=udp:5602"])


def test_video_option_on_the_command_line():
    import argparse
    import subprocess
    import sys
    from pathlib import Path

    from gcs.commands import register

    p = argparse.ArgumentParser(prog="rov")
    register(p.add_subparsers(dest="command"))
    args = p.parse_args(["gcs", "--video", "udp:5600", "--video", "2=udp:5602",
                         "--no-video-discovery"])
    assert args.video == ["udp:5600", "2=udp:5602"] and args.no_video_discovery
    assert p.parse_args(["gcs"]).video is None
    out = subprocess.run([sys.executable, "-m", "gcs", "--video", "udp:7x"],
                         cwd=Path(__file__).resolve().parents[2], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines() == [
        "rov gcs: --video 'udp:7x': the port must be 1..65535; give udp:PORT (e.g. udp:5600) "
        "or /dev/videoN (a webcam)"]


def test_stream_uris():
    assert source_from_uri("udp://0.0.0.0:5600") == ("udp:5600", None)
    assert source_from_uri("udp://127.0.0.1:5602\x00") == ("udp:5602", None)
    source, problem = source_from_uri("rtsp://192.168.2.2:8554/cam")
    assert source is None and "only udp://HOST:PORT" in problem


class FakeCamera:
    """The camera process on the GCS link: component 100 of the vehicle's system, with its own
    HEARTBEAT, answering MAV_CMD_REQUEST_MESSAGE(269) with VIDEO_STREAM_INFORMATION."""

    def __init__(self, gcs_port: int, sysid: int = 1, uri: str = "udp://0.0.0.0:5602") -> None:
        self.ep = Endpoint(UdpTransport("127.0.0.1", gcs_port, listen=False), sysid,
                           mavlink.MAV_COMP_ID_CAMERA)
        self.uri = uri
        self.requests: list = []
        self.answer = True

    def heartbeat(self) -> None:
        self.ep.send(self.ep.mav.heartbeat_encode(mavlink.MAV_TYPE_CAMERA,
                                                  mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                                  mavlink.MAV_STATE_ACTIVE))

    def poll(self) -> None:
        for msg in self.ep.recv():
            if (msg.get_type() == "COMMAND_LONG" and msg.target_component ==
                    mavlink.MAV_COMP_ID_CAMERA and msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE):
                self.requests.append(msg)
                if self.answer and int(msg.param1) == 269:
                    self.ep.send(self.ep.mav.command_ack_encode(
                        msg.command, mavlink.MAV_RESULT_ACCEPTED))  # as CameraComponent does
                    self.ep.send(self.ep.mav.video_stream_information_encode(
                        1, 1, mavlink.VIDEO_STREAM_TYPE_RTPUDP, 1, 15.0, 320, 240, 1000000, 0,
                        70, b"bow", self.uri.encode()))

    def close(self) -> None:
        self.ep.close()


def test_a_camera_heartbeat_brings_a_request_and_its_answer_opens_the_stream(qtbot, opened,
                                                                             make_vehicle,
                                                                             wait_for):
    window = make_window(qtbot, opened)  # nothing given by hand: discovery
    camera = FakeCamera(window.port)
    timer = QtCore.QTimer()
    timer.timeout.connect(camera.poll)
    timer.start(10)
    try:
        make_vehicle(window.port)
        wait_for(lambda: window.tab(1) is not None)
        assert camera.requests == [] and opened == []  # no camera heard: nothing asked
        camera.answer = False
        camera.heartbeat()
        wait_for(lambda: camera.requests)
        [request] = camera.requests
        assert (request.target_system, request.param1) == (1, 269.0)
        wait_for(lambda: len(camera.requests) >= 2, timeout_ms=2500)  # no answer: asked again
        camera.answer = True
        wait_for(lambda: opened, timeout_ms=2500)
        assert [r.source for r in opened] == ["udp:5602"]
        assert window.tab(1).video.source == "udp:5602"
        # the camera's acknowledgement of the station's own asking is no news to the pilot
        assert "request message" not in window.tab(1).log.plain_text()
    finally:
        timer.stop()
        camera.close()
        window.shutdown()


def test_a_source_given_by_hand_wins_and_discovery_can_be_off(qtbot, opened, make_vehicle,
                                                              wait_for):
    window = make_window(qtbot, opened, video={1: "/dev/video0"}, video_discovery=False)
    camera = FakeCamera(window.port)
    timer = QtCore.QTimer()
    timer.timeout.connect(camera.poll)
    timer.start(10)
    try:
        make_vehicle(window.port)
        wait_for(lambda: window.tab(1) is not None and opened)
        camera.heartbeat()
        wait_for(lambda: window.tab(1).state.camera_heartbeat_s is not None)
        refreshes = window.tab(1).refreshes
        wait_for(lambda: window.tab(1).refreshes >= refreshes + 3)  # three slow ticks in which
        camera.poll()  # a request would have gone out, and would be here now
        assert camera.requests == [] and [r.source for r in opened] == ["/dev/video0"]
    finally:
        timer.stop()
        camera.close()
        window.shutdown()


def test_the_finder_asks_again_after_a_camera_restart():
    from gcs.vehicle import VehicleState

    sent = []
    endpoint = SimpleNamespace(mav=mavlink.MAVLink(None, 255, 190),
                               send=lambda msg: sent.append(msg))
    finder = CameraFinder(endpoint)
    s = VehicleState(1)
    finder.poll([s], 0.0)
    assert sent == []
    s.camera_heartbeat_s = 0.0
    for t in (0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0):
        finder.poll([s], t)
    assert len(sent) == 5  # once a second, then it stops asking
    s.camera_heartbeat_s = 20.0  # heard again after 20 s of silence: a restarted camera
    finder.poll([s], 20.0)
    assert len(sent) == 6
    s.video_stream, s.video_stream_t_s = SimpleNamespace(uri=b"udp://0.0.0.0:5600"), 20.1
    finder.poll([s], 21.5)
    assert len(sent) == 6 and finder.discovered(s) == ("udp:5600", None)


def test_no_video_warning_after_the_station_itself_stood_still(video_window, streaming,
                                                              wait_for):
    """The station stands still for 1.5 s (this test holds its GUI thread, and the fake
    receiver's frames, delivered from a Qt timer, stop with it, as a decoder's do when the
    whole process stands still): the pane never says NO VIDEO for it, nor the status log
    anything about the video, while the frames come again."""
    pane = video_window.tab(1).video
    wait_for(lambda: pane.status.kind == "live")
    judged = []
    judge = pane.current_status
    pane.current_status = lambda *args: judged.append(judge(*args)) or judged[-1]
    frames = pane.receiver.frames
    time.sleep(1.5)  # the stimulus: the station stands still
    wait_for(lambda: pane.receiver.frames > frames + 15, timeout_ms=4000)
    assert judged and "stopped" not in {s.kind for s in judged}
    assert not any("video" in line.text for line in pane.state.log)


def test_a_stream_that_stopped_before_the_station_stood_still_is_said_stopped_at_once(
        video_window, streaming, wait_for):
    """Its last frame came 0.35 s before the station stood still for 1 s: the stall did not
    stop it, so NO VIDEO at the first look afterwards (no grace)."""
    pane = video_window.tab(1).video
    wait_for(lambda: pane.status.kind == "live")
    judged = []
    judge = pane.current_status
    pane.current_status = lambda *args: judged.append(judge(*args)) or judged[-1]
    receiver = pane.receiver
    receiver.stop()
    receiver.deliver(time.time() - 0.35)
    n = len(judged)
    wait_for(lambda: len(judged) > n)
    n = len(judged)
    time.sleep(1.0)  # the stimulus: the station stands still
    wait_for(lambda: len(judged) > n)
    assert judged[n].kind == "stopped", judged[n]
