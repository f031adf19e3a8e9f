"""The decentralized controller: loops, the depth switch, α_r, anti-windup, bad input."""

import math
from dataclasses import replace

import pytest

from control.config import DecConfig, RefLimits
from control.decentralized import DecentralizedController
from control.pid import PID
from control.types import Pilot, References
from rovcore.params import ParamRegistry
from rovcore.state import Estimate
from rovcore.vehicle import Vehicle

VEH = Vehicle.load()
DEFAULTS = DecConfig.from_params(ParamRegistry())


def controller(**changes) -> tuple[DecentralizedController, DecConfig]:
    """A controller on the default gains with ``changes`` (DecConfig's fields)."""
    config = replace(DEFAULTS, **changes)
    return DecentralizedController(config, VEH), config


def test_depth_error_pushes_both_verticals_down_scaled_by_alpha_r():
    c, config = controller(depth_use_rate=False, out_tau_s=0.0)
    out = c.step(Estimate(depth_m=1.0), References(depth=1.2), Pilot(), 0.01)
    f_zf = ((out.codes[3] - 127) / 128) ** 2
    f_zr = ((out.codes[4] - 127) / 128) ** 2
    assert out.codes[3] > 127 and out.codes[4] > 127
    assert f_zr / f_zf == pytest.approx(config.alpha_r, rel=0.05)
    assert f_zf == pytest.approx(config.depth_kp * 0.2, rel=0.05)


def test_the_output_low_pass_reaches_the_unfiltered_output_with_its_time_constant():
    tau_s, dt = 0.1, 0.01
    c, config = controller(depth_use_rate=False, out_tau_s=tau_s)
    est, refs = Estimate(depth_m=1.0), References(depth=1.2)
    fraction = [((c.step(est, refs, Pilot(), dt).codes[3] - 127) / 128) ** 2 / 0.2
                for _ in range(100)]
    k = dt / (tau_s + dt)
    assert fraction[0] == pytest.approx(k, rel=0.1)  # one step: a k-th of the way
    after_tau = 1.0 - (1.0 - k) ** 10  # 10 steps = one time constant: about 63 %
    assert fraction[9] == pytest.approx(after_tau, rel=0.05)
    assert fraction[-1] == pytest.approx(config.depth_kp, rel=0.02)
    c.reset()
    assert ((c.step(est, refs, Pilot(), dt).codes[3] - 127) / 128) ** 2 / 0.2 == pytest.approx(
        k, rel=0.1)  # reset forgets the filter


def test_pitch_and_yaw_rate_loops_have_the_right_signs():
    c, _ = controller()
    up = c.step(Estimate(depth_m=1.0), References(depth=1.0, pitch_rate=0.3), Pilot(), 0.01)
    assert up.codes[3] < 127 < up.codes[4]  # nose up: bow up, stern down
    c.reset()
    right = c.step(Estimate(depth_m=1.0), References(depth=1.0, yaw_rate=0.3), Pilot(), 0.01)
    assert right.codes[1] > 127 > right.codes[2]  # nose to starboard


def test_the_depth_switch_turns_the_loop_off_and_holds_where_released():
    c, _ = controller()
    refs = References(depth=2.0)
    c.step(Estimate(depth_m=2.0), refs, Pilot(), 0.01)
    out = c.step(Estimate(depth_m=1.0), refs, Pilot(heave=-0.5), 0.01)  # operator rises
    assert not c.depth_loop_on
    assert out.codes[3] < 127  # only the operator's up command acts
    c.step(Estimate(depth_m=0.8), refs, Pilot(heave=-0.5), 0.01)  # still rising, at 0.8 m
    c.step(Estimate(depth_m=0.75), refs, Pilot(heave=0.0), 0.01)  # released
    assert c.depth_loop_on and c.depth_hold == pytest.approx(0.8)
    c.step(Estimate(depth_m=0.8), References(depth=3.0), Pilot(), 0.01)  # a new reference wins
    assert c.depth_hold == 3.0


def test_a_new_config_changes_the_gains_at_the_next_step_and_keeps_the_integrals():
    c, config = controller(depth_use_rate=False, out_tau_s=0.0, depth_ki=1.0)
    est, refs = Estimate(depth_m=1.0), References(depth=1.2)
    for _ in range(10):
        c.step(est, refs, Pilot(), 0.01)
    integral = c.depth_integral
    assert integral > 0
    c.configure(replace(config, depth_kp=2 * config.depth_kp, pitch_rate_kp=3.0, i_limit=0.2))
    assert (c.pitch_pid.kp, c.pitch_pid.i_limit, c.yaw_pid.i_limit) == (3.0, 0.2, 0.2)
    assert c.depth_integral == integral
    f_zf = ((c.step(est, refs, Pilot(), 0.01).codes[3] - 127) / 128) ** 2
    assert f_zf == pytest.approx(2 * config.depth_kp * 0.2 + c.depth_integral, rel=0.05)


def test_pid_anti_windup_and_derivative_on_measurement():
    pid = PID(kp=1.0, ki=1.0, kd=0.5, out_limit=1.0, i_limit=0.5)
    for _ in range(1000):
        out = pid.update(10.0, 0.0, 0.01)  # saturated the whole time
    assert out == 1.0 and pid.integral == 0.0  # never integrated while pushing outward
    pid.reset()
    pid.update(0.0, 0.0, 0.01)
    kick = pid.update(1.0, 0.0, 0.01)  # a reference step
    assert kick == pytest.approx(1.0)  # P alone: no derivative kick from the reference step
    pid = PID(kp=0.0, kd=1.0, out_limit=100.0, d_filter_s=0.0)
    pid.update(0.0, 0.0, 0.01)
    assert pid.update(0.0, 0.1, 0.01) == pytest.approx(-10.0)  # -kd * dy/dt


def test_operator_translation_is_added():
    c, _ = controller()
    out = c.step(Estimate(depth_m=1.0), References(depth=1.0), Pilot(surge=0.5, sway=0.3), 0.01)
    assert out.codes[0] > 127 and out.codes[1] > 127 and out.codes[2] > 127


def test_bad_estimates_and_sticks():
    c, _ = controller()
    assert c.step(Estimate(pitch_rad=math.inf), References(), Pilot(), 0.01).codes == [127] * 5
    out = c.step(Estimate(depth_m=1.0), References(depth=1.0), Pilot(surge=math.nan, sway=7.0),
                 0.01)
    assert out.codes[0] == 127 and out.codes[1] == 255  # NaN → 0, 7 → full


def test_references_are_clamped_and_reported():
    refs, notes = References(depth=-3.0, pitch=math.radians(80), yaw=4.0, u=9.0,
                             pitch_rate=math.nan).clamped(RefLimits.from_params(ParamRegistry()))
    assert refs.depth == 0.0 and refs.pitch == pytest.approx(math.radians(45))
    assert refs.yaw == pytest.approx(4.0 - 2 * math.pi) and refs.u == 1.5
    assert refs.pitch_rate is None
    assert len(notes) == 4 and any("depth" in n for n in notes)
