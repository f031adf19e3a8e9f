"""Counts to SI: the board's scales from the registry, the calibrations, and the rails."""

import math

import numpy as np
import pytest

from estimator.convert import CountsConverter
from rovcore.params import ParamRegistry


@pytest.fixture
def params():
    return ParamRegistry()


def test_imu_counts_become_si_with_the_sensor_scales(params):
    cv = CountsConverter.from_params(params, g=9.81)
    # Level at rest the MPU-6000 at ±4 g reads -8192 on z: -1 g.
    assert cv.acc((0, 0, -8192)) == pytest.approx((0.0, 0.0, -9.81))
    # 655 counts at 65.5 counts per deg/s.
    assert cv.gyro((655, 0, -655)) == pytest.approx((math.radians(10), 0.0, -math.radians(10)))


def test_magnetometer_has_hard_and_soft_iron_removed(params):
    for name, v in (("EKF_MAG_HX", 4.0), ("EKF_MAG_HY", -3.0), ("EKF_MAG_HZ", 6.0),
                    ("EKF_MAG_SXX", 1.1), ("EKF_MAG_SXY", 0.05)):
        params.set(name, v)
    cv = CountsConverter.from_params(params)
    raw_uT = np.array([20.0, 1.0, 50.0])
    counts = np.round(raw_uT * params["MAG_LSB_UT"]).astype(int)
    soft = np.array([[1.1, 0.05, 0.0], [0.05, 1.0, 0.0], [0.0, 0.0, 1.0]])
    expected = soft @ (counts / params["MAG_LSB_UT"] - np.array([4.0, -3.0, 6.0]))
    assert cv.mag(tuple(counts)) == pytest.approx(tuple(expected))
    # What a compass calibration collects: the same counts in µT, nothing removed.
    assert cv.mag_raw(tuple(counts)) == pytest.approx(tuple(counts / params["MAG_LSB_UT"]))
    assert all(math.isnan(v) for v in cv.mag_raw((100, -4096, 200)))


def test_accelerometer_and_gyro_bias_and_scale_are_applied(params):
    params.set("EKF_ACC_BX", 0.1)
    params.set("EKF_ACC_SX", 1.02)
    params.set("EKF_GYR_BZ", 0.01)
    cv = CountsConverter.from_params(params, g=9.81)
    assert cv.acc((8192, 0, 0))[0] == pytest.approx((9.81 - 0.1) * 1.02)
    assert cv.gyro((0, 0, 0))[2] == pytest.approx(-0.01)


def test_pressure_counts_follow_the_adc_and_the_sensor_curve(params):
    cv = CountsConverter.from_params(params)
    # 0.5 V is 0 Pa and 4.5 V is 250 kPa; 1 count is 5/1023 V.
    counts_at_surface = 101325 / 250000 * 4.0 / 5.0 * 1023 + 0.5 / 5.0 * 1023
    p0, _ = cv.pressure((round(counts_at_surface), 300))
    assert abs(p0 - 101325) < 305.5 / 2 + 1  # within half a count (≈305 Pa)
    assert cv.pa_per_count == pytest.approx(305.5, abs=0.1)


def test_counts_at_the_rails_are_nan_not_numbers(params):
    cv = CountsConverter.from_params(params)
    assert math.isnan(cv.acc((32767, 0, 0))[0]) and not math.isnan(cv.acc((32767, 0, 0))[1])
    assert math.isnan(cv.gyro((0, -32768, 0))[1])
    assert all(math.isnan(v) for v in cv.mag((100, -4096, 200)))  # HMC5883L overflow code
    assert all(math.isnan(v) for v in cv.mag((2047, 0, 0)))  # saturated axis
    assert math.isnan(cv.pressure((0, 500))[0])  # open wire
    assert math.isnan(cv.pressure((500, 1023))[1])  # saturated


def test_battery_counts_become_pack_volts_and_the_bus_is_the_highest(params):
    params.set("ADC_VREF", 4.096)
    params.set("BATT_DIVIDER", 7.5)
    cv = CountsConverter.from_params(params)
    counts = [800, 812, 790, 0, 1023, 805]
    packs = cv.battery(counts)
    # The autopilot's arithmetic, in its order: the numbers must be the same to the bit.
    volts_per_count = params["ADC_VREF"] / 1023.0
    pack_v_per_count = volts_per_count * params["BATT_DIVIDER"]
    assert packs == tuple(c * pack_v_per_count for c in counts)
    assert all(type(v) is float for v in packs)
    assert packs[0] == pytest.approx(800 * 4.096 / 1023 * 7.5)
    assert cv.bus_volts(counts) == max(c * pack_v_per_count for c in counts) == packs[4]
    assert cv.battery([]) == ()
    assert math.isnan(cv.bus_volts([]))


def test_the_leak_channel_is_wet_above_its_voltage(params):
    params.set("LEAK_V_WET", 2.0)
    cv = CountsConverter.from_params(params)  # 5 V reference: 2 V is 409.2 counts
    assert not cv.leak_wet(0) and not cv.leak_wet(409)
    assert cv.leak_wet(410) and cv.leak_wet(1023)
    assert cv.leak_wet(410) is True and cv.leak_wet(409) is False
    for count in range(0, 1024, 7):
        assert cv.leak_wet(count) == (count * (params["ADC_VREF"] / 1023.0)
                                      > params["LEAK_V_WET"])


def test_the_analog_scales_follow_the_registry(params):
    cv = CountsConverter.from_params(params)
    params.set("BATT_DIVIDER", 3.0)
    cv2 = CountsConverter.from_params(params)
    assert cv2.battery([500])[0] == pytest.approx(cv.battery([500])[0] / 2.0)
    assert cv2.version == params.version != cv.version
