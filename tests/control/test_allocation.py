"""Allocation: the round trip, and what saturation keeps."""

import math

import numpy as np
import pytest

from control.allocation import (
    Allocator,
    MotorDirections,
    reversed_code,
    volts_of_fraction,
    volts_to_codes,
)
from rovcore import model
from rovcore.params import ParamError
from rovcore.vehicle import Vehicle

VEH = Vehicle.load()
ALLOC = Allocator(VEH)


def test_round_trip_within_limits():
    rng = np.random.default_rng(0)
    for _ in range(200):
        tau = rng.uniform(-1, 1, 5) * [20, 20, 20, 5, 5]
        volts = ALLOC.volts(tau, 24.0)
        assert np.allclose(ALLOC.tau(volts), tau, atol=1e-9)
        assert not ALLOC.saturated


def test_codes_match_the_models_conversion_outside_the_dead_band():
    volts = np.linspace(-30, 30, 601)
    model_codes = model.volts_to_code(VEH, volts, 24.0)
    in_band = np.abs(model_codes - VEH.code_stop) <= VEH.deadband_codes
    assert 0 < in_band.sum() < len(volts) // 10
    got = np.array(volts_to_codes(VEH, volts, 24.0))
    assert got[~in_band].tolist() == model_codes[~in_band].tolist()
    # A code the motor does not turn at is sent as the stop itself (no hum within the band).
    assert set(got[in_band].tolist()) == {VEH.code_stop}
    assert volts_to_codes(VEH, [math.nan, math.inf, -math.inf], 24.0) == [127, 255, 0]


def test_saturation_keeps_depth_and_pitch_before_surge():
    # Ask for far more surge, yaw and heave than there is, and some pitch.
    tau = np.array([500.0, 0.0, 80.0, 10.0, 300.0])
    volts = np.array(ALLOC.volts(tau, 24.0))
    got = ALLOC.tau(volts)
    assert ALLOC.saturated
    assert got[2] == pytest.approx(80.0) and got[3] == pytest.approx(10.0)  # heave and pitch kept
    assert np.all(np.abs(volts) <= 24.0 + 1e-9)
    assert 0 < got[4] < 300.0 and 0 < got[0] < 500.0  # yaw and surge get what is left


def test_an_impossible_top_level_keeps_its_direction():
    tau = np.array([0.0, 0.0, 400.0, 200.0, 0.0])  # heave and pitch beyond the verticals
    got = ALLOC.tau(ALLOC.volts(tau, 24.0))
    assert got[3] / got[2] == pytest.approx(200.0 / 400.0)
    assert max(abs(v) for v in ALLOC.volts(tau, 24.0)) == pytest.approx(24.0)


def test_non_finite_demand_stops_every_motor():
    assert ALLOC.codes([math.nan, 0, 0, 0, 0], 24.0) == [127] * 5
    assert ALLOC.codes([1.0, 0, 0, 0, 0], math.nan) == [127] * 5


def test_a_reversed_code_gives_the_opposite_voltage():
    """Mirrored about the stop in volts, not in codes (127 codes below the stop, 128 above):
    the voltage is the opposite one to within one code's step, the ends map onto each other,
    and the stop and the dead band stay put."""
    step_v = 24.0 / 127
    for code in range(256):
        back = reversed_code(VEH, code)
        assert abs(model.code_to_volts(VEH, back, deadband=False)
                   + model.code_to_volts(VEH, code, deadband=False)) <= step_v / 2 + 1e-12
    ends = (reversed_code(VEH, 255), reversed_code(VEH, 0), reversed_code(VEH, 127))
    assert ends == (0, 255, 127)
    assert reversed_code(VEH, 160) == 94
    assert all(abs(reversed_code(VEH, c) - 127) <= VEH.deadband_codes for c in range(124, 131))


def test_motor_directions_mirror_only_the_reversed_motors():
    codes = [200, 60, 127, 160, 255]
    as_wired = MotorDirections([1, 1, 1, 1, 1], VEH)
    assert as_wired.wire(codes) == codes and as_wired.signs == (1.0,) * 5
    two = MotorDirections([1, 1, 1, -1, -1], VEH)
    assert two.signs == (1.0, 1.0, 1.0, -1.0, -1.0)
    assert two.wire(codes) == [200, 60, 127, 94, 0]
    assert MotorDirections([1, 1, 1, 1, -1], VEH).wire(codes) == [200, 60, 127, 160, 0]
    with pytest.raises(ValueError, match="4 motor directions for 5 thrusters"):
        MotorDirections([1, 1, 1, -1], VEH)


def test_motor_directions_from_parameters_fail_naming_a_missing_one():
    values = {f"MOT{i}_DIRECTION": 1.0 for i in (1, 2, 4, 5)}
    with pytest.raises(ParamError, match="MotorDirections: no parameter 'MOT3_DIRECTION'"):
        MotorDirections.from_params(values, VEH)
    reversed_third = MotorDirections.from_params({**values, "MOT3_DIRECTION": -1.0}, VEH)
    assert reversed_third.signs == (1.0, 1.0, -1.0, 1.0, 1.0)


def test_a_motor_keeps_its_direction_for_a_small_push_the_other_way():
    from control.allocation import ReversalGuard

    guard, stop, band = ReversalGuard(2), VEH.code_stop, VEH.deadband_codes
    hyst = 5
    small_back = stop - band - hyst  # the largest reverse push that is held at the stop
    seq = [stop + 20, stop, small_back, stop + 10, small_back - 1, small_back, stop + 20]
    got = [guard.apply(VEH, [c, stop], hyst)[0] for c in seq]
    # forward; stop passes; a small reverse is held at the stop; forward again; a reverse
    # beyond the hysteresis goes through and takes the direction, so the small reverse after
    # it goes through too; a large forward push goes through.
    assert got == [stop + 20, stop, stop, stop + 10, small_back - 1, small_back, stop + 20]
    assert guard.apply(VEH, [stop + band + 1, stop], hyst)[0] == stop + band + 1
    guard.reset()  # a fresh start knows no direction: the first push goes either way
    assert guard.apply(VEH, [small_back, stop - 4], hyst) == [small_back, stop - 4]
    assert guard.apply(VEH, [stop + 6, stop + 6], 0) == [stop + 6, stop + 6]  # 0: no hysteresis


def _without(lost=(), reversed_=()):
    """Effectiveness per motor: 0 for a dead one, -1 for one wired backwards."""
    return [0.0 if i in lost else -1.0 if i in reversed_ else 1.0 for i in range(5)]


@pytest.mark.parametrize("lost, given_up", [
    ((3,), (3,)),    # zf dead: one vertical left holds the depth, the pitch is given up
    ((4,), (3,)),    # zr dead: the same
    ((1,), (1,)),    # yf dead: one lateral left holds the yaw, the sway is given up
    ((0,), (0,)),    # the main thruster dead: nothing else pushes forward
    ((3, 4), (2, 3)),  # both verticals: neither heave nor pitch
])
def test_flying_around_a_dead_thruster_serves_what_the_others_can(lost, given_up):
    a = Allocator(Vehicle.load())
    assert a.fly_with(_without(lost)) == given_up
    tau = [5.0, 3.0, 2.0, 2.0, 1.0]  # X, Y, Z, M, N: within what the motors give
    ut = np.array(a.u_tilde(tau, 24.0))
    assert all(ut[i] == 0.0 for i in lost)  # nothing asked of a dead one
    delivered = a.C_u @ ut
    kept = [d for d in range(5) if d not in given_up]
    np.testing.assert_allclose(delivered[kept], np.array(tau)[kept], atol=1e-9)
    a.fly_with()  # all back: the full inverse again
    assert a.heave_limit_N == math.inf
    np.testing.assert_allclose(a.C_u @ np.array(a.u_tilde(tau, 24.0)), tau, atol=1e-9)


@pytest.mark.parametrize("dead", [3, 4])
def test_with_one_vertical_the_heave_is_limited_to_what_tips_the_vehicle_15_degrees(dead):
    veh = Vehicle.load()
    a = Allocator(veh)
    a.fly_with(_without((dead,)))
    ut = np.array(a.u_tilde([0.0, 0.0, 40.0, 0.0, 0.0], 24.0))  # a hard push down
    Z_, M_ = (a.C_u @ ut)[[2, 3]]
    assert a.saturated and Z_ == pytest.approx(a.heave_limit_N)
    # at rest the restoring moment -z_b B sin(theta) balances the moment the heave gives
    theta = math.asin(abs(M_) / (-veh.r_b[2] * veh.B))
    assert math.degrees(theta) == pytest.approx(15.0)
    assert a.heave_limit_N > veh.B - veh.W  # it can still hold the vehicle down


def test_a_weak_thruster_is_driven_harder():
    a = Allocator(Vehicle.load())
    h = [1.0, 1.0, 0.5, 1.0, 1.0]
    assert a.fly_with(h) == ()
    tau = [5.0, 3.0, 20.0, 2.0, 1.0]
    ut = np.array(a.u_tilde(tau, 24.0))
    np.testing.assert_allclose(a.C_u @ (ut * h), tau, atol=1e-9)


def test_a_reversed_thruster_is_driven_the_other_way_and_nothing_is_lost():
    a = Allocator(Vehicle.load())
    assert a.fly_with(_without(reversed_=(2,))) == ()
    tau = [5.0, 3.0, 20.0, 2.0, 1.0]
    ut = np.array(a.u_tilde(tau, 24.0))
    wired = np.array([1.0, 1.0, -1.0, 1.0, 1.0])  # what the backwards motor really gives
    np.testing.assert_allclose(a.C_u @ (ut * wired), tau, atol=1e-9)


def test_a_thrust_fraction_takes_the_square_root_of_the_bus_voltage_and_is_clipped():
    """Thrust goes as u|u|: a quarter of full thrust is half the bus voltage, either way, and
    a fraction past ±1 asks for no more than the bus gives."""
    assert volts_of_fraction(0.25, 24.0) == 12.0 and volts_of_fraction(-0.25, 24.0) == -12.0
    assert volts_of_fraction(3.0, 24.0) == 24.0 and volts_of_fraction(-1.5, 24.0) == -24.0
    assert volts_of_fraction(0.0, 24.0) == 0.0
