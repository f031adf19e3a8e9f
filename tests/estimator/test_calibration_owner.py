"""Level and surface calibrations give their owner a result; the registry is the owner's.

The estimator never writes into the parameter registry: a completed calibration's value is
used at once (an override on top of the registry) and offered once by ``take_calibration``;
the owner sets it through the registry, after which the filter goes on exactly as before.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from est_helpers import perfect_sample

from estimator import AttitudeDepthEKF, CalibrationResult, EkfConfig
from estimator.convert import CountsConverter
from rovcore.params import ParamRegistry


def flat(e) -> list[float]:
    """An estimate's numbers as one list of floats."""
    out = []
    for v in e:
        out.extend(v if isinstance(v, tuple) else (v,))
    return out


def run(ekf, data, frames, owner=None, at=None):
    """Step ``frames`` of recorded counts; ``owner(k, ekf)`` after each, ``at[k](ekf)`` before.

    Returns the estimates as an (n, m) float array.
    """
    t, acc, gyr = data["t"].tolist(), data["acc"].tolist(), data["gyr"].tolist()
    mag, prs = data["mag"].tolist(), data["prs"].tolist()
    rows = []
    for k in frames:
        if at and k in at:
            at[k](ekf)
        ekf.step_counts(t[k], acc[k], gyr[k], mag[k], prs[k])
        rows.append(flat(ekf.estimate()))
        if owner is not None:
            owner(k, ekf)
    return np.array(rows)


def start_both(ekf):
    """The calibrations the autopilot commands at rest: surface (the CG 1 m deep) and level."""
    ekf.calibrate_surface(100, cg_depth_m=1.0)
    ekf.calibrate_level(200)


class Owner:
    """Takes every result after each frame; applies it ``delay`` frames later (None: never)."""

    def __init__(self, params: ParamRegistry, delay: int | None = 0) -> None:
        self.params, self.delay = params, delay
        self.taken: list[CalibrationResult] = []
        self.due: list[tuple[int, CalibrationResult]] = []

    def __call__(self, k: int, ekf) -> None:
        while (r := ekf.take_calibration()) is not None:
            self.taken.append(r)
            if self.delay is not None:
                self.due.append((k + self.delay, r))
        for item in [d for d in self.due if d[0] <= k]:
            self.due.remove(item)
            for name, value in item[1].values.items():
                self.params.set(name, value)  # what PARAM_SET does


def test_a_calibration_leaves_the_registry_alone_and_gives_its_result_once(static_data):
    params = ParamRegistry()
    ekf = AttitudeDepthEKF(params)
    owner = Owner(params, delay=None)
    run(ekf, static_data, range(400), owner, at={10: start_both})
    assert not ekf.calibrating
    assert params.version == 0 and params.values == ParamRegistry().values
    assert [r.kind for r in owner.taken] == ["surface", "level"]  # in the order they ended
    surface, level = owner.taken
    assert surface.accepted and level.accepted and not surface.refused
    assert surface.values["EKF_P_ATM"] == pytest.approx(101325.0, abs=300.0)
    assert abs(level.values["EKF_ACC_BY"]) < 0.1  # the SITL run has no accelerometer bias
    # ... and the filter uses them already.
    assert ekf.cfg.p_atm == ekf.health.p_atm_pa == surface.values["EKF_P_ATM"]
    assert ekf.convert.acc_b[1] == level.values["EKF_ACC_BY"]
    assert ekf.health.p_atm_calibrated and ekf.health.level_calibrated
    assert ekf.take_calibration() is None


def test_a_value_out_of_range_gives_a_refused_result_and_keeps_the_old_one(static_data):
    params = ParamRegistry()
    ekf = AttitudeDepthEKF(params)
    # Said to be 5 m above the surface at 1 m deep: a p_atm of ~160 kPa, beyond EKF_P_ATM's range.
    ekf.calibrate_surface(100, cg_depth_m=-5.0)
    run(ekf, static_data, range(200))
    result = ekf.take_calibration()
    assert result.kind == "surface" and not result.accepted and result.values == {}
    assert result.refused.startswith("surface calibration refused: EKF_P_ATM=")
    assert "out of range [80000, 110000] Pa" in result.refused
    assert ekf.health.last_reset_reason == result.refused
    assert ekf.cfg.p_atm == 101325.0 and not ekf.health.p_atm_calibrated
    assert params.version == 0 and ekf.take_calibration() is None


def test_a_level_beyond_the_bias_range_is_refused():
    """A y reading of 2.5 m/s² at rest would need EKF_ACC_BY = 2.5, beyond its ±2."""
    params = ParamRegistry()
    ekf = AttitudeDepthEKF(params)
    ekf.calibrate_level(50)
    acc, gyro, mag, press = perfect_sample((0.0, 0.0, 0.0), 1.0)
    acc = (acc[0], acc[1] + 2.5, acc[2])
    for k in range(60):
        ekf.step(k * 0.01, acc, gyro, mag, press)
    result = ekf.take_calibration()
    assert result == CalibrationResult(
        "level", {}, "level calibration refused: EKF_ACC_BY=2.5 out of range [-2, 2] m/s^2")
    assert ekf.health.last_reset_reason == result.refused
    assert ekf.convert.acc_b == (0.0, 0.0, 0.0) and not ekf.health.level_calibrated


def test_applying_a_result_changes_nothing_the_filter_computes(static_data):
    """The owner applying the results at once, 25 frames later, or not taking them at all:
    the same numbers to the last bit, before and after a later registry change; and once
    applied, the filter's configuration is the registry's own."""
    frames = range(len(static_data["t"]))
    runs = {}
    for name, delay in (("at once", 0), ("later", 25), ("not taken", None)):
        params = ParamRegistry()
        ekf = AttitudeDepthEKF(params)
        owner = Owner(params, delay) if delay is not None else None
        later = {10: start_both, 1200: lambda e: e.params.set("EKF_CHI_ACC", 20.0)}
        runs[name] = (run(ekf, static_data, frames, owner, at=later), ekf, params)
    ref, ekf_ref, params_ref = runs["not taken"]
    assert params_ref.version == 1  # only the EKF_CHI_ACC change
    for name in ("at once", "later"):
        out, ekf, params = runs[name]
        assert params["EKF_P_ATM"] == ekf_ref.cfg.p_atm != 101325.0
        assert params["EKF_ACC_BY"] == ekf_ref.convert.acc_b[1] != 0.0
        assert params.version == 3
        np.testing.assert_array_equal(out.view(np.int64), ref.view(np.int64), err_msg=name)
        assert ekf.cfg == EkfConfig.from_params(params, ekf.g)
        assert ekf.convert == CountsConverter.from_params(params, ekf.g)
    # Exactly what a registry holding the values gives, though that one never held them.
    _, ekf_applied, params_applied = runs["at once"]
    assert dataclasses.replace(ekf_ref.cfg, version=3) == ekf_applied.cfg
    assert dataclasses.replace(ekf_ref.convert, version=3) == ekf_applied.convert


def test_a_result_taken_and_not_applied_is_lost_at_the_next_registry_change(static_data):
    params = ParamRegistry()
    ekf = AttitudeDepthEKF(params)
    ekf.calibrate_surface(100, cg_depth_m=1.0)
    run(ekf, static_data, range(150))
    result = ekf.take_calibration()
    assert ekf.cfg.p_atm == result.values["EKF_P_ATM"] != 101325.0
    params.set("EKF_CHI_MAG", 20.0)  # something else changes; EKF_P_ATM was not set
    run(ekf, static_data, range(150, 151))
    assert ekf.cfg.p_atm == ekf.health.p_atm_pa == 101325.0


def test_a_result_not_yet_taken_stays_in_use_across_registry_changes(static_data):
    params = ParamRegistry()
    ekf = AttitudeDepthEKF(params)
    ekf.calibrate_surface(100, cg_depth_m=1.0)
    run(ekf, static_data, range(150))
    p_atm = ekf.cfg.p_atm
    params.set("EKF_CHI_MAG", 20.0)
    run(ekf, static_data, range(150, 151))
    assert ekf.cfg.p_atm == p_atm != 101325.0 and ekf.cfg.chi_mag == 20.0
    assert ekf.take_calibration().values == {"EKF_P_ATM": p_atm}


def test_the_start_up_surface_calibration_takes_the_same_path(static_data):
    params = ParamRegistry()
    params.set("EKF_PATM_N", 50)
    ekf = AttitudeDepthEKF(params)
    assert ekf.calibrating
    run(ekf, static_data, range(100))
    result = ekf.take_calibration()
    # 1 m of water over the CG, read as air pressure: beyond EKF_P_ATM's range, refused.
    assert result.kind == "surface" and not result.accepted
    assert params["EKF_P_ATM"] == 101325.0 and params.version == 1
    assert math.isfinite(ekf.depth_m)
