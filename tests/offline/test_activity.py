"""Thruster activity (logtools.activity) on arrays whose answers are known by hand."""

import numpy as np
import pytest

from logtools import activity

STOP, DEADBAND = 127, 3  # the vehicle file's stop code and dead band


def test_std_and_mean_step_of_codes_that_swing_around_stop():
    # Column 0 alternates 117, 137: spread 10 codes, 20 codes every frame.  Column 1 ramps
    # 127, 128, ... by one code a frame.  Column 2 holds still.
    n = 100
    codes = np.column_stack([np.where(np.arange(n) % 2, 137, 117), 127 + np.arange(n),
                             np.full(n, 127)])
    np.testing.assert_allclose(activity.code_std(codes), [10.0, np.std(np.arange(n)), 0.0])
    np.testing.assert_allclose(activity.code_step_mean(codes), [20.0, 1.0, 0.0])
    assert np.isnan(activity.code_step_mean(codes[:1])).all()  # no step in one frame


def test_reversals_ignore_the_dead_band_and_it_does_not_reset_the_sign():
    # Signs beyond 127 ± 3: + 0 0 + − 0 + 0 −  → signed + + − + −: three reversals.
    assert activity.reversal_counts([140, 129, 125, 140, 110, 126, 131, 128, 100],
                                    STOP, DEADBAND).tolist() == [3]
    # 124 and 130 are inside the band (no thrust), 123 and 131 are not.
    assert activity.reversal_counts([131, 123], STOP, DEADBAND).tolist() == [1]
    assert activity.reversal_counts([130, 124, 130, 124], STOP, DEADBAND).tolist() == [0]
    # Forward, through the band, forward again: the band does not count as a change.
    assert activity.reversal_counts([135, 127, 127, 135], STOP, DEADBAND).tolist() == [0]


def test_reversals_and_energy_per_minute_of_window():
    # 30 s at 100 Hz: a square wave between 137 and 117 flipping every second (29 changes),
    # and every motor drawing 2 A at 24 V: 48 W for half a minute = 0.4 Wh, 0.8 Wh/min.
    dt, n = 0.01, 3000
    wave = np.where((np.arange(n) // 100) % 2, 117, 137)
    codes = np.column_stack([wave, np.full(n, 127)])
    energy = activity.energy_wh(np.full((n, 2), 2.0), np.full(n, 24.0), dt)
    np.testing.assert_allclose(energy, [0.4, 0.4])
    a = activity.activity(codes, dt, STOP, DEADBAND, energy)
    assert a.minutes == pytest.approx(0.5)
    np.testing.assert_allclose(a.reversals_per_min, [58.0, 0.0])
    np.testing.assert_allclose(a.energy_wh_per_min, [0.8, 0.8])
    assert a.named(("T", "yf")) == pytest.approx(
        {"code_std_T": 10.0, "code_std_yf": 0.0, "code_step_mean_T": 20 * 29 / 2999,
         "code_step_mean_yf": 0.0, "reversals_per_min_T": 58.0, "reversals_per_min_yf": 0.0,
         "energy_wh_per_min_T": 0.8, "energy_wh_per_min_yf": 0.8})
    # Without currents there is no energy, rather than a zero.
    quiet = activity.activity(codes, dt, STOP, DEADBAND)
    assert quiet.energy_wh_per_min is None
    assert not any(k.startswith("energy") for k in quiet.named(("T", "yf")))


def test_energy_of_samples_that_hold_for_different_times():
    # 1 A at 10 V for 36 s, then 3 A at 20 V for 18 s: 0.1 Wh + 0.3 Wh.
    energy = activity.energy_wh([[1.0], [3.0]], [10.0, 20.0], [36.0, 18.0])
    np.testing.assert_allclose(energy, [0.4])
