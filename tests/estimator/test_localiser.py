"""The localiser on synthetic dives (``localiser_data.py``): tracking, global initialisation,
a kidnap, outliers, a wrong map, determinism.

The dives take about a second each, so they are marked slow; the quick tier keeps the short
checks (the cone, a start, determinism over a few seconds).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from localiser_data import (
    CONE_RAD,
    Outliers,
    Route,
    converged_after_s,
    fly,
    random_start,
    wandering,
)

from estimator.localiser import CONE_RAYS, Beam, Localiser, LocaliserConfig, LocaliserHealth
from rovcore.world import DEFAULT_WORLD, World, rectangle

POOL = World.load()
L_POOL = World.load(DEFAULT_WORLD.with_name("l_pool.toml"))
#: a path through each pool, clear of its walls and objects, at a depth clear of its floor
PATHS = {"pool": (POOL, Route((0.0, 0.0), (7.0, 2.5))),
         "l_pool": (L_POOL, Route((12.0, 4.0), (5.0, 2.0), depth_m=1.0))}


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x ** 2)))


# --- quick ----------------------------------------------------------------------------------

@pytest.mark.parametrize("direction", [(1.0, 0.0, 0.0), (-0.6, 0.8, 0.0), (0.0, 0.0, 1.0)])
def test_a_beams_rays_are_its_axis_and_a_ring_on_its_edge(direction):
    rays = Beam(direction, 5.0, CONE_RAD, CONE_RAD, 20.0).rays()
    assert rays.shape == (CONE_RAYS, 3)
    np.testing.assert_allclose(rays[0], direction, atol=1e-12)
    np.testing.assert_allclose(np.arccos(np.clip(rays[1:] @ rays[0], -1, 1)), CONE_RAD / 2)


def test_a_known_start_starts_converged_where_it_was_put():
    loc = Localiser(POOL, seed=3)
    assert loc.estimate().health is LocaliserHealth.AMBIGUOUS  # searching the whole pool
    loc.reset_at(2.0, -1.0, sd_m=0.1)
    est = loc.estimate()
    assert est.health is LocaliserHealth.CONVERGED
    assert math.hypot(est.n_m - 2.0, est.e_m + 1.0) < 0.05
    assert 0.005 < est.cov[0, 0] < 0.02 and est.cov.shape == (4, 4)


def test_between_readings_the_estimate_moves_with_the_model():
    loc = Localiser(POOL, seed=3)
    loc.reset_at(0.0, 0.0, sd_m=0.01)
    loc.predict(0.0, 0.0)
    for k in range(1, 101):  # 1 s of full surge thrust, heading north
        loc.predict(k * 0.01, 0.0, 40.0, 0.0)
    est = loc.estimate()
    assert est.vn_m_s > 0.3 and abs(est.ve_m_s) < 0.1 + 2 * math.sqrt(est.cov[3, 3])
    assert est.n_m > 0.1  # the model's displacement, before any reading moved a particle
    assert est.cov[0, 0] > 0.01 ** 2  # and its uncertainty grew with it


def test_the_same_seed_gives_the_same_estimates_bit_for_bit():
    world, path = PATHS["l_pool"]
    a, b = (fly(world, path, 4.0, seed=21) for _ in range(2))
    other = fly(world, path, 4.0, seed=22)
    assert np.array_equal(a.est_ne, b.est_ne) and np.array_equal(a.est_v, b.est_v)
    assert a.health == b.health
    assert not np.array_equal(a.est_ne, other.est_ne)  # the seed does reach the filter


# --- the dives ------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name", PATHS)
def test_from_a_known_start_it_tracks_the_path(name):
    world, path = PATHS[name]
    dive = fly(world, path, 60.0, seed=1, start_known=True)
    travelled = np.hypot(*np.diff(dive.truth_ne, axis=0).T).sum()
    assert travelled > 15.0  # it did go somewhere
    assert rms(dive.error_m()) < 0.15
    assert rms(np.hypot(*(dive.est_v - dive.truth_v).T)) < 0.15
    assert all(h is LocaliserHealth.CONVERGED for h in dive.health)


@pytest.mark.slow
@pytest.mark.parametrize("name", PATHS)
def test_from_an_unknown_start_it_finds_itself_within_10_s_in_most_starts(name):
    world = PATHS[name][0]
    rng = np.random.default_rng(7)
    times = []
    for seed in range(20):
        start = random_start(world, rng)
        loc = Localiser(world, seed=seed)
        assert loc.estimate().health is LocaliserHealth.AMBIGUOUS  # it did not start knowing
        dive = fly(world, wandering(start, rng.uniform(-math.pi, math.pi)), 12.0, seed=seed,
                   localiser=loc)
        times.append(converged_after_s(dive))
    # bench/localiser.py counts 50 starts a pool: all found, most within a second
    assert np.mean(np.array(times) <= 10.0) >= 0.9, times


@pytest.mark.slow
@pytest.mark.parametrize("way", ["across", "along"])
def test_a_kidnap_is_noticed_and_recovered_within_10_s(way):
    world, path = PATHS["pool"]
    n20, e20, _, _ = path.at(20.0)
    # Along the pool's length, only the beams that see its ends see the move.
    to = (3.0, -4.0) if way == "across" else (n20 - 5.0, e20)
    dive = fly(world, path, 40.0, seed=3, start_known=True, kidnap=(20.0, *to))
    i = int(np.searchsorted(dive.t_s, 20.0))
    assert math.dist(dive.truth_ne[i - 1], dive.truth_ne[i]) > 4.0  # carried several metres
    before = [h for t, h in zip(dive.t_s, dive.health, strict=True) if t < 20.0]
    soon = [h for t, h in zip(dive.t_s, dive.health, strict=True) if 20.0 <= t < 22.0]
    assert all(h is LocaliserHealth.CONVERGED for h in before)
    assert LocaliserHealth.LOST in soon  # noticed within 2 s
    assert converged_after_s(dive, since_s=20.0) <= 10.0


@pytest.mark.slow
def test_a_known_start_1_m_wrong_is_put_right():
    # Starts where only a beam or two tell the error: what the search's cloud could settle
    # on; the outlier term makes every particle of a narrow cloud equally wrong there.
    rng = np.random.default_rng(5)
    times = []
    for seed in range(10):
        start, angle = random_start(POOL, rng), rng.uniform(-math.pi, math.pi)
        loc = Localiser(POOL, seed=seed)
        loc.reset_at(start[0] + 1.2 * math.cos(angle), start[1] + 1.2 * math.sin(angle))
        est = loc.estimate()
        assert math.dist((est.n_m, est.e_m), start) > 1.0
        dive = fly(POOL, wandering(start, rng.uniform(-math.pi, math.pi)), 15.0, seed=seed,
                   localiser=loc)
        times.append(converged_after_s(dive))
    assert max(times) <= 10.0, times


@pytest.mark.slow
@pytest.mark.parametrize("name", PATHS)
def test_outliers_do_not_pull_it(name):
    world, path = PATHS[name]
    # False short returns and multipath now and then, and a diver in front of the bow beam
    # for 5 s.
    outliers = Outliers(short_p=0.05, long_p=0.05, blocked=[(10.0, 15.0, 0, 1.2)])
    clean = fly(world, path, 30.0, seed=4, start_known=True)
    dirty = fly(world, path, 30.0, seed=4, start_known=True, outliers=outliers)
    assert rms(dirty.error_m()) < max(0.1, 1.5 * rms(clean.error_m()))
    assert dirty.error_m().max() < 0.3
    assert all(h is LocaliserHealth.CONVERGED for h in dirty.health)


@pytest.mark.slow
def test_a_map_whose_walls_are_1_m_out_says_map_does_not_match():
    world, path = PATHS["pool"]
    wrong = dataclasses.replace(world, outline=rectangle((-13.5, 13.5), (-7.25, 7.25)))
    dive = fly(world, path, 30.0, seed=5, map_world=wrong)
    late = [h for t, h in zip(dive.t_s, dive.health, strict=True) if t >= 12.0]
    assert late and all(h is LocaliserHealth.MAP_MISMATCH for h in late)
    right = fly(world, path, 30.0, seed=5)  # the same dive on the right map
    assert LocaliserHealth.MAP_MISMATCH not in right.health


def test_a_config_without_particles_is_refused():
    with pytest.raises(ValueError, match="n_track"):
        LocaliserConfig(n_track=0)
