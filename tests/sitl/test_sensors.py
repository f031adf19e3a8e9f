"""Sensor models: statistics, scales and quantization, as the board reports them."""

import math

import numpy as np
import pytest

from rovcore.params import ParamRegistry
from sitl.faults import Faults
from sitl.sensors import G, SensorConfig, Sensors

PARAMS = ParamRegistry()
LEVEL = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


def sample_imu(n: int, config=None, seed=1, f=(0.0, 0.0, -G), omega=(0.0, 0.0, 0.0),
               amps=(0.0,) * 5, faults=None):
    s = Sensors(PARAMS, config or SensorConfig(), np.random.default_rng(seed))
    faults = faults or Faults()
    out = [s.imu(f, omega, LEVEL, amps, 0.01, faults) for _ in range(n)]
    acc = np.array([o[0] for o in out], float) / PARAMS["IMU_ACC_LSB_G"] * G
    gyro = np.radians(np.array([o[1] for o in out], float) / PARAMS["IMU_GYR_LSB_DPS"])
    mag = np.array([o[2] for o in out], float) / PARAMS["MAG_LSB_UT"]
    return acc, gyro, mag, s


def test_accelerometer_reads_minus_g_level_at_rest_with_the_stated_noise():
    config = SensorConfig(acc_bias=0.0, gyro_bias=0.0, gyro_bias_walk=0.0)
    acc, gyro, _, _ = sample_imu(4000, config)
    assert acc.mean(axis=0) == pytest.approx([0, 0, -G], abs=0.003)
    assert acc.std(axis=0) == pytest.approx([config.acc_noise] * 3, rel=0.08)
    assert gyro.std(axis=0) == pytest.approx([config.gyro_noise] * 3, rel=0.08)
    assert abs(gyro.mean()) < 1e-4


def test_gyro_bias_is_constant_plus_a_random_walk():
    config = SensorConfig(gyro_noise=0.0, gyro_bias=math.radians(0.5), gyro_bias_walk=2e-4)
    _, gyro, _, s = sample_imu(6000, config)
    assert np.abs(gyro[:100].mean(axis=0)).max() > 1e-3  # a turn-on bias of order 0.5 deg/s
    drift = gyro[-500:].mean(axis=0) - gyro[:500].mean(axis=0)
    # 60 s of walk at 2e-4 rad/s/sqrt(s): about 1.5e-3 rad/s, and certainly not zero.
    assert 1e-5 < np.abs(drift).max() < 8e-3


def test_counts_are_quantized_at_the_configured_range():
    config = SensorConfig(acc_noise=0, gyro_noise=0, acc_bias=0, gyro_bias=0, gyro_bias_walk=0,
                          mag_noise=0, hard_iron=(0, 0, 0))
    s = Sensors(PARAMS, config, np.random.default_rng(0))
    acc, gyro, mag, temp = s.imu((0.0, 0.0, -G), (math.radians(10), 0.0, 0.0), LEVEL,
                                 [0.0] * 5, 0.01, Faults())
    assert acc == [0, 0, -8192]
    assert gyro == [655, 0, 0]  # 10 deg/s * 65.5 LSB/(deg/s)
    assert mag == [round(v * 10.9) for v in config.earth_field_ned]
    assert temp == 2500


def test_magnetometer_sees_earths_field_turned_with_the_vehicle_and_motor_currents():
    config = SensorConfig(mag_noise=0.0, hard_iron=(0.0, 0.0, 0.0))
    s = Sensors(PARAMS, config, np.random.default_rng(0))
    # Heading east: the body x axis points east, so north appears on body -y.
    R_east = (0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    _, _, mag, _ = s.imu((0, 0, -G), (0, 0, 0), R_east, [0.0] * 5, 0.01, Faults())
    bn, be, bd = config.earth_field_ned
    assert np.array(mag) / 10.9 == pytest.approx([be, -bn, bd], abs=0.1)
    _, _, loaded, _ = s.imu((0, 0, -G), (0, 0, 0), R_east, [15.0] * 5, 0.01, Faults())
    disturbance = np.linalg.norm((np.array(loaded) - mag) / 10.9)
    assert disturbance > 3.0  # µT at 15 A a motor (docs/vehicle.md, "Magnetometer")


def test_pressure_counts_follow_depth_lever_arm_and_dynamic_pressure():
    s = Sensors(PARAMS, SensorConfig(pressure_noise_v=0.0), np.random.default_rng(0))
    faults = Faults()
    surface, _, _ = s.analog(0.0, LEVEL, 0.0, [24.0] * 6, faults)
    deep, _, _ = s.analog(2.0, LEVEL, 0.0, [24.0] * 6, faults)
    pa_per_count = 250e3 / 4.0 * 5.0 / 1023  # ≈ 305 Pa (docs/vehicle.md, "6. Electronics")
    assert pa_per_count == pytest.approx(305.5, abs=0.5)
    expected = 998 * G * 2.0 / pa_per_count
    assert deep[0] - surface[0] == pytest.approx(expected, abs=1.0)
    # Nose down 10 deg: the bow port (x = 0.85 m) goes deeper, the aft port (x = -0.45) shallower.
    th = math.radians(-10)
    R = (math.cos(th), 0, math.sin(th), 0, 1, 0, -math.sin(th), 0, math.cos(th))
    assert s.pressure_pa(2.0, R, 0.0, 1) - s.pressure_pa(2.0, LEVEL, 0.0, 1) == pytest.approx(
        998 * G * 0.85 * math.sin(-th) + 998 * G * 0.06 * (math.cos(th) - 1), rel=1e-6)
    # 1 m depth at 2 m/s: the dynamic part is about 20 % of the static (docs/vehicle.md,
    # "Pressure sensors").
    dyn = s.pressure_pa(1.0, LEVEL, 2.0, 0) - s.pressure_pa(1.0, LEVEL, 0.0, 0)
    assert dyn / (998 * G * 1.0) == pytest.approx(0.2, abs=0.01)


def test_analog_noise_and_adc_quantization():
    s = Sensors(PARAMS, SensorConfig(), np.random.default_rng(3))
    p = np.array([s.analog(1.0, LEVEL, 0.0, [24.0] * 6, Faults())[0][0] for _ in range(3000)])
    assert np.all(p == np.round(p)) and len(set(p.tolist())) >= 2  # integer counts, some noise
    sigma_counts = SensorConfig().pressure_noise_v / 5.0 * 1023
    assert p.std() == pytest.approx(math.sqrt(sigma_counts**2 + 1 / 12), rel=0.15)
