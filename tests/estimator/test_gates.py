"""Each rejection gate fires on the disturbance it is for, and the estimate stays within bounds.

SITL faults (``mag_burst``, ``acc_spike``) and a hard vertical acceleration on SITL data;
synthetic field rotations for the dip and heading-innovation gates, which no SITL fault makes.
"""

import math

import numpy as np
import pytest
from est_helpers import SitlRun, perfect_sample, run_ekf, wrap_deg

from estimator import AttitudeDepthEKF
from rovcore.kinematics import Ry, Rz
from rovcore.params import ParamRegistry
from sitl.sensors import SensorConfig

LOOP_HZ = 100


def quiet_run(seed=21):
    return SitlRun(seed=seed, start_pos_ned=(0.0, 0.0, 1.5),
                   start_euler=(0.0, 0.0, math.radians(60)), sensors=SensorConfig(acc_bias=0.0))


@pytest.fixture(scope="module")
def burst_data():
    """Rest; a 25 µT magnetometer burst from 4 s to 8 s; rest."""
    run = quiet_run().fly(4.0, yaw_deg=60.0, depth_m=1.5)
    run.fault("mag_burst", 4.0, 25.0).fly(4.0, yaw_deg=60.0, depth_m=1.5)
    return run.fly(4.0, yaw_deg=60.0, depth_m=1.5).data()


def open_mag_gates(params: ParamRegistry) -> ParamRegistry:
    params.set("EKF_EPS_M", 50.0)
    params.set("EKF_EPS_DIP", 1.0)
    params.set("EKF_CHI_MAG", 1000.0)
    return params


def test_mag_burst_is_rejected_and_the_yaw_holds(burst_data):
    burst = slice(4 * LOOP_HZ + 1, 8 * LOOP_HZ)
    ekf = AttitudeDepthEKF()
    run_ekf({k: v[:burst.start] for k, v in burst_data.items() if _per_frame(k, v, burst_data)},
            ekf=ekf)
    before = ekf.health.mag.rejected_total
    r = run_ekf({k: v[burst.start:] for k, v in burst_data.items()
                 if _per_frame(k, v, burst_data)}, ekf=ekf)
    samples = burst.stop - burst.start
    rejected = ekf.health.mag.rejected_total - before
    assert rejected >= 0.95 * samples, f"{rejected} of {samples} burst samples rejected"
    assert ekf.health.mag.rejected.get("norm", 0) >= 0.9 * samples  # the ε_m gate did it
    yaw_err = np.abs(r["err_deg"][:, 2])
    assert yaw_err.max() < 1.5, f"yaw error {yaw_err.max():.2f} deg through the burst"
    # The same data with the gates opened: the burst drags the heading far off.
    open_r = run_ekf(burst_data, open_mag_gates(ParamRegistry()))
    assert np.abs(open_r["err_deg"][burst, 2]).max() > 10.0


def _per_frame(key, value, data):
    return np.ndim(value) and len(value) == len(data["t"])


def test_acc_spikes_are_rejected_and_neither_tilt_nor_depth_move(monkeypatch):
    run = quiet_run(seed=22).fly(4.0, yaw_deg=60.0, depth_m=1.5)
    run.fault("acc_spike", 2.0, 3.0).fly(2.0, yaw_deg=60.0, depth_m=1.5)
    data = run.fly(3.0, yaw_deg=60.0, depth_m=1.5).data()
    r = run_ekf(data)
    h = r["ekf"].health
    # a spike in every sample is a buzz to the detector (large jumps): "vibration" soon after
    # the first ones ("norm")
    gated = h.acc.rejected.get("norm", 0) + h.acc.rejected.get("vibration", 0)
    assert gated >= 0.9 * 2 * LOOP_HZ, h.acc.rejected
    assert h.acc_disturbances >= 1 and not h.acc_disturbed  # it began, and it ended
    assert np.abs(r["err_deg"][:, :2]).max() < 0.5
    # (from 1 s on: the very first depth is one ADC sample, ±3 cm)
    assert np.abs(r["depth_err"][100:]).max() < 0.03  # the spikes did not drive the depth
    # Without the detector (ε_a, the vertical gate, vibration) the spikes tilt the estimate.
    params = ParamRegistry()
    params.set("EKF_EPS_A", 20.0)
    params.set("EKF_CHI_ACC", 1000.0)
    monkeypatch.setattr("estimator.disturbances.VERT_ACC_MAX", math.inf)
    ungated = run_ekf(data, params)
    assert np.abs(ungated["err_deg"][:, :2]).max() > 2 * np.abs(r["err_deg"][:, :2]).max()


def test_hard_vertical_acceleration_trips_the_norm_gate_and_attitude_holds():
    """Full thrust down then up on both verticals: |‖f‖ - g| ≈ 1 m/s², more than ε_a."""
    run = quiet_run(seed=23).fly(4.0, yaw_deg=60.0, depth_m=1.5)
    run.fly(1.5, yaw_deg=60.0, heave_n=90.0).fly(1.5, yaw_deg=60.0, heave_n=-90.0)
    data = run.fly(3.0, yaw_deg=60.0).data()
    f = np.linalg.norm(data["acc"] / 8192.0 * 9.81, axis=1)
    assert np.abs(f - 9.81).max() > 0.8  # the manoeuvre did accelerate hard
    r = run_ekf(data)
    assert r["ekf"].health.acc.rejected.get("norm", 0) > 20
    assert np.abs(r["err_deg"][:, :2]).max() < 1.0
    assert np.abs(r["err_deg"][50:, 2]).max() < 2.0  # after the first heading updates
    assert np.abs(r["depth_err"][100:]).max() < 0.05


def test_forward_sprint_does_not_tilt_the_estimate():
    """Full main thrust from rest (≈1 m/s² forward): read as surge, not as pitch."""
    run = quiet_run(seed=24).fly(5.0, yaw_deg=60.0, depth_m=1.5)
    data = run.fly(4.0, thrust_n=45.0, yaw_deg=60.0, depth_m=1.5).data()
    r = run_ekf(data)
    assert np.abs(r["err_deg"][:, 1]).max() < 1.0, "pitch took the acceleration"
    # A plain gravity-reference filter (no pressure: the surge model is held) tilts by
    # several degrees on the same data.
    plain = run_ekf(data, pressure=False)
    assert np.abs(plain["err_deg"][:, 1]).max() > 2 * np.abs(r["err_deg"][:, 1]).max()


def _fly_synthetic(ekf, seconds, yaw_deg=40.0, field_turn=None, t0=0.0):
    """Noise-free samples at rest; ``field_turn`` rotates the measured field (a disturbance)."""
    t = t0
    for _ in range(int(seconds * LOOP_HZ)):
        acc, gyro, mag, press = perfect_sample((0.0, 0.0, yaw_deg), depth_m=1.0)
        if field_turn is not None:
            mag = tuple(field_turn @ np.array(mag))
        ekf.step(t, acc, gyro, mag, press)
        t += 1.0 / LOOP_HZ
    return t


def test_dip_gate_rejects_a_field_tilted_without_changing_its_length():
    ekf = AttitudeDepthEKF()
    t = _fly_synthetic(ekf, 2.0)
    n_dip = ekf.health.mag.rejected.get("dip", 0)
    _fly_synthetic(ekf, 1.0, field_turn=Ry(math.radians(5.0)), t0=t)  # 5° more dip
    assert ekf.health.mag.rejected.get("dip", 0) - n_dip >= 0.95 * LOOP_HZ
    assert abs(wrap_deg(math.degrees(ekf.estimate().yaw_rad) - 40.0)) < 0.2


def test_heading_innovation_gate_then_yaw_reset_for_a_lasting_disagreement():
    """A field turned 30° about the vertical keeps its length and dip: only the χ² heading
    gate sees it. Briefly (0.4 s) it is rejected; held longer than EKF_YAW_RST_S the filter
    concludes its own yaw is wrong and resets to the magnetometer (by design)."""
    turn = Rz(math.radians(-30.0))  # the field turned by -30° reads as the vehicle at +30°
    ekf = AttitudeDepthEKF()
    t = _fly_synthetic(ekf, 2.0)
    t = _fly_synthetic(ekf, 0.4, field_turn=turn, t0=t)
    assert ekf.health.mag.rejected.get("innovation", 0) >= 0.9 * 0.4 * LOOP_HZ
    assert abs(wrap_deg(math.degrees(ekf.estimate().yaw_rad) - 40.0)) < 0.2
    assert ekf.health.yaw_resets == 0
    t = _fly_synthetic(ekf, 1.0, t0=t)  # clean again: fused, the run of rejections ends
    _fly_synthetic(ekf, 3.0, field_turn=turn, t0=t)
    assert ekf.health.yaw_resets == 1
    assert abs(wrap_deg(math.degrees(ekf.estimate().yaw_rad) - 70.0)) < 1.0
    assert ekf.health.notices == ["heading off compass 0.5 s: reset +30 deg"]


def test_the_compass_norm_gate_passes_clean_samples_at_rest():
    """At rest every compass sample is clean: the ε_m gate, sized to the HMC5883L's noise
    (0.2 µT per axis, ``EKF_EPS_M`` = 4σ of the norm), turns away well under 1 % of them
    (it was ~5 % at 2σ, and "mag rej" climbed at rest)."""
    data = quiet_run(seed=23).fly(20.0, yaw_deg=60.0, depth_m=1.5).data()
    r = run_ekf(data)
    frames = len(data["t"])
    rejected = r["ekf"].health.mag.rejected.get("norm", 0)
    assert rejected < 0.005 * frames, f"{rejected} of {frames} clean samples rejected"
    # with the former 2σ gate the same data loses a few per cent: the test can tell
    params = ParamRegistry()
    params.set("EKF_EPS_M", 0.4)
    tight = run_ekf(data, params)["ekf"].health.mag.rejected.get("norm", 0)
    assert tight > 0.02 * frames, f"{tight} of {frames} at 0.4 µT"
