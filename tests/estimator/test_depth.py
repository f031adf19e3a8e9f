"""Pressure to depth: lever arms at a pitch angle, dynamic pressure, the surface calibration."""

import math

import numpy as np
import pytest
from est_helpers import FIELD_NED, G, SitlRun, perfect_sample, run_ekf

from estimator import AttitudeDepthEKF
from rovcore.kinematics import R_nb_euler
from rovcore.params import ParamRegistry
from sitl.sensors import SensorConfig


def settle(ekf, seconds, euler_deg=(0.0, 0.0, 0.0), depth_m=1.0, t0=0.0, ports=(0, 1),
           u_m_s=0.0, params=None, p_atm=None):
    """Feed noise-free samples of a vehicle at a fixed attitude and depth.

    ``p_atm`` is the day's air pressure in the samples (default 101325 Pa, EKF_P_ATM's
    default).
    """
    t = t0
    for _ in range(int(seconds * 100)):
        acc, gyro, mag, press = perfect_sample(euler_deg, depth_m, params, u_m_s=u_m_s,
                                               p_atm=101325.0 if p_atm is None else p_atm)
        press = tuple(p if i in ports else math.nan for i, p in enumerate(press))
        ekf.step(t, acc, gyro, mag, press)
        t += 0.01
    return t


@pytest.mark.parametrize("ports, use", [((0, 1), 3), ((0,), 1), ((1,), 2)])
def test_lever_arm_at_a_pitch_angle(ports, use):
    """Nose up 20° at 2 m: the ports are 15 cm deeper (aft) and 23 cm shallower (bow) than
    the CG. The estimate is the CG's depth, from either port alone or from both."""
    params = ParamRegistry()
    params.set("EKF_PRESS_USE", use)
    ekf = AttitudeDepthEKF(params)
    settle(ekf, 3.0, euler_deg=(0.0, 20.0, 45.0), depth_m=2.0, ports=ports, params=params)
    R = R_nb_euler(0.0, math.radians(20.0), math.radians(45.0))
    for i in ports:  # what a naive depth from that port would say
        r = np.array([params[f"PRESS{i}_X"], 0.0, params[f"PRESS{i}_Z"]])
        assert abs(R[2] @ r) > 0.1
    assert ekf.depth_m == pytest.approx(2.0, abs=0.005)
    assert math.degrees(ekf.estimate().pitch_rad) == pytest.approx(20.0, abs=0.1)


def test_lever_arm_on_sitl_data_during_a_pitch_excursion():
    run = SitlRun(seed=31, start_pos_ned=(0.0, 0.0, 2.0), sensors=SensorConfig(acc_bias=0.0))
    run.fly(4.0, yaw_deg=0.0, depth_m=2.0)
    data = run.fly(8.0, yaw_deg=0.0, depth_m=2.0, pitch_deg=20.0).data()
    assert data["euler_deg"][-300:, 1].min() > 18.0  # it did pitch up
    r = run_ekf(data)
    late = slice(-400, None)
    assert np.sqrt(np.mean(r["depth_err"][late] ** 2)) < 0.02
    # The aft port alone, read without its lever arm, is 15 cm off at this pitch.
    cv = r["ekf"].convert
    aft = np.array([cv.pressure(p)[0] for p in data["prs"][late].tolist()])
    naive = (aft - 101325.0) / (998.0 * G)
    assert abs(np.mean(naive - data["depth"][late])) > 0.1


def test_dynamic_pressure_is_accounted_for(cruise_data):
    """At 1.5 m/s the ports read ½ρu² ≈ 11 cm of water more; the filter explains part of it
    by its surge speed. With the dynamic term switched off (k = 0) it reads deeper."""
    aware = run_ekf(cruise_data)
    params = ParamRegistry()
    params.set("EKF_P0_KDYN", 0.0)
    params.set("EKF_P1_KDYN", 0.0)
    unaware = run_ekf(cruise_data, params)
    fast = cruise_data["nu"][:, 0] > 1.0
    assert fast.sum() > 1000
    err_aware = np.sqrt(np.mean(aware["depth_err"][fast] ** 2))
    err_unaware = np.sqrt(np.mean(unaware["depth_err"][fast] ** 2))
    dynamic = np.sqrt(np.mean((cruise_data["nu"][fast, 0] ** 2 / (2 * G)) ** 2))
    assert err_unaware == pytest.approx(dynamic, rel=0.2)  # it reads the dynamic pressure
    assert err_aware < 0.7 * err_unaware, f"{err_aware:.3f} m vs {err_unaware:.3f} m"


def test_surge_speed_from_noise_free_acceleration_and_dynamic_pressure():
    """Noise-free: 3 s at 0.5 m/s² forward, then 1.5 m/s cruise; u and depth follow.

    (Held longer, a featureless cruise lets u relax with EKF_SURGE_LEAK: without a speed
    sensor nothing tells a steady 1.5 m/s from a slow depth change; see estimator.ekf.)
    """
    ekf = AttitudeDepthEKF()
    t = settle(ekf, 4.0, depth_m=1.0)
    rho = 998.0
    u = 0.0
    for k in range(400):
        a = 0.5 if k < 300 else 0.0
        u += a * 0.01
        acc, gyro, mag, press = perfect_sample((0.0, 0.0, 0.0), 1.0, u_m_s=u, rho=rho)
        acc = (acc[0] + a, acc[1], acc[2])  # the forward specific force
        ekf.step(t, acc, gyro, mag, press)
        t += 0.01
    e = ekf.estimate()
    assert e.surge_m_s == pytest.approx(1.5, abs=0.25)
    # ½ρu² at 1.5 m/s is 11.5 cm of water: at most a quarter of it may be taken for depth.
    assert e.depth_m == pytest.approx(1.0, abs=0.03)
    assert abs(math.degrees(e.pitch_rad)) < 0.2  # the acceleration was not read as pitch


def test_with_the_thrust_known_a_long_cruise_keeps_its_speed_and_depth():
    """Given the surge force (the autopilot knows its motor codes), u follows the vehicle's
    surge equation: 20 s of featureless cruise at 1.5 m/s do not relax it, so the dynamic
    pressure is not taken for depth (the case the test above must avoid)."""
    from rovcore.vehicle import Vehicle

    veh = Vehicle.load()
    ekf = AttitudeDepthEKF(vehicle=veh)
    t = settle(ekf, 4.0, depth_m=1.0)
    m_x = veh.m - veh.added_mass[0]
    xu, xuu = veh.linear_damping[0], veh.quadratic_damping[0]
    u_cruise = 1.5
    x_cruise = -(xu * u_cruise + xuu * u_cruise * u_cruise)  # thrust = drag
    u = 0.0
    for k in range(2500):
        x = x_cruise if k >= 0 else 0.0
        a = (x + xu * u + xuu * abs(u) * u) / m_x
        u += a * 0.01
        acc, gyro, mag, press = perfect_sample((0.0, 0.0, 0.0), 1.0, u_m_s=u)
        ekf.step(t, (acc[0] + a, acc[1], acc[2]), gyro, mag, press, surge_force_N=x)
        t += 0.01
    e = ekf.estimate()
    assert u == pytest.approx(u_cruise, abs=0.05)  # the data did reach the cruise
    assert e.surge_m_s == pytest.approx(u, abs=0.1)
    assert e.depth_m == pytest.approx(1.0, abs=0.01)


def test_surface_calibration_finds_p_atm_and_uses_it():
    """The day's air pressure is 100.5 kPa, not the 101.325 kPa default: calibrating at the
    surface finds it, uses it at once and offers it for EKF_P_ATM (the registry is the
    owner's to set), and the depth is right afterwards."""
    params = ParamRegistry()
    ekf = AttitudeDepthEKF(params)
    ekf.calibrate_surface(100)
    assert ekf.calibrating
    t = settle(ekf, 1.2, depth_m=0.0, params=params, p_atm=100500.0)
    assert not ekf.calibrating and ekf.health.p_atm_calibrated
    result = ekf.take_calibration()
    assert result.kind == "surface" and result.accepted
    assert result.values["EKF_P_ATM"] == pytest.approx(100500.0, abs=1.0)
    assert ekf.health.p_atm_pa == result.values["EKF_P_ATM"] == ekf.cfg.p_atm
    assert params["EKF_P_ATM"] == 101325.0  # not written by the estimator
    settle(ekf, 3.0, depth_m=1.5, params=params, p_atm=100500.0, t0=t)
    assert ekf.depth_m == pytest.approx(1.5, abs=0.005)


def test_surface_calibration_of_a_floating_vehicle():
    """Floating, the CG is 8 cm under the surface: saying so keeps depth = CG depth."""
    params = ParamRegistry()
    ekf = AttitudeDepthEKF(params)
    ekf.calibrate_surface(100, cg_depth_m=0.08)
    settle(ekf, 1.2, depth_m=0.08, params=params, p_atm=100500.0)
    assert ekf.take_calibration().values["EKF_P_ATM"] == pytest.approx(100500.0, abs=1.0)
    with pytest.raises(ValueError):
        ekf.calibrate_surface(0)


def test_surface_calibration_at_start_from_the_parameter():
    params = ParamRegistry()
    params.set("EKF_PATM_N", 50)
    ekf = AttitudeDepthEKF(params)
    settle(ekf, 1.0, depth_m=0.0, params=params, p_atm=102000.0)
    result = ekf.take_calibration()  # the same path as a commanded calibration
    assert result.kind == "surface"
    assert result.values["EKF_P_ATM"] == pytest.approx(102000.0, abs=300.0)
    assert ekf.health.p_atm_calibrated and ekf.take_calibration() is None


def test_a_port_out_of_the_water_is_not_used():
    """At the surface nose up, the bow port is in the air and reads p_atm: not fused."""
    ekf = AttitudeDepthEKF()
    settle(ekf, 2.0, euler_deg=(0.0, 20.0, 0.0), depth_m=0.2)
    assert ekf.health.pressure.rejected.get("out_of_water", 0) > 0
    assert ekf.depth_m == pytest.approx(0.2, abs=0.02)


def test_field_constant_is_what_the_defaults_describe():
    """The synthetic samples use Linköping's field; the registry defaults must agree."""
    from estimator.config import EkfConfig

    cfg = EkfConfig.from_params(ParamRegistry(), G)
    assert cfg.mag_field_ned == pytest.approx(FIELD_NED, abs=0.1)
