"""The vehicle's horizontal position in the pool from the SONAR's ranges and the map.

:class:`Localiser` is a particle filter (docs/vehicle.md, "The localiser"). Each particle is a
horizontal position and a water velocity (n, e, c_n, c_e): the current plus what the vehicle
model gets wrong. Between SONAR readings the vehicle model (:class:`rovcore.dynamics.Dynamics`,
Fossen's equation, driven by the commanded surge and sway forces as the EKF's surge model is)
integrates the body speeds once a frame, on floats, and sums the displacement; the particles
take that displacement at the next reading, so a frame costs a few microseconds and the heavy
work, one cast of every beam from every particle (:meth:`rovcore.world.World.rays`), comes at
the SONAR's few hertz.

Why a particle filter: the start may be anywhere in the pool, and a vehicle carried by hand
must be found again; both need many hypotheses at once, which a Gaussian cannot hold. Once the
cloud is one tight blob the filter keeps few particles (:attr:`LocaliserConfig.n_track`) and
reports the cloud's mean and covariance, the Gaussian summary the controllers want. It is
deterministic: every random number comes from the seeded generator, and nothing reads a clock.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rovcore.dynamics import Dynamics
from rovcore.kinematics import R_nb_euler, wrap_pi
from rovcore.vehicle import Vehicle
from rovcore.world import RING_RAYS, World, cone_rays

__all__ = ["CONE_RAYS", "Beam", "Localiser", "LocaliserConfig", "LocaliserEstimate",
           "LocaliserHealth"]

_MAX_MODEL_STEP_S = 0.05  #: s: a longer gap between frames is integrated in steps this long
_SETTLED_SPREADS = 3.0  #: a cloud within this many converged_sd_m has settled somewhere
_OUTSIDE_LOG_W = -1e3  #: log-weight penalty of a particle outside the pool's outline


CONE_RAYS = 1 + RING_RAYS  #: rays cast per beam: :func:`rovcore.world.cone_rays`'s


class LocaliserHealth(enum.StrEnum):
    """What the localiser can say of its position."""

    CONVERGED = "converged"  #: one tight hypothesis that explains the ranges
    AMBIGUOUS = "ambiguous"  #: still searching from an unknown start, several hypotheses
    LOST = "lost"  #: it had a position, the ranges stopped fitting it: searching the pool again
    MAP_MISMATCH = "map does not match"  #: nowhere in the map explains the ranges


@dataclass(frozen=True)
class Beam:
    """One SONAR beam's reading.

    ``direction`` is the beam's axis, a unit vector in body axes; ``range_m`` the range, m
    (``inf``: nothing within ``max_range_m``, m); ``width_h_rad`` and ``width_v_rad`` its full
    angles across and up and down, rad (equal for the fixed beams' round cones, a fan for the
    scanning head's); ``position`` the transducer's position in body axes, m.  What a
    ``sitl.sonar.Reading`` or a DISTANCE_SENSOR gives.
    """

    direction: tuple[float, float, float]
    range_m: float
    width_h_rad: float
    width_v_rad: float
    max_range_m: float
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def rays(self) -> np.ndarray:
        """The rays that stand for the beam's cone, body axes: its axis and a ring on its
        edge (:func:`rovcore.world.cone_rays`, the SITL's too), shape (:data:`CONE_RAYS`, 3).
        """
        dn, de, dd = self.direction
        pitch = math.asin(max(-1.0, min(1.0, -dd)))
        return cone_rays(math.atan2(de, dn), pitch, self.width_h_rad, self.width_v_rad)


@dataclass(frozen=True)
class LocaliserConfig:
    """The localiser's tuning, in SI units, and why each number is what it is."""

    #: particles while searching the whole pool: about one per 0.15 m² of the 312 m² default
    #: pool, close enough that one lands near the truth
    n_global: int = 2000
    #: particles while tracking: enough for a blob a few decimetres across (a reading casts
    #: one ray a beam a particle, and the cones from the mean: about 1 ms in the L-shaped pool)
    n_track: int = 100
    range_sd_m: float = 0.02  #: m, the SONAR's range noise, 1σ ...
    range_sd_frac: float = 0.005  #: ... plus this fraction of the range
    #: m, 1σ: what the map and a cloud of few particles add to the range noise; without it
    #: the likelihood is so sharp that a cloud of 200 collapses onto one particle
    map_sd_m: float = 0.08
    #: share of readings that are outliers (a diver, a rope, multipath), spread evenly over
    #: the range: it bounds how much one wrong beam can weigh against a particle
    outlier_frac: float = 0.1
    pos_rw_m_s: float = 0.05  #: m/√s: the position's random walk, what the model misses
    motion_frac: float = 0.1  #: 1σ error of the modelled displacement, share of its length
    current_sd_m_s: float = 0.1  #: m/s, 1σ: the water velocity at the start
    current_rw_m_s: float = 0.01  #: m/s/√s: how fast the water velocity may change
    #: m, 1σ of the cloud's longest axis below which one hypothesis is tight enough to track
    converged_sd_m: float = 0.3
    #: m, 1σ added to the range noise at the start of a search, down to none over anneal_s:
    #: particles of the search are 0.4 m apart, and without it the one that happens to fall
    #: nearest a place that fits takes all the weight at the first reading, right or not
    anneal_m: float = 1.0
    #: s a search lasts at least (the annealing's length): time for the motion to tell
    #: places apart that one reading does not
    anneal_s: float = 2.0
    jitter_m: float = 0.02  #: m, 1σ added to each particle after resampling (no duplicates)
    #: while tracking, this share of the particles takes wide_sd_m more at each reading and
    #: a water velocity drawn afresh
    wide_frac: float = 0.1
    wide_sd_m: float = 0.7  #: m, 1σ
    #: the ranges fit the position when the median over the beams of |range − predicted| is
    #: within fit_sigmas σ of the range noise (the SONAR's and the map's): four beams in
    #: nine may be outliers ...
    fit_sigmas: float = 3.0
    #: ... and no beam has read longer than long_sigmas σ for persistent_s: a kidnap along a
    #: wall changes only the few beams that see the walls across it.  Twice fit_sigmas: where
    #: the cone's edge grazes a step, the mean's cone (while tracking) is a few σ off
    long_sigmas: float = 6.0
    persistent_s: float = 1.0
    doubt_after_s: float = 0.5  #: s of ranges that do not fit before the position is LOST
    lost_after_s: float = 1.5  #: s of ranges that do not fit before the pool is searched again
    #: a reading fits the map when three beams in four are within fit_sigmas.  Not the
    #: median: in a pool whose walls are each 1 m out, a position in a corner fits the walls
    #: there, and the median with them; only the beams to the far walls say otherwise
    map_fit_quantile: float = 0.75
    #: "map does not match" when fewer than mismatch_share of the readings of the last
    #: mismatch_after_s fitted the map: outliers spoil a reading now and then, a wrong map
    #: most of them
    mismatch_after_s: float = 10.0  #: s
    mismatch_share: float = 0.5
    start_sd_m: float = 0.2  #: m, 1σ of a start given by :meth:`Localiser.reset_at`

    def __post_init__(self) -> None:
        for name in ("n_global", "n_track", "map_sd_m", "converged_sd_m",
                     "mismatch_after_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"LocaliserConfig.{name} must be positive, not "
                                 f"{getattr(self, name)}")
        if not 0.0 < self.outlier_frac < 1.0:
            raise ValueError(f"LocaliserConfig.outlier_frac must be in (0, 1), not "
                             f"{self.outlier_frac}")

    def range_sd(self, range_m: np.ndarray) -> np.ndarray:
        """The range noise the filter assumes at ``range_m``: the SONAR's and the map's, m."""
        return np.hypot(self.range_sd_m + self.range_sd_frac * range_m, self.map_sd_m)


class LocaliserEstimate(NamedTuple):
    """The localiser's output at ``t_s``: position, m, NED; velocity over ground, m/s; their
    covariance in that order (n, e, v_n, v_e), m² and (m/s)²; the health; ``residual_sigmas``
    the last reading's median range residual in σ of the range noise (``nan`` before any)."""

    t_s: float
    n_m: float
    e_m: float
    vn_m_s: float
    ve_m_s: float
    cov: np.ndarray
    health: LocaliserHealth
    residual_sigmas: float


class Localiser:
    """Horizontal position and velocity in a known pool from the SONAR, the compass and depth.

    Parameters
    ----------
    world : World
        The pool's map.
    config : LocaliserConfig, optional
    seed : int
        Seeds the one random generator: the same seed and inputs give the same estimates.
    vehicle : Vehicle, optional
        For the motion model (default: the packaged vehicle).

    Call :meth:`predict` every frame with the commanded forces, :meth:`update_ranges` with
    every SONAR reading, :meth:`estimate` whenever. It starts searching the whole pool;
    :meth:`reset_at` starts it from a known position instead.
    """

    def __init__(self, world: World, config: LocaliserConfig | None = None, seed: int = 0,
                 vehicle: Vehicle | None = None) -> None:
        self.world = world
        self.cfg = config or LocaliserConfig()
        self._rng = np.random.default_rng(seed)
        self._dyn = Dynamics(vehicle or Vehicle.load())
        # The motion model's state: body speeds, m/s, and the displacement since the last
        # reading, m, NED.
        self._u = self._v = 0.0
        self._yaw = 0.0
        self._t_model: float | None = None
        self._dn = self._de = 0.0
        self._t_update: float | None = None
        self._t_first: float | None = None  # the first reading that saw anything
        self._t_unfit: float | None = None  # first reading of the current run that did not fit
        self._map_fits: deque[tuple[float, bool]] = deque()  # (t_s, fits), the last readings'
        self._beam_long_since: dict[tuple, float] = {}  # beam → first reading of its run
        self._lost = False
        self._residual = math.nan
        self._cones: dict[tuple, np.ndarray] = {}
        self.reset_global()

    # --- starting -----------------------------------------------------------------------------

    def reset_global(self) -> None:
        """Forget the position: spread :attr:`LocaliserConfig.n_global` particles evenly over
        the pool."""
        c = self.cfg
        (n0, n1), (e0, e1) = self.world.north, self.world.east
        pos = np.empty((0, 2))
        while len(pos) < c.n_global:  # uniform in the outline, by rejection from its box
            cand = self._rng.uniform((n0, e0), (n1, e1), size=(c.n_global, 2))
            pos = np.concatenate([pos, cand[self.world.walls.contains_many(cand[:, 0],
                                                                           cand[:, 1])]])
        self._set_particles(pos[:c.n_global], searching=True)

    def reset_at(self, n_m: float, e_m: float, sd_m: float | None = None) -> None:
        """Start from a known position (n_m, e_m), m, with 1σ ``sd_m`` (default
        :attr:`LocaliserConfig.start_sd_m`)."""
        c = self.cfg
        sd = c.start_sd_m if sd_m is None else sd_m
        pos = np.array([n_m, e_m]) + sd * self._rng.standard_normal((c.n_track, 2))
        self._set_particles(pos, searching=False)
        self._cov[:2, :2] = np.eye(2) * sd ** 2

    def _set_particles(self, pos: np.ndarray, searching: bool) -> None:
        n = len(pos)
        current = self.cfg.current_sd_m_s * self._rng.standard_normal((n, 2))
        self._x = np.concatenate([pos, current], axis=1)  # n, e, c_n, c_e per particle
        self._log_w = np.full(n, -math.log(n))
        self._searching = searching
        self._t_search: float | None = None  # the first reading of this search
        self._summarise()

    # --- the motion model, every frame ---------------------------------------------------------

    def predict(self, t_s: float, yaw_rad: float, surge_force_N: float = 0.0,
                sway_force_N: float = 0.0) -> None:
        """Carry the vehicle model to ``t_s``.

        Parameters
        ----------
        t_s : float
            Board time, s.
        yaw_rad : float
            The EKF's heading, rad.
        surge_force_N, sway_force_N : float
            The thrusters' commanded force along body x and y, N (as the EKF's surge model
            takes it from the motor codes sent).
        """
        if self._t_model is None:
            self._t_model, self._yaw = t_s, yaw_rad
            return
        dt = t_s - self._t_model
        if dt <= 0.0:
            return
        r = wrap_pi(yaw_rad - self._yaw) / dt
        tau = (surge_force_N, sway_force_N, 0.0, 0.0, 0.0, 0.0)
        level = (0.0, 0.0, 1.0)  # the attitude's effect on horizontal speed is small: level
        steps = max(1, math.ceil(dt / _MAX_MODEL_STEP_S))
        h = dt / steps
        u, v = self._u, self._v
        for k in range(steps):
            a = self._dyn.nu_dot_floats(level, (u, v, 0.0, 0.0, 0.0, r), tau)
            u += a[0] * h
            v += a[1] * h
            psi = self._yaw + r * h * (k + 1)
            c, s = math.cos(psi), math.sin(psi)
            self._dn += (c * u - s * v) * h
            self._de += (s * u + c * v) * h
        self._u, self._v, self._yaw, self._t_model = u, v, yaw_rad, t_s

    def _model_velocity(self) -> tuple[float, float]:
        """The model's velocity through the water, NED, m/s."""
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        return c * self._u - s * self._v, s * self._u + c * self._v

    # --- a SONAR reading -----------------------------------------------------------------------

    def update_ranges(self, t_s: float, beams: list[Beam], roll_rad: float, pitch_rad: float,
                      yaw_rad: float, depth_m: float) -> None:
        """Weigh the particles by one reading of the SONAR's beams.

        Parameters
        ----------
        t_s : float
            Board time of the reading, s.
        beams : list of Beam
        roll_rad, pitch_rad, yaw_rad : float
            The EKF's attitude at ``t_s``, rad.
        depth_m : float
            The EKF's depth at ``t_s``, m.
        """
        self._move(t_s)
        c = self.cfg
        reach = np.array([b.max_range_m for b in beams])
        z = np.minimum([b.range_m for b in beams], reach)
        zhat = self._predicted_ranges(beams, roll_rad, pitch_rad, yaw_rad, depth_m)
        if self._searching and self._t_search is None:
            self._t_search = t_s
        sd = np.hypot(c.range_sd(z), self._anneal_sd(t_s))
        norm = (z - zhat) / sd
        # Each beam a hit with Gaussian noise or an outlier anywhere in range: a wrong beam
        # costs a particle a bounded amount, however wrong it is.
        hit = (1.0 - c.outlier_frac) * np.exp(-0.5 * norm * norm) / (math.sqrt(2 * math.pi) * sd)
        log_l = np.log(hit + c.outlier_frac / reach).sum(axis=1)
        inside = self.world.walls.contains_many(self._x[:, 0], self._x[:, 1])
        self._log_w += np.where(inside, log_l, log_l + _OUTSIDE_LOG_W)
        self._log_w -= np.logaddexp.reduce(self._log_w)
        best = int(np.argmax(self._log_w))
        self._summarise()
        map_fits = self._judge(t_s, beams, z, zhat[best])
        searched_s = t_s - self._t_search if self._t_search is not None else 0.0
        if (self._searching and searched_s >= c.anneal_s and map_fits
                and self._spread < c.converged_sd_m and self._t_unfit is None):
            self._searching = self._lost = False  # one hypothesis left, and it fits: track it
        self._resample(self._anneal_sd(t_s))

    def _anneal_sd(self, t_s: float) -> float:
        """What the search's annealing adds to the range noise at ``t_s``, m (1σ)."""
        if not self._searching or self._t_search is None:
            return 0.0
        return self.cfg.anneal_m * max(0.0, 1.0 - (t_s - self._t_search) / self.cfg.anneal_s)

    def _move(self, t_s: float) -> None:
        """Move every particle by the model's displacement since the last reading, its water
        velocity and the process noise."""
        c = self.cfg
        if self._t_model is not None and t_s > self._t_model:  # no frame since: extrapolate
            vn, ve = self._model_velocity()
            self._dn += vn * (t_s - self._t_model)
            self._de += ve * (t_s - self._t_model)
            self._t_model = t_s
        dt = 0.0 if self._t_update is None else max(0.0, t_s - self._t_update)
        self._t_update = t_s
        x, n = self._x, len(self._x)
        step_sd = math.sqrt(c.pos_rw_m_s ** 2 * dt
                            + (c.motion_frac * math.hypot(self._dn, self._de)) ** 2)
        x[:, 0] += self._dn + x[:, 2] * dt
        x[:, 1] += self._de + x[:, 3] * dt
        x[:, :2] += step_sd * self._rng.standard_normal((n, 2))
        if not self._searching:
            # A few particles a reading look further afield, with a water velocity afresh: a
            # cloud off along a direction that only a beam or two see (a wall-parallel one)
            # has all its particles equally wrong in those beams, which the outlier term then
            # does not tell apart; one that lands near the truth wins them back.
            wide = self._rng.random(n) < c.wide_frac
            k = int(wide.sum())
            x[wide, :2] += c.wide_sd_m * self._rng.standard_normal((k, 2))
            x[wide, 2:] = c.current_sd_m_s * self._rng.standard_normal((k, 2))
        x[:, 2:] += c.current_rw_m_s * math.sqrt(dt) * self._rng.standard_normal((n, 2))
        self._dn = self._de = 0.0

    def _predicted_ranges(self, beams: list[Beam], roll: float, pitch: float, yaw: float,
                          depth: float) -> np.ndarray:
        """Each particle's expected range of each beam, m, shape (particles, beams): the
        nearest of its cone's rays, the beam's max_range_m where nothing is hit.

        While searching, every particle casts every ray of every cone.  While tracking, the
        cloud is a few decimetres across, over which what the cone's edge adds to the axis
        hardly changes: every particle casts the beams' axes, and the cloud's mean alone the
        whole cones, whose difference from its axes every particle takes (nine times fewer
        rays, so that an update fits in the frame's budget).
        """
        R = R_nb_euler(roll, pitch, yaw)
        cones, offsets = [], []
        for b in beams:
            key = (tuple(b.direction), b.width_h_rad, b.width_v_rad)
            if key not in self._cones:  # a beam's geometry never changes: make it once
                self._cones[key] = b.rays()
            cones.append(self._cones[key] @ R.T)
            offsets.append(R @ np.asarray(b.position, dtype=float))
        cones, offsets = np.array(cones), np.array(offsets)  # (beams, rays, 3), (beams, 3)
        at = np.concatenate([self._x[:, :2], np.full((len(self._x), 1), depth)], axis=1)
        nb, n = len(beams), len(self._x)
        if self._searching:
            origins = at[:, None, None, :] + offsets[None, :, None, :]  # (n, beams, 1, 3)
            directions = cones[None]
            shape = (n, nb, CONE_RAYS)
        else:
            mean = np.array([*self._mean[:2], depth])
            origins = np.concatenate([(at[:, None, :] + offsets).reshape(-1, 3),
                                      np.repeat(mean + offsets, CONE_RAYS, axis=0)])
            directions = np.concatenate([np.tile(cones[:, 0], (n, 1)), cones.reshape(-1, 3)])
            shape = None
        origins, directions = np.broadcast_arrays(origins, directions)
        # float32 directions cast in float32, twice as fast; millimetres are far below noise
        reach = max(b.max_range_m for b in beams)
        t = np.minimum(self.world.rays(origins, directions.astype(np.float32), reach),
                       reach).astype(float)
        if shape is not None:
            return np.minimum(t.reshape(shape).min(axis=2), [b.max_range_m for b in beams])
        axes, cone = t[:n * nb].reshape(n, nb), t[n * nb:].reshape(nb, CONE_RAYS)
        out = np.maximum(axes + (cone.min(axis=1) - cone[:, 0]), 0.0)
        return np.minimum(out, [b.max_range_m for b in beams])

    def _judge(self, t_s: float, beams: list[Beam], z: np.ndarray, zhat: np.ndarray) -> bool:
        """Whether the ranges fit the best particle, and what follows: search the pool again
        when they have not for a while (a kidnap), say the map does not match when too many
        beams have not fitted for most of the last mismatch_after_s.  Returns whether this
        reading fits the map."""
        c = self.cfg
        keys = [tuple(b.direction) for b in beams]
        reach = np.array([b.max_range_m for b in beams])
        seen = (z < reach) | (zhat < reach)
        if not seen.any():  # nothing in range, nothing to judge by
            return False
        residual = np.abs(z - zhat)[seen] / c.range_sd(z[seen])
        self._residual = float(np.median(residual))
        # A beam that reads longer than the map allows, reading after reading: something in
        # the water can only shorten a range (a diver, a rope), and multipath comes and goes;
        # so the vehicle is not where the cloud is (carried along a wall, where most beams do
        # not see the move) or the map is wrong.
        long_since = self._beam_long_since
        too_long = (z - zhat) / c.range_sd(z) > c.long_sigmas
        for key, is_long in zip(keys, (too_long & seen).tolist(), strict=True):
            if is_long:
                long_since.setdefault(key, t_s)
            else:
                long_since.pop(key, None)
        persistent = any(t_s - t0 >= c.persistent_s for t0 in long_since.values())
        position_fits = self._residual <= c.fit_sigmas and not persistent
        map_fits = bool(np.quantile(residual, c.map_fit_quantile) <= c.fit_sigmas)
        self._map_fits.append((t_s, map_fits))
        while self._map_fits[0][0] <= t_s - c.mismatch_after_s:
            self._map_fits.popleft()
        if self._t_first is None:
            self._t_first = t_s
        if position_fits:
            self._t_unfit = None
            return map_fits
        if self._t_unfit is None:
            self._t_unfit = t_s
        settled = self._spread < _SETTLED_SPREADS * c.converged_sd_m
        if t_s - self._t_unfit >= c.lost_after_s and settled:
            # A kidnap, or a search that settled on the wrong place: search the pool again
            # (a search still spread out is left to go on).
            self._lost = self._lost or not self._searching
            self._t_unfit = t_s
            self.reset_global()
        return map_fits

    def _map_mismatch(self) -> bool:
        """Whether too few readings of the last mismatch_after_s fitted the map."""
        c = self.cfg
        if self._t_first is None or self._t_update - self._t_first < c.mismatch_after_s:
            return False
        fitted = sum(fits for _, fits in self._map_fits)
        return fitted < c.mismatch_share * len(self._map_fits)

    # --- the cloud -----------------------------------------------------------------------------

    def _summarise(self) -> None:
        """The cloud's weighted mean and covariance, and its spread."""
        w = np.exp(self._log_w)
        self._mean = w @ self._x
        dx = self._x - self._mean
        self._cov = (dx * w[:, None]).T @ dx
        p = self._cov[:2, :2]
        half_trace, det = 0.5 * (p[0, 0] + p[1, 1]), p[0, 0] * p[1, 1] - p[0, 1] ** 2
        self._spread = math.sqrt(max(half_trace + math.sqrt(max(half_trace ** 2 - det, 0.0)),
                                     0.0))

    def _resample(self, anneal_sd: float) -> None:
        """Systematic resampling when the weights have degenerated (or the search is over);
        then a little jitter, so that no two particles stay the same."""
        c = self.cfg
        n_want = c.n_global if self._searching else c.n_track
        w = np.exp(self._log_w)
        if len(w) == n_want and 1.0 / (w @ w) > 0.5 * n_want:
            return
        cum = np.cumsum(w)
        cum[-1] = 1.0
        picks = np.searchsorted(cum, (self._rng.random() + np.arange(n_want)) / n_want)
        self._x = self._x[picks]
        jitter = c.jitter_m + 0.2 * anneal_sd  # a search's jitter explores around its picks
        self._x[:, :2] += jitter * self._rng.standard_normal((n_want, 2))
        self._log_w = np.full(n_want, -math.log(n_want))

    # --- the output ----------------------------------------------------------------------------

    def health(self) -> LocaliserHealth:
        """What the localiser can say of its position now."""
        c = self.cfg
        if self._map_mismatch():
            return LocaliserHealth.MAP_MISMATCH
        if self._lost:
            return LocaliserHealth.LOST
        if self._searching:
            return LocaliserHealth.AMBIGUOUS
        if self._t_unfit is not None and self._t_update - self._t_unfit >= c.doubt_after_s:
            return LocaliserHealth.LOST
        return LocaliserHealth.CONVERGED

    def estimate(self) -> LocaliserEstimate:
        """Position, velocity and their covariance now (at the last :meth:`predict` or
        reading), with the model's displacement since the last reading."""
        c = self.cfg
        t = self._t_model if self._t_model is not None else (self._t_update or 0.0)
        dt = 0.0 if self._t_update is None else max(0.0, t - self._t_update)
        n, e, cn, ce = self._mean.tolist()
        vn, ve = self._model_velocity()
        cov = self._cov.copy()
        grow = c.pos_rw_m_s ** 2 * dt + (c.motion_frac * math.hypot(self._dn, self._de)) ** 2
        cov[0, 0] += grow
        cov[1, 1] += grow
        return LocaliserEstimate(t, n + self._dn + cn * dt, e + self._de + ce * dt, vn + cn,
                                 ve + ce, cov, self.health(), self._residual)
