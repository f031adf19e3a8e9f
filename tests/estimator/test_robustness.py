"""Bad input is rejected and counted, never reaches the state; a broken covariance resets."""

import math

import numpy as np
import pytest
from est_helpers import perfect_sample, run_ekf

from estimator import AttitudeDepthEKF

NAN, INF = math.nan, math.inf


def estimate_is_finite(ekf) -> bool:
    e = ekf.estimate()
    values = [*e.quat_nb, e.roll_rad, e.pitch_rad, e.yaw_rad, e.p_rad_s, e.q_rad_s, e.r_rad_s,
              e.depth_m, e.depth_rate_m_s, e.surge_m_s, *e.gyro_bias_rad_s, *e.acc_bias_m_s2]
    return all(math.isfinite(v) for v in values) and np.isfinite(ekf.covariance).all()


def feed(ekf, n, t0=0.0, corrupt=None, euler=(0.0, 0.0, 40.0)):
    """n noise-free frames; ``corrupt(k, sample) -> sample`` may spoil some."""
    t = t0
    for k in range(n):
        sample = list(perfect_sample(euler, 1.0))
        if corrupt is not None:
            sample = corrupt(k, sample)
        ekf.step(t, *sample)
        t += 0.01
        assert estimate_is_finite(ekf), f"non-finite estimate after frame {k}"
    return t


BAD_VALUES = [NAN, INF, -INF, 1e9]


@pytest.mark.parametrize("sensor, index", [("acc", 0), ("gyro", 1), ("mag", 2)])
@pytest.mark.parametrize("bad", BAD_VALUES)
def test_bad_imu_values_are_counted_and_never_reach_the_state(sensor, index, bad):
    ekf = AttitudeDepthEKF()
    t = feed(ekf, 200)

    def corrupt(k, sample):
        if k % 3 == 0:
            v = list(sample[index])
            v[k % 3 + 1] = bad
            sample[index] = tuple(v)
        return sample

    feed(ekf, 300, t0=t, corrupt=corrupt)
    stats = getattr(ekf.health, sensor)
    assert stats.invalid == 100
    e = ekf.estimate()
    assert math.degrees(e.yaw_rad) == pytest.approx(40.0, abs=0.5)
    assert abs(math.degrees(e.roll_rad)) < 0.2 and abs(math.degrees(e.pitch_rad)) < 0.2


@pytest.mark.parametrize("bad", [INF, -INF, -5.0, 1e9])
def test_bad_pressures_are_counted_and_the_depth_holds(bad):
    ekf = AttitudeDepthEKF()
    t = feed(ekf, 200)

    def corrupt(k, sample):
        sample[3] = (bad, sample[3][1]) if k % 2 else (sample[3][0], bad)
        return sample

    feed(ekf, 200, t0=t, corrupt=corrupt)
    assert ekf.health.pressure.invalid == 200
    assert ekf.depth_m == pytest.approx(1.0, abs=0.01)


def test_missing_samples_are_not_bad_input():
    """None and NaN-only pressures are a sensor that did not report: not counted as bad."""
    ekf = AttitudeDepthEKF()
    t = feed(ekf, 100)

    def drop(k, sample):
        return [None if k % 2 else sample[0], sample[1], None, (NAN, NAN)]

    feed(ekf, 100, t0=t, corrupt=drop)
    h = ekf.health
    assert h.acc.invalid == h.mag.invalid == h.pressure.invalid == 0


def test_a_missing_gyro_does_not_stop_the_filter():
    ekf = AttitudeDepthEKF()
    t = feed(ekf, 100)
    feed(ekf, 100, t0=t, corrupt=lambda k, s: [s[0], None, *s[2:]])
    assert ekf.health.gyro.invalid == 0
    assert math.degrees(ekf.estimate().yaw_rad) == pytest.approx(40.0, abs=0.5)
    assert ekf.estimate().roll_sd_rad > 0  # it knows it is flying blinder


def test_bad_counts_at_the_rails_are_counted(static_data):
    ekf = AttitudeDepthEKF()
    run_ekf({k: v[:100] for k, v in static_data.items() if np.ndim(v) and len(v) == 2000},
            ekf=ekf)
    t = static_data["t"][99]
    for _ in range(50):
        t += 0.01
        ekf.step_counts(t, (32767, 0, -8192), (0, 40000, 0), (-4096, 100, 500), (0, 1023))
    h = ekf.health
    assert h.acc.invalid == h.gyro.invalid == h.mag.invalid == 50
    assert h.pressure.invalid == 100  # both ports, open wire and saturated
    assert estimate_is_finite(ekf)


@pytest.mark.parametrize("bad_t", [NAN, INF, 0.5, 0.99])
def test_bad_timestamps_are_refused_and_counted(bad_t):
    ekf = AttitudeDepthEKF()
    t = feed(ekf, 100)  # last frame at 0.99 s
    sample = perfect_sample((0.0, 0.0, 40.0), 1.0)
    assert not ekf.step(bad_t, *sample)
    assert ekf.health.bad_time == 1
    assert ekf.step(t, *sample)  # and the next good one is taken
    assert estimate_is_finite(ekf)


def test_garbage_types_are_invalid_not_exceptions():
    ekf = AttitudeDepthEKF()
    t = feed(ekf, 50)
    assert ekf.step(t, ("a", "b", "c"), [1.0, 2.0], "nonsense", object())
    h = ekf.health
    assert h.gyro.invalid == h.acc.invalid == h.mag.invalid == h.pressure.invalid == 1
    assert estimate_is_finite(ekf)


def test_non_finite_covariance_is_reset_and_reported():
    ekf = AttitudeDepthEKF()
    t = feed(ekf, 200)
    ekf._P[4, 4] = NAN  # as if an update had gone wrong
    t = feed(ekf, 20, t0=t)
    h = ekf.health
    assert h.covariance_resets == 1 and "not finite" in h.last_reset_reason
    assert h.state_resets == 0  # the state was kept
    feed(ekf, 300, t0=t)
    assert math.degrees(ekf.estimate().yaw_rad) == pytest.approx(40.0, abs=0.5)


@pytest.mark.parametrize("how", ["negative variance", "correlation above 1"])
def test_covariance_that_is_not_positive_definite_is_reset(how):
    ekf = AttitudeDepthEKF()
    t = feed(ekf, 200)
    P = ekf._P
    if how == "negative variance":
        P[11, 11] = -P[11, 11]  # depth variance (checked every 10 frames)
    else:  # every variance positive, but P indefinite (Cholesky, every 100 frames)
        P[6, 9] = P[9, 6] = 10.0 * math.sqrt(P[6, 6] * P[9, 9])
    feed(ekf, 150, t0=t)
    assert ekf.health.covariance_resets == 1, ekf.health.last_reset_reason
    assert "positive" in ekf.health.last_reset_reason
    assert estimate_is_finite(ekf)


def test_non_finite_state_re_initializes_and_aligns_again():
    ekf = AttitudeDepthEKF()
    t = feed(ekf, 100)
    ekf._u = INF
    # The next frame finds it before using it, starts afresh and aligns on that frame.
    t = feed(ekf, 1, t0=t)
    assert ekf.health.state_resets == 1 and ekf.health.aligned
    assert "state not finite" in ekf.health.last_reset_reason
    feed(ekf, 300, t0=t)
    assert math.degrees(ekf.estimate().yaw_rad) == pytest.approx(40.0, abs=0.5)


@pytest.mark.parametrize("content", [None, "[mass\nm = 12.0\n", "[mass]\nm = 12.0\n"],
                         ids=["missing", "not TOML", "incomplete"])
def test_a_vehicle_file_it_cannot_load_stops_the_filter_with_a_clear_message(
        tmp_path, monkeypatch, content):
    """No silent fallback to placeholder mass and drag: the message names the file and what
    to do; a vehicle passed in is used as it is."""
    import rovcore.vehicle
    from rovcore.vehicle import Vehicle, VehicleFileError

    good = Vehicle.load()
    path = tmp_path / "vehicle.toml"
    if content is not None:
        path.write_text(content)
    monkeypatch.setattr(rovcore.vehicle, "DEFAULT_VEHICLE_FILE", path)
    with pytest.raises(VehicleFileError) as err:
        AttitudeDepthEKF()
    message = str(err.value)
    assert message.startswith(f"cannot load the vehicle file {path}: ")
    assert message.endswith("fix it or pass vehicle= (a rovcore.vehicle.Vehicle) to "
                            "AttitudeDepthEKF")
    assert "\n" not in message and message.count(str(path)) == 1
    ekf = AttitudeDepthEKF(vehicle=good)
    assert ekf.g == good.g
    feed(ekf, 10)
