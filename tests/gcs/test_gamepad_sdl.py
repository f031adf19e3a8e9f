"""Driving through SDL's virtual joystick (pygame's own SDL; no uinput, no real pad): sticks to
MANUAL_CONTROL at 25 Hz, buttons as its bits for the vehicle to act on (and the station's own
EMERGENCY button), unplug to neutral with a warning, hot-plug."""

from __future__ import annotations

import pytest

from gcs.virtualpad import VirtualPad
from rovlink.protocol import mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load


@pytest.fixture
def user_map(tmp_path) -> str:
    """The text of the user's gamepad.toml (none: the default map)."""
    return ""


@pytest.fixture
def padwin(qtbot, monkeypatch, tmp_path, user_map):
    """A MainWindow that uses the gamepad (the default map, or ``user_map``), on a free UDP
    port."""
    from gcs.app import GcsOptions, MainWindow
    from rovlink.links import UdpTransport

    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))  # no user map from the home folder
    if user_map:
        (tmp_path / "rov").mkdir()
        (tmp_path / "rov" / "gamepad.toml").write_text(user_map)
    listener = UdpTransport("127.0.0.1", 0, listen=True)
    w = MainWindow(GcsOptions(gamepad=True), transports=[listener])
    w.port = listener.local_address[1]
    qtbot.addWidget(w)
    w.show()
    pad = w.pilot_input.pad
    assert pad is not None and pad.error is None, pad and pad.error
    yield w
    w.shutdown()


@pytest.fixture
def pad(padwin):
    """A virtual pad, plugged in; unplugged at the end of the test whatever happened."""
    p = VirtualPad()
    yield p
    p.unplug()


def manual(vehicle, since: int = 0) -> list:
    return vehicle.of_type("MANUAL_CONTROL")[since:]


def test_sticks_drive_manual_control_at_25_hz(padwin, pad, make_vehicle, wait_for, qtbot,
                                              monkeypatch):
    vehicle = make_vehicle(padwin.port)
    ticks: list[float] = []  #: the station's clock at each fast tick's PilotInput.drive(now)
    sent_s: list[float] = []  #: the clock of the tick that sent each MANUAL_CONTROL
    drive, send = padwin.pilot_input.drive, padwin.link.manual_control

    def drive_spy(now, *args):
        ticks.append(now)
        drive(now, *args)

    def send_spy(sysid, *fields, buttons=0):
        sent_s.append(ticks[-1])
        send(sysid, *fields, buttons=buttons)

    monkeypatch.setattr(padwin.pilot_input, "drive", drive_spy)
    monkeypatch.setattr(padwin.link, "manual_control", send_spy)
    wait_for(lambda: padwin.pilot_input.target == 1 and padwin.pilot_input.pad.connected)
    pad.stick("righty", -1.0)  # right stick fully forward: surge
    pad.stick("lefty", 1.0)  # left stick fully back: down
    pad.stick("righttrigger", 1.0)  # nose up
    wait_for(lambda: manual(vehicle) and manual(vehicle)[-1].x == 1000)
    m = manual(vehicle)[-1]
    # full stick is full scale: the pilot's gain is the vehicle's; heave down is z below 500
    assert (m.x, m.y, m.z, m.r, m.s, m.buttons) == (1000, 0, 0, 0, 1000, 0)
    assert m.target == 1 and m.enabled_extensions & 0x01
    # Sticks held still: the same message goes on at the steady 25 Hz.  How often the timer
    # ticks, a busy machine decides; what the sender does at each tick is checked here, on the
    # station's clock (gcs/gamepad.py's ManualControlSender keeps the phase, and
    # tests/gcs/test_gamepad_map.py checks its 25 Hz on a clock of its own).
    n0, k0 = len(manual(vehicle)), len(sent_s)
    wait_for(lambda: len(sent_s) > k0 + 25 and len(manual(vehicle)) > n0 + 20)
    steady = sent_s[k0:]
    period_s = 1 / 25
    # Never faster: each steady send is due 1/25 s after the last one's due time (the phase
    # is kept), so n of them span at least n - 2 periods whatever the timer's lateness.
    span_s = steady[-1] - steady[0]
    assert span_s >= (len(steady) - 2) / 25 - 1e-3, f"{len(steady)} sends in {span_s:.2f} s"
    # Never slower than the ticks allow: a send is due at most one period after the last one,
    # so no tick that late went by without sending.
    last, sent = steady[0], set(steady)
    for t in (t for t in ticks if steady[0] <= t <= steady[-1]):
        if t in sent:
            last = t
        else:
            assert t - last <= period_s + 1e-3, \
                f"a tick {1e3 * (t - last):.0f} ms after the last send sent nothing"
    assert all(m.x == 1000 for m in manual(vehicle, n0)), "the held stick, every time"


def test_dead_zone_holds_a_slightly_off_centre_stick_at_neutral(padwin, pad, make_vehicle,
                                                                  wait_for):
    vehicle = make_vehicle(padwin.port)
    wait_for(lambda: padwin.pilot_input.target == 1 and padwin.pilot_input.pad.connected)
    pad.stick("leftx", 0.08)  # inside the 10 % dead zone
    pad.stick("rightx", 0.3)
    wait_for(lambda: manual(vehicle) and manual(vehicle)[-1].y != 0)
    m = manual(vehicle)[-1]
    assert m.r == 0 and m.y == round(1000 * (0.3 - 0.1) / 0.9)


def click(pad, wait_for, button, done):
    """Press ``button`` until ``done()`` (what the press does) shows the station saw it: a
    press let go between two polls of the pad would go unseen."""
    pad.press(button)
    wait_for(done)
    pad.release(button)


def test_buttons_go_to_the_vehicle_as_manual_control_bits(padwin, pad, make_vehicle, wait_for):
    vehicle = make_vehicle(padwin.port)
    wait_for(lambda: padwin.pilot_input.target == 1 and padwin.pilot_input.pad.connected)
    for button, bit in (("start", 6), ("guide", 5), ("dpright", 14), ("a", 0)):
        n0 = len(manual(vehicle))
        click(pad, wait_for, button,
              lambda n0=n0, bit=bit: any(m.buttons == 1 << bit for m in manual(vehicle, n0)))
        wait_for(lambda: manual(vehicle)[-1].buttons == 0)  # and let go
        assert all(m.buttons in (0, 1 << bit) and m.buttons2 == 0 for m in manual(vehicle, n0))
    pad.press("x")  # held: every message says so, as QGroundControl's do
    wait_for(lambda: len([m for m in manual(vehicle) if m.buttons == 1 << 2]) >= 5)
    pad.release("x")
    wait_for(lambda: manual(vehicle)[-1].buttons == 0)
    assert not vehicle.of_type("COMMAND_LONG"), "the station acted on a vehicle's button"


@pytest.mark.parametrize("user_map", ['[buttons]\na = "emergency"\n'])
def test_a_button_the_map_gives_the_station_acts_there_and_is_not_sent(padwin, pad, make_vehicle,
                                                                       wait_for):
    vehicle = make_vehicle(padwin.port)
    wait_for(lambda: padwin.pilot_input.target == 1 and padwin.pilot_input.pad.connected)
    click(pad, wait_for, "a", lambda: [m for m in vehicle.of_type("COMMAND_LONG")
                                       if m.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH])
    click(pad, wait_for, "b", lambda: any(m.buttons == 1 << 1 for m in manual(vehicle)))
    assert not any(m.buttons & 1 for m in manual(vehicle)), "the station's button was sent"


def test_the_real_vehicle_arms_and_steps_its_gain_from_the_pad(padwin, pad, lockstep_vehicle,
                                                               wait_for):
    v = lockstep_vehicle(padwin.port)
    wait_for(lambda: padwin.pilot_input.target == 1 and padwin.pilot_input.pad.connected, 5000)
    wait_for(lambda: v.ls.ap.frame is not None and v.ls.ap.frame.healthy, 10000)
    click(pad, lambda done: wait_for(done, 5000), "start", lambda: v.ls.ap.armed)
    wait_for(lambda: "gain 50 %" in padwin.pad_label.text(), 5000)  # the vehicle's PilotGain
    click(pad, lambda done: wait_for(done, 5000), "dpup",
          lambda: "gain 75 %" in padwin.pad_label.text())
    assert v.ls.ap.buttons.gain == 0.75
    assert "#Gain is 75%" in padwin.tab(1).log.plain_text()


def test_unplug_sends_neutral_and_warns_then_hot_plug_drives_again(padwin, pad, make_vehicle,
                                                                   wait_for, qtbot, monkeypatch):
    vehicle = make_vehicle(padwin.port)
    # Every MANUAL_CONTROL the station sends, with whether it knew the pad was gone: what it
    # sent before it noticed may still be on its way to the vehicle when it notices.
    sent: list[tuple[bool, tuple]] = []
    send = padwin.link.manual_control

    def spy(sysid, *fields, buttons=0):
        sent.append((padwin.pilot_input.pad_lost, (*fields, buttons)))
        send(sysid, *fields, buttons=buttons)

    monkeypatch.setattr(padwin.link, "manual_control", spy)
    wait_for(lambda: padwin.pilot_input.target == 1 and padwin.pilot_input.pad.connected)
    box = padwin.pilot_input.source_box
    box.setCurrentIndex(box.findData("none"))  # "pad only"
    pad.stick("righty", -1.0)
    pad.stick("leftx", 1.0)
    pad.press("x")
    wait_for(lambda: manual(vehicle) and manual(vehicle)[-1].x == 1000)
    pad.unplug()  # with both sticks held over, and a button
    wait_for(lambda: sum(lost for lost, _ in sent) > 3)
    after = [fields for lost, fields in sent if lost]
    assert all(f == (0, 0, 500, 0, 0, 0) for f in after), \
        f"never a stuck stick, never a held button: {after}"
    wait_for(lambda: len(manual(vehicle)) >= len(sent) - 1)  # and they got there
    last = manual(vehicle)[-1]
    assert (last.x, last.y, last.z, last.r, last.s, last.buttons) == (0, 0, 500, 0, 0, 0)
    wait_for(lambda: any(a.key == "gamepad" for a in padwin.banner.showing()))
    assert "GAMEPAD UNPLUGGED" in padwin.banner.label.text()
    assert "unplugged" in padwin.tab(1).log.plain_text()

    again = VirtualPad()  # plugged back in, with a stick already pushed and a button held
    try:
        again.stick("rightx", 1.0)
        again.press("start")
        wait_for(lambda: padwin.pilot_input.pad.connected)
        n = len(manual(vehicle))
        wait_for(lambda: len(manual(vehicle)) > n + 3)  # what the plugged pad made got there
        last = manual(vehicle)[-1]
        assert (last.y, last.buttons) == (0, 0), "what is held while plugging in is ignored"
        again.stick("rightx", 0.0)  # centred once, and let go ...
        again.release("start")
        wait_for(lambda: padwin.pilot_input.pad.at_rest_seen)
        again.stick("rightx", 1.0)  # ... then it drives
        wait_for(lambda: manual(vehicle)[-1].y == 1000)
        assert not padwin.pilot_input.pad_lost
    finally:
        again.unplug()


def test_a_connected_pad_wins_over_the_keyboard_which_takes_over_at_unplug(padwin, pad,
                                                                          make_vehicle,
                                                                          wait_for, qtbot):
    from PySide6 import QtCore, QtWidgets

    vehicle = make_vehicle(padwin.port)
    wait_for(lambda: padwin.pilot_input.target == 1 and padwin.pilot_input.pad.connected)
    padwin.pilot_input.source_box.setCurrentIndex(padwin.pilot_input.source_box.findData("keyboard"))
    padwin.activateWindow()
    wait_for(lambda: QtWidgets.QApplication.activeWindow() is padwin)
    wait_for(lambda: padwin.pilot_input.pilot_label.text().startswith("pilot input: gamepad"))
    assert padwin.pilot_input.source() == "pad"
    pad.stick("rightx", 1.0)
    wait_for(lambda: manual(vehicle) and manual(vehicle)[-1].y == 1000)
    qtbot.keyPress(padwin, QtCore.Qt.Key.Key_W)  # the pad drives: the keys do not
    assert not padwin.pilot_input.keyboard.pilot.held
    qtbot.keyRelease(padwin, QtCore.Qt.Key.Key_W)
    assert manual(vehicle)[-1].x == 0
    pad.unplug()
    wait_for(lambda: padwin.pilot_input.source() == "keyboard")
    wait_for(lambda: padwin.pilot_input.pilot_label.text().startswith("pilot input: keyboard"))
    wait_for(lambda: (manual(vehicle)[-1].x, manual(vehicle)[-1].y) == (0, 0))  # not stuck
    qtbot.keyPress(padwin, QtCore.Qt.Key.Key_W)
    wait_for(lambda: manual(vehicle)[-1].x == 500)
    qtbot.keyRelease(padwin, QtCore.Qt.Key.Key_W)
    assert not padwin.pilot_input.pad_lost
    assert "gamepad" not in {a.key for a in padwin.banner.showing()}, \
        "the keyboard took over: nothing is lost"
