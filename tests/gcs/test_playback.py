"""Tlog playback: a recorded session plays back into the same views with the same values;
play, pause, seek, speed; damaged and unreadable logs give a message in the window."""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest
from rovtest.streams import FrameRecorder

from gcs.playback import TlogPlayer

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load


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
    # ~2 s of telemetry, counted in the vehicle's frames (a busy machine runs the timer late);
    # then until the station has read the last frame sent.
    _run_until(lambda: v.frame >= 100)
    timer.stop()
    v.statustext("the end")  # loopback keeps the order: once it is read, everything is
    _run_until(lambda: 1 in w.link.fleet.vehicles
               and "the end" in [x.text for x in w.link.fleet.vehicles[1].log])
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


def _run_until(condition, timeout_s: float = 60.0) -> None:
    """Let Qt run until ``condition()`` holds (a module fixture has no qtbot)."""
    from PySide6 import QtCore

    deadline = time.monotonic() + timeout_s
    loop = QtCore.QEventLoop()
    while not condition():
        assert time.monotonic() < deadline, "the recorded session did not get through"
        QtCore.QTimer.singleShot(10, loop.quit)
        loop.exec()


def test_playback_reproduces_the_live_values(recorded, qtbot, wait_for):
    from gcs.app import GcsOptions, MainWindow

    path, live = recorded
    w = MainWindow(GcsOptions(gamepad=False, connect=[], playback=str(path)))
    qtbot.addWidget(w)
    w.show()
    wait_for(lambda: w.playback.ready and w.tab(1, "tlog"))
    w.playback.speed_box.setCurrentIndex(w.playback.speed_box.findData(10.0))
    wait_for(lambda: w.playback.player.at_end, 3000)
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
    wait_for(lambda: w.playback.ready and w.playback.player.playing)
    assert w.playback.isVisible()
    w.playback.play_button.click()
    assert not w.playback.player.playing
    w.playback.seek_slider.sliderMoved.emit(500)
    assert w.playback.player.position_s == pytest.approx(w.playback.player.duration_s / 2, rel=0.01)
    bar = w.playback
    wait_for(lambda: bar.play_time.text().strip().startswith(f"{bar.player.position_s:.1f}"))
    w.playback.play_button.click()
    wait_for(lambda: w.playback.player.position_s > w.playback.player.duration_s * 0.6)
    w.playback.close_tlog()
    assert w.tab(1, "tlog") is None and not w.playback.isVisible()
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
    wait_for(lambda: w.playback.ready)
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
    wait_for(lambda: w.playback.ready)
    assert any(words in n for n in w.notices()), w.notices()
    assert w.notice_bar.isVisible() or not w.isVisible()
    assert w.playback.player.records == 0
    w.playback.close_tlog()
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


# ---- a seek rebuilds the moment sought -------------------------------------------------------

LEAK_AT_S, END_S = 12.0, 20.0


def dive_with_a_late_leak(path, vehicle_class, leak_until_s: float = END_S,
                          truncate_bytes: int = 0):
    """Write a 20 s tlog, as a station would have received it: STABILIZE with the LQ
    controller at 0.4-0.6 m; at 12 s a leak (failsafe, SURFACE), the vehicle sinks to 6 m
    and the link gets bad (5 of every 6 messages lost, 83 %, though every ROV_STATUS gets
    through, so the leak is seen however short); the leak lasts until
    ``leak_until_s``.  ``truncate_bytes`` cuts that much off the end (a killed recorder)."""
    from rovlink.endpoint import Endpoint
    from rovlink.protocol import COMP_AUTOPILOT, mavlink
    from rovlink.tlog import TlogWriter

    t0 = 1.7e9  # the tlog's stamps, s since the epoch
    v = vehicle_class(9)  # its UDP endpoint is never used: replaced by one that records
    v.ep.close()
    wire = FrameRecorder()
    v.ep = Endpoint(wire, 1, COMP_AUTOPILOT)
    v.mode, v.armed, v.ref = mavlink.ROV_MODE_STABILIZE, True, (0.5, 0.0, 1.0)
    reason = b""

    def status():  # the FakeVehicle's, with the controller and the failsafe's reason
        v.ep.send(v.ep.mav.rov_status_encode(
            int(v.t_s * 1e6), v.mode, 1, v.failsafes, int(v.leak), 0, 0, 0, 0, 24.0,
            0b111, 0, 1, mavlink.ROV_CONTROLLER_LQ, 0, reason))

    v.status = status
    sent, status_id = 0, mavlink.MAVLINK_MSG_ID_ROV_STATUS
    with TlogWriter(path) as tlog:
        while v.t_s < END_S:
            late = v.t_s >= LEAK_AT_S
            v.depth = 0.5 + 0.1 * math.sin(v.t_s) if not late else \
                0.5 + 5.5 * (v.t_s - LEAK_AT_S) / (END_S - LEAK_AT_S)
            leak = LEAK_AT_S <= v.t_s < leak_until_s
            if leak != v.leak:
                v.leak, v.failsafes = leak, mavlink.ROV_FS_LEAK if leak else 0
                if leak:
                    v.mode, reason = mavlink.ROV_MODE_SURFACE, b"FAILSAFE leak"
                status()
            v.send_telemetry()
            for frame in wire.frames:
                sent += 1
                is_status = int.from_bytes(frame[7:10], "little") == status_id
                if not late or sent % 6 == 0 or is_status:  # the bad link
                    tlog.write(frame, t0 + v.t_s)
            wire.frames.clear()
    if truncate_bytes:
        data = path.read_bytes()
        path.write_bytes(data[:-truncate_bytes])
    return path


@pytest.fixture(scope="module")
def late_leak(tmp_path_factory, fake_vehicle_class):
    return dive_with_a_late_leak(tmp_path_factory.mktemp("leak") / "leak.tlog",
                                 fake_vehicle_class)


def _open_paused(path, qtbot, wait_for):
    from gcs.app import GcsOptions, MainWindow

    w = MainWindow(GcsOptions(gamepad=False, connect=[], playback=str(path)))
    qtbot.addWidget(w)
    w.show()
    wait_for(lambda: w.playback.ready and w.tab(1, "tlog"))
    w.playback.play_button.click()
    assert not w.playback.player.playing
    return w, w.tab(1, "tlog")


def _loss(tab) -> float:
    text = tab.numbers.text("loss %").strip()
    return float(text)


def _depth_range(tab) -> tuple[float, float]:
    return tuple(tab.plots.plots[0].item.viewRange()[1])


def test_a_seek_back_shows_that_moment_not_the_later_one(late_leak, qtbot, wait_for):
    """At the end: the LEAK, SURFACE, 83 % loss, 6 m.  Back at 6 s (at once, within the plots'
    half-second range period): no alarm, the mode's own hint, no loss, the early depths."""
    from gcs.widgets.controls import PLAYBACK_HINT

    w, tab = _open_paused(late_leak, qtbot, wait_for)
    w.playback.seek_slider.sliderMoved.emit(1000)
    wait_for(lambda: [a.key for a in w.banner.showing()] == ["leak"])
    assert w.banner.showing()[0].active
    wait_for(lambda: "SURFACE (FAILSAFE leak): emergency" in tab.controls.surface_label.text())
    wait_for(lambda: _loss(tab) > 70.0)
    wait_for(lambda: _depth_range(tab)[1] > 5.5)

    w.playback.seek_slider.sliderMoved.emit(300)  # 6 s: long before the leak
    assert w.playback.player.position_s == pytest.approx(6.0, abs=0.05)
    wait_for(lambda: tab.numbers.text("mode").strip() == "STABILIZE LQ")
    assert w.banner.showing() == [], [a.text for a in w.banner.showing()]
    assert not w.alarms.active("playback vehicle 1")
    wait_for(lambda: tab.controls.surface_label.text() == PLAYBACK_HINT)
    wait_for(lambda: _loss(tab) < 1.0)
    wait_for(lambda: _depth_range(tab)[1] < 3.0)  # 0.4-0.6 m and the 0.5 m reference
    lo, hi = _depth_range(tab)
    assert lo < 0.4 and hi > 0.6
    assert "ALARM" not in tab.log.plain_text()
    assert tab.numbers.text("leak").strip() == "dry"

    w.playback.seek_slider.sliderMoved.emit(1000)  # and forward again: the leak is back
    wait_for(lambda: [a.key for a in w.banner.showing()] == ["leak"])
    wait_for(lambda: "ALARM LEAK" in tab.log.plain_text())
    w.shutdown()


def test_a_seek_over_a_leak_that_ended_shows_it_cleared(tmp_path, fake_vehicle_class):
    """Jumping from the start to past a leak of 13-14 s: it is in the banner, cleared; and
    back before it, it is gone."""
    from gcs.alarms import AlarmBoard

    path = dive_with_a_late_leak(tmp_path / "short.tlog", fake_vehicle_class,
                                 leak_until_s=LEAK_AT_S + 1.0)
    board = AlarmBoard()
    p = TlogPlayer(path, alarms=board)
    while not p.load_some(500):
        pass
    p.seek(16.0)
    leak = board.alarms.get(("playback vehicle 1", "leak"))
    assert leak is not None and not leak.active and not leak.acknowledged
    assert any(x.text.startswith("ALARM LEAK") and LEAK_AT_S <= x.t_s < LEAK_AT_S + 0.2
               for x in p.fleet.vehicles[1].log)
    p.seek(5.0)
    assert board.unacknowledged() == []
    p.seek(LEAK_AT_S + 0.5)  # in the middle of it
    assert [a.key for a in board.active("playback vehicle 1")] == ["leak"]


def test_a_truncated_tlog_says_so_and_still_seeks_and_plays(tmp_path, fake_vehicle_class,
                                                           qtbot, wait_for):
    path = dive_with_a_late_leak(tmp_path / "cut.tlog", fake_vehicle_class, truncate_bytes=20)
    w, tab = _open_paused(path, qtbot, wait_for)
    notes = " ".join(w.notices())
    assert "truncated record at the end" in notes and "good records" in notes, notes
    w.playback.seek_slider.sliderMoved.emit(1000)
    assert w.playback.player.at_end
    wait_for(lambda: [a.key for a in w.banner.showing()] == ["leak"])
    w.playback.seek_slider.sliderMoved.emit(100)
    wait_for(lambda: tab.numbers.text("mode").strip() == "STABILIZE LQ")
    assert w.banner.showing() == []
    w.playback.play_button.click()
    bar = w.playback
    assert bar.player.playing and bar.play_button.isEnabled() and bar.seek_slider.isEnabled()
    wait_for(lambda: w.playback.player.position_s > 2.1)
    w.shutdown()


# ---- the alarms do not depend on how the tlog is played -----------------------------------------

#: (start, end) of the pack below BATT_LOW_VOLT, the vehicle reporting no battery failsafe (the
#: station's own comparison, which flaps): the second 3 s after the first (the same alarm), the
#: third 20 s later (a new one); and of two GCS losses 20 s apart, log time, s
PACK_LOW_S = ((2.0, 3.0), (6.0, 7.0), (27.0, 28.0))
GCS_LOST_S = ((4.0, 4.5), (24.5, 25.0))
FLAP_END_S = 30.0


def dive_with_a_flapping_pack(path, vehicle_class):
    """Write a 30 s tlog of a vehicle whose lowest pack dips under BATT_LOW_VOLT at
    :data:`PACK_LOW_S` and whose GCS failsafe is on at :data:`GCS_LOST_S`."""
    from rovlink.endpoint import Endpoint
    from rovlink.protocol import COMP_AUTOPILOT, mavlink
    from rovlink.tlog import TlogWriter

    v = vehicle_class(9)  # its UDP endpoint is never used: replaced by one that records
    v.ep.close()
    wire = FrameRecorder()
    v.ep = Endpoint(wire, 1, COMP_AUTOPILOT)
    with TlogWriter(path) as tlog:
        while v.t_s < FLAP_END_S:
            low = any(a <= v.t_s < b for a, b in PACK_LOW_S)
            lost = mavlink.ROV_FS_GCS_LOST if any(a <= v.t_s < b for a, b in GCS_LOST_S) else 0
            packs = [21.0 if low else 24.0] * 6
            if (packs, lost) != (v.packs_v, v.failsafes):
                v.packs_v, v.failsafes = packs, lost
                v.status()  # at once, as the autopilot does on a change
            v.send_telemetry()
            for frame in wire.frames:
                tlog.write(frame, 1.7e9 + v.t_s)
            wire.frames.clear()
    return path


@pytest.fixture(scope="module")
def flapping_pack(tmp_path_factory, fake_vehicle_class):
    return dive_with_a_flapping_pack(tmp_path_factory.mktemp("flap") / "flap.tlog",
                                     fake_vehicle_class)


def _alarm_lines(path, speed: float | None, pause_at_s: float | None = None,
                 pause_s: float = 0.0, seek_to_s: float | None = None) -> list:
    """The ALARM and "alarm over" lines of a playback of ``path``, sorted: played at ``speed``
    (None: one seek to the end) in 20 ms ticks of a fake wall clock (the board's too), paused
    for ``pause_s`` at ``pause_at_s`` of log time and then moved on to ``seek_to_s``."""
    from gcs.alarms import AlarmBoard

    wall = [1000.0]
    p = TlogPlayer(path, alarms=AlarmBoard(), clock=lambda: wall[0])
    while not p.load_some(5000):
        pass
    if speed is None:
        p.seek(p.duration_s)
    else:
        p.set_speed(speed)
        p.play()
        tick = 0.02
        while p.playing:
            if pause_at_s is not None and p.position_s >= pause_at_s:
                p.pause()
                for _ in range(round(pause_s / tick)):
                    wall[0] += tick
                    p.advance(tick)
                pause_at_s = None
                if seek_to_s is not None:
                    p.seek(seek_to_s)
                p.play()
            wall[0] += tick
            p.advance(tick)
    assert p.at_end
    return sorted((round(x.t_s, 6), x.text) for x in p.fleet.vehicles[1].log
                  if x.text.startswith(("ALARM", "alarm over")))


@pytest.mark.parametrize("speed, pause_at_s, seek_to_s", [
    (1.0, None, None), (0.25, 4.8, None), (1.0, 4.8, None), (10.0, 4.8, None),
    (50.0, 4.8, None), (4.0, 4.8, 15.0),
])
def test_a_playback_raises_the_same_alarms_whatever_its_speed_pauses_and_seeks(
        flapping_pack, speed, pause_at_s, seek_to_s):
    """The debounce is measured on the log's time: the pack's dip 3 s after its first is the
    same alarm, the one 20 s later a new one, and so are the GCS losses 20 s apart, played at
    a quarter or 50 times the speed, paused for 30 s between the first two dips, or moved on
    by a seek — exactly as one seek to the end raises them (and as live did)."""
    expected = _alarm_lines(flapping_pack, None)
    raised = [(t, text) for t, text in expected if text.startswith("ALARM")]
    assert [text.split(":")[0] for _, text in raised] == [
        "ALARM BATTERY LOW", "ALARM FAILSAFE", "ALARM FAILSAFE", "ALARM BATTERY LOW"], raised
    assert [round(t) for t, _ in raised] == [2, 4, 24, 27]  # (24.5 rounds to even)
    got = _alarm_lines(flapping_pack, speed, pause_at_s, 30.0, seek_to_s)
    assert got == expected


# ---- the recording station is the one in the tlog ------------------------------------------------

def record_at_sysid_250(path, vehicle_class, stall: bool) -> list[tuple[float, str]]:
    """A 10 s session of a station with ``--sysid 250`` (its own GcsLink, its tlog, its
    alarms by the station's rules) on a fake clock, 10 ms polls, with a vehicle at 50 Hz over
    an in-memory link: the station drives it from 0.5 s on (MANUAL_CONTROL at 25 Hz), the
    vehicle says "pilot input lost" from 3 to 3.5 s, and with ``stall`` the station stands
    still from 5 to 8 s while the vehicle sends on.  Return the live ALARM and "stood still"
    lines, (session s, text), and the session's start (s since the epoch)."""
    from gcs.alarms import AlarmBoard, AlarmFeed
    from gcs.link import GcsLink
    from rovlink.endpoint import Endpoint
    from rovlink.links import MemoryTransport
    from rovlink.protocol import COMP_AUTOPILOT, mavlink

    wall = [1.7e9]
    station_end, vehicle_end = MemoryTransport.pair()
    link = GcsLink([station_end], system_id=250, tlog=str(path), clock=lambda: wall[0])
    feed = AlarmFeed(AlarmBoard(), lambda sysid: f"vehicle {sysid}", lambda t: t)
    link.fleet.on_message = feed.after
    v = vehicle_class(9)  # its UDP endpoint is never used: replaced by the in-memory one
    v.ep.close()
    v.link = type(v.link)(vehicle_end)  # (the FakeVehicle's HeldLink)
    v.ep = Endpoint(v.link, 1, COMP_AUTOPILOT)
    for i in range(1000):
        now = i * 0.01
        wall[0] = link.t0 + now
        if i % 2 == 0:
            lost = mavlink.ROV_FS_PILOT_LOST if 3.0 <= now < 3.5 else 0
            if lost != v.failsafes:
                v.failsafes = lost
                v.status()
            v.send_telemetry()
        if not (stall and 5.0 <= now < 8.0):
            link.poll()
            if now >= 0.5 and i % 4 == 0:
                link.manual_control(1, 0, 0, 500, 0, 0)
            for state in link.fleet.vehicles.values():
                feed.check(state, link.now())
        v.poll()  # answers the TIMESYNC requests
    link.close()
    return [(x.t_s, x.text) for x in link.fleet.vehicles[1].log
            if x.source == "gcs" and x.text.startswith("ALARM") or "stood still" in x.text], \
        link.t0


@pytest.mark.parametrize("stall", [True, False])
def test_a_tlog_recorded_by_a_station_with_another_sysid_plays_as_it_was_live(
        tmp_path, fake_vehicle_class, stall):
    """Recorded at ``--sysid 250``, played by a station of its own id (255): the recording
    station is known from the tlog (its ROV_STATION_EVENT records, else the GCS heartbeats it
    sent), so its MANUAL_CONTROL (the pilot-input alarm's rule), its TIMESYNC (the round trip)
    and its stall (no LINK LOST over it) play as they were: the same alarms as live."""
    from gcs.alarms import AlarmBoard

    path = tmp_path / "sysid250.tlog"
    said, t0 = record_at_sysid_250(path, fake_vehicle_class, stall)
    live = [(t, text) for t, text in said if text.startswith("ALARM")]
    assert [text.split(":")[0] for _, text in live] == ["ALARM FAILSAFE"], said
    assert any("stood still for 3.0 s" in text for _, text in said) == stall

    p = TlogPlayer(path, own_sysid=255, alarms=AlarmBoard())
    while not p.load_some(5000):
        pass
    p.seek(p.duration_s)
    state = p.fleet.vehicles[1]
    shift = p.t0_s - t0  # playback time + shift = the live session's time
    played = [(x.t_s + shift, x.text) for x in state.log if x.text.startswith("ALARM")]
    assert [text for _, text in played] == [text for _, text in live]
    for (t_play, _), (t_live, text) in zip(played, live, strict=True):
        assert t_play == pytest.approx(t_live, abs=0.002), text
    assert not any("LINK LOST" in x.text for x in state.log)
    assert math.isfinite(state.rtt_s) and state.rtt_s > 0, "its TIMESYNC were its own"
    assert p.own_sysid == 250
    assert len(p.stalls) == (1 if stall else 0)
    if stall:
        assert any(x.text.startswith("the station said: it stood still for 3.0 s")
                   for x in state.log)
