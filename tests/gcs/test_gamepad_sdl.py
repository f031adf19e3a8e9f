"""Driving through SDL's virtual joystick (pygame's own SDL; no uinput, no real pad): sticks to
MANUAL_CONTROL at 25 Hz, buttons to commands, unplug to neutral with a warning, hot-plug."""

from __future__ import annotations

import pytest

from gcs.virtualpad import VirtualPad
from rovlink.protocol import mavlink


@pytest.fixture
def padwin(qtbot, monkeypatch, tmp_path):
    """A MainWindow that uses the gamepad (with the default map), on a free UDP port."""
    from gcs.app import GcsOptions, MainWindow
    from rovlink.links import UdpTransport

    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))  # no user map from the home folder
    listener = UdpTransport("127.0.0.1", 0, listen=True)
    w = MainWindow(GcsOptions(gamepad=True), transports=[listener])
    w.port = listener.local_address[1]
    qtbot.addWidget(w)
    w.show()
    assert w.pad is not None and w.pad.error is None, w.pad and w.pad.error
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


def test_sticks_drive_manual_control_at_25_hz(padwin, pad, make_vehicle, wait_for, qtbot):
    vehicle = make_vehicle(padwin.port)
    wait_for(lambda: padwin.pad_target == 1 and padwin.pad.connected)
    pad.stick("righty", -1.0)  # right stick fully forward: surge
    pad.stick("lefty", 1.0)  # left stick fully back: down
    pad.stick("righttrigger", 1.0)  # nose up
    wait_for(lambda: manual(vehicle) and manual(vehicle)[-1].x == 500)
    m = manual(vehicle)[-1]
    # gain 50 %: full stick is 500 of 1000; heave down is z below 500
    assert (m.x, m.y, m.z, m.r, m.s) == (500, 0, 250, 0, 500)
    assert m.target == 1 and m.enabled_extensions & 0x01
    n0 = len(manual(vehicle))
    qtbot.wait(1000)  # sticks held still for one second: the steady rate
    rate = len(manual(vehicle)) - n0
    assert 21 <= rate <= 29, f"{rate} MANUAL_CONTROL in 1 s, expected 25"


def test_dead_zone_holds_a_slightly_off_centre_stick_at_neutral(padwin, pad, make_vehicle,
                                                                  wait_for):
    vehicle = make_vehicle(padwin.port)
    wait_for(lambda: padwin.pad_target == 1 and padwin.pad.connected)
    pad.stick("leftx", 0.08)  # inside the 10 % dead zone
    pad.stick("rightx", 0.3)
    wait_for(lambda: manual(vehicle) and manual(vehicle)[-1].y != 0)
    m = manual(vehicle)[-1]
    assert m.r == 0 and m.y == round(1000 * 0.5 * (0.3 - 0.1) / 0.9)


def test_buttons_arm_change_mode_gain_lamps_and_emergency(padwin, pad, make_vehicle, wait_for):
    vehicle = make_vehicle(padwin.port)
    wait_for(lambda: padwin.pad_target == 1 and padwin.pad.connected)

    def click(button):
        pad.press(button)
        wait_for(lambda: button in padwin.pad._held)
        pad.release(button)
        wait_for(lambda: button not in padwin.pad._held)

    def cmds(command):
        return [m for m in vehicle.of_type("COMMAND_LONG") if m.command == command]

    click("start")
    wait_for(lambda: cmds(mavlink.MAV_CMD_COMPONENT_ARM_DISARM))
    assert cmds(mavlink.MAV_CMD_COMPONENT_ARM_DISARM)[-1].param1 == 1.0
    click("y")
    wait_for(lambda: cmds(mavlink.MAV_CMD_DO_SET_MODE))
    assert cmds(mavlink.MAV_CMD_DO_SET_MODE)[-1].param2 == mavlink.ROV_MODE_STABILIZE
    click("dpright")
    wait_for(lambda: len(cmds(mavlink.MAV_CMD_DO_SET_RELAY)) == 2)
    assert {(m.param1, m.param2) for m in cmds(mavlink.MAV_CMD_DO_SET_RELAY)} == {(3, 1), (4, 1)}
    click("dpup")
    assert padwin.pad.gain == 0.75
    pad.stick("righty", -1.0)
    wait_for(lambda: manual(vehicle) and manual(vehicle)[-1].x == 750)
    click("guide")
    wait_for(lambda: cmds(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    click("back")
    wait_for(lambda: cmds(mavlink.MAV_CMD_COMPONENT_ARM_DISARM)[-1].param1 == 0.0)


def test_unplug_sends_neutral_and_warns_then_hot_plug_drives_again(padwin, pad, make_vehicle,
                                                                   wait_for, qtbot):
    vehicle = make_vehicle(padwin.port)
    wait_for(lambda: padwin.pad_target == 1 and padwin.pad.connected)
    pad.stick("righty", -1.0)
    pad.stick("leftx", 1.0)
    wait_for(lambda: manual(vehicle) and manual(vehicle)[-1].x == 500)
    pad.unplug()  # with both sticks held over
    wait_for(lambda: padwin.pad_lost)
    n0 = len(manual(vehicle))
    wait_for(lambda: len(manual(vehicle)) > n0 + 3)
    after = manual(vehicle, n0)
    assert all((m.x, m.y, m.z, m.r, m.s) == (0, 0, 500, 0, 0) for m in after), \
        "never a stuck stick"
    wait_for(lambda: any(a.key == "gamepad" for a in padwin.banner.showing()))
    assert "GAMEPAD UNPLUGGED" in padwin.banner.label.text()
    assert "unplugged" in padwin.tab(1).log.plain_text()

    again = VirtualPad()  # plugged back in, with a stick already pushed
    try:
        again.stick("rightx", 1.0)
        wait_for(lambda: padwin.pad.connected)
        qtbot.wait(200)
        assert manual(vehicle)[-1].y == 0, "a stick held while plugging in is ignored"
        again.stick("rightx", 0.0)  # centred once ...
        wait_for(lambda: padwin.pad.at_rest_seen)
        again.stick("rightx", 1.0)  # ... then it drives
        wait_for(lambda: manual(vehicle)[-1].y == 500)
        assert not padwin.pad_lost
    finally:
        again.unplug()
