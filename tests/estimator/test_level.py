"""Level calibration: the accelerometer's y bias, which nothing in flight can tell from roll."""

from __future__ import annotations

import math

import numpy as np
import pytest
from est_helpers import SitlRun, run_ekf

from estimator import AttitudeDepthEKF
from rovcore.params import ParamRegistry

BIAS_Y = 0.15  # m/s², 3 σ of the SITL's turn-on bias: a 0.88° roll if taken for tilt


@pytest.fixture(scope="module")
def biased_rest():
    """6 s at rest, level, heading 0 (where roll maps into heading), with a y bias."""
    run = SitlRun(seed=4, start_pos_ned=(0.0, 0.0, 1.0))
    run.sim.sensors.acc_bias = [0.0, BIAS_Y, 0.0]
    return run.fly(6.0, yaw_deg=0.0, depth_m=1.0).data()


def _late_roll_error_deg(out, data) -> float:
    """Mean roll error of the last second, deg."""
    return float(np.mean(out["err_deg"][-100:, 0]))


def test_uncalibrated_the_bias_is_taken_for_roll(biased_rest):
    out = run_ekf(biased_rest)
    # f_y = g sin(roll) + b_y: a bias of +b reads as a roll of -b/g.
    assert _late_roll_error_deg(out, biased_rest) == pytest.approx(
        -math.degrees(BIAS_Y / 9.81), abs=0.15)


def test_level_calibration_learns_the_bias_and_levels_roll(biased_rest):
    params = ParamRegistry()
    ekf = AttitudeDepthEKF(params)
    ekf.calibrate_level(200)
    assert ekf.calibrating
    out = run_ekf(biased_rest, params=params, ekf=ekf)
    assert not ekf.calibrating and ekf.health.level_calibrated
    result = ekf.take_calibration()
    assert result.kind == "level" and result.accepted and list(result.values) == ["EKF_ACC_BY"]
    assert result.values["EKF_ACC_BY"] == pytest.approx(BIAS_Y, abs=0.02)
    # In use at once; the x bias is left alone (pitch is the pressure ports' business).
    assert ekf.convert.acc_b == (0.0, result.values["EKF_ACC_BY"], 0.0)
    assert params["EKF_ACC_BY"] == 0.0 and params.version == 0  # the owner's to set
    assert abs(_late_roll_error_deg(out, biased_rest)) < 0.15


def test_level_calibration_refuses_nonsense():
    with pytest.raises(ValueError):
        AttitudeDepthEKF().calibrate_level(0)
