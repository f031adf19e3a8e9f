"""The localiser's cost and accuracy on synthetic dives (``tests/estimator/localiser_data.py``).

Usage::

    .venv/bin/python bench/localiser.py [--starts N] [--seed S]

Prints, one ``key=value`` per line, for the default pool and the L-shaped pool (``pool_`` and
``l_pool_`` prefixes) and the worse of the two (no prefix):

- ``localiser_us_per_frame``: the mean cost of the localiser per 100 Hz board frame while
  tracking, µs (``predict`` every frame and ``update_ranges`` every 25th: the SONAR's 4 Hz);
- ``localiser_update_ms_max``: the longest single ``update_ranges`` while tracking, ms;
- ``global_update_ms_mean``: one ``update_ranges`` while searching the whole pool, ms (off
  the frame path);
- ``global_init_success_pct``: the share of ``--starts`` random unknown starts found (within
  0.3 m, CONVERGED, and staying so) within 10 s, and ``global_init_median_s`` how long they
  took, s;
- ``kidnap_recovery_s``: the longest of five kidnaps (the vehicle carried by hand, 20 s into
  the path, to a random place 3 m or more away) until CONVERGED within 0.3 m again, s;
- ``pos_rms_m``: the horizontal position's error from a known start over 60 s of the path, m.

The vehicle flies the synthetic data's paths (a vehicle 10 % off the model, a current, the
SITL's SONAR noise); times are ``time.perf_counter`` on this machine, whatever else runs on it.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "tests" / "estimator"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from localiser_data import (  # noqa: E402
    SONAR_EVERY,
    Route,
    converged_after_s,
    fly,
    random_start,
    wandering,
)

from rovcore.world import DEFAULT_WORLD, World  # noqa: E402

POOLS = {"pool": (World.load(), Route((0.0, 0.0), (7.0, 2.5))),
         "l_pool": (World.load(DEFAULT_WORLD.with_name("l_pool.toml")),
                    Route((12.0, 4.0), (5.0, 2.0), depth_m=1.0))}
KIDNAPS = 5  #: kidnaps a pool, each to a random place at least 3 m from the vehicle


def measure(world: World, path: Route, starts: int, seed: int) -> dict[str, float]:
    track = fly(world, path, 60.0, seed=seed, start_known=True, timed=True)
    frames = len(track.predict_s)
    us_per_frame = (track.predict_s.sum() + track.update_s.sum()) / frames * 1e6
    rng = np.random.default_rng(seed)
    found, global_ms = [], []
    for k in range(starts):
        start = random_start(world, rng)
        dive = fly(world, wandering(start, rng.uniform(-math.pi, math.pi)), 12.0,
                   seed=seed + k, timed=True)
        found.append(converged_after_s(dive))
        global_ms.append(dive.update_s[0] * 1e3)  # the first reading searches the whole pool
    recovery = []
    at_20_s = track.truth_ne[int(np.searchsorted(track.t_s, 20.0))]
    for _ in range(KIDNAPS):
        to = random_start(world, rng)
        while math.dist(to, at_20_s) < 3.0:
            to = random_start(world, rng)
        dive = fly(world, path, 35.0, seed=seed, start_known=True, kidnap=(20.0, *to))
        recovery.append(converged_after_s(dive, since_s=20.0))
    return {"localiser_us_per_frame": us_per_frame,
            "localiser_update_ms_max": track.update_s.max() * 1e3,
            "global_update_ms_mean": float(np.mean(global_ms)),
            "global_init_success_pct": 100.0 * float(np.mean(np.array(found) <= 10.0)),
            "global_init_median_s": float(np.median(found)),
            "kidnap_recovery_s": max(recovery),
            "pos_rms_m": float(np.sqrt(np.mean(track.error_m() ** 2)))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--starts", type=int, default=50, help="random unknown starts per pool")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    assert SONAR_EVERY == 25  # the figures above assume the SONAR's 4 Hz
    results = {name: measure(world, path, args.starts, args.seed)
               for name, (world, path) in POOLS.items()}
    for name, figures in results.items():
        for key, value in figures.items():
            print(f"{name}_{key}={value:.3f}")
    worse_is_lower = {"global_init_success_pct"}  # for the rest, the higher is the worse
    for key in results["pool"]:
        values = [figures[key] for figures in results.values()]
        print(f"{key}={(min if key in worse_is_lower else max)(values):.3f}")


if __name__ == "__main__":
    main()
