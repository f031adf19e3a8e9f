"""Driving without a gamepad: the keyboard and the on-screen sticks send the MANUAL_CONTROL a pad
would (captured on the vehicle's endpoint), text fields keep their keys, no key stays held
across a focus change, the window always says what the pilot's input is, and no pilot input
is a plain state, not an alarm.  Without a pad the station drives with the keyboard unless
the pilot chose otherwise ("pad, else keyboard" is the default)."""

from __future__ import annotations

import pytest
from PySide6 import QtCore, QtWidgets

from gcs.alarms import PILOT_LOST_ALARM
from gcs.keyboard import GAIN_DOWN_BIT, GAIN_UP_BIT
from gcs.pilot_input import NO_PILOT_INPUT
from rovlink.protocol import mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

Key = QtCore.Qt.Key
NEUTRAL = (0, 0, 500, 0, 0, 0)


def manual(vehicle, since: int = 0) -> list:
    return vehicle.of_type("MANUAL_CONTROL")[since:]


def last_fields(vehicle) -> tuple | None:
    """(x, y, z, r, s, buttons) of the newest MANUAL_CONTROL the vehicle received."""
    m = vehicle.last("MANUAL_CONTROL")
    return None if m is None else (m.x, m.y, m.z, m.r, m.s, m.buttons)


def drive_with(window, source: str) -> None:
    box = window.pilot_input.source_box
    box.setCurrentIndex(box.findData(source))


def next_messages(vehicle, wait_for, n: int = 3) -> list:
    """The next ``n`` MANUAL_CONTROL to arrive (the station sends at 25 Hz)."""
    n0 = len(manual(vehicle))
    wait_for(lambda: len(manual(vehicle)) >= n0 + n)
    return manual(vehicle, n0)


@pytest.fixture
def keyed(window, vehicle, qtbot, wait_for):
    """The window driving vehicle 1 with the keyboard, active (it has the keys)."""
    window.activateWindow()
    wait_for(lambda: QtWidgets.QApplication.activeWindow() is window)
    wait_for(lambda: window.pilot_input.target == 1)
    drive_with(window, "keyboard")
    wait_for(lambda: last_fields(vehicle) == NEUTRAL)
    return window


# ---- keyboard ---------------------------------------------------------------------------------

KEYS = [  # key, field index in (x, y, z, r, s), value sent while held (half stick)
    (Key.Key_W, 0, 500), (Key.Key_S, 0, -500),  # surge forward / back
    (Key.Key_E, 1, 500), (Key.Key_Q, 1, -500),  # sway starboard / port
    (Key.Key_R, 2, 750), (Key.Key_F, 2, 250),  # heave up / down (z 500 neutral)
    (Key.Key_D, 3, 500), (Key.Key_A, 3, -500),  # yaw starboard / port
    (Key.Key_T, 4, 500), (Key.Key_G, 4, -500),  # pitch nose up / down
]


def test_each_key_drives_its_axis_with_its_sign_and_lets_go(keyed, vehicle, qtbot, wait_for):
    for key, index, value in KEYS:
        expected = list(NEUTRAL)
        expected[index] = value
        qtbot.keyPress(keyed, key)
        wait_for(lambda e=tuple(expected): last_fields(vehicle) == e)
        qtbot.keyRelease(keyed, key)
        wait_for(lambda: last_fields(vehicle) == NEUTRAL)
    qtbot.keyPress(keyed, Key.Key_Shift)  # Shift held: full stick
    qtbot.keyPress(keyed, Key.Key_W, QtCore.Qt.KeyboardModifier.ShiftModifier)
    wait_for(lambda: last_fields(vehicle) == (1000, 0, 500, 0, 0, 0))
    qtbot.keyRelease(keyed, Key.Key_Shift)  # back to half, W still held
    wait_for(lambda: last_fields(vehicle) == (500, 0, 500, 0, 0, 0))
    qtbot.keyPress(keyed, Key.Key_S)  # opposite keys cancel
    wait_for(lambda: last_fields(vehicle) == NEUTRAL)
    qtbot.keyRelease(keyed, Key.Key_S)
    qtbot.keyRelease(keyed, Key.Key_W)
    m = vehicle.last("MANUAL_CONTROL")
    assert m.target == 1 and m.enabled_extensions & 0x01  # pitch travels, as from the pad


def test_without_a_pad_the_keyboard_drives_by_default(window, vehicle, wait_for):
    """A new pilot without a pad expects to drive: "pad, else keyboard" is chosen, and the
    station sends neutral sticks to the vehicle on screen until a key is pressed."""
    assert window.pilot_input.source_box.currentData() == "keyboard"
    assert window.pilot_input.source_box.currentText() == "pad, else keyboard"
    wait_for(lambda: window.pilot_input.source() == "keyboard" and window.pilot_input.target == 1)
    wait_for(lambda: last_fields(vehicle) == NEUTRAL)
    assert window.pilot_input.pilot_label.text().startswith("pilot input: keyboard")


def test_keys_do_not_drive_until_the_keyboard_is_chosen(window, vehicle, qtbot, wait_for):
    window.activateWindow()
    wait_for(lambda: window.pilot_input.target == 1)
    drive_with(window, "none")
    assert window.pilot_input.source() == "none"
    qtbot.keyPress(window, Key.Key_W)
    assert not window.pilot_input.keyboard.pilot.held
    qtbot.keyRelease(window, Key.Key_W)
    drive_with(window, "keyboard")
    qtbot.keyPress(window, Key.Key_W)
    assert window.pilot_input.keyboard.pilot.held == {"surge+1"}
    qtbot.keyRelease(window, Key.Key_W)


def test_gain_keys_send_the_vehicles_gain_buttons(keyed, vehicle, qtbot, wait_for):
    for key, bit in ((Key.Key_Plus, GAIN_UP_BIT), (Key.Key_Minus, GAIN_DOWN_BIT),
                     (Key.Key_Equal, GAIN_UP_BIT)):
        n0 = len(manual(vehicle))
        qtbot.keyClick(keyed, key)  # a tap shorter than one message still goes out once
        wait_for(lambda n0=n0, bit=bit: any(m.buttons == bit for m in manual(vehicle, n0)))
        wait_for(lambda: last_fields(vehicle) == NEUTRAL)  # and let go
        assert all(m.buttons in (0, bit) for m in manual(vehicle, n0))
    assert GAIN_UP_BIT == 1 << 11 and GAIN_DOWN_BIT == 1 << 12  # BTN11/12: gain_inc/gain_dec


def test_a_held_key_is_released_when_the_window_loses_focus(keyed, vehicle, qtbot, wait_for):
    qtbot.keyPress(keyed, Key.Key_W)
    wait_for(lambda: last_fields(vehicle)[0] == 500)
    QtWidgets.QApplication.sendEvent(keyed, QtCore.QEvent(QtCore.QEvent.Type.WindowDeactivate))
    wait_for(lambda: last_fields(vehicle) == NEUTRAL)
    assert all(m.x == 0 for m in next_messages(vehicle, wait_for)), "W stuck after focus loss"
    qtbot.keyRelease(keyed, Key.Key_W)  # the late release changes nothing
    qtbot.keyPress(keyed, Key.Key_D)  # the keys still drive afterwards
    wait_for(lambda: last_fields(vehicle)[3] == 500)
    qtbot.keyRelease(keyed, Key.Key_D)
    wait_for(lambda: last_fields(vehicle) == NEUTRAL)


def test_a_held_key_is_released_when_a_text_field_takes_the_focus(keyed, vehicle, qtbot,
                                                                  wait_for):
    depth = keyed.tab(1).controls.dec_form.depth
    qtbot.keyPress(keyed, Key.Key_R)
    wait_for(lambda: last_fields(vehicle)[2] == 750)
    depth.setFocus()
    wait_for(lambda: depth.hasFocus())
    wait_for(lambda: last_fields(vehicle) == NEUTRAL)
    assert all(m.z == 500 for m in next_messages(vehicle, wait_for)), "R stuck in a text field"
    qtbot.keyRelease(depth, Key.Key_R)


def test_typing_in_a_text_field_does_not_drive(keyed, vehicle, qtbot, wait_for):
    tab = keyed.tab(1)
    tab.bottom.setCurrentWidget(tab.params)
    field = tab.params.filter
    field.setFocus()
    wait_for(lambda: field.hasFocus())
    qtbot.keyClicks(field, "DEC_RATE")  # D, E, R, A, T, E: all driving keys elsewhere
    assert field.text() == "DEC_RATE", "the field lost keys to driving"
    qtbot.keyPress(field, Key.Key_W)  # held in the field: still not driving
    assert not keyed.pilot_input.keyboard.pilot.held
    assert all(m[:5] == NEUTRAL[:5] for m in
               [(m.x, m.y, m.z, m.r, m.s) for m in next_messages(vehicle, wait_for)])
    qtbot.keyRelease(field, Key.Key_W)
    depth = tab.controls.dec_form.depth
    depth.setFocus()
    depth.selectAll()
    qtbot.keyClicks(depth, "3")
    assert depth.text().startswith("3")
    qtbot.keyPress(depth, Key.Key_S)
    assert not keyed.pilot_input.keyboard.pilot.held
    qtbot.keyRelease(depth, Key.Key_S)


def test_ctrl_with_a_driving_key_is_a_shortcut_not_driving(keyed, qtbot):
    qtbot.keyPress(keyed, Key.Key_A, QtCore.Qt.KeyboardModifier.ControlModifier)
    assert not keyed.pilot_input.keyboard.pilot.held
    qtbot.keyRelease(keyed, Key.Key_A, QtCore.Qt.KeyboardModifier.ControlModifier)


# ---- on-screen sticks ------------------------------------------------------------------------

def test_dragging_the_sticks_drives_and_they_spring_back(window, vehicle, qtbot, wait_for):
    wait_for(lambda: window.pilot_input.target == 1)
    drive_with(window, "sticks")
    wait_for(lambda: window.pilot_input.sticks_dock.isVisible())
    wait_for(lambda: last_fields(vehicle) == NEUTRAL)
    sticks = window.pilot_input.sticks
    right, left, pitch = sticks.right, sticks.left, sticks.pitch
    left_button = QtCore.Qt.MouseButton.LeftButton
    centre = QtCore.QPoint(right.width() // 2, right.height() // 2)  # rect().center() is 1 px off
    qtbot.mousePress(right, left_button, pos=centre)
    qtbot.mouseMove(right, QtCore.QPoint(centre.x(), 0))  # dragged to the top: forward
    wait_for(lambda: last_fields(vehicle) == (1000, 0, 500, 0, 0, 0))
    qtbot.mouseMove(right, QtCore.QPoint(right.width() - 1, centre.y()))  # right: starboard
    wait_for(lambda: last_fields(vehicle) == (0, 1000, 500, 0, 0, 0))
    qtbot.mouseRelease(right, left_button, pos=QtCore.QPoint(right.width() - 1, centre.y()))
    wait_for(lambda: last_fields(vehicle) == NEUTRAL)  # sprung back
    assert (right.x, right.y) == (0.0, 0.0)

    c = QtCore.QPoint(left.width() // 2, left.height() // 2)
    qtbot.mousePress(left, left_button, pos=QtCore.QPoint(c.x(), left.height() - 1))  # down
    wait_for(lambda: last_fields(vehicle) == (0, 0, 0, 0, 0, 0))
    qtbot.mouseMove(left, QtCore.QPoint(0, c.y()))  # to the left: yaw to port
    wait_for(lambda: last_fields(vehicle) == (0, 0, 500, -1000, 0, 0))
    qtbot.mouseRelease(left, left_button, pos=QtCore.QPoint(0, c.y()))
    wait_for(lambda: last_fields(vehicle) == NEUTRAL)

    qtbot.mousePress(pitch, left_button, pos=QtCore.QPoint(pitch.width() // 2, 0))  # nose up
    wait_for(lambda: last_fields(vehicle) == (0, 0, 500, 0, 1000, 0))
    qtbot.mouseRelease(pitch, left_button, pos=QtCore.QPoint(pitch.width() // 2, 0))
    wait_for(lambda: last_fields(vehicle) == NEUTRAL)

    n0 = len(manual(vehicle))
    qtbot.mouseClick(sticks.gain_up, left_button)
    wait_for(lambda: any(m.buttons == GAIN_UP_BIT for m in manual(vehicle, n0)))
    qtbot.mouseClick(sticks.gain_down, left_button)
    wait_for(lambda: any(m.buttons == GAIN_DOWN_BIT for m in manual(vehicle, n0)))
    wait_for(lambda: last_fields(vehicle) == NEUTRAL)


def test_a_stick_held_when_another_input_is_chosen_is_let_go(window, vehicle, qtbot, wait_for):
    wait_for(lambda: window.pilot_input.target == 1)
    drive_with(window, "sticks")
    right = window.pilot_input.sticks.right
    qtbot.mousePress(right, QtCore.Qt.MouseButton.LeftButton, pos=QtCore.QPoint(
        right.width() // 2, 0))
    wait_for(lambda: last_fields(vehicle) == (1000, 0, 500, 0, 0, 0))
    drive_with(window, "keyboard")  # chosen while the mouse still holds the stick
    wait_for(lambda: last_fields(vehicle) == NEUTRAL)
    assert not window.pilot_input.sticks_dock.isVisible() and (right.x, right.y) == (0.0, 0.0)


# ---- what the window says ---------------------------------------------------------------------

def test_the_source_label_reads_right_and_moves_no_control(window, vehicle, wait_for):
    window.resize(1280, 800)
    wait_for(lambda: window.pilot_input.target == 1)
    c = window.tab(1).controls
    watched = [c.arm_button, c.emergency_button, c.lq_form.send_button,
               *c.mode_buttons.values()]

    def places():
        QtCore.QCoreApplication.processEvents()
        return [(w.mapTo(window, QtCore.QPoint(0, 0)), w.size()) for w in watched]

    label = window.pilot_input.pilot_label
    drive_with(window, "none")
    wait_for(lambda: label.text() == NO_PILOT_INPUT)
    assert label.isVisible()
    width, before = label.width(), places()
    drive_with(window, "keyboard")
    wait_for(lambda: label.text().startswith("pilot input: keyboard"))
    assert label.text().endswith("→ vehicle 1") and label.width() == width
    assert places() == before
    window.tab(1).state.named_values["PilotGain"] = 0.5
    wait_for(lambda: "gain 50 %" in label.text())
    drive_with(window, "none")
    wait_for(lambda: label.text() == NO_PILOT_INPUT)
    assert places() == before and label.width() == width
    drive_with(window, "sticks")  # (their dock takes room from the tab: chosen, not a label)
    wait_for(lambda: label.text().startswith("pilot input: on-screen sticks"))
    assert label.width() == width


def test_no_pilot_input_is_said_plainly_not_an_alarm(window, vehicle, wait_for):
    """Armed with no pad, the vehicle's pilot-input failsafe is its own business (its
    FS_PILOT_INPUT): the station says "no pilot input" and raises no alarm.  With the keyboard
    chosen the station does send, so the same failsafe is an alarm then."""
    tab = window.tab(1)
    wait_for(lambda: window.pilot_input.target == 1)
    drive_with(window, "none")
    vehicle.armed = True
    vehicle.failsafes = mavlink.ROV_FS_PILOT_LOST
    vehicle.status()
    wait_for(lambda: tab.state.failsafes & mavlink.ROV_FS_PILOT_LOST and tab.state.armed)
    label = window.pilot_input.pilot_label
    wait_for(lambda: "a60" in label.styleSheet())  # amber: armed, nothing drives
    assert window.pilot_input.pilot_label.text() == NO_PILOT_INPUT
    assert PILOT_LOST_ALARM not in {a.key for a in window.banner.showing()}
    assert "ALARM" not in tab.log.plain_text() and "CRITICAL" not in tab.log.plain_text()
    drive_with(window, "keyboard")  # now it should have heard this station: that is an alarm
    wait_for(lambda: PILOT_LOST_ALARM in {a.key for a in window.banner.showing()}, 4000)


def test_the_failsafe_from_before_the_station_drove_is_no_alarm(window, vehicle, wait_for,
                                                                monkeypatch):
    """Armed in MANUAL with nothing driving, the vehicle's pilot-input failsafe is on; the
    pilot chooses the keyboard, and for a round trip the vehicle still reports the failsafe it
    had before it heard the station.  That is no alarm (the pilot's tour met it): for
    PILOT_ALARM_GRACE_S after the station starts sending (made long here, so no machine is too
    slow for the test), then the vehicle hears it and the failsafe ends."""
    import gcs.vehicle

    monkeypatch.setattr(gcs.vehicle, "PILOT_ALARM_GRACE_S", 3600.0)
    tab = window.tab(1)
    wait_for(lambda: window.pilot_input.target == 1)
    drive_with(window, "none")
    vehicle.armed, vehicle.failsafes = True, mavlink.ROV_FS_PILOT_LOST
    vehicle.status()
    wait_for(lambda: tab.state.failsafes & mavlink.ROV_FS_PILOT_LOST and tab.state.armed)
    drive_with(window, "keyboard")
    next_messages(vehicle, wait_for)  # the station sends, the vehicle has not answered yet
    received = tab.state.link.received
    wait_for(lambda: tab.state.link.received > received + 100)  # reports of the old failsafe
    assert tab.state.failsafes & mavlink.ROV_FS_PILOT_LOST
    assert PILOT_LOST_ALARM not in {a.key for a in window.banner.showing()}
    vehicle.failsafes = 0  # it heard the station
    vehicle.status()
    wait_for(lambda: not tab.state.failsafes)
    assert "ALARM" not in tab.log.plain_text()


# ---- against the real vehicle --------------------------------------------------------------------

def test_keys_drive_the_real_vehicle_forward_and_step_its_gain(window, lockstep_vehicle, qtbot,
                                                               wait_for):
    """SITL + the autopilot in lockstep: armed in MANUAL with no pad the vehicle's pilot-input
    failsafe starts and the station shows it as no pilot input, not an alarm; with the
    keyboard, W moves the vehicle forward and "+" steps the vehicle's gain (ArduSub's
    gain_inc on button 11)."""
    v = lockstep_vehicle(window.port, start_pos_ned=(0.0, 0.0, 1.0))
    ap = v.ls.ap
    drive_with(window, "none")
    wait_for(lambda: window.tab(1) is not None and window.pilot_input.target == 1, 5000)
    wait_for(lambda: ap.frame is not None and ap.frame.healthy, 5000)
    window.tab(1).controls.arm_button.click()
    wait_for(lambda: ap.armed and ap.refi.mode == mavlink.ROV_MODE_MANUAL, 5000)
    wait_for(lambda: window.tab(1).state.failsafes & mavlink.ROV_FS_PILOT_LOST, 5000)
    assert window.pilot_input.pilot_label.text() == NO_PILOT_INPUT
    assert PILOT_LOST_ALARM not in {a.key for a in window.banner.showing()}

    window.activateWindow()
    wait_for(lambda: QtWidgets.QApplication.activeWindow() is window)
    drive_with(window, "keyboard")
    wait_for(lambda: not window.tab(1).state.failsafes & mavlink.ROV_FS_PILOT_LOST, 5000)
    label = window.pilot_input.pilot_label
    wait_for(lambda: "gain 50 %" in label.text(), 5000)  # the vehicle's PilotGain
    qtbot.keyPress(window, Key.Key_W)
    wait_for(lambda: v.ls.sim.truth().nu[0] > 0.05, 8000)  # surge, m/s: forward
    qtbot.keyRelease(window, Key.Key_W)
    qtbot.keyClick(window, Key.Key_Plus)
    wait_for(lambda: ap.buttons.gain == pytest.approx(0.75), 5000)
    wait_for(lambda: "gain 75 %" in window.pilot_input.pilot_label.text(), 5000)
    assert "#Gain is 75%" in window.tab(1).log.plain_text()
