"""Synthetic dives for the localiser's tests and ``bench/localiser.py``.

The truth is the vehicle model (a vehicle 10 % off the packaged one, so that the localiser's
model is not the truth's) with a water current, steered by a PD law along a known path; the
commanded surge and sway forces are what the localiser is given, as the node will give them.
The SONAR is eight horizontal beams at 45° steps and one down, 6° cones, at 4 Hz, cast against
the same World as the map with 17 rays a beam (the axis and 16 points of the cone's edge:
not the localiser's 9), the SITL's range noise, and outliers when asked.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from estimator.localiser import Beam, Localiser, LocaliserConfig, LocaliserHealth
from rovcore.dynamics import Dynamics
from rovcore.kinematics import R_nb_euler, wrap_pi
from rovcore.vehicle import Vehicle
from rovcore.world import World

FRAME_S = 0.01  #: s, the board's frame
SONAR_EVERY = 25  #: frames between SONAR readings: 4 Hz
CONE_RAD = math.radians(6.0)
SONAR_AT = (0.80, 0.0, -0.08)  #: m, body: the SITL's transducers, on top of the bow
MAX_RANGE_M = 20.0
RANGE_SD_M, RANGE_SD_FRAC = 0.02, 0.005  #: the SITL's SONAR noise
#: the beams' body directions: eight level at 45° steps, and straight down
DIRECTIONS = tuple((math.cos(math.radians(a)), math.sin(math.radians(a)), 0.0)
                   for a in range(0, 360, 45)) + ((0.0, 0.0, 1.0),)
MAX_FORCE_N = 40.0  #: N, the steering law's limit on each horizontal force


@dataclass(frozen=True)
class Route:
    """Where the vehicle is steered: centre + amplitude × (sin(ω_n t), sin(ω_e t + φ)), m,
    with the heading ψ0 + a sin(ω_ψ t), rad, at ``depth_m``."""

    centre: tuple[float, float]
    amplitude: tuple[float, float]
    periods_s: tuple[float, float] = (60.0, 40.0)
    phase_rad: float = 0.0
    yaw0_rad: float = 0.3
    yaw_amp_rad: float = 0.6
    yaw_period_s: float = 30.0
    depth_m: float = 1.5

    def at(self, t: float) -> tuple[float, float, float, float]:
        """Desired n, e (m) and their rates (m/s) at ``t`` s."""
        wn, we = (2 * math.pi / p for p in self.periods_s)
        (cn, ce), (an, ae) = self.centre, self.amplitude
        return (cn + an * math.sin(wn * t), ce + ae * math.sin(we * t + self.phase_rad),
                an * wn * math.cos(wn * t), ae * we * math.cos(we * t + self.phase_rad))

    def yaw(self, t: float) -> float:
        return wrap_pi(self.yaw0_rad + self.yaw_amp_rad * math.sin(2 * math.pi * t
                                                                   / self.yaw_period_s))


@dataclass
class Outliers:
    """Outliers in the synthetic SONAR: each beam's reading is short (a diver, a rope: a
    uniform range short of the truth) with ``short_p``, long (multipath: 0.5-5 m beyond) with
    ``long_p``; ``blocked`` lists (t0, t1, beam, range_m): a diver in front of one beam."""

    short_p: float = 0.0
    long_p: float = 0.0
    blocked: list[tuple[float, float, int, float]] = field(default_factory=list)


@dataclass
class Dive:
    """What one dive recorded, a row per SONAR reading."""

    t_s: np.ndarray
    truth_ne: np.ndarray  #: (k, 2), m
    truth_v: np.ndarray  #: (k, 2), m/s over ground
    est_ne: np.ndarray  #: (k, 2), m
    est_v: np.ndarray  #: (k, 2), m/s
    health: list[LocaliserHealth]
    predict_s: np.ndarray  #: s of each predict() call (every frame)
    update_s: np.ndarray  #: s of each update_ranges() call

    def error_m(self) -> np.ndarray:
        return np.hypot(*(self.est_ne - self.truth_ne).T)


def sonar(world: World, n: float, e: float, d: float, euler: tuple[float, float, float],
          rng: np.random.Generator, t: float, outliers: Outliers | None) -> list[Beam]:
    """One reading of the nine beams from the vehicle at (n, e, d), m, with attitude
    ``euler`` (roll, pitch, yaw), rad."""
    R = R_nb_euler(*euler)
    origin = np.array([n, e, d]) + R @ np.array(SONAR_AT)
    half = CONE_RAD / 2
    rays = []
    for axis in DIRECTIONS:  # the axis and 16 points of the cone's edge (the filter casts 8)
        a = np.array(axis)
        up = np.array([0.0, 0.0, 1.0]) - a[2] * a
        if np.linalg.norm(up) < 1e-6:
            up = np.array([1.0, 0.0, 0.0])
        up /= np.linalg.norm(up)
        side = np.cross(a, up)
        rays += [a] + [math.cos(half) * a + math.sin(half) * (math.cos(b) * up
                                                              + math.sin(b) * side)
                       for b in np.arange(16) * math.pi / 8]
    hits = world.rays(origin, (R @ np.array(rays).T).T, MAX_RANGE_M).reshape(len(DIRECTIONS),
                                                                              -1).min(axis=1)
    noise = rng.standard_normal(len(DIRECTIONS))
    draws = rng.random((len(DIRECTIONS), 2))
    beams = []
    for k, (axis, r) in enumerate(zip(DIRECTIONS, hits.tolist(), strict=True)):
        if math.isfinite(r):
            r = max(0.0, r + noise[k] * (RANGE_SD_M + RANGE_SD_FRAC * r))
        if outliers is not None:
            if draws[k, 0] < outliers.short_p:
                r = 0.3 + draws[k, 1] * (min(r, MAX_RANGE_M) - 0.3)
            elif draws[k, 0] > 1.0 - outliers.long_p and math.isfinite(r):
                r = r + 0.5 + 4.5 * draws[k, 1]
                r = r if r < MAX_RANGE_M else math.inf
            for t0, t1, beam, blocked_at in outliers.blocked:
                if beam == k and t0 <= t < t1:
                    r = blocked_at
        beams.append(Beam(axis, r, CONE_RAD, CONE_RAD, MAX_RANGE_M, SONAR_AT))
    return beams


def fly(world: World, path: Route, duration_s: float, seed: int, *,
        localiser: Localiser | None = None, map_world: World | None = None,
        config: LocaliserConfig | None = None, start_known: bool = False,
        kidnap: tuple[float, float, float] | None = None, outliers: Outliers | None = None,
        current: tuple[float, float] = (0.05, -0.03), timed: bool = False) -> Dive:
    """Fly ``path`` in ``world`` for ``duration_s`` with a localiser on ``map_world``
    (default: the same world) and record it.

    ``kidnap`` = (t, n, e): at t s the vehicle is carried by hand to (n, e), m (from where
    it flies back to its path).
    ``timed`` measures the localiser's calls with ``time.perf_counter`` (the bench).
    """
    rng = np.random.default_rng(seed + 1000)
    truth = Dynamics(Vehicle.load().perturbed(0.1, seed))
    loc = localiser or Localiser(map_world or world, config, seed=seed)
    n, e, _, _ = path.at(0.0)
    if start_known:
        loc.reset_at(n, e)
    u = v = 0.0
    yaw = path.yaw(0.0)
    rows, p_times, u_times = [], [], []
    clock = time.perf_counter if timed else (lambda: 0.0)
    for k in range(int(round(duration_s / FRAME_S))):
        t = k * FRAME_S
        if kidnap is not None and abs(t - kidnap[0]) < FRAME_S / 2:
            n, e = kidnap[1], kidnap[2]
        # The steering law on the truth: PD towards the path, in body axes.
        nd, ed, vnd, ved = path.at(t)
        c, s = math.cos(yaw), math.sin(yaw)
        vn, ve = c * u - s * v + current[0], s * u + c * v + current[1]
        fn = 30.0 * (nd - n) + 60.0 * (vnd - vn)
        fe = 30.0 * (ed - e) + 60.0 * (ved - ve)
        X = max(-MAX_FORCE_N, min(MAX_FORCE_N, c * fn + s * fe))
        Y = max(-MAX_FORCE_N, min(MAX_FORCE_N, -s * fn + c * fe))
        t0 = clock()
        loc.predict(t, yaw, X, Y)
        p_times.append(clock() - t0)
        if k % SONAR_EVERY == 0:
            euler = (0.05 * math.sin(0.7 * t), 0.04 * math.sin(0.5 * t + 1.0), yaw)
            depth = path.depth_m + 0.1 * math.sin(0.2 * t)
            beams = sonar(world, n, e, depth, euler, rng, t, outliers)
            t0 = clock()
            loc.update_ranges(t, beams, *euler, depth)
            u_times.append(clock() - t0)
            est = loc.estimate()
            rows.append((t, n, e, vn, ve, est.n_m, est.e_m, est.vn_m_s, est.ve_m_s, est.health))
        # The truth one frame on (the model's sway and yaw coupling included).
        yaw_next = path.yaw(t + FRAME_S)
        r = wrap_pi(yaw_next - yaw) / FRAME_S
        a = truth.nu_dot_floats((0.0, 0.0, 1.0), (u, v, 0.0, 0.0, 0.0, r),
                                (X, Y, 0.0, 0.0, 0.0, 0.0))
        u, v, yaw = u + a[0] * FRAME_S, v + a[1] * FRAME_S, yaw_next
        c, s = math.cos(yaw), math.sin(yaw)
        n += (c * u - s * v + current[0]) * FRAME_S
        e += (s * u + c * v + current[1]) * FRAME_S
    cols = list(zip(*rows, strict=True))
    arr = np.array(cols[:9], dtype=float).T
    return Dive(arr[:, 0], arr[:, 1:3], arr[:, 3:5], arr[:, 5:7], arr[:, 7:9], list(cols[9]),
                np.array(p_times), np.array(u_times))


def random_start(world: World, rng: np.random.Generator, clearance_m: float = 1.5
                 ) -> tuple[float, float]:
    """A start anywhere in the pool at least ``clearance_m`` from its walls and objects."""
    (n0, n1), (e0, e1) = world.north, world.east
    while True:
        n, e = rng.uniform(n0, n1), rng.uniform(e0, e1)
        if (world.walls.contains(n, e) and world.walls.distance(n, e) >= clearance_m
                and world.clearance((n, e, 1.0)) >= 0.5):
            return float(n), float(e)


def wandering(start: tuple[float, float], yaw0_rad: float) -> Route:
    """A slow small wander about ``start``, for the global-initialisation trials."""
    return Route(centre=start, amplitude=(0.6, 0.6), periods_s=(40.0, 30.0),
                yaw0_rad=yaw0_rad, yaw_amp_rad=0.8, depth_m=1.0)


def converged_after_s(dive: Dive, since_s: float = 0.0, tol_m: float = 0.3) -> float:
    """Seconds from ``since_s`` until the estimate is CONVERGED within ``tol_m`` of the truth
    and stays so to the end (inf if it never does)."""
    after = dive.t_s >= since_s
    good = (dive.error_m() < tol_m) & np.array([h is LocaliserHealth.CONVERGED
                                                for h in dive.health])
    bad = np.flatnonzero(after & ~good)
    if not len(bad):
        return 0.0
    if bad[-1] == len(good) - 1:
        return math.inf
    return float(dive.t_s[bad[-1] + 1] - since_s)
