"""What the controllers read and write besides the estimate: the operator's input, the
references, the output.

All SI: m, s, rad.  The estimate is :class:`rovcore.state.Estimate`, as the estimator makes it.
The controllers know nothing of MAVLink; the autopilot fills these in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from control.config import RefLimits
from rovcore.kinematics import wrap_pi


@dataclass
class Pilot:
    """The operator's stick commands, each in [-1, 1] (MANUAL_CONTROL scaled by 1/1000).

    surge + forward, sway + starboard, heave + down, pitch + nose up, yaw + to starboard.
    """

    surge: float = 0.0
    sway: float = 0.0
    heave: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0

    def clamped(self) -> Pilot:
        """The same input with NaN → 0 and each axis within [-1, 1]."""
        return Pilot(*(0.0 if not math.isfinite(v) else max(-1.0, min(1.0, v))
                       for v in (self.surge, self.sway, self.heave, self.pitch, self.yaw)))


@dataclass
class References:
    """What the stabilised modes aim for (the original's decRef and LQRef in one)."""

    depth: float = 0.0  #: m
    pitch: float = 0.0  #: rad
    yaw: float = 0.0  #: rad
    pitch_rate: float | None = None  #: rad/s; when set, the decentralized pitch loop tracks it
    yaw_rate: float | None = None  #: rad/s; likewise for yaw
    u: float = 0.0  #: surge speed feed-forward, m/s
    v: float = 0.0  #: sway speed feed-forward, m/s
    d_dot: float = 0.0  #: depth rate feed-forward, m/s (decentralized)

    def clamped(self, limits: RefLimits) -> tuple[References, list[str]]:
        """These references within their ``limits``, and one message per field that was
        changed.

        Depth within [0, REF_DEPTH_MAX]; pitch within ±REF_PITCH_MAX; yaw wrapped to
        (-π, π]; rates within ±REF_RATE_MAX; speeds within ±REF_SPEED_MAX.  A non-finite value
        is replaced by the field's neutral value (0, or None for rates).
        """
        notes: list[str] = []

        def clamp(name: str, value, lo: float, hi: float, neutral):
            if value is None:
                return None
            if not math.isfinite(value):
                notes.append(f"{name} {value} is not finite; using {neutral}")
                return neutral
            c = max(lo, min(hi, value))
            if c != value:
                notes.append(f"{name} {value:g} clamped to {c:g}")
            return c

        depth_max, pitch_max = limits.depth_max_m, limits.pitch_max_rad
        rate_max, speed_max = limits.rate_max_rad_s, limits.speed_max_m_s
        yaw = self.yaw if math.isfinite(self.yaw) else None
        out = References(
            depth=clamp("depth", self.depth, 0.0, depth_max, 0.0),
            pitch=clamp("pitch", self.pitch, -pitch_max, pitch_max, 0.0),
            yaw=wrap_pi(yaw) if yaw is not None else clamp("yaw", self.yaw, 0, 0, 0.0),
            pitch_rate=clamp("pitch_rate", self.pitch_rate, -rate_max, rate_max, None),
            yaw_rate=clamp("yaw_rate", self.yaw_rate, -rate_max, rate_max, None),
            u=clamp("u", self.u, -speed_max, speed_max, 0.0),
            v=clamp("v", self.v, -speed_max, speed_max, 0.0),
            d_dot=clamp("d_dot", self.d_dot, -speed_max, speed_max, 0.0),
        )
        return out, notes


@dataclass
class Output:
    """What a controller step produced."""

    codes: list[int]  #: motor driver codes (T, yf, yr, zf, zr), 127 = stop
    tau: list[float] = field(default_factory=lambda: [0.0] * 5)  #: demanded (X, Y, Z, M, N)
    saturated: bool = False  #: the allocation had to scale a demand down
    fault: str = ""  #: why the motors were stopped, if they were
