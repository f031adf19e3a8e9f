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


# ---- surfacing: how the vehicle comes to rest at its floating depth -------------------------

D_F, SURF = 0.10, 0.3  # m: a floating depth and SURF_DEPTH


def surfacing_trace(points):
    """Depth against time through ``points`` [(t, depth), ...], linear between, at 100 Hz."""
    t = np.arange(0.0, points[-1][0] + 1e-9, 1.0 / mv.LOOP_HZ)
    return t, np.interp(t, *zip(*points, strict=True))


def test_bobbing_as_before_issue_25_misses_every_surfacing_goal():
    """The old SURFACE on a perturbed plant: motors off at 0.3 m, up to 0.04 m, back down to
    0.30 m, then slowly up again, within 2 cm of the floating depth 14 s after the crossing."""
    t, d = surfacing_trace([(0.0, 2.0), (6.0, SURF), (7.0, 0.04), (9.0, 0.30), (20.0, 0.12),
                            (21.0, D_F), (30.0, D_F)])
    f = mv.surfacing_metrics(t, d, SURF, D_F)
    assert f["float_overshoot_m"] == pytest.approx(0.06)
    assert f["sink_back_m"] == pytest.approx(0.20)
    assert f["float_settle_s"] == pytest.approx(20.0 - 6.0, abs=0.02)
    assert mv.verdict("gcs_loss_surface", True, f) == (
        "FAIL(float_overshoot_m=0.06>0.05,sink_back_m=0.2>0.05,float_settle_s=14>8)")


def test_a_monotonic_approach_from_below_has_no_sink_back_nor_overshoot():
    t, d = surfacing_trace([(0.0, 1.0), (2.3, SURF), (4.0, D_F + 0.01), (6.0, D_F + 0.005),
                            (9.0, D_F + 0.004)])
    f = mv.surfacing_metrics(t, d, SURF, D_F)
    assert f["float_overshoot_m"] == 0.0 and f["sink_back_m"] == 0.0
    # Outside ±2 cm until the straight line from 0.3 m at 2.3 s reaches 0.12 m.
    assert f["float_settle_s"] == pytest.approx((0.18 / 0.19) * 1.7, abs=0.02)
    assert mv.verdict("leak_surface", True, f) == "pass"


def test_sinking_back_counts_from_the_shallowest_depth_reached_no_higher_than_d_f():
    # Stopped 3 cm short of d_f, then back down 2 cm: 2 cm of sink-back.
    t, d = surfacing_trace([(0.0, 0.5), (1.0, SURF), (2.0, D_F + 0.03), (3.0, D_F + 0.05),
                            (4.0, D_F)])
    assert mv.surfacing_metrics(t, d, SURF, D_F)["sink_back_m"] == pytest.approx(0.02)
    # Up 3 cm beyond d_f, then down to 4 cm below it: the sink-back counts from d_f.
    t, d = surfacing_trace([(0.0, 0.5), (1.0, SURF), (2.0, D_F - 0.03), (3.0, D_F + 0.04),
                            (4.0, D_F)])
    f = mv.surfacing_metrics(t, d, SURF, D_F)
    assert f["float_overshoot_m"] == pytest.approx(0.03)
    assert f["sink_back_m"] == pytest.approx(0.04)


def test_what_happens_before_the_crossing_of_surf_depth_does_not_count():
    # Bobbing at depth (an ALT_HOLD wobble) before the crossing: not the surfacing's.
    t, d = surfacing_trace([(0.0, 0.5), (1.0, 0.4), (2.0, 0.6), (3.0, SURF), (4.0, D_F),
                            (6.0, D_F)])
    f = mv.surfacing_metrics(t, d, SURF, D_F)
    assert f["sink_back_m"] == 0.0 and f["float_settle_s"] == pytest.approx(0.9, abs=0.02)
    # Per-frame SURF_DEPTH and floating depth, as fly() records them, give the same.
    n = len(t)
    assert mv.surfacing_metrics(t, d, np.full(n, SURF), np.full(n, D_F)) == f


def test_a_vehicle_that_never_reaches_surf_depth_misses_every_bound():
    t, d = surfacing_trace([(0.0, 2.0), (10.0, 0.5)])
    f = mv.surfacing_metrics(t, d, SURF, D_F)
    assert set(f) == set(mv.FLOATING) and all(v == float("inf") for v in f.values())
    assert set(mv.FLOATING) <= set(mv.METRICS["gcs_loss_surface"])
    assert set(mv.FLOATING) <= set(mv.METRICS["leak_surface"]) <= set(mv.ALL_METRICS)
