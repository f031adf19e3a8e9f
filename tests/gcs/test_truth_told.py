"""The station's side: the pilot is told the truth, once, at the right time.

- the top bar shows each vehicle's link as it is: its TIMESYNC round trip and loss, and a late
  link in colour and words;
- every new failsafe raises a new alarm (a second GCS loss, even at once), every
  acknowledgement is in the status log;
- what waited in the buffers while the station stood still is shown at the vehicle's time;
- no "stood still" at start-up;
- a playback of the dive raises exactly the vehicle's alarms the live station raised, at the
  same vehicle times, and writes them to the same ``--log``.

The vehicle is :class:`FakeVehicle` (it answers TIMESYNC as ArduPilot does).  The station is
made to stand still by this test holding its GUI thread (:func:`stand_still`) while the vehicle
goes on sending, as a real one would, into the station's socket: that is the stimulus, paced
by the vehicle's 50 Hz; every wait for the station is on a condition.
"""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import pytest
from PySide6 import QtCore, QtWidgets

from gcs.link import QUIET_S
from rovlink.protocol import mavlink
from rovlink.tlog import TlogReader

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

LOG_LINE = re.compile(r"^\S+\s+(-?\d+\.\d+) s  ((?:playback )?vehicle \d+)\s+(vehicle|gcs)\s+"
                      r"(\w+)\s+(.*)$")


def stand_still(seconds: float, vehicle=None, during=None) -> None:
    """The station stands still for ``seconds`` (this test holds its GUI thread), while
    ``vehicle`` goes on sending its 50 Hz telemetry; ``during(vehicle)`` is called once,
    halfway."""
    end, half = time.monotonic() + seconds, time.monotonic() + seconds / 2
    while time.monotonic() < end:
        if vehicle is not None:
            vehicle.send_telemetry()
            if during is not None and time.monotonic() >= half:
                during(vehicle)
                during = None
        time.sleep(0.02)  # the vehicle's pace, not a wait for the station


def log_lines(path: Path) -> list[tuple[float, str, str, str, str]]:
    """(placed time s, whose, source, severity, text) of every vehicle line of a --log."""
    out = []
    for line in path.read_text().splitlines():
        m = LOG_LINE.match(line)
        if m:
            out.append((float(m[1]), m[2].strip(), m[3], m[4], m[5]))
    return out


def heard_for(window, sysid: int, seconds: float) -> bool:
    state = window.link.fleet.vehicles.get(sysid)
    return (state is not None and state.t_first_s is not None
            and window.link.now() - state.t_first_s > seconds)


# ---- the top bar ----------------------------------------------------------------------------

def test_the_top_bar_shows_the_links_round_trip_loss_and_when_it_is_late(window, vehicle,
                                                                         wait_for):
    """The round trip by TIMESYNC and the loss, in a label that never changes its width; the
    data arriving 3 s late (a link that holds it) and a round trip of 2 s are said in colour
    and words; a silent link is NO LINK."""
    window.resize(1280, 800)
    label = window.link_state
    c = window.tab(1).controls

    def places():
        QtCore.QCoreApplication.processEvents()
        return [w.mapTo(window, QtCore.QPoint(0, 0)) for w in (c.arm_button, c.emergency_button)]

    # The round trip is measured and shown, whatever its length (a loaded machine decides
    # that; speed goals are the bench scripts', not a test's): on a busy machine the label may
    # say LATE before it.
    wait_for(lambda: re.search(r"rtt \d+ ms · lost \d+\.\d %", label.text()), 4000)
    width, before = label.width(), places()
    state = window.tab(1).state
    rtt = state.round_trip_s(window.link.now())
    assert math.isfinite(rtt) and rtt > 0.0
    assert vehicle.of_type("TIMESYNC") and all(m.tc1 == 0 for m in vehicle.of_type("TIMESYNC"))

    vehicle.link.delay_s = 3.0  # the link holds every message 3 s from now on
    # (3 s and what a busy machine adds to it: awaited, never a bound on the station's speed)
    def said_late(at_least_s: float) -> bool:  # "LATE, data 3.4 s old": at least, never at most
        m = re.search(r"LATE, data (\d+\.\d) s old", label.text())
        return m is not None and float(m.group(1)) >= at_least_s and "ffb74d" in label.text()

    wait_for(lambda: said_late(3.0), 6000)
    assert label.width() == width and places() == before
    vehicle.link.delay_s = 0.0  # on time again
    wait_for(lambda: "LATE" not in label.text(), 8000)

    vehicle.timesync_delay_s = 2.0  # only the answers are held, 2 s
    def round_trip_s() -> float:  # "rtt 2043 ms", or "rtt 12 s" from 10 s on
        m = re.search(r"rtt (\d+) (ms|s)\b", label.text())
        return math.nan if m is None else int(m.group(1)) * (1e-3 if m.group(2) == "ms" else 1.0)

    wait_for(lambda: "LATE" in label.text() and round_trip_s() >= 2.0, 6000)
    vehicle.timesync_delay_s = 0.0
    wait_for(lambda: "LATE" not in label.text(), 6000)

    vehicle.timer.stop()
    wait_for(lambda: "NO LINK" in label.text() and "c00000" in label.text(), 4000)
    assert label.width() == width and places() == before


def test_the_top_bar_cuts_what_does_not_fit_and_lists_every_vehicle_in_its_tooltip(
        qtbot, make_vehicle, wait_for):
    """Eight vehicles (rov demo --vehicles 8), two of them heard: the label keeps its width and
    the window its layout, what does not fit ends in "…", and the tooltip has every vehicle's
    whole line."""
    from PySide6 import QtGui

    from gcs.app import GcsOptions, MainWindow
    from gcs.link_state import LINK_STATE_WIDTH_PX
    from rovlink.links import UdpTransport

    listener = UdpTransport("127.0.0.1", 0, listen=True)
    w = MainWindow(GcsOptions(gamepad=False, vehicles=list(range(1, 9))), transports=[listener])
    qtbot.addWidget(w)
    w.show()
    w.resize(1280, 800)
    label = w.link_state
    for sysid in (1, 2):
        make_vehicle(listener.local_address[1], sysid=sysid)
    try:
        def plain() -> str:
            doc = QtGui.QTextDocument()
            doc.setHtml(label.text())
            return doc.toPlainText()

        def tip_lines() -> list[str]:
            return [line for line in label.toolTip().splitlines() if line.startswith("vehicle")]

        wait_for(lambda: len(tip_lines()) == 8
                 and all(re.match(r"vehicle [12]: .*rtt \d+ ms · lost", line)
                         for line in tip_lines()[:2]), 6000)
        assert [line.split(":")[0] for line in tip_lines()] == [f"vehicle {k}" for k in
                                                                range(1, 9)]
        assert tip_lines()[7] == "vehicle 8: waiting"
        assert plain().startswith("vehicle 1: ") and plain().endswith("…"), plain()
        assert "vehicle 8" not in plain()
        assert label.width() == LINK_STATE_WIDTH_PX
        doc = QtGui.QTextDocument()  # as the label lays it out: within its width
        doc.setDocumentMargin(0)
        doc.setDefaultFont(label.font())
        doc.setHtml(label.text())
        assert doc.idealWidth() <= label.width(), (doc.idealWidth(), plain())
    finally:
        w.shutdown()


# ---- alarms ---------------------------------------------------------------------------------

def test_a_gcs_loss_that_comes_back_at_once_is_a_new_alarm(window, vehicle, wait_for,
                                                           monkeypatch):
    """A GCS loss, acknowledged, ended (over at once: it is the vehicle's failsafe, no
    debounce), and back at once: a new alarm, unacknowledged, beeped, with a second ALARM
    line.  (The debounce of a flapping pack: tests/gcs/test_model.py, on its own clock.)"""
    tab = window.tab(1)
    key = f"failsafe:{mavlink.ROV_FS_GCS_LOST}"
    beeps = []
    monkeypatch.setattr(QtWidgets.QApplication, "beep", lambda: beeps.append(window.link.now()))

    def fail(on: bool) -> None:
        vehicle.failsafes = mavlink.ROV_FS_GCS_LOST if on else 0
        vehicle.status()
        wait_for(lambda: bool(tab.state.failsafes) == on)

    fail(True)
    wait_for(lambda: key in {a.key for a in window.banner.showing()})
    first = window.alarms.alarms[("vehicle 1", key)]
    assert len(beeps) == 1
    window.banner.acknowledge()
    fail(False)  # (the station has applied the end: it waited for it)
    fail(True)  # and back at once
    wait_for(lambda: window.alarms.alarms.get(("vehicle 1", key)) not in (None, first))
    again = window.alarms.alarms[("vehicle 1", key)]
    assert again.active and not again.acknowledged
    wait_for(lambda: again in window.banner.showing())
    assert len(beeps) == 2
    said = [x for x in tab.state.log if x.text.startswith(("ALARM FAILSAFE: GCS lost",
                                                            "alarm over: FAILSAFE: GCS lost"))]
    assert [x.text.split(":")[0] for x in said] == ["ALARM FAILSAFE", "alarm over",
                                                    "ALARM FAILSAFE"]
    assert said[1].severity == mavlink.MAV_SEVERITY_NOTICE, "an end is news, not an alarm"


def test_every_acknowledgement_is_in_the_status_log_and_the_file(qtbot, make_vehicle, wait_for,
                                                                tmp_path):
    from gcs.app import GcsOptions, MainWindow
    from rovlink.links import UdpTransport

    listener = UdpTransport("127.0.0.1", 0, listen=True)
    log = tmp_path / "gcs.log"
    w = MainWindow(GcsOptions(gamepad=False, log=str(log)), transports=[listener])
    qtbot.addWidget(w)
    w.show()
    vehicle = make_vehicle(listener.local_address[1])
    try:
        wait_for(lambda: w.tab(1) is not None)
        vehicle.leak, vehicle.failsafes = True, mavlink.ROV_FS_LEAK
        vehicle.status()
        wait_for(lambda: w.banner.showing())
        w.activateWindow()
        wait_for(lambda: QtWidgets.QApplication.activeWindow() is w)
        qtbot.keyClick(w, QtCore.Qt.Key.Key_K, QtCore.Qt.KeyboardModifier.ControlModifier)
        wait_for(lambda: "acknowledged by Ctrl+K: LEAK: water inside the hull"
                 in w.tab(1).log.plain_text())
        vehicle.packs_v = [20.0] * 6  # a second alarm, by the button this time
        wait_for(lambda: any(a.key == "battery" and not a.acknowledged
                             for a in w.banner.showing()))
        w.banner.ack_button.click()
        wait_for(lambda: "acknowledged by the Acknowledge button: BATTERY LOW"
                 in w.tab(1).log.plain_text())
        wait_for(lambda: sum("acknowledged by" in t for *_, t in log_lines(log)) == 2)
    finally:
        w.shutdown()


def test_a_long_alarm_is_cut_with_an_ellipsis_and_whole_in_its_tooltip(window, vehicle, wait_for):
    banner = window.banner
    window.resize(900, 700)
    height = banner.height()
    long_text = "FAILSAFE: " + " ".join(["a very long reason for this alarm"] * 8)
    window.alarms.update("vehicle 1", {"long": long_text}, 0.0)
    banner.refresh()
    wait_for(lambda: banner.shown_text().strip().endswith("…"))
    assert long_text in banner.label.toolTip()
    assert banner.height() == height
    QtCore.QCoreApplication.processEvents()
    assert banner.label.sizeHint().width() <= banner.label.width() + 1, "clipped, not cut"
    from PySide6 import QtGui

    line = QtGui.QFontMetrics(banner.label.font()).height()
    assert banner.label.height() >= line, "the line's descenders cut off"


# ---- what waited in a buffer ----------------------------------------------------------------

def test_what_waited_in_the_buffers_is_shown_at_the_vehicles_time(qtbot, make_vehicle, wait_for,
                                                                  tmp_path):
    """The station stands still for 2 s while the vehicle sends on and says "Leak Detected"
    halfway: afterwards the plots hold those 2 s at the vehicle's times, the line is placed
    where the vehicle said it (status log and --log), the tlog keeps the read time, and a
    playback of the tlog places it at the same vehicle time."""
    from gcs.app import GcsOptions, MainWindow
    from gcs.playback import TlogPlayer
    from rovlink.links import UdpTransport

    listener = UdpTransport("127.0.0.1", 0, listen=True)
    log, tlog = tmp_path / "gcs.log", tmp_path / "gcs.tlog"
    w = MainWindow(GcsOptions(gamepad=False, log=str(log), tlog=str(tlog)),
                   transports=[listener])
    qtbot.addWidget(w)
    w.show()
    vehicle = make_vehicle(listener.local_address[1])
    try:
        wait_for(lambda: heard_for(w, 1, QUIET_S + 0.5), 6000)
        state = w.tab(1).state
        said = {}

        def leak(v) -> None:
            v.statustext("Leak Detected", mavlink.MAV_SEVERITY_CRITICAL)
            said["vehicle_s"] = v.t_s

        vehicle.timer.stop()
        stand_still(2.0, vehicle, leak)
        stood_from = w.link.now() - 2.0
        vehicle.timer.start(20)
        wait_for(lambda: any(x.text == "Leak Detected" for x in state.log))
        wait_for(lambda: "this station stood still for 2." in w.tab(1).log.plain_text())
        offset = state.clock.offset_s  # station − vehicle time, s
        line = next(x for x in state.log if x.text == "Leak Detected")
        assert line.t_s == pytest.approx(said["vehicle_s"] + offset, abs=0.06)
        resumed = max(w.link.stalls, key=lambda s: s[1] - s[0])[1]  # this test's stall
        assert line.t_s < resumed - 0.5, "placed at the read time"
        t, _ = state.att_hist.since(stood_from + 0.2)
        during = t[t < resumed - 0.1]
        assert len(during) > 30, "the attitude of those seconds is spread over them"
        wait_for(lambda: any(text == "Leak Detected" and abs(s - line.t_s) < 0.005
                             for s, _, _, _, text in log_lines(log)))

        w.link.endpoint.tlog.flush()
        read = [(t, m) for t, m in TlogReader(tlog)
                if m.get_type() == "STATUSTEXT" and m.get_srcSystem() == 1]
        assert read[0][0] - w.link.t0 >= resumed - 0.01, "the tlog: read time"
        p = TlogPlayer(tlog)
        while not p.load_some(5000):
            pass
        p.seek(p.duration_s)
        played = next(x for x in p.fleet.vehicles[1].log if x.text == "Leak Detected")
        shift = p.t0_s - w.link.t0
        assert played.t_s + shift == pytest.approx(line.t_s, abs=0.002)
    finally:
        w.shutdown()


# ---- no warning when nothing is wrong --------------------------------------------------------

def test_no_stood_still_for_a_new_tabs_first_paint(window, make_vehicle, wait_for, monkeypatch):
    """A stall as a vehicle's tab appears (its first paint: a second on a busy machine) is given
    its grace but is no news: no "stood still", no LINK LOST.  (QUIET_S is made long here, so
    that no machine is too slow for the story; a stall later is said: the tests above.)"""
    import gcs.link

    monkeypatch.setattr(gcs.link, "QUIET_S", 60.0)
    wait_for(lambda: window.link.now() > 1.5, 4000)  # the station ran a while before
    vehicle = make_vehicle(window.port)
    wait_for(lambda: window.tab(1) is not None)
    wait_for(lambda: window.tab(1).refreshes > 2)  # heard, and the station ticked on
    vehicle.timer.stop()
    before = len(window.link.stalls)
    stand_still(1.5, vehicle)
    vehicle.timer.start(20)
    # this test's stall, seen; any of those since (a busy machine adds short ones after it)
    wait_for(lambda: any(end - start > 1.4 for start, end in window.link.stalls[before:]))
    wait_for(lambda: window.tab(1).state.link.received > 200)
    text = window.tab(1).log.plain_text()
    assert "stood still" not in text and "LINK LOST" not in text


# ---- live and playback agree -------------------------------------------------------------------

def test_a_playback_raises_the_vehicles_alarms_the_live_station_raised(qtbot, make_vehicle,
                                                                       wait_for, tmp_path):
    """One dive with faults, told twice in one --log: live, and by the playback of its tlog.

    GCS lost, ended, and again at once (a new alarm: the vehicle's failsafe); pilot input lost
    while the station sends no sticks (no alarm: the vehicle's business) and again while it
    sends the on-screen sticks' (an alarm); the station stands still 1.5 s and a leak begins
    meanwhile.  The
    ALARM lines of "vehicle 1" and of "playback vehicle 1" are the same, in the same order, at
    the same vehicle times (to 2 ms: the tlog's microseconds), with no LINK LOST in either."""
    from gcs.app import GcsOptions, MainWindow
    from rovlink.links import UdpTransport

    listener = UdpTransport("127.0.0.1", 0, listen=True)
    log, tlog = tmp_path / "gcs.log", tmp_path / "dive.tlog"
    w = MainWindow(GcsOptions(gamepad=False, log=str(log), tlog=str(tlog), drive_with="none"),
                   transports=[listener])
    qtbot.addWidget(w)
    w.show()
    vehicle = make_vehicle(listener.local_address[1])
    try:
        wait_for(lambda: heard_for(w, 1, QUIET_S + 0.5), 6000)
        state = w.tab(1).state

        def failsafe(bits: int) -> None:
            vehicle.failsafes = bits
            vehicle.leak = bool(bits & mavlink.ROV_FS_LEAK)
            vehicle.status()
            wait_for(lambda: state.failsafes == bits)

        def quiet_for(seconds: float) -> None:
            t = w.link.now()
            wait_for(lambda: w.link.now() - t > seconds, int(seconds * 1000) + 3000)

        failsafe(mavlink.ROV_FS_GCS_LOST)
        quiet_for(0.3)
        failsafe(0)
        failsafe(mavlink.ROV_FS_GCS_LOST)  # back at once: a new alarm all the same
        quiet_for(0.3)
        failsafe(0)
        failsafe(mavlink.ROV_FS_PILOT_LOST)  # nothing drives: no alarm
        quiet_for(0.5)
        failsafe(0)
        w.pilot_input.source_box.setCurrentIndex(w.pilot_input.source_box.findData("sticks"))
        wait_for(lambda: state.sending_pilot_input(w.link.now()), 3000)
        failsafe(mavlink.ROV_FS_PILOT_LOST)  # the station drives: something is wrong
        quiet_for(0.3)
        failsafe(0)
        w.pilot_input.source_box.setCurrentIndex(w.pilot_input.source_box.findData("none"))

        def leak(v) -> None:
            v.failsafes, v.leak = mavlink.ROV_FS_LEAK, True
            v.status()
            v.statustext("Leak Detected", mavlink.MAV_SEVERITY_CRITICAL)

        vehicle.timer.stop()
        stand_still(1.5, vehicle, leak)
        vehicle.timer.start(20)
        wait_for(lambda: state.leak)
        quiet_for(0.5)

        w.link.endpoint.tlog.flush()
        w.open_tlog(tlog)
        wait_for(lambda: w.playback.ready and w.tab(1, "tlog") is not None, 10000)
        w.playback.player.pause()
        w.playback.player.seek(w.playback.player.duration_s)
        shift = w.playback.player.t0_s - w.link.t0  # playback time + shift = live session time

        lines = log_lines(log)
        said = ("ALARM", "alarm over")
        live = [(t, text) for t, whose, src, _, text in lines
                if whose == "vehicle 1" and src == "gcs" and text.startswith("ALARM")]
        played = [(t + shift, text) for t, whose, src, _, text in lines
                  if whose == "playback vehicle 1" and src == "gcs" and text.startswith("ALARM")]
        # and each vehicle failsafe's end, at once (no debounce), the same in both
        ends = [[(t + (shift if whose.startswith("playback") else 0.0), text)
                 for t, w, src, _, text in lines
                 if w == whose and src == "gcs" and text.startswith(said)]
                for whose in ("vehicle 1", "playback vehicle 1")]
        assert [text for _, text in ends[1]] == [text for _, text in ends[0]]
        assert sum(text.startswith("alarm over") for _, text in ends[0]) == 3
        for (t_live, text), (t_play, _) in zip(*ends, strict=True):
            assert t_play == pytest.approx(t_live, abs=0.002), text
        texts = [text for _, text in live]
        assert texts == [
            "ALARM FAILSAFE: GCS lost",
            "ALARM FAILSAFE: GCS lost",
            "ALARM FAILSAFE: pilot input lost",
            "ALARM LEAK: water inside the hull",
        ], texts
        assert [text for _, text in played] == texts
        for (t_live, text), (t_play, _) in zip(live, played, strict=True):
            assert t_play == pytest.approx(t_live, abs=0.002), text
        leak_t = live[-1][0]
        stall = max(w.link.stalls, key=lambda s: s[1] - s[0])  # this test's
        assert stall[0] < leak_t < stall[1] - 0.3, "the leak at the vehicle's time of it"
        said = [text for _, whose, _, _, text in lines if whose == "playback vehicle 1"]
        # as long as it stood still: 1.5 s and more on a busy machine
        stood = [float(m.group(1)) for text in said
                 if (m := re.match(r"the station said: it stood still for ([\d.]+) s", text))]
        assert any(x >= 1.45 and abs(x - (stall[1] - stall[0])) < 0.1 for x in stood), (
            stood, stall)
        assert not any("LINK LOST" in text for *_, text in lines)
    finally:
        w.shutdown()


def test_stock_tools_skip_the_stations_own_records(tmp_path):
    """A station's tlog with its ROV_STATION_EVENT records: pymavlink with its default dialect
    (what mavlogdump, mavflightmodes and MAVProxy read with) knows no such message and sees no
    station message it would act on; our reader reads them."""
    from pymavlink import mavutil

    from gcs.link import GcsLink
    from rovlink.links import MemoryTransport

    path = tmp_path / "station.tlog"
    a, _b = MemoryTransport.pair()
    link = GcsLink([a], tlog=str(path))
    link.station_event(mavlink.ROV_STATION_STALL, 0, 3.0, "")
    link.station_event(mavlink.ROV_STATION_ACK, 1, 0.0, "acknowledged by Ctrl+K: LEAK")
    link.close()
    stock = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    seen = []
    while (m := stock.recv_match()) is not None:
        seen.append(m.get_type())
    assert seen and all(kind.startswith("UNKNOWN_") for kind in seen), seen
    ours = [m for _, m in TlogReader(path)]
    assert [m.kind for m in ours] == [mavlink.ROV_STATION_STALL, mavlink.ROV_STATION_ACK]
    assert math.isclose(ours[0].value, 3.0)


# ---- a damaged tlog ---------------------------------------------------------------------------

def test_a_damaged_stretch_is_no_lost_link(tmp_path, fake_vehicle_class):
    """2.5 s of a steady dive's tlog scribbled over: what the link did there is unknown, so no
    LINK LOST (the status log says "damaged stretch" instead); the rest plays as it was."""
    import os

    from rovtest.streams import FrameRecorder

    from gcs.alarms import AlarmBoard
    from gcs.playback import TlogPlayer
    from rovlink.endpoint import Endpoint
    from rovlink.protocol import COMP_AUTOPILOT
    from rovlink.tlog import TlogWriter

    path = tmp_path / "steady.tlog"
    v = fake_vehicle_class(9)
    v.ep.close()
    wire = FrameRecorder()
    v.ep = Endpoint(wire, 1, COMP_AUTOPILOT)
    offsets, at = [], 0  # (vehicle time, byte offset of its records)
    with TlogWriter(path) as tlog:
        while v.t_s < 12.0:
            v.send_telemetry()
            offsets.append((v.t_s, at))
            for frame in wire.frames:
                tlog.write(frame, 1.7e9 + v.t_s)
                at += 8 + len(frame)
            wire.frames.clear()
    data = bytearray(path.read_bytes())
    start = next(o for t, o in offsets if t >= 5.0)
    end = next(o for t, o in offsets if t >= 7.5)
    data[start:end] = bytes(b & 0x7F | 0x01 for b in os.urandom(end - start))  # no 0xfd/0xfe
    path.write_bytes(bytes(data))

    board = AlarmBoard()
    p = TlogPlayer(path, alarms=board)
    while not p.load_some(5000):
        pass
    assert p.damage
    for k in range(1, 121):  # played through, 0.1 s at a time
        p.seek(k * 0.1)
        assert ("playback vehicle 1", "link") not in board.alarms, f"LINK LOST at {k * 0.1:.1f} s"
    log = [x.text for x in p.fleet.vehicles[1].log]
    assert any(t.startswith("damaged stretch of the tlog") for t in log), log
    assert not any("LINK LOST" in t for t in log)


# ---- small things -----------------------------------------------------------------------------

def test_a_heading_reads_the_same_everywhere_and_a_typed_one_stays_as_typed(window, vehicle,
                                                                           qtbot, wait_for):
    """359.96° is 000.0 on the tape and in the numbers; a yaw typed as 180 stays 180 when the
    vehicle reports it back as -180; a reference the vehicle reports at -90 reads 270.0."""
    from PySide6 import QtGui

    from gcs.widgets.hud import draw_heading_tape, heading_text

    class Recording(QtGui.QPainter):
        texts: list = []

        def drawText(self, *args):  # noqa: N802 - Qt's name
            self.texts.append(args[-1])
            super().drawText(*args)

    image = QtGui.QImage(400, 40, QtGui.QImage.Format.Format_RGB32)
    p = Recording(image)
    draw_heading_tape(p, 400, 32, math.radians(359.96), None)
    p.end()
    assert "000.0°" in Recording.texts and "360.0°" not in Recording.texts
    assert heading_text(math.radians(-90.0)) == "270.0"

    vehicle.yaw = math.radians(359.96)
    tab = window.tab(1)
    wait_for(lambda: tab.numbers.text("yaw °").strip() == "000.0")

    form = tab.controls.lq_form
    vehicle.ref = (2.0, 0.0, -math.pi / 2)
    wait_for(lambda: form.yaw.value() == pytest.approx(270.0))
    form.yaw.setFocus()
    form.yaw.selectAll()
    qtbot.keyClicks(form.yaw, "180")
    qtbot.keyClick(form.yaw, QtCore.Qt.Key.Key_Return)
    wait_for(lambda: vehicle.of_type("ROV_LQ_REF"))
    assert vehicle.last("ROV_LQ_REF").psi == pytest.approx(math.pi)
    form.yaw.clearFocus()
    vehicle.ref = (2.0, 0.0, -math.pi)  # the vehicle reports it back, wrapped
    state = tab.state
    wait_for(lambda: state.lq_ref is not None and state.lq_ref.psi == pytest.approx(-math.pi))
    refreshes = tab.refreshes
    wait_for(lambda: tab.refreshes > refreshes + 2)
    assert form.yaw.value() == pytest.approx(180.0) and form.yaw.cleanText() == "180.0"
