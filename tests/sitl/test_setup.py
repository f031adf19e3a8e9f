"""Setting a vehicle up from a ground station, as stories in lockstep: thruster directions
(MOTn_DIRECTION), the motor test (MAV_CMD_DO_MOTOR_TEST) and the compass calibration
(MAV_CMD_DO_START_MAG_CAL and its MAG_CAL_PROGRESS / MAG_CAL_REPORT).

Every wait is in simulated time with a tolerance and a timeout (``tests/rovtest/autotest.py``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from rovtest.autotest import AutoTest, Timeout

from control.allocation import reversed_code
from rovlink.params import ParamRegistry
from rovlink.protocol import mavlink
from rovlink.vehicle import Vehicle

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
VEHICLE = Vehicle.load()
ZF = VEHICLE.thruster_index("zf")
#: The mode that holds a depth: ALT_HOLD once the modes are renumbered (#14), STABILIZE_LQ
#: before; the story is the same in either.
HOLD = getattr(mavlink, "ROV_MODE_ALT_HOLD", None)
HOLD = HOLD if HOLD is not None else mavlink.ROV_MODE_STABILIZE_LQ


def wired_backwards(index: int) -> Vehicle:
    """The truth model with thruster ``index`` pushing the other way for a positive code (its
    leads or its propeller swapped): what the SITL then simulates."""
    dirs = np.array(VEHICLE.thruster_dir)
    dirs[index] *= -1.0
    return dataclasses.replace(VEHICLE, thruster_dir=dirs, source="zf wired backwards")


# ---- thruster directions ----------------------------------------------------------------------


def test_a_thruster_wired_backwards_holds_depth_once_its_direction_is_reversed():
    """The fore vertical thruster is wired backwards in the simulated vehicle and
    MOT4_DIRECTION = -1 says so: the vehicle dives and holds 2 m, and every ROV_MOTOR_COMMAND
    carries that motor's code mirrored about 127 (what the controller asked, reversed), as
    SERVO_OUTPUT_RAW reports it."""
    params = ParamRegistry()
    params.set("MOT4_DIRECTION", -1)
    t = AutoTest(params, seed=2, truth_vehicle=wired_backwards(ZF))
    t.run(2.0)
    t.arm()
    assert t.set_mode(HOLD) == ACCEPTED
    t.dive_to(2.0, timeout_s=30)
    t.wait_depth(2.0, tol=0.05, hold_s=5, timeout_s=30)
    for _ in range(50):
        sent = list(t.ap.codes_sent)
        t.step()  # the board applies what was sent in the frame before
        assert t.sim.board.out.codes == sent
        asked, sent = t.ap.out.codes, t.ap.codes_sent
        assert sent[ZF] == reversed_code(VEHICLE, asked[ZF]) and sent[:ZF] == asked[:ZF]
        assert sent[ZF] != asked[ZF] or asked[ZF] == 127
    t.wait(lambda: (m := t.last("SERVO_OUTPUT_RAW")) is not None
           and m.time_usec == t.ap.t_us & 0xFFFFFFFF, 1.0, "a SERVO_OUTPUT_RAW of this frame")
    pwm = t.last("SERVO_OUTPUT_RAW").servo4_raw
    assert pwm == round(1500 + 400 * (t.ap.codes_sent[ZF] - 127) / 128)


def test_a_thruster_wired_backwards_without_its_direction_cannot_hold_depth():
    """The same vehicle with MOT4_DIRECTION left at 1: the fore vertical pushes the wrong way,
    the vehicle pitches far over and never reaches 2 m (so the story above can fail)."""
    t = AutoTest(seed=2, truth_vehicle=wired_backwards(ZF))
    t.run(2.0)
    t.arm()
    assert t.set_mode(HOLD) == ACCEPTED
    with pytest.raises(Timeout):
        t.dive_to(2.0, timeout_s=15)
    assert abs(t.truth_euler_deg()[1]) > 20.0
