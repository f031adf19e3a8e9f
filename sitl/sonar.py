"""The SONAR: fixed beams or a mechanically scanning head, and an altimeter, cast against the pool.

Two heads, chosen by ``rov sitl --sonar`` (:attr:`sitl.sim.SimConfig.sonar_head`), their
numbers in the vehicle file's ``[sonar]`` table (:meth:`SonarConfig.load`):

- ``fixed`` (the default): eight horizontal beams 45° apart and one looking down, all
  pinging together at ``rate_hz``;
- ``scanning``: one beam, narrow across and tall (a Ping360's 2° × 25°), stepped round by
  ``step_deg`` after every ping, like a Ping360 or a Tritech Micron.  A ping waits for the
  echo from ``max_range`` (2·range/1500 m/s) plus the head's processing, so a turn of 360°
  takes several seconds (:attr:`SonarConfig.scan_period_s`: 7.3 s with the packaged file).
  The down beam of the fixed head stays, as the altimeter.

**The cone.**  A beam returns the nearest surface within its cone, not the one on its axis:
a 6° beam meeting a wall at 45° reads d / cos 42° and not d / cos 45°, 5 % short.  Each beam
is cast as its axis and a ring of eight rays on its edge, an ellipse of the two half widths
(:func:`rovcore.world.cone_rays`, which a localiser casts too), all beams in one call of
:meth:`rovcore.world.World.rays`.  Against a plane the
nearest point of the cone is on its edge (or is the foot of the normal, when the normal lies
inside the cone: then the axis is within 1 − cos(half width) of it); eight rays 45° apart
round the edge miss it by at most 22.5° round the edge, a range at most about
sin θ · sin α · (1 − cos 22.5°) / cos(θ − α) long (θ the axis's angle to the normal, α the
half width): 0.38 % at 45° for the 6° beam, below the range noise's 0.5 %.  Four rays would
miss by 1.5 %, sixteen cost twice as much for 0.1 %.

**Reported** as DISTANCE_SENSOR, one message per range (:meth:`Sonar.messages`): the fixed
beams with MAVLink's orientation codes (YAW_0 … YAW_315, PITCH_270: the down beam, id 8),
the scanning head (id :data:`SCAN_ID`) with MAV_SENSOR_ROTATION_CUSTOM and its ``quaternion``,
body x turned to the beam's axis (w, x, y, z), and both with ``horizontal_fov`` and
``vertical_fov`` (rad) and ``time_boot_ms``.  Not OBSTACLE_DISTANCE: its 72 sectors share
one time stamp and one frame for a whole turn, while a scanning head gives one range at a
time over seven seconds, and a localiser needs each range with its own direction, width and
time, which is what a DISTANCE_SENSOR carries.  Stock tools (MAVProxy, mavlogdump,
QGroundControl's MAVLink inspector) decode both forms; ``rov gcs`` draws both.  A beam that
sees nothing within range reports ``max_distance + 1`` cm, ArduPilot's "out of range".

**Outliers.**  Each ping of each beam may be replaced by a short false return
(``short_return_prob``: a diver, a rope, uniformly between ``min_range`` and the true range,
or ``max_range`` when nothing was there) or a long one (``long_return_prob``: multipath,
uniformly between the true range and twice it; beyond ``max_range`` it reads as nothing).

**Random streams.**  The fixed beams' range noise is drawn from the sensors' generator, as it
always was, so that every run of the fixed head draws the sensors' noise as before;
everything else — the outliers, and all of the scanning head's and its altimeter's noise —
from a stream of the SONAR's own, seeded from the simulator's noise seed
(:func:`own_stream`).  (With the scanning head the sensors' generator no longer serves the
SONAR, so the IMU's noise differs from a fixed-head run of the same seed, as it does with no
SONAR.)

**Time.**  A ping is cast from the pose of the frame in which it completes and stamped with
that frame's board time: the rule the node applies to the real SONAR, which is wired to the
onboard PC (README, *The SONAR*).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from rovcore.kinematics import quat_from_euler
from rovcore.vehicle import VehicleFileError, read_vehicle_file
from rovcore.world import World, cone_rays
from rovlink.protocol import mavlink

#: (MAV_SENSOR_ORIENTATION, yaw, pitch) of each fixed beam in the body frame, rad; the last
#: is the down beam, the altimeter.
BEAMS = tuple((getattr(mavlink, name), math.radians(yaw), math.radians(pitch))
              for name, yaw, pitch in (
                  ("MAV_SENSOR_ROTATION_NONE", 0, 0), ("MAV_SENSOR_ROTATION_YAW_45", 45, 0),
                  ("MAV_SENSOR_ROTATION_YAW_90", 90, 0), ("MAV_SENSOR_ROTATION_YAW_135", 135, 0),
                  ("MAV_SENSOR_ROTATION_YAW_180", 180, 0), ("MAV_SENSOR_ROTATION_YAW_225", 225, 0),
                  ("MAV_SENSOR_ROTATION_YAW_270", 270, 0), ("MAV_SENSOR_ROTATION_YAW_315", 315, 0),
                  ("MAV_SENSOR_ROTATION_PITCH_270", 0, -90)))
ALTIMETER_ID = len(BEAMS) - 1  #: DISTANCE_SENSOR.id of the down beam, with either head
SCAN_ID = len(BEAMS)  #: DISTANCE_SENSOR.id of the scanning head
HEADS = ("fixed", "scanning")
SOUND_SPEED_M_S = 1500.0  #: in water, m/s: a ping waits 2 range / this for its echo
SCAN_STEP_DEG = (0.9, 3.6)  #: the step angles a scanning head offers, deg
_OWN_STREAM = 0x534F4E  #: "SON": the SONAR's own generator is seeded (noise seed, this)


def own_stream(seed: int) -> np.random.Generator:
    """The SONAR's own random generator for the simulator's noise seed ``seed`` (≥ 0)."""
    return np.random.default_rng([seed, _OWN_STREAM])


@dataclass(frozen=True)
class SonarConfig:
    """The SONAR's numbers (the vehicle file's ``[sonar]``, :meth:`load`); angles rad.

    ``beam_width``, ``max_range`` and ``rate_hz`` are the fixed beams' and the altimeter's;
    the ``scan_`` fields the scanning head's.  The module docstring says what the outliers
    are.
    """

    position: tuple[float, float, float]  #: m, body frame, from the CG
    min_range: float  #: m
    noise: float  #: m, 1 σ, plus noise_frac of the range
    noise_frac: float  #: dimensionless
    short_return_prob: float  #: per ping and beam
    long_return_prob: float  #: per ping and beam
    beam_width: float  #: rad, full cone angle
    max_range: float  #: m
    rate_hz: float  #: Hz, every fixed beam
    scan_step: float  #: rad between two pings
    scan_width_h: float  #: rad, full angle across the scan
    scan_width_v: float  #: rad, full angle up and down
    scan_max_range: float  #: m
    scan_processing_s: float  #: s per ping besides the echo's travel

    @property
    def ping_period_s(self) -> float:
        """Time from one ping of the scanning head to the next, s: the echo's way to
        ``scan_max_range`` and back, plus the processing."""
        return 2.0 * self.scan_max_range / SOUND_SPEED_M_S + self.scan_processing_s

    @property
    def scan_steps(self) -> int:
        """Pings in one turn of the scanning head."""
        return round(2 * math.pi / self.scan_step)

    @property
    def scan_period_s(self) -> float:
        """Time of one 360° turn of the scanning head, s."""
        return self.scan_steps * self.ping_period_s

    @classmethod
    def load(cls, path: str | Path | None = None) -> SonarConfig:
        """Read ``[sonar]`` from a vehicle file (default: the packaged one).

        Raises
        ------
        VehicleFileError
            One line naming the file and the key that is missing or wrong.
        """
        file, doc = read_vehicle_file(path)

        def get(where: str, low: float = 0.0, high: float = math.inf, count: int = 0):
            *tables, key = where.split(".")
            node = doc
            for t in tables:
                node = node.get(t) if isinstance(node, dict) else None
            v = node.get(key) if isinstance(node, dict) else None
            values = v if count and isinstance(v, list) and len(v) == count else [v]
            if (count and values is not v) or not all(
                    not isinstance(x, bool) and isinstance(x, int | float) and low <= x <= high
                    for x in values):
                what = f"{count} numbers" if count else "a number"
                raise VehicleFileError(f"{file}: {where}: must be {what} in [{low:g}, "
                                       f"{high:g}], got {v!r}")
            return [float(x) for x in values] if count else float(v)

        step = get("sonar.scanning.step_deg", *SCAN_STEP_DEG)
        if abs(360.0 / step - round(360.0 / step)) > 1e-6:
            raise VehicleFileError(f"{file}: sonar.scanning.step_deg: must divide 360 (the "
                                   f"head comes back to the same bearings), got {step:g}")
        width_h, width_v = get("sonar.scanning.beam_width_deg", 0.1, 90.0, count=2)
        return cls(
            position=tuple(get("sonar.position", -5.0, 5.0, count=3)),
            min_range=get("sonar.min_range", 0.0, 10.0),
            noise=get("sonar.noise", 0.0, 1.0),
            noise_frac=get("sonar.noise_frac", 0.0, 0.5),
            short_return_prob=get("sonar.short_return_prob", 0.0, 0.5),
            long_return_prob=get("sonar.long_return_prob", 0.0, 0.5),
            beam_width=math.radians(get("sonar.fixed.beam_width_deg", 0.1, 90.0)),
            max_range=get("sonar.fixed.max_range", 0.5, 300.0),
            rate_hz=get("sonar.fixed.rate_hz", 0.1, 100.0),
            scan_step=math.radians(step),
            scan_width_h=math.radians(width_h),
            scan_width_v=math.radians(width_v),
            scan_max_range=get("sonar.scanning.max_range", 0.5, 300.0),
            scan_processing_s=get("sonar.scanning.processing_s", 0.0, 1.0),
        )


class Reading(NamedTuple):
    """One range of one beam: what a localiser needs of it."""

    t_s: float  #: board time of the frame it came with, s
    range_m: float  #: m; inf: nothing within max_range_m
    quaternion: tuple[float, float, float, float]  #: body x turned to the beam's axis (w, x, y, z)
    width_h_rad: float  #: full beam angle across, rad
    width_v_rad: float  #: full beam angle up and down, rad
    max_range_m: float  #: m
    sensor_id: int  #: DISTANCE_SENSOR.id
    orientation: int  #: MAV_SENSOR_ORIENTATION (CUSTOM for the scanning head)


class Sonar:
    """The SONAR of one vehicle (module docstring): :meth:`update` once a board frame.

    Parameters
    ----------
    world : World
    config : SonarConfig
    rng : numpy.random.Generator
        The sensors' generator: the fixed beams' range noise.
    head : str
        "fixed" or "scanning".
    seed : int
        The simulator's noise seed, ≥ 0: the SONAR's own stream (:func:`own_stream`).
    loop_hz : int
        Board frames per second.
    """

    def __init__(self, world: World, config: SonarConfig, rng: np.random.Generator,
                 head: str = "fixed", seed: int = 0, loop_hz: int = 100) -> None:
        if head not in HEADS:
            raise ValueError(f"sonar head must be one of {', '.join(HEADS)}, got {head!r}")
        c = config
        self.world, self.c, self.head = world, c, head
        self.own_rng = own_stream(seed)
        self.noise_rng = rng if head == "fixed" else self.own_rng
        self.beams = BEAMS if head == "fixed" else BEAMS[ALTIMETER_ID:]
        self._quats = [tuple(float(x) for x in quat_from_euler(0.0, p, y))
                       for _, y, p in self.beams]
        self._fixed_rays = np.concatenate(
            [cone_rays(y, p, c.beam_width, c.beam_width) for _, y, p in self.beams])
        self._every = max(1, round(loop_hz / c.rate_hz))
        self.frame_dt = 1.0 / loop_hz
        if head == "scanning":
            bearings = [k * c.scan_step for k in range(c.scan_steps)]
            self._scan_rays = np.stack([cone_rays(b, 0.0, c.scan_width_h, c.scan_width_v)
                                        for b in bearings])
            self._scan_quats = [tuple(float(x) for x in quat_from_euler(0.0, 0.0, b))
                                for b in bearings]
            self.scan_index = 0  #: the step the next ping looks along
            self.pings = 0  #: the scanning head's pings so far
        self.last_ranges: list[float] = []  #: the fixed beams' latest ranges, m

    def update(self, frame: int, pos_ned, R_nb) -> list[Reading]:
        """What the SONAR reports in board frame ``frame`` (1, 2, …) from the vehicle's
        position (NED, m) and attitude (R_nb, 9 floats row major): the fixed beams every
        ``loop_hz / rate_hz`` frames, and each ping of the scanning head that completed since
        the last frame."""
        t_s = frame * self.frame_dt
        out: list[Reading] = []
        if frame % self._every == 0:
            self.last_ranges = ranges = self.measure(pos_ned, R_nb)
            c = self.c
            out += [Reading(t_s, r, q, c.beam_width, c.beam_width, c.max_range, i, o)
                    for i, ((o, _, _), r, q) in enumerate(
                        zip(self.beams, ranges, self._quats, strict=True),
                        start=len(BEAMS) - len(self.beams))]
        if self.head == "scanning":
            # The head has pinged `pings` times by now: one every ping period from the start.
            due = int((t_s + 1e-9) / self.c.ping_period_s) - self.pings
            if due > 0:
                out += self._scan(t_s, due, pos_ned, R_nb)
        return out

    def measure(self, pos_ned, R_nb) -> list[float]:
        """Range of each fixed beam (the down beam alone with the scanning head), m, with
        noise and outliers; ``inf`` where nothing is within range."""
        c = self.c
        hits = self._cast(self._fixed_rays, pos_ned, R_nb, c.max_range)
        noise = self.noise_rng.standard_normal(len(self.beams))
        return self._observe(hits.reshape(len(self.beams), -1).min(axis=1), noise, c.max_range)

    def _scan(self, t_s: float, due: int, pos_ned, R_nb) -> list[Reading]:
        c, n = self.c, self.c.scan_steps
        steps = [(self.scan_index + k) % n for k in range(due)]
        hits = self._cast(self._scan_rays[steps].reshape(-1, 3), pos_ned, R_nb, c.scan_max_range)
        ranges = self._observe(hits.reshape(due, -1).min(axis=1),
                               self.own_rng.standard_normal(due), c.scan_max_range)
        self.scan_index = (self.scan_index + due) % n
        self.pings += due
        custom = mavlink.MAV_SENSOR_ROTATION_CUSTOM
        return [Reading(t_s, r, self._scan_quats[k], c.scan_width_h, c.scan_width_v,
                        c.scan_max_range, SCAN_ID, custom) for k, r in zip(steps, ranges,
                                                                           strict=True)]

    def _cast(self, rays_body: np.ndarray, pos_ned, R_nb, max_range: float) -> np.ndarray:
        """Ranges of body-frame rays from the transducers, m (inf: nothing in range)."""
        R = np.asarray(R_nb, dtype=float).reshape(3, 3)
        origin = np.asarray(pos_ned, dtype=float) + R @ np.asarray(self.c.position)
        return self.world.rays(origin, rays_body @ R.T, max_range)

    def _observe(self, nearest: np.ndarray, noise: np.ndarray, max_range: float) -> list[float]:
        """True nearest ranges → what the SONAR reads: noise, then the outliers."""
        c = self.c
        finite = np.isfinite(nearest)
        seen = np.where(finite, nearest, max_range)
        r = np.where(finite, np.maximum(0.0, seen + noise * (c.noise + c.noise_frac * seen)),
                     np.inf)
        if c.short_return_prob or c.long_return_prob:
            which, where = self.own_rng.random((2, len(r)))
            short = which < c.short_return_prob
            long = ~short & (which < c.short_return_prob + c.long_return_prob)
            seen = np.where(finite, r, max_range)
            r = np.where(short, c.min_range + where * np.maximum(seen - c.min_range, 0.0), r)
            far = r * (1.0 + where)
            r = np.where(long, np.where(far < max_range, far, np.inf), r)
        return r.tolist()

    def messages(self, mav, time_boot_ms: int, readings: list[Reading]) -> list:
        """DISTANCE_SENSOR messages for ``readings``, one each (module docstring)."""
        lo = int(self.c.min_range * 100)
        out = []
        for rd in readings:
            hi = int(rd.max_range_m * 100)
            r = rd.range_m
            cm = hi + 1 if not math.isfinite(r) else max(lo, min(hi, int(round(r * 100))))
            custom = rd.orientation == mavlink.MAV_SENSOR_ROTATION_CUSTOM
            out.append(mav.distance_sensor_encode(
                time_boot_ms, lo, hi, cm, mavlink.MAV_DISTANCE_SENSOR_ULTRASOUND, rd.sensor_id,
                rd.orientation, 255, rd.width_h_rad, rd.width_v_rad,
                list(rd.quaternion) if custom else [0.0, 0.0, 0.0, 0.0], 100))
        return out
