"""The estimator's parameters: declared once, well formed, and what the filter reads."""

import math

import pytest

from estimator.config import EkfConfig
from estimator.convert import CountsConverter
from rovcore.params import NAME_MAX, ParamRegistry, load_definitions


def test_every_estimator_parameter_is_complete_and_short():
    defs = [d for d in load_definitions() if d.group == "estimator"]
    assert len(defs) > 40
    for d in defs:
        assert d.name.startswith("EKF_") and len(d.name) <= NAME_MAX, d.name
        assert d.min <= d.default <= d.max and d.description, d.name


def test_the_config_reads_every_estimator_parameter():
    """No parameter declared and then ignored (a sign of a typo somewhere)."""
    reg = ParamRegistry()
    used = set()

    class Spy(dict):
        def __getitem__(self, name):
            used.add(name)
            return reg[name]

        @property
        def version(self):
            return reg.version

    EkfConfig.from_params(Spy(), 9.81)
    CountsConverter.from_params(Spy(), 9.81)
    declared = {n for n in reg if n.startswith("EKF_")}
    assert declared <= used, f"never read: {sorted(declared - used)}"
    # Every board count becomes SI in the converter, the battery and leak channels included.
    assert {"ADC_VREF", "BATT_DIVIDER", "LEAK_V_WET", "IMU_ACC_LSB_G", "MAG_LSB_UT"} <= used


def test_the_filter_never_writes_into_the_registry(static_data):
    """Not even the calibrations: their values go to the owner (test_calibration_owner.py)."""
    from est_helpers import run_ekf

    from estimator import AttitudeDepthEKF

    reg = ParamRegistry()
    reg.set("EKF_PATM_N", 20)
    ekf = AttitudeDepthEKF(reg)
    ekf.calibrate_level(50)
    before = dict(reg.values), reg.version
    run_ekf(static_data, ekf=ekf)
    assert ekf.health.level_calibrated and ekf.take_calibration() is not None
    assert (dict(reg.values), reg.version) == before


def test_the_gates_are_refused_outside_their_range():
    reg = ParamRegistry()
    with pytest.raises(ValueError):
        reg.set("EKF_EPS_A", -1.0)
    with pytest.raises(ValueError):
        reg.set("EKF_EPS_M", math.nan)
    assert reg["EKF_EPS_A"] == 0.5  # the old value stays
