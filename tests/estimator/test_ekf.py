"""The filter on SITL data: static accuracy, convergence, heading at and through 180°."""

import math

import numpy as np
import pytest
from est_helpers import SitlRun, perfect_sample, run_ekf, wrap_deg

from estimator import AttitudeDepthEKF
from rovcore.kinematics import quat_from_euler
from rovcore.params import ParamRegistry
from sitl.sensors import SensorConfig


def rms(x, axis=0):
    return np.sqrt(np.nanmean(np.square(x), axis=axis))


def yawed(q, deg):
    """q turned by ``deg`` about NED down."""
    from rovcore.kinematics import quat_mul

    return quat_mul(quat_from_euler(0.0, 0.0, math.radians(deg)), np.asarray(q))


def test_static_accuracy(static_data):
    r = run_ekf(static_data)
    settled = slice(500, None)  # after 5 s
    roll, pitch, yaw = rms(r["err_deg"][settled])
    assert roll < 0.1 and pitch < 0.1, f"tilt RMS {roll:.3f}/{pitch:.3f} deg, expected < 0.1"
    assert yaw < 0.5, f"yaw RMS {yaw:.2f} deg, expected < 0.5"
    assert rms(r["depth_err"][settled]) < 0.01
    e = r["ekf"].estimate()
    bias_err = np.degrees(np.subtract(e.gyro_bias_rad_s, static_data["gyro_bias"]))
    assert np.all(np.abs(bias_err[:2]) < 0.05), f"x/y gyro bias off by {bias_err} deg/s"
    assert abs(bias_err[2]) < 0.15, f"z gyro bias off by {bias_err[2]:.3f} deg/s"
    # The rate outputs are the gyro less the bias: at rest, zero within the noise.
    assert max(abs(e.p_rad_s), abs(e.q_rad_s), abs(e.r_rad_s)) < math.radians(0.3)
    # The reported uncertainties are in the right range.
    assert 0.01 < math.degrees(e.roll_sd_rad) < 1.0 and e.depth_sd_m < 0.02


def test_aligns_from_the_first_frame(static_data):
    """No q0: tilt from gravity and heading from the field of the very first sample."""
    r = run_ekf({k: v[:1] for k, v in static_data.items()})
    assert np.all(np.abs(r["err_deg"][0]) < [1.0, 1.0, 3.0])


@pytest.mark.parametrize("p0_yaw", [None, math.pi])
def test_converges_from_a_90_degree_yaw_error_within_3_s(static_data, p0_yaw):
    """With the default P0 the χ² gate holds the magnetometer off and the yaw reset after
    EKF_YAW_RST_S (2 s) takes its heading; with a wide P0 the first updates do it."""
    params = ParamRegistry()
    if p0_yaw is not None:
        params.set("EKF_P0_YAW", p0_yaw)
    q0 = yawed(static_data["q"][0], 90.0)
    r = run_ekf(static_data, params, q0=q0)
    assert abs(r["err_deg"][0, 2]) > 85.0  # it did start 90° off
    after = r["err_deg"][300:, 2]  # from t = 3 s on
    assert np.all(np.abs(after) < 2.0), f"yaw error {np.abs(after).max():.1f} deg after 3 s"
    assert np.all(np.abs(r["err_deg"][:, :2]) < 0.5)  # roll and pitch never disturbed
    if p0_yaw is None:
        assert r["ekf"].health.yaw_resets == 1


def test_heading_south_is_not_confused_with_north():
    """The original design's east = 0 pseudo-measurement is met at 0° and at 180°; atan2 is not."""
    run = SitlRun(seed=3, start_pos_ned=(0.0, 0.0, 1.0), start_euler=(0.0, 0.0, math.pi),
                  sensors=SensorConfig(acc_bias=0.0))
    data = run.fly(5.0, yaw_deg=180.0, depth_m=1.0).data()
    r = run_ekf(data)
    assert np.all(np.abs(r["err_deg"][:, 2]) < 2.0)
    assert np.all(np.abs(np.abs(r["euler_deg"][:, 2]) - 180.0) < 2.0)


def test_recovers_from_a_180_degree_yaw_error(static_data):
    q0 = yawed(static_data["q"][0], 180.0)
    r = run_ekf(static_data, q0=q0)
    assert abs(r["err_deg"][0, 2]) > 175.0
    assert np.all(np.abs(r["err_deg"][300:, 2]) < 2.0)


def test_turning_through_plus_minus_180_degrees(cruise_data):
    """Yaw 150° → -150° at 1.5 m/s: the estimate wraps with the truth, no jump in error."""
    r = run_ekf(cruise_data)
    yaw_true = cruise_data["euler_deg"][:, 2]
    assert yaw_true.max() > 175 and yaw_true.min() < -175  # the turn did cross ±180°
    err = r["err_deg"][100:]
    assert np.abs(err[:, 2]).max() < 4.0 and rms(err[:, 2]) < 2.5
    assert np.abs(err[:, :2]).max() < 2.0 and np.all(rms(err[:, :2]) < 0.8)


def test_synthetic_wrap_is_continuous():
    """Noise-free samples turning from 170° to -170° through south: error stays tiny."""
    ekf = AttitudeDepthEKF()
    t = 0.0
    for k in range(401):
        yaw = 170.0 + 20.0 * k / 400  # 170 → 190 = -170
        acc, gyro, mag, press = perfect_sample((0.0, 0.0, yaw), depth_m=1.0)
        gyro = (0.0, 0.0, math.radians(20.0 / 4.0))  # 20° in 4 s
        ekf.step(t, acc, gyro, mag, press)
        t += 0.01
        err = wrap_deg(math.degrees(ekf.estimate().yaw_rad) - yaw)
        assert abs(err) < 0.5, f"at yaw {yaw:.1f}: error {err:.2f} deg"


def test_a_parameter_change_takes_effect_at_the_next_frame(static_data):
    """The registry's version is checked every frame: a new declination turns the yaw."""
    params = ParamRegistry()
    ekf = AttitudeDepthEKF(params)
    half = len(static_data["t"]) // 2
    first = {k: v[:half] for k, v in static_data.items() if len(np.shape(v)) and
             len(v) == len(static_data["t"])}
    run_ekf(first, ekf=ekf)
    yaw_before = ekf.estimate().yaw_rad
    params.set("EKF_MAG_DECL", params["EKF_MAG_DECL"] + math.radians(5.0))
    rest = {k: v[half:] for k, v in first.items()} | {
        k: v[half:] for k, v in static_data.items() if k in first}
    run_ekf(rest, ekf=ekf)
    turned = math.degrees(ekf.estimate().yaw_rad - yaw_before)
    assert turned == pytest.approx(5.0, abs=1.0)


def _rates_from(params: ParamRegistry, gyro_z, seed: int = 0):
    """Feed a level, still vehicle whose gyro z reads ``gyro_z`` (rad/s per frame)."""
    ekf = AttitudeDepthEKF(params)
    acc, _, mag, press = perfect_sample((0.0, 0.0, 0.0), 1.0)
    out = []
    for k, wz in enumerate(gyro_z):
        ekf.step(k * 0.01, acc, (0.0, 0.0, float(wz)), mag, press)
        out.append(ekf.estimate().r_rad_s)
    return np.array(out), ekf


def test_the_rate_states_take_the_gyro_as_a_measurement_update():
    """p, q, r are rate states updated by the gyro: with the MPU-6000's noise the gain is
    near 1 (a 0.2 rad/s step is followed within a frame); with a smaller angular-acceleration
    noise the same noisy gyro gives a smoother rate; the innovations are in health.gyro."""
    step = np.r_[np.zeros(100), np.full(100, 0.2)]
    r, ekf = _rates_from(ParamRegistry(), step)
    assert r[101] == pytest.approx(0.2, abs=0.002)
    assert ekf.health.gyro.fused == 199  # every frame after the one that aligns
    assert math.isfinite(ekf.health.gyro.mean_nis)
    noisy = np.random.default_rng(3).normal(0.0, 0.02, 400)
    raw, _ = _rates_from(ParamRegistry(), noisy)
    smooth_params = ParamRegistry()
    smooth_params.set("EKF_GYR_NSE", 0.02)
    smooth_params.set("EKF_ANG_ACC_SD", 0.1)
    smooth, _ = _rates_from(smooth_params, noisy)
    assert np.std(raw[100:]) == pytest.approx(0.02, rel=0.2)
    assert np.std(smooth[100:]) < 0.5 * np.std(raw[100:])


def test_the_estimate_is_the_stack_s_one_state_type_with_the_bus_voltage(static_data):
    from rovcore.state import Estimate

    r = run_ekf({k: v[:300] for k, v in static_data.items() if np.ndim(v) and len(v) > 300})
    ekf = r["ekf"]
    e = ekf.estimate()
    assert type(e) is Estimate and math.isnan(e.v_bus_v) and e.finite() is False
    e = ekf.estimate(v_bus_v=24.5)
    assert e.v_bus_v == 24.5 and e.finite()
    assert e[:-1] == ekf.estimate()[:-1]  # the bus voltage is only passed through


def test_the_inline_euler_angles_are_the_kinematics_ones_to_the_bit(cruise_data):
    """estimate() writes rovcore.kinematics.euler_from_quat out for speed: the same numbers,
    through a turn across ±180° and at every attitude of the run."""
    from rovcore.kinematics import euler_from_quat

    ekf = AttitudeDepthEKF()
    t, acc, gyr, mag, prs = (cruise_data[k].tolist() for k in ("t", "acc", "gyr", "mag", "prs"))
    yaws = []
    for k in range(len(t)):
        ekf.step_counts(t[k], acc[k], gyr[k], mag[k], prs[k])
        e = ekf.estimate()
        assert (e.roll_rad, e.pitch_rad, e.yaw_rad) == tuple(euler_from_quat(e.quat_nb)), k
        yaws.append(e.yaw_rad)
    assert max(yaws) > 3.0 and min(yaws) < -3.0  # it did cross ±180°
