"""The flight modes as classes, and set_mode as the one way into them."""

from __future__ import annotations

import pytest

from autopilot.lockstep import Lockstep
from autopilot.modes import ALT_HOLD, MANUAL, MODE_LIST, MODES, STABILIZE, SURFACE, Mode
from rovcore.params import ParamRegistry
from rovlink.protocol import MODE_NAMES, mavlink


def _mode_classes(cls=Mode) -> set[type]:
    """Every class of autopilot.modes below ``cls``, listed in MODES or not."""
    return {c for sub in cls.__subclasses__() for c in {sub} | _mode_classes(sub)}


def test_every_mode_of_the_dialect_has_its_class():
    without = [name for number, name in MODE_NAMES.items() if number not in MODES]
    assert not without, f"ROV_CUSTOM_MODE entries with no class in autopilot/modes.py: {without}"


def test_every_mode_class_has_its_entry_in_the_dialect_and_is_listed():
    classes = _mode_classes()
    without = sorted(c.__name__ for c in classes if getattr(c, "number", None) not in MODE_NAMES)
    assert not without, f"mode classes with no ROV_CUSTOM_MODE entry in rov.xml: {without}"
    assert {type(m) for m in MODES.values()} == classes, "a mode class not listed in MODES"
    assert all(number == m.number for number, m in MODES.items())


def test_each_mode_says_which_controller_flies_it():
    p = ParamRegistry()
    p.set("CTL_TYPE", 1)
    assert {m.name: m.controller(p) for m in MODES.values()} == {
        "MANUAL": mavlink.ROV_CONTROLLER_MANUAL, "STABILIZE": mavlink.ROV_CONTROLLER_PID,
        "ALT_HOLD": mavlink.ROV_CONTROLLER_LQ, "SURFACE": mavlink.ROV_CONTROLLER_SURFACE}
    p.set("CTL_TYPE", 0)
    assert MODES[ALT_HOLD].controller(p) == mavlink.ROV_CONTROLLER_PID


@pytest.mark.parametrize("mode", [STABILIZE, ALT_HOLD])
def test_a_holding_mode_refuses_an_unhealthy_estimate_and_says_why(mode):
    assert MODES[mode].refusal(False, "not aligned") == \
        "mode refused: estimator unhealthy: not aligned"
    assert MODES[mode].refusal(True, "") == ""


@pytest.mark.parametrize("mode", [MANUAL, SURFACE])
def test_manual_and_surface_are_entered_whatever_the_estimate(mode):
    assert MODES[mode].refusal(False, "not aligned") == ""


@pytest.fixture
def unhealthy():
    """A lockstep vehicle whose estimate is not trusted: its tilt spread is beyond an
    EST_MAX_TILT_SD of 0.5° while it settles."""
    params = ParamRegistry()
    params.set("EST_MAX_TILT_SD", 0.5)
    loop = Lockstep(params=params, seed=5)
    loop.step()
    assert not loop.ap.frame.healthy
    yield loop
    loop.close()


def test_set_mode_gives_every_caller_the_same_checks_and_only_a_forced_one_passes(unhealthy):
    ap = unhealthy.ap
    assert ap.set_mode(ALT_HOLD, reason="by a test") == \
        "mode refused: estimator unhealthy: tilt uncertain"
    assert ap.refi.mode == MANUAL
    assert ap.set_mode(ALT_HOLD, reason="a failsafe", force=True) == ""
    assert ap.refi.mode == ALT_HOLD and ap.mode_reason == "a failsafe"


def test_a_station_asking_for_a_holding_mode_is_refused_with_the_reason(unhealthy):
    unhealthy.send_command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                           ALT_HOLD)
    unhealthy.step()
    acks = [m for m in unhealthy.received if m.get_type() == "COMMAND_ACK"]
    assert [(a.command, a.result) for a in acks] == [(mavlink.MAV_CMD_DO_SET_MODE,
                                                     mavlink.MAV_RESULT_DENIED)]
    assert (unhealthy.t, "mode refused: estimator unhealthy: tilt uncertain") in \
        unhealthy.statustexts
    assert unhealthy.ap.refi.mode == MANUAL


def test_set_mode_refuses_a_number_that_is_no_mode_with_the_list(unhealthy):
    assert unhealthy.ap.set_mode(7) == "no mode 7: " + MODE_LIST
    assert MODE_LIST == "use STABILIZE ALT_HOLD SURFACE MANUAL"
    assert unhealthy.ap.refi.mode == MANUAL
