"""Joystick buttons in the whole vehicle, told as stories (ArduPilot autotest style): a ground
station sends MANUAL_CONTROL with buttons as QGroundControl does for an Xbox pad, and the
vehicle does what its BTNn_FUNCTION parameters say."""

from __future__ import annotations

import pytest
from rovtest.autotest import AutoTest

from rovlink.protocol import mavlink

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
B, X, Y, BACK, START, RSTICK, DPUP, DPRIGHT = 1, 2, 3, 4, 6, 8, 11, 14


def named(t: AutoTest, name: str) -> float | None:
    """The value of the newest NAMED_VALUE_FLOAT ``name`` the GCS received, or None."""
    return next((m.value for m in reversed(t.received)
                 if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == name), None)


def surge_thrust(t: AutoTest) -> float:
    """The stern motor's thrust at the board, relative: it goes with the voltage squared, and
    the code with the voltage."""
    return (t.sim.board.out.codes[0] - 127) ** 2


def full_ahead(t: AutoTest, seconds: float) -> None:
    for _ in range(round(seconds * 25)):  # a ground station's 25 Hz, full stick ahead
        t.manual(x=1000)
        for _ in range(4):
            t.step()


@pytest.fixture
def vehicle() -> AutoTest:
    t = AutoTest(seed=11)
    t.run(2.0)  # the estimator aligns
    return t


def test_the_pad_arms_holds_depth_steps_the_gain_and_lights_a_lamp(vehicle):
    t = vehicle
    t.press(START)
    t.wait(lambda: t.ap.armed, 0.1, "armed by the start button")
    assert any(text == "armed by joystick" for _, text in t.statustexts)
    t.press(X)
    t.wait(lambda: t.ap.refi.mode == mavlink.ROV_MODE_ALT_HOLD, 0.1, "ALT_HOLD by the x button")
    assert any(text.startswith("mode ALT_HOLD") and text.endswith("by joystick")
               for _, text in t.statustexts)
    t.wait(lambda: named(t, "PilotGain") == 0.5, 1.1, "PilotGain 0.5 reported")

    full_ahead(t, 0.5)
    half = surge_thrust(t)
    t.press(DPUP)
    t.wait(lambda: any(text == "#Gain is 75%" for _, text in t.statustexts), 0.1,
           "the gain announced", seen=lambda: t.statustexts[-3:])
    t.wait(lambda: named(t, "PilotGain") == 0.75, 0.1, "PilotGain 0.75 reported at once")
    full_ahead(t, 0.5)
    three_quarters = surge_thrust(t)
    assert three_quarters / half == pytest.approx(1.5, rel=0.05), (half, three_quarters)

    assert t.sim.board.out.lamps == 0
    t.press(DPRIGHT)
    t.wait(lambda: t.sim.board.out.lamps == 0b01, 0.1, "lamp 1 on at the board")
    t.wait(lambda: named(t, "Lights1") == 1.0, 0.1, "Lights1 reported on (ArduSub's 1 = 100 %)")
    assert named(t, "Lights2") == 0.0


def test_a_button_held_through_a_dropout_does_not_press_again(vehicle):
    t = vehicle
    t.press(START)
    assert t.ap.armed
    t.run(1.5)  # the station falls silent (longer than FS_PILOT_TIMEOUT) ...
    t.manual(buttons=1 << BACK)  # ... and comes back with disarm held
    t.step()
    t.manual(buttons=1 << BACK)
    t.step()
    assert t.ap.armed, "a stale 'pressed' bitmask disarmed the vehicle"
    t.press(BACK)
    assert not t.ap.armed


def test_buttons_are_remapped_by_parameter_and_bad_functions_are_refused(vehicle):
    t = vehicle
    assert t.set_param("BTN3_FUNCTION", 7) == 7  # what MAVProxy's `param set` sends
    t.press(Y)
    assert t.ap.refi.mode == mavlink.ROV_MODE_ALT_HOLD
    refused = t.ap.counters.commands_refused
    assert t.set_param("BTN3_FUNCTION", 22) == 7  # mount_tilt_up: not ours, the old value holds
    assert any(text.startswith("refused: BTN3_FUNCTION=22: mount_tilt_up")
               for _, text in t.statustexts)
    assert t.ap.counters.commands_refused == refused + 1
    assert t.set_param("BTN20_FUNCTION", 3) == 3  # arm, on bit 4 of buttons2
    t.press(20)
    assert t.ap.armed


def test_input_hold_keeps_the_vehicle_going_until_disarmed(vehicle):
    t = vehicle
    t.press(START)
    for _ in range(5):
        t.manual(x=800)
        t.step()
    t.press(RSTICK, x=800)
    assert any(text == "#Input Hold Set" for _, text in t.statustexts)
    for _ in range(20):
        t.manual()  # sticks centred: the hold drives
        t.step()
    assert t.ap.out.codes[0] > 140 and named(t, "InputHold") == 1.0
    assert t.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0) == ACCEPTED
    assert t.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    t.manual()
    t.step()
    t.step()
    assert t.ap.out.codes[0] == 127, "an input hold outlived the disarm"
