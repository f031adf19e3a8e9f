"""The compass's motor interference: fitted from a run, then compensated in the estimator."""

from __future__ import annotations

import numpy as np
import pytest
from est_helpers import VEHICLE, SitlRun, run_ekf

from estimator import CountsConverter
from estimator.calibration import fit_motor_interference
from rovcore.kinematics import R_nb_quat
from rovcore.model import Motors
from rovcore.params import ParamRegistry
from sitl.sensors import SensorConfig

FIELD_NED = np.array(SensorConfig().earth_field_ned)


def efforts(data) -> np.ndarray:
    """Each motor's effort per frame, as the autopilot computes it from its codes."""
    motors = Motors(VEHICLE)
    out = []
    for codes, v in zip(data["codes"].tolist(), data["bus_v"].tolist(), strict=True):
        motors.update(codes, v, 0.01)
        out.append(list(motors.effort))
    return np.array(out)


@pytest.fixture(scope="module")
def thrusting():
    """Hard thrust, turns and heave, so every motor runs at high and low power."""
    run = SitlRun(seed=8, start_pos_ned=(0.0, 0.0, 1.5))
    run.fly(3.0, yaw_deg=0.0, depth_m=1.5)
    run.fly(6.0, thrust_n=40.0, yaw_deg=60.0, depth_m=1.5)
    run.fly(4.0, thrust_n=-20.0, yaw_deg=-30.0, heave_n=40.0)
    run.fly(4.0, thrust_n=10.0, yaw_deg=20.0, heave_n=-40.0)
    run.fly(4.0, thrust_n=0.0, yaw_deg=0.0, depth_m=1.5)
    return run.data()


def test_the_fit_explains_the_motors_and_the_ekf_then_keeps_the_compass(thrusting):
    params = ParamRegistry()
    cv = CountsConverter.from_params(params)
    mag = np.array([cv.mag(c) for c in thrusting["mag"].tolist()])
    # The truth's attitude stands in for a tied-down vehicle.
    expected = np.array([R_nb_quat(q).T @ FIELD_NED for q in thrusting["q"]])
    e = efforts(thrusting)
    fit = fit_motor_interference(mag, e, expected)
    assert fit.fitted.all()
    assert fit.residual_rms_before_uT > 1.0  # the motors did disturb the compass
    assert fit.residual_rms_after_uT < 0.3 * fit.residual_rms_before_uT
    # With the fit in the registry the norm gate stops throwing the compass away.
    plain = run_ekf(thrusting)["ekf"].health.mag.rejected.get("norm", 0)
    for n, row in enumerate(fit.offsets_uT, 1):
        for axis, value in zip("XYZ", row, strict=True):
            params.set(f"EKF_MOT{n}_{axis}", float(value))
    compensated = run_ekf_with_effort(thrusting, params, e)
    assert plain > 300
    assert compensated.health.mag.rejected.get("norm", 0) < 0.2 * plain


def run_ekf_with_effort(data, params, effort):
    from estimator import AttitudeDepthEKF

    ekf = AttitudeDepthEKF(params)
    t, acc, gyr = data["t"].tolist(), data["acc"].tolist(), data["gyr"].tolist()
    mag, prs = data["mag"].tolist(), data["prs"].tolist()
    for k in range(len(t)):
        ekf.step_counts(t[k], acc[k], gyr[k], mag[k], prs[k], None, effort[k].tolist())
    return ekf


def test_the_fit_refuses_data_without_motors():
    with pytest.raises(ValueError, match="no motor ran"):
        fit_motor_interference(np.ones((50, 3)), np.zeros((50, 5)))
