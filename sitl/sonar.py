"""A fixed multi-beam SONAR: eight horizontal beams around the vehicle and one down.

Each beam casts three rays (its axis and the upper and lower edges of its cone) against the
world and reports the nearest hit with range noise, as a DISTANCE_SENSOR message
with MAVLink's orientation codes, so stock tools show it.  A beam that sees
nothing within range reports ``max_distance + 1`` cm, ArduPilot's "out of range".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rovcore.world import World
from rovlink.protocol import mavlink

#: (MAV_SENSOR_ORIENTATION, yaw, pitch) of each beam in the body frame, rad.
BEAMS = tuple((getattr(mavlink, name), math.radians(yaw), math.radians(pitch))
              for name, yaw, pitch in (
                  ("MAV_SENSOR_ROTATION_NONE", 0, 0), ("MAV_SENSOR_ROTATION_YAW_45", 45, 0),
                  ("MAV_SENSOR_ROTATION_YAW_90", 90, 0), ("MAV_SENSOR_ROTATION_YAW_135", 135, 0),
                  ("MAV_SENSOR_ROTATION_YAW_180", 180, 0), ("MAV_SENSOR_ROTATION_YAW_225", 225, 0),
                  ("MAV_SENSOR_ROTATION_YAW_270", 270, 0), ("MAV_SENSOR_ROTATION_YAW_315", 315, 0),
                  ("MAV_SENSOR_ROTATION_PITCH_270", 0, -90)))


@dataclass(frozen=True)
class SonarConfig:
    """A small mechanical/multibeam imaging sonar of the Tritech Micron class."""

    position: tuple[float, float, float] = (0.80, 0.0, -0.08)  # m, body, on top of the bow
    beam_width: float = math.radians(6.0)  # rad, full cone angle
    min_range: float = 0.3  # m
    max_range: float = 20.0  # m
    noise: float = 0.02  # m, 1 σ, plus noise_frac of the range
    noise_frac: float = 0.005
    rate_hz: float = 4.0  # every beam


def _direction(yaw: float, pitch: float) -> tuple[float, float, float]:
    """Body-frame unit vector at ``yaw`` (to starboard) and ``pitch`` (up) from forward."""
    c = math.cos(pitch)
    return (c * math.cos(yaw), c * math.sin(yaw), -math.sin(pitch))


class Sonar:
    """Ray-casts the beams; :meth:`measure` gives one range per beam in m (inf = nothing)."""

    def __init__(self, world: World, config: SonarConfig, rng: np.random.Generator) -> None:
        self.world, self.c, self.rng = world, config, rng
        half = config.beam_width / 2
        # The vertical spread matters most: it is what sees the floor and the surface.
        self.rays = [[_direction(y, p + dp) for dp in (0.0, half, -half)] for _, y, p in BEAMS]

    def measure(self, pos_ned, R_nb) -> list[float]:
        """Range of each beam, m, with noise; ``inf`` where nothing is within range."""
        R = R_nb
        px, py, pz = self.c.position
        origin = (pos_ned[0] + R[0] * px + R[1] * py + R[2] * pz,
                  pos_ned[1] + R[3] * px + R[4] * py + R[5] * pz,
                  pos_ned[2] + R[6] * px + R[7] * py + R[8] * pz)
        # Every ray of every beam in one cast; a beam's range is its nearest ray's.
        dirs = [(R[0] * dx + R[1] * dy + R[2] * dz, R[3] * dx + R[4] * dy + R[5] * dz,
                 R[6] * dx + R[7] * dy + R[8] * dz) for rays in self.rays for dx, dy, dz in rays]
        hits = self.world.rays(origin, np.array(dirs), self.c.max_range).reshape(len(self.rays), -1)
        ranges = []
        noise = self.rng.standard_normal(len(self.rays)).tolist()
        for best, n in zip(hits.min(axis=1).tolist(), noise, strict=True):
            if math.isfinite(best):
                best = max(0.0, best + n * (self.c.noise + self.c.noise_frac * best))
            ranges.append(best)
        return ranges

    def messages(self, mav, time_boot_ms: int, ranges: list[float]) -> list:
        """DISTANCE_SENSOR messages for ``ranges`` (m), one per beam."""
        c = self.c
        lo, hi = int(c.min_range * 100), int(c.max_range * 100)
        out = []
        for i, ((orientation, _, _), r) in enumerate(zip(BEAMS, ranges, strict=True)):
            cm = hi + 1 if not math.isfinite(r) else max(lo, min(hi, int(round(r * 100))))
            out.append(mav.distance_sensor_encode(
                time_boot_ms, lo, hi, cm, mavlink.MAV_DISTANCE_SENSOR_ULTRASOUND, i, orientation,
                255, c.beam_width, c.beam_width, [0.0, 0.0, 0.0, 0.0], 100))
        return out
