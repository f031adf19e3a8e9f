"""The hold manoeuvres' metrics on a synthetic run: the measured window, the summaries, the
goals."""

import numpy as np
import pytest

from autopilot.evaluate import manoeuvres as mv


def synthetic_hold(seconds=4.0):
    """A depth hold whose first half is wild and whose last half is known: 1 cm off 2 m, the
    verticals swinging 117 ↔ 137 every frame at 1 A from 24 V, the others stopped."""
    n = round(seconds * mv.LOOP_HZ)
    t = np.arange(n) / mv.LOOP_HZ
    late = t >= seconds / 2
    swing = np.where(np.arange(n) % 2, 137.0, 117.0)
    codes = np.full((n, 5), 127.0)
    codes[:, 3] = codes[:, 4] = np.where(late, swing, np.where(np.arange(n) % 7, 0.0, 255.0))
    amps = np.zeros((n, 5))
    amps[:, 3:] = np.where(late, 1.0, 30.0)[:, None]
    return {"t": t, "y": np.where(late, 2.01, 2.5), "depth": np.where(late, 2.01, 2.5),
            "pitch": np.zeros(n), "peak": np.abs(codes - 127).max(axis=1), "codes": codes,
            "amps": amps, "bus_v": np.full(n, 24.0)}


def test_the_hold_metrics_are_taken_over_the_measured_window_only():
    m = mv.with_seconds(mv.BY_NAME["depth_hold"], 4.0, window_s=2.0)
    f = mv.metrics(m, synthetic_hold())
    assert set(f) == {"rise_s", "overshoot_pct", *mv.METRICS["depth_hold"]}  # nan: a hold's
    assert f["rms"] == pytest.approx(0.01)
    assert f["code_std"] == f["code_std_zf"] == pytest.approx(10.0)
    assert f["code_step_mean"] == pytest.approx(20.0)
    # 199 reversals in the window's 200 frames, 2 s: per minute ×30.
    assert f["reversals_per_min"] == pytest.approx(199 * 30)
    # 24 W on each vertical: 24/60 Wh a minute, twice.
    assert f["energy_wh_per_min_zr"] == pytest.approx(0.4)
    assert f["energy_wh_per_min"] == pytest.approx(0.8)
    assert f["code_std_T"] == f["reversals_per_min_yf"] == f["energy_wh_per_min_T"] == 0.0
    verdict = mv.activity_verdict("lq", "depth_hold", f)
    assert verdict.startswith("FAIL(") and "code_std=10>5" in verdict and "rms=" not in verdict


def test_a_run_shorter_than_its_window_is_measured_whole():
    m = mv.with_seconds(mv.BY_NAME["depth_hold"], 4.0)  # the window stays 20 s
    f = mv.metrics(m, synthetic_hold())
    assert f["rms"] == pytest.approx(np.sqrt((0.5**2 + 0.01**2) / 2))
