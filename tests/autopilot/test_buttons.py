"""The joystick buttons on the vehicle (autopilot/buttons.py), against a stand-in vehicle:
edges, the gap rule, shift, modes and arming, gain steps and their announcements, lamps and
relays, input hold, the named values reported."""

from __future__ import annotations

import pytest

from autopilot.buttons import Buttons, start_gain
from autopilot.modes import ALT_HOLD, MANUAL, MODES, STABILIZE
from autopilot.node import Counters
from control.types import Pilot
from rovcore.params import ParamRegistry
from rovlink.protocol import mavlink

ACCEPTED, DENIED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
A, B, X, Y, BACK, GUIDE, START, LSTICK, RSTICK = range(9)
DPUP, DPDOWN, DPLEFT, DPRIGHT = 11, 12, 13, 14
PERIOD_S = 0.04  # a ground station's 25 Hz
CENTRED = Pilot()


class StandIn:
    """The part of the node the buttons act on, recording what they asked for."""

    def __init__(self, params: ParamRegistry, healthy: bool = True) -> None:
        self.armed, self.relays, self.lamps, self.mode = False, 0b111, 0, MANUAL
        self.healthy = healthy
        self.counters = Counters()
        self.texts: list[str] = []
        self.arm_calls: list[bool] = []
        self.modes_by: list[str] = []
        self.buttons = Buttons(params, self)
        self.t_s = 0.0

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self.texts.append(text)

    def arm(self, on: bool) -> tuple[int, str]:
        self.arm_calls.append(on)
        self.buttons.clear_hold()  # as the node does
        if on and not self.healthy:
            return DENIED, "arming refused: estimator unhealthy"
        self.armed = on
        return ACCEPTED, "armed" if on else "disarmed"

    def set_mode(self, mode: int, reason: str = "") -> str:
        if MODES[mode].holds and not self.healthy:
            return "mode refused: estimator unhealthy"
        self.mode = mode
        self.modes_by.append(reason.removeprefix("by "))
        return ""

    def send(self, *held: int, sticks: Pilot = CENTRED, after_s: float = PERIOD_S) -> Pilot:
        """One MANUAL_CONTROL holding buttons ``held``, ``after_s`` after the one before."""
        self.t_s += after_s
        return self.buttons.manual_control(sticks, sum(1 << b for b in held), self.t_s)

    def click(self, button: int, *held: int) -> None:
        self.send(*held, button)
        self.send(*held)


@pytest.fixture
def params() -> ParamRegistry:
    return ParamRegistry()


@pytest.fixture
def v(params) -> StandIn:
    """A stand-in vehicle that has heard one MANUAL_CONTROL, nothing held."""
    s = StandIn(params)
    s.send(after_s=0.0)
    return s


def test_a_press_acts_once_and_holding_it_repeats_nothing(v):
    v.send(START)
    assert v.armed and v.arm_calls == [True] and v.texts == ["armed by joystick"]
    for _ in range(50):  # two seconds held
        v.send(START)
    v.send()
    v.click(START)  # arm while armed: nothing to do
    assert v.arm_calls == [True]
    v.click(BACK)
    assert not v.armed and v.arm_calls == [True, False] and v.texts[-1] == "disarmed by joystick"


def test_the_first_message_and_one_after_a_gap_act_on_their_axes_not_their_buttons(params):
    v = StandIn(params)
    sticks = Pilot(surge=1.0)
    assert v.send(START, sticks=sticks, after_s=0.0).surge == 0.5  # the first: axes only
    assert not v.armed
    v.send(START)
    assert not v.armed  # still the same press
    v.send()
    v.send(START)
    assert v.armed
    v.send()
    # A dropout longer than FS_PILOT_TIMEOUT; the station comes back with disarm held.
    assert v.send(BACK, sticks=sticks, after_s=1.01).surge == 0.5
    v.send(BACK)
    assert v.armed, "a bitmask held through a dropout pressed again"
    v.send()
    v.send(BACK, after_s=1.0)  # exactly FS_PILOT_TIMEOUT: not a dropout
    assert not v.armed


def test_shift_selects_the_shift_functions_while_held(v):
    v.click(DPRIGHT)
    assert v.lamps == 0b01  # lights1_brighter
    v.send(GUIDE)
    v.click(DPRIGHT, GUIDE)  # shift + d-pad right: lights2_brighter
    assert v.lamps == 0b11
    v.click(DPLEFT, GUIDE)
    assert v.lamps == 0b01  # lights2_dimmer
    v.send()
    v.click(DPLEFT)
    assert v.lamps == 0  # lights1_dimmer
    v.send(GUIDE, DPRIGHT)  # shift in the same message as the press still shifts
    assert v.lamps == 0b10


def test_mode_buttons_ask_for_the_mode_as_the_joystick(v):
    for button, mode in ((X, ALT_HOLD), (Y, STABILIZE), (B, MANUAL)):
        v.click(button)
        assert v.mode == mode
    assert v.modes_by == ["joystick"] * 3


def test_refused_arming_and_modes_are_said_counted_and_change_nothing(params):
    v = StandIn(params, healthy=False)
    v.send(after_s=0.0)
    v.click(START)
    v.click(X)
    assert not v.armed and v.mode == MANUAL and v.counters.commands_refused == 2
    assert v.texts == ["arming refused: estimator unhealthy", "mode refused: estimator unhealthy"]


def test_remapped_buttons_arm_toggle_and_use_buttons2(params, v):
    params.set("BTN0_FUNCTION", 2)  # arm_toggle on a
    params.set("BTN20_FUNCTION", 33)  # lights1_dimmer on bit 4 of buttons2
    v.click(A)
    assert v.armed
    v.click(A)
    assert not v.armed
    v.lamps = 0b11
    v.click(20)
    assert v.lamps == 0b10


def test_gain_steps_within_its_limits_and_is_announced(v):
    assert v.buttons.gain == 0.5
    texts = []
    for button in (DPUP, DPUP, DPUP, DPDOWN, DPDOWN, DPDOWN, DPDOWN):
        v.click(button)
        texts.append(v.texts[-1])
    assert texts == ["#Gain is 75%", "#Gain is 100%", "#Gain is 100%", "#Gain is 75%",
                     "#Gain is 50%", "#Gain is 25%", "#Gain is 25%"]
    assert v.buttons.gain == 0.25


def test_gain_settings_follow_the_parameters(params, v):
    params.set("JS_GAIN_MIN", 0.2)
    params.set("JS_GAIN_STEPS", 3)  # 0.2, 0.6, 1.0
    v.click(DPUP)
    assert v.buttons.gain == pytest.approx(0.9)  # 0.5 is off the grid; ArduSub does not snap
    v.click(DPDOWN)
    v.click(DPDOWN)
    assert v.buttons.gain == pytest.approx(0.2)
    params.set("JS_GAIN_STEPS", 1)  # one setting: a press goes back to the default
    v.click(DPUP)
    assert v.buttons.gain == 0.5 and v.texts[-1] == "#Gain is 50%"
    params.set("JS_GAIN_MAX", 0.4)  # the limits take the gain inside them at once
    v.send()
    assert v.buttons.gain == 0.4 and v.texts[-1] == "#Gain is 40%"


def test_gain_toggle_goes_to_half_then_full(params, v):
    params.set("BTN0_FUNCTION", 41)
    v.click(A)
    assert (v.buttons.gain, v.texts[-1]) == (0.5, "#Gain: 50%")
    v.click(A)
    assert (v.buttons.gain, v.texts[-1]) == (1.0, "#Gain: 100%")


def test_the_gain_at_start_is_ardusubs(params):
    assert start_gain(params) == 0.5
    params.set("JS_GAIN_DEFAULT", 0.1)  # outside [0.25, 1]: the middle of the 4 settings
    assert start_gain(params) == pytest.approx(0.5)
    params.set("JS_GAIN_STEPS", 6)  # 0.25, 0.4, ..., 1.0: the third
    assert start_gain(params) == pytest.approx(0.55)
    params.set("JS_GAIN_STEPS", 1)  # a single setting: the default within the limits
    assert start_gain(params) == 0.25


def test_the_gain_scales_every_axis(v):
    out = v.send(sticks=Pilot(surge=1.0, sway=-1.0, heave=0.5, pitch=0.4, yaw=-0.2))
    assert (out.surge, out.sway, out.heave, out.pitch, out.yaw) == pytest.approx(
        (0.5, -0.5, 0.25, 0.2, -0.1))
    v.click(DPUP)
    v.click(DPUP)
    assert v.send(sticks=Pilot(surge=1.0)).surge == 1.0


def test_relay_buttons_switch_the_motor_relays_and_say_so(params, v):
    params.set("BTN0_FUNCTION", 52)  # relay_1_off
    params.set("BTN1_FUNCTION", 59)  # relay_3_toggle
    params.set("BTN2_FUNCTION", 51)  # relay_1_on
    v.click(A)
    assert v.relays == 0b110 and v.texts[-1] == "relay 1 off by joystick"
    v.click(B)
    assert v.relays == 0b010 and v.texts[-1] == "relay 3 off by joystick"
    v.click(B)
    v.click(X)
    assert v.relays == 0b111


def test_lights_cycle_toggles_a_lamp(params, v):
    params.set("BTN0_FUNCTION", 34)  # lights2_cycle
    v.click(A)
    assert v.lamps == 0b10
    v.click(A)
    assert v.lamps == 0


def test_input_hold_takes_the_sticks_before_the_press_and_waits_for_them_centred(v):
    v.click(START)
    v.send(sticks=Pilot(surge=0.6, sway=0.04, heave=-0.3, yaw=0.5))
    # The press: the stick moved as it was clicked; the message before is what is held.
    out = v.send(RSTICK, sticks=Pilot(surge=0.9, heave=-0.3, yaw=0.5))
    assert v.texts[-1] == "#Input Hold Set" and v.buttons.hold_engaged
    assert (out.surge, out.sway, out.heave, out.yaw) == pytest.approx((0.3, 0.0, -0.15, 0.25))
    out = v.send(sticks=Pilot(surge=-0.8, heave=0.02))  # not centred: the trims alone
    assert (out.surge, out.heave) == pytest.approx((0.3, -0.15))
    out = v.send(sticks=Pilot(surge=0.04, sway=-0.04, heave=0.09))  # centred: still the trims
    assert (out.surge, out.sway, out.heave) == pytest.approx((0.3, 0.0, -0.15))
    out = v.send(sticks=Pilot(surge=0.2, heave=0.1))  # now the sticks add to the trims
    assert (out.surge, out.heave) == pytest.approx((0.4, -0.1))
    v.send()
    out = v.send(RSTICK, sticks=Pilot(surge=0.5))  # pressed with the sticks centred: ends it
    assert v.texts[-1] == "#Input Hold Disabled" and not v.buttons.hold_engaged
    assert out.surge == 0.25


def test_input_hold_ends_with_arming_requests_and_dropouts_and_needs_armed(v):
    v.click(RSTICK)
    assert v.texts[-1] == "input hold refused: disarmed" and v.counters.commands_refused == 1
    v.click(START)
    v.send(sticks=Pilot(surge=0.6))
    v.click(RSTICK)
    assert v.buttons.hold_engaged
    v.arm(True)  # a GCS's arm command, though armed
    assert not v.buttons.hold_engaged and v.send().surge == 0.0
    v.send(sticks=Pilot(surge=0.6))
    v.click(RSTICK)
    out = v.send(after_s=1.5)  # a dropout: the hold ends, and it is said
    assert not v.buttons.hold_engaged and out.surge == 0.0
    assert v.texts[-1] == "#Input Hold Disabled"


def test_the_named_values_go_once_a_second_and_at_once_on_a_change(v):
    b = v.buttons
    assert dict(b.reports(10.0)) == {"PilotGain": 0.5, "Lights1": 0.0, "Lights2": 0.0,
                                     "InputHold": 0.0}
    assert b.reports(10.5) == []
    v.click(DPRIGHT)
    assert b.reports(10.6) == [("Lights1", 1.0)]
    v.click(DPUP)
    assert b.reports(10.7) == [("PilotGain", 0.75)]
    assert len(b.reports(11.0)) == 4


def test_a_function_that_slipped_past_the_registry_is_refused_and_does_nothing(params, v):
    params.values["BTN0_FUNCTION"] = 22.0  # mount_tilt_up, set around the checks
    v.click(A)
    assert v.texts == ["button 0: mount_tilt_up is not available"]
    assert v.counters.commands_refused == 1 and (v.armed, v.lamps, v.relays) == (False, 0, 0b111)
