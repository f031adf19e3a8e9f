"""Lock-outs, the disturbed-accelerometer detector and the estimator's trust in itself.

A lock-out is a kind of clean measurement gated for LOCKOUT_S (0.5 s): the state is what is
wrong, and it restarts from the measurements. Each test makes the state wrong (by a glitch the
filter believes, or by setting it where no sensor leads it) or the fault, and holds the
estimate against the simulator's truth.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from est_helpers import SitlRun, wrap_deg

from estimator import AttitudeDepthEKF
from estimator.layout import LOCKOUT_S, TRUST_REGAIN_S
from sitl.sensors import SensorConfig

LOOP_HZ = 100


def _run(seed=31) -> SitlRun:
    return SitlRun(seed=seed, start_pos_ned=(0.0, 0.0, 2.0),
                   start_euler=(0.0, 0.0, math.radians(30)), sensors=SensorConfig(acc_bias=0.0))


@pytest.fixture(scope="module")
def steady():
    """12 s holding 2 m and 30° on truth, nothing wrong."""
    return _run().fly(12.0, yaw_deg=30.0, depth_m=2.0).data()


def _fly(data, poke=None, at_s=4.0, pressure=True):
    """Feed ``data`` to a fresh filter; call ``poke(ekf)`` once at ``at_s``. Per frame:
    depth error (m), roll/pitch/yaw errors (deg), trusted, depth rate (m/s)."""
    ekf = AttitudeDepthEKF()
    t, acc, gyr = data["t"].tolist(), data["acc"].tolist(), data["gyr"].tolist()
    mag, prs = data["mag"].tolist(), data["prs"].tolist()
    rows = []
    for k in range(len(t)):
        if poke is not None and t[k] >= at_s:
            poke(ekf)
            poke = None
        press = prs[k] if pressure is True else pressure(t[k], prs[k])
        ekf.step_counts(t[k], acc[k], gyr[k], mag[k], press)
        e = ekf.estimate()
        rows.append((e.depth_m, math.degrees(e.roll_rad), math.degrees(e.pitch_rad),
                     math.degrees(e.yaw_rad), ekf.health.trusted, e.depth_rate_m_s))
    r = np.array(rows, dtype=float)
    truth = data["euler_deg"]
    return ekf, {"t": data["t"], "depth_err": r[:, 0] - data["depth"],
                 "err_deg": wrap_deg(r[:, 1:4] - truth), "trusted": r[:, 4].astype(bool),
                 "depth_rate": r[:, 5]}


def _first(mask, t, after_s=0.0):
    idx = np.flatnonzero(mask & (t >= after_s))
    return t[idx[0]] if len(idx) else math.inf


def test_a_depth_that_ran_away_restarts_from_the_pressure_with_its_rate(steady):
    """3 m off and sinking at 1 m/s (what an accelerometer spike used to leave): every port's
    innovation is gated; after LOCKOUT_S the depth and its rate restart from the pressure, the
    estimate is distrusted for TRUST_REGAIN_S with the reason kept, and the pilot is told."""
    def poke(ekf):
        ekf._d += 3.0
        ekf._vd += 1.0

    ekf, r = _fly(steady, poke)
    t = r["t"]
    assert ekf.health.depth_resets == 1
    reset_s = _first(np.abs(r["depth_err"]) < 0.05, t, after_s=4.0)
    assert reset_s - 4.0 <= LOCKOUT_S + 0.1
    after = t >= reset_s + 0.2
    assert np.abs(r["depth_err"][after]).max() < 0.05  # and it stays: the rate restarted too
    assert np.abs(r["depth_rate"][after]).max() < 0.1
    untrusted = t[~r["trusted"] & (t > 1.0)]
    assert untrusted.min() == pytest.approx(reset_s, abs=0.05)
    assert untrusted.max() - untrusted.min() == pytest.approx(TRUST_REGAIN_S, abs=0.05)
    assert r["trusted"][-1]
    assert ekf.health.distrust_latched == "depth reset"
    assert any(n.startswith("depth off pressure 0.5 s: reset -3.") for n in ekf.health.notices)


def test_a_tilt_that_is_wrong_restarts_from_the_accelerometer(steady):
    """20° of roll error, left by a gyro glitch (200°/s about x for 0.1 s, a roll the vehicle
    never made): the accelerometer's clean samples are gated by their innovation; after
    EKF_ACC_REJ_S (0.5 s) roll and pitch restart from it."""
    convert = AttitudeDepthEKF().convert
    counts_per_rad_s = 1.0 / (convert.gyro((1, 0, 0))[0] - convert.gyro((0, 0, 0))[0])
    gyr = steady["gyr"].copy()
    gyr[(steady["t"] >= 4.0) & (steady["t"] < 4.1 - 1e-9), 0] += round(
        math.radians(200.0) * counts_per_rad_s)
    ekf, r = _fly({**steady, "gyr": gyr})
    t = r["t"]
    assert np.abs(r["err_deg"][(t > 4.0) & (t < 4.3), 0]).max() > 15.0  # it was wrong
    assert ekf.health.tilt_resets == 1
    back_s = _first(np.abs(r["err_deg"][:, 0]) < 2.0, t, after_s=4.1)  # the glitch's end
    assert back_s - 4.1 <= LOCKOUT_S + 0.3
    assert np.abs(r["err_deg"][t > back_s + 0.5, :2]).max() < 1.0
    assert ekf.health.distrust_latched == "tilt reset"
    assert ekf.health.notices == ["tilt off accel 0.5 s: reset 20 deg"]


@pytest.mark.parametrize("fault, value, gate", [("vibration", 3.0, "vibration"),
                                                ("acc_saturation", 6.0, "invalid"),
                                                ("acc_spike", 6.0, "vibration")])
def test_a_disturbed_accelerometer_is_ridden_out_on_the_gyro_and_pressure(fault, value, gate):
    """3 s of a disturbed accelerometer: the detector names it, the attitude and depth stay
    within 1° and 5 cm, nothing is reset, the estimate stays trusted, and the pilot hears of
    it (longer than 1 s) and of its end."""
    run = _run(seed=32).fly(4.0, yaw_deg=30.0, depth_m=2.0)
    run.fault(fault, 3.0, value).fly(3.0, yaw_deg=30.0, depth_m=2.0)
    data = run.fly(4.0, yaw_deg=30.0, depth_m=2.0).data()
    ekf, r = _fly(data)
    h = ekf.health
    # a clipped axis reads NaN (invalid); the detector gates what is near it too
    gated = h.acc.invalid if gate == "invalid" else h.acc.rejected.get(gate, 0)
    assert gated > 0.3 * 3 * LOOP_HZ, (h.acc.invalid, h.acc.rejected)
    assert h.acc.rejected.get("quiet", 0) > 0
    assert h.acc_disturbances >= 1 and not h.acc_disturbed
    t = r["t"]
    assert np.abs(r["err_deg"][t > 1.0, :2]).max() < 1.0
    assert np.abs(r["depth_err"][t > 1.0]).max() < 0.05
    assert h.depth_resets == h.tilt_resets == h.yaw_resets == 0
    assert h.pushes == 0  # random spikes, a clipping and a buzz are not the vehicle moving
    assert r["trusted"][t > 1.0].all()
    assert any(n.startswith("accel disturbed (") for n in h.notices), h.notices
    assert h.notices[-1].startswith("accel back after")
    assert all(len(n) <= 45 for n in h.notices)  # "EKF: " and the line fit a STATUSTEXT


@pytest.mark.parametrize("value", [50.0, 400.0])  # µT: off the field's length; off the range
def test_a_disturbed_compass_is_said_and_its_end_too(value):
    """3 s of a magnetometer burst: the heading rides on the gyro (within 1°), and the pilot
    hears of the disturbance and of its end; a burst under a second is only counted."""
    run = _run(seed=33).fly(4.0, yaw_deg=30.0, depth_m=2.0)
    run.fault("mag_burst", 3.0, value).fly(5.0, yaw_deg=30.0, depth_m=2.0)
    run.fault("mag_burst", 0.5, value).fly(2.0, yaw_deg=30.0, depth_m=2.0)
    ekf, r = _fly(run.data())
    notices = ekf.health.notices
    assert notices == ["compass disturbed: heading on the gyro", "compass back after 3.0 s"]
    assert np.abs(r["err_deg"][r["t"] > 1.0, 2]).max() < 1.0
    assert ekf.health.yaw_resets == 0


@pytest.mark.parametrize("port, value", [(0, 5.0), (1, 50.0)])  # kPa
def test_a_spiking_pressure_port_is_said(port, value, steady):
    """3 s of spikes on one port: its readings are dropped, the depth stays within 5 cm on the
    other, and the pilot hears which port; the clean dive before it said nothing."""
    ekf, _ = _fly(steady)
    assert ekf.health.notices == []
    run = _run(seed=34).fly(4.0, yaw_deg=30.0, depth_m=2.0)
    run.fault("pressure_glitch", 3.0, value, index=port).fly(5.0, yaw_deg=30.0, depth_m=2.0)
    ekf, r = _fly(run.data())
    assert ekf.health.notices == [f"pressure port {port} spiking: readings dropped"]
    assert np.abs(r["depth_err"][r["t"] > 1.0]).max() < 0.05


def test_without_any_pressure_reading_the_estimate_is_not_trusted(steady):
    """Both ports open (no valid reading) from 4 s to 6 s: distrusted from LOCKOUT_S on,
    trusted again once the readings are back."""
    def pressure(t_s, counts):
        return (0, 0) if 4.0 <= t_s < 6.0 else counts  # 0 V: an open wire on both

    ekf, r = _fly(steady, pressure=pressure)
    t = r["t"]
    untrusted = t[~r["trusted"] & (t > 1.0)]
    assert untrusted.min() == pytest.approx(4.0 + LOCKOUT_S, abs=0.05)
    assert untrusted.max() == pytest.approx(6.0, abs=0.1)
    assert ekf.health.distrust_latched == "no pressure"


def test_a_clean_dive_is_trusted_throughout_and_says_nothing(steady):
    """The false-alarm side: nothing wrong, nothing reset, nothing said, trusted after the
    start."""
    ekf, r = _fly(steady)
    h = ekf.health
    assert r["trusted"][r["t"] > 1.0].all()
    assert h.depth_resets == h.tilt_resets == h.yaw_resets == 0
    assert h.notices == [] and h.distrust_latched == ""


@pytest.mark.parametrize("value, direction", [(40.0, 0.0), (20.0, 90.0)])
def test_a_push_is_motion_the_surge_speed_and_the_tilt_follow_it(value, direction):
    """A shove of 0.05 s: 40 m/s² forward (the accelerometer clips at 4 g) gives 2 m/s of
    surge, 20 m/s² to starboard 1 m/s of sway. The push is told from spikes (one counted,
    said), its speed goes into the surge speed, and the sway's drag afterwards is not read as
    roll: surge within 10 %, tilt within 0.3°, depth within 3 cm. Without it the dynamic
    pressure of the unseen 2 m/s read as 20 cm of depth, and the sway's drag as a roll that
    the compass's tilt compensation turned into a heading error (0.7°, 4σ)."""
    run = _run(seed=33).fly(4.0, yaw_deg=30.0, depth_m=2.0)
    run.fault("shock", None, value, direction=direction)
    data = run.fly(6.0, yaw_deg=30.0, depth_m=2.0).data()
    ekf = AttitudeDepthEKF()
    t, acc, gyr = data["t"].tolist(), data["acc"].tolist(), data["gyr"].tolist()
    mag, prs = data["mag"].tolist(), data["prs"].tolist()
    surge, tilt, depth = [], [], []
    for k in range(len(t)):
        ekf.step_counts(t[k], acc[k], gyr[k], mag[k], prs[k])
        e = ekf.estimate()
        surge.append(e.surge_m_s)
        tilt.append((math.degrees(e.roll_rad), math.degrees(e.pitch_rad)))
        depth.append(e.depth_m)
    after = data["t"] > 4.3
    u_true = data["nu"][:, 0]
    err_u = (np.array(surge) - u_true)[after]
    pushed_u = value * 0.05 * math.cos(math.radians(direction))  # m/s
    assert np.abs(err_u).max() < max(0.1 * pushed_u, 0.1)
    tilt_err = wrap_deg(np.array(tilt) - data["euler_deg"][:, :2])
    assert np.abs(tilt_err[after]).max() < 0.3
    assert np.abs((np.array(depth) - data["depth"])[after]).max() < 0.03
    h = ekf.health
    assert h.pushes == 1
    assert any(n.startswith("pushed ") for n in h.notices), h.notices


@pytest.mark.parametrize("index", [0, 1])
def test_a_frozen_pressure_port_is_told_by_its_missing_noise_and_not_used(index):
    """A port stuck at its count for 3 s while the vehicle pitches to 8° and back: a live port
    shows its noise (about a count), so it is frozen after PRESS_FROZEN_S and left out (said,
    counted). The pitch stays within 1° (what one port and the accelerometer give); fusing
    the stale count put it 2.3° off, and the depth 7 cm."""
    from estimator.layout import PRESS_FROZEN_S

    run = _run(seed=34).fly(4.0, yaw_deg=30.0, depth_m=2.0)
    run.fault("pressure_stuck", 3.0, index=index)
    run.fly(1.5, yaw_deg=30.0, depth_m=2.0, pitch_deg=8.0)
    data = run.fly(3.5, yaw_deg=30.0, depth_m=2.0, pitch_deg=0.0).data()
    ekf, r = _fly(data)
    h = ekf.health
    assert h.pressure.rejected.get("frozen", 0) > 0.8 * (3.0 - PRESS_FROZEN_S) * LOOP_HZ
    assert any(n.startswith(f"pressure port {index} frozen") for n in h.notices), h.notices
    t = r["t"]
    assert np.abs(r["err_deg"][t > 1.0, 1]).max() < 1.0
    assert np.abs(r["depth_err"][t > 1.0]).max() < 0.04
    assert r["trusted"][t > 1.0].all()
