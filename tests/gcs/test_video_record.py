"""Recording and replay: ``rov gcs --tlog`` records the video beside the tlog, and
``--playback`` shows, at every position, the frame recorded at that tlog time (within one
frame); a missing or damaged MP4 is one line in the status log and the telemetry plays on.

The stream is real: an H264RtpSender on a free port feeds the station's VideoReceiver with
frames whose black/white bars spell their number (tests/video/test_recording.py).
"""

from __future__ import annotations

import bisect
import math
import shutil
import socket
import time

import pytest

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

FRAME_S = 1 / 15
BITS = 10


def bars(index, h=240, w=320):
    import numpy as np

    rgb = np.zeros((h, w, 3), np.uint8)
    for b in range(BITS):
        if index >> b & 1:
            rgb[:, b * 32:(b + 1) * 32] = 255
    return rgb


def index_in_image(image) -> int:
    """The number the bars spell in a view's QImage (read along its middle row)."""
    w, y = image.width(), image.height() // 2
    return sum(1 << b for b in range(BITS)
               if image.pixelColor(int((b + 0.5) * w / BITS), y).value() > 128)


def free_video_port() -> int:
    """An even UDP port whose RTCP neighbour is free too."""
    for _ in range(50):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1] & ~1
        s.close()
        try:
            for p in (port, port + 1):
                probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                probe.bind(("0.0.0.0", p))
                probe.close()
        except OSError:
            continue
        return port
    raise RuntimeError("no free UDP port pair")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, fake_vehicle_class):
    """~3 s of telemetry at 50 Hz and video at 15 frames/s, recorded by a station with
    ``--tlog``; returns the tlog, the wall time (the tlog's clock) each frame was sent, and
    the tlog time of the first frame recorded (frames sent before the receiver opened are
    not)."""
    from PySide6 import QtCore, QtWidgets

    from gcs.app import GcsOptions, MainWindow
    from rovlink.links import UdpTransport
    from video.stream import H264RtpSender

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    path = tmp_path_factory.mktemp("rec") / "dive.tlog"
    port = free_video_port()
    listener = UdpTransport("127.0.0.1", 0, listen=True)
    w = MainWindow(GcsOptions(gamepad=False, tlog=str(path), video={1: f"udp:{port}"},
                              video_discovery=False), transports=[listener])
    v = fake_vehicle_class(listener.local_address[1])
    sender = H264RtpSender("127.0.0.1", port, 320, 240, 15.0)
    sent: list[float] = []

    def telemetry():
        v.depth = 1.0 + 0.5 * math.sin(2.0 * v.t_s)
        v.send_telemetry()
        v.poll()

    def video():
        t = time.time()
        sender.send(bars(len(sent)), t)
        sent.append(t)

    timers = []
    for ms, slot in ((20, telemetry), (int(FRAME_S * 1000), video)):
        timer = QtCore.QTimer()
        timer.setTimerType(QtCore.Qt.TimerType.PreciseTimer)
        timer.timeout.connect(slot)
        timer.start(ms)
        timers.append(timer)

    def until(condition, timeout_s):
        end = time.monotonic() + timeout_s
        while not condition():
            assert time.monotonic() < end, "timed out"
            app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 20)

    until(lambda: w.recorders is not None and 1 in w.recorders.recorders
          and w.recorders.recorders[1].written >= 45, 15.0)
    timers[1].stop()  # what the recorder still holds, the shutdown writes
    # a little telemetry after the video: playback past the last frame
    end = time.monotonic() + 0.3
    until(lambda: time.monotonic() > end, 2.0)
    timers[0].stop()
    recorder = w.recorders.recorders[1]
    w.shutdown()
    sender.close()
    v.close()
    assert recorder.dropped == 0 and recorder.errors == 0
    return path, sent, recorder.t0_s


def open_playback(qtbot, wait_for, path):
    from gcs.app import GcsOptions, MainWindow

    w = MainWindow(GcsOptions(gamepad=False, connect=[], playback=str(path)))
    qtbot.addWidget(w)
    w.resize(1280, 800)
    w.show()
    wait_for(lambda: w.playback.ready and w.tab(1, "tlog"))
    return w


def shown_at(w, wait_for, position_s: float) -> int:
    """Seek the playback to ``position_s`` and return the number of the frame painted."""
    w.playback.player.pause()
    w.playback.player.seek(position_s)
    pane = w.tab(1, "tlog").video
    want = lambda: pane.receiver.latest()  # noqa: E731
    wait_for(lambda: want() is not None and pane.view.index == want().index
             and pane.view.isVisible())
    return index_in_image(pane.view.image)


def expected_at(sent: list[float], t_s: float) -> int:
    """The last frame sent at or before tlog time ``t_s``."""
    return bisect.bisect_right(sent, t_s) - 1


def test_the_recording_plays_in_step_with_the_tlog_within_one_frame(recorded, qtbot,
                                                                    wait_for):
    path, sent, first_s = recorded
    assert path.with_name("dive.vehicle1.mp4").is_file()
    w = open_playback(qtbot, wait_for, path)
    t0 = w.playback.player.t0_s
    # forwards, backwards (a rewind), and forwards again
    for after_first_s in (0.5, 2.0, 1.2, 0.2, 2.5):
        t = first_s + after_first_s
        shown = shown_at(w, wait_for, t - t0)
        assert abs(shown - expected_at(sent, t)) <= 1, (after_first_s, shown)
    # playing at 4× moves the video with the telemetry
    w.playback.player.seek(first_s + 0.3 - t0)
    w.playback.player.set_speed(4.0)
    w.playback.player.play()
    wait_for(lambda: w.playback.player.position_s > first_s + 2.0 - t0, 3000)
    w.playback.player.pause()
    pane = w.tab(1, "tlog").video
    wait_for(lambda: pane.view.index == pane.receiver.latest().index)
    t = t0 + w.playback.player.position_s
    assert abs(index_in_image(pane.view.image) - expected_at(sent, t)) <= 1
    w.shutdown()


def lines(state, word: str) -> list[str]:
    return [x.text for x in state.log if word in x.text]


def test_a_missing_mp4_is_one_line_and_the_telemetry_plays(recorded, qtbot, wait_for,
                                                          tmp_path):
    path = recorded[0]
    alone = tmp_path / "alone.tlog"
    shutil.copy(path, alone)
    w = open_playback(qtbot, wait_for, alone)
    w.playback.speed_box.setCurrentIndex(w.playback.speed_box.findData(10.0))
    wait_for(lambda: w.playback.player.at_end, 3000)
    state = w.tab(1, "tlog").state
    assert lines(state, "video") == [
        "no video beside alone.tlog (looked for alone.vehicle1.mp4, alone.mp4)"]
    assert len(state.depth_hist.latest()[0]) > 50  # the telemetry played
    w.playback.player.seek(0.5)  # a rewind clears the status log: the line comes back, once
    w.tab(1, "tlog").video.frame(w.playback.player.position_s)
    assert len(lines(state, "no video beside")) == 1
    w.shutdown()


@pytest.mark.parametrize("damage", ["truncated", "garbage"])
def test_a_damaged_mp4_is_one_line_and_the_telemetry_plays(recorded, qtbot, wait_for,
                                                          tmp_path, damage):
    path, sent, first_s = recorded
    copy = tmp_path / "cut.tlog"
    shutil.copy(path, copy)
    data = path.with_name("dive.vehicle1.mp4").read_bytes()
    video = data[: len(data) // 2] if damage == "truncated" else b"\x00junk" * 500
    copy.with_name("cut.vehicle1.mp4").write_bytes(video)
    w = open_playback(qtbot, wait_for, copy)
    w.playback.player.pause()
    state = w.tab(1, "tlog").state
    said = lines(state, "cut.vehicle1.mp4")
    assert len(said) == 1
    if damage == "truncated":
        assert "damaged" in said[0]
        t = first_s + 0.5
        shown = shown_at(w, wait_for, t - w.playback.player.t0_s)
        assert abs(shown - expected_at(sent, t)) <= 1
    else:
        assert said[0].startswith("cannot play video cut.vehicle1.mp4")
    w.playback.player.set_speed(10.0)
    w.playback.player.play()
    wait_for(lambda: w.playback.player.at_end, 3000)
    assert len(state.depth_hist.latest()[0]) > 50
    w.shutdown()
