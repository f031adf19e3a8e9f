"""Fitting the magnetometer's hard iron, on exact samples and on a SITL turning manoeuvre."""

import math

import numpy as np
import pytest
from est_helpers import FIELD_NED, SitlRun

from estimator.calibration import fit_hard_iron
from rovcore.kinematics import R_nb_euler
from sitl.sensors import SensorConfig


def rotated_fields(hard, rolls=(0.0,), pitches=(-20.0, 0.0, 20.0), yaws=range(0, 360, 15)):
    b = np.array(FIELD_NED)
    return np.array([R_nb_euler(*np.radians((r, p, y))).T @ b + hard
                     for r in rolls for p in pitches for y in yaws])


def test_exact_samples_give_the_offset_back():
    hard = np.array([4.0, -3.0, 6.0])
    fit = fit_hard_iron(rotated_fields(hard), field_uT=float(np.linalg.norm(FIELD_NED)))
    assert fit.hard_iron_uT == pytest.approx(hard, abs=1e-6)
    assert fit.residual_rms_uT < 1e-6
    free = fit_hard_iron(rotated_fields(hard, rolls=(-30.0, 0.0, 30.0)))
    assert free.hard_iron_uT == pytest.approx(hard, abs=1e-6)
    assert free.radius_uT == pytest.approx(np.linalg.norm(FIELD_NED), abs=1e-6)


def test_too_few_or_degenerate_samples_are_refused():
    with pytest.raises(ValueError, match="at least 10"):
        fit_hard_iron(np.full((5, 3), 1.0))
    with pytest.raises(ValueError, match="directions"):
        fit_hard_iron(np.tile([1.0, 2.0, 3.0], (50, 1)))


def test_sitl_turning_manoeuvre_recovers_the_simulated_hard_iron():
    """Turn in 30° steps at three pitch angles; fit the samples taken while the vehicle is
    still (|ω| < 2°/s by the gyro: turning, the lateral thrusters' currents disturb the field).
    The fit finds the SITL's (4, -3, 6) µT."""
    run = SitlRun(seed=41, start_pos_ned=(0.0, 0.0, 1.5), sensors=SensorConfig())
    for pitch in (0.0, 20.0, -20.0):
        for yaw in range(0, 360, 30):
            run.fly(1.5, yaw_deg=yaw, depth_m=1.5, pitch_deg=pitch)
    data = run.data()
    still = np.linalg.norm(data["gyr"] / 65.5, axis=1) < 2.0
    assert still.sum() > 500
    fit = fit_hard_iron(data["mag"][still] / 10.9, field_uT=math.hypot(*FIELD_NED))
    assert fit.hard_iron_uT == pytest.approx(SensorConfig().hard_iron, abs=0.3)
    assert fit.residual_rms_uT < 0.5
