"""Tlog playback: a recorded session plays back into the same views with the same values;
play, pause, seek, speed; damaged and unreadable logs give a message in the window."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from gcs.playback import TlogPlayer


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, fake_vehicle_class):
    """A live session of ~2 s against a changing synthetic vehicle, logged by the station
    (``--tlog``); returns the tlog path and what the live window had in its histories."""
    from PySide6 import QtCore, QtWidgets

    from gcs.app import GcsOptions, MainWindow
    from rovlink.links import UdpTransport

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    path = tmp_path_factory.mktemp("tlog") / "dive.tlog"
    listener = UdpTransport("127.0.0.1", 0, listen=True)
    w = MainWindow(GcsOptions(gamepad=False, tlog=str(path)), transports=[listener])
    v = fake_vehicle_class(listener.local_address[1])

    def step():
        v.depth = 1.0 + 0.5 * math.sin(2.0 * v.t_s)
        v.yaw = 3.0 * math.sin(0.7 * v.t_s)
        v.codes = [int(127 + 100 * math.sin(v.t_s + i)) for i in range(5)]
        if v.frame == 60:
            v.statustext("halfway down")
        v.send_telemetry()
        v.poll()

    v.frame = -1
    timer = QtCore.QTimer()
    timer.timeout.connect(step)
    timer.start(20)
    loop = QtCore.QEventLoop()
    QtCore.QTimer.singleShot(2000, loop.quit)
    loop.exec()
    timer.stop()
    QtCore.QTimer.singleShot(100, loop.quit)  # the last datagrams in
    loop.exec()
    live = w.link.fleet.vehicles[1]
    snapshot = {
        "depth": live.depth_hist.latest(), "att": live.att_hist.latest(),
        "motors": live.motor_hist.latest(), "last_depth": live.depth,
        "codes": list(live.motor_codes), "log": [x.text for x in live.log],
    }
    snapshot = {k: (tuple(a.copy() for a in val) if isinstance(val, tuple) else val)
                for k, val in snapshot.items()}
    w.shutdown()
    v.close()
    del app
    return path, snapshot


def test_playback_reproduces_the_live_values(recorded, qtbot, wait_for):
    from gcs.app import GcsOptions, MainWindow

    path, live = recorded
    w = MainWindow(GcsOptions(gamepad=False, connect=[], playback=str(path)))
    qtbot.addWidget(w)
    w.show()
    wait_for(lambda: w.playback_ready and w.tab(1, "tlog"))
    w.speed_box.setCurrentIndex(w.speed_box.findData(10.0))
    wait_for(lambda: w.player.at_end, 3000)
    state = w.tab(1, "tlog").state
    for key, buf in (("depth", state.depth_hist), ("att", state.att_hist),
                     ("motors", state.motor_hist)):
        t_live, y_live = live[key]
        t_play, y_play = buf.latest()
        np.testing.assert_array_equal(y_play, y_live, err_msg=key)
        # the same instants: the tlog stamps are the live receive times, shifted by its start
        np.testing.assert_allclose(np.diff(t_play), np.diff(t_live), atol=2e-6, err_msg=key)
    assert state.depth == live["last_depth"] and state.motor_codes == live["codes"]
    assert "halfway down" in [x.text for x in state.log]
    tab = w.tab(1, "tlog")
    assert not tab.live and not tab.controls.arm_button.isEnabled()
    wait_for(lambda: tab.numbers.text("depth m").strip() == f"{live['last_depth']:.2f}")
    w.shutdown()


def test_the_playback_bar_pauses_and_seeks(recorded, qtbot, wait_for):
    from gcs.app import GcsOptions, MainWindow

    path, _ = recorded
    w = MainWindow(GcsOptions(gamepad=False, connect=[], playback=str(path)))
    qtbot.addWidget(w)
    w.show()
    wait_for(lambda: w.playback_ready and w.player.playing)
    assert w.play_bar.isVisible()
    w.play_button.click()
    assert not w.player.playing
    w.seek_slider.sliderMoved.emit(500)
    assert w.player.position_s == pytest.approx(w.player.duration_s / 2, rel=0.01)
    wait_for(lambda: w.play_time.text().strip().startswith(f"{w.player.position_s:.1f}"))
    w.play_button.click()
    wait_for(lambda: w.player.position_s > w.player.duration_s * 0.6)
    w.close_tlog()
    assert w.tab(1, "tlog") is None and not w.play_bar.isVisible()
    w.shutdown()


def test_pause_seek_and_speed(recorded):
    path, live = recorded
    p = TlogPlayer(path)
    while not p.load_some(500):
        pass
    assert p.error is None and p.damage == [] and p.duration_s > 1.5
    p.set_speed(4.0)
    p.play()
    p.advance(0.1)
    assert p.position_s == pytest.approx(0.4)
    p.pause()
    p.advance(1.0)
    assert p.position_s == pytest.approx(0.4), "paused"
    p.seek(p.duration_s)
    state = p.fleet.vehicles[1]
    assert state.depth == live["last_depth"]
    n_end = state.depth_hist.count
    p.seek(p.duration_s / 2)  # backwards: replayed from the start up to there
    assert state.depth_hist.count < n_end
    t_half = state.depth_hist.last()[0]
    assert t_half <= p.duration_s / 2
    p.seek(p.duration_s)
    assert state.depth_hist.count == n_end


def test_a_damaged_tlog_plays_what_is_good_and_says_what_was_skipped(recorded, tmp_path, qtbot,
                                                                     wait_for):
    from gcs.app import GcsOptions, MainWindow

    path, _ = recorded
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 40] = os.urandom(40)  # a corrupt stretch
    bad = tmp_path / "damaged.tlog"
    bad.write_bytes(bytes(data[:-7]))  # and a truncated end
    w = MainWindow(GcsOptions(gamepad=False, connect=[], playback=str(bad)))
    qtbot.addWidget(w)
    wait_for(lambda: w.playback_ready)
    notes = " ".join(w.notices())
    assert "damaged" in notes and "skipped" in notes and "byte" in notes
    wait_for(lambda: w.tab(1, "tlog") is not None)
    w.shutdown()


@pytest.mark.parametrize("content, words", [
    (None, "no such file"),
    (b"", "empty"),
    (os.urandom(3000), "no MAVLink records"),
])
def test_an_unreadable_tlog_is_a_message_in_the_window(tmp_path, qtbot, wait_for, content,
                                                       words):
    from gcs.app import GcsOptions, MainWindow

    path = tmp_path / "x.tlog"
    if content is not None:
        path.write_bytes(content)
    w = MainWindow(GcsOptions(gamepad=False, connect=[], playback=str(path)))
    qtbot.addWidget(w)
    wait_for(lambda: w.playback_ready)
    assert any(words in n for n in w.notices()), w.notices()
    assert w.notice_bar.isVisible() or not w.isVisible()
    assert w.player.records == 0
    w.close_tlog()
    assert not w.notices()
    w.shutdown()


def test_a_tlog_from_before_the_renumbering_plays_with_todays_mode_names():
    """tests/data/dialect3_modes.tlog (dialect version 3: MANUAL 0, STABILIZE_DEC 1,
    STABILIZE_LQ 2, SURFACE 3) seeks through its modes with today's names and controllers."""
    from pathlib import Path

    p = TlogPlayer(Path(__file__).parents[1] / "data" / "dialect3_modes.tlog")
    while not p.load_some(500):
        pass
    seen = []
    for k in range(1, 61):  # every 0.1 s of the 6 s log
        p.seek(k * p.duration_s / 60)
        name = p.fleet.vehicles[1].mode_name
        if not seen or seen[-1] != name:
            seen.append(name)
    assert seen == ["MANUAL", "ALT_HOLD PID", "ALT_HOLD LQ", "SURFACE", "MANUAL"]
