"""The simulated vehicle turned by hand, as an operator turns it for a compass calibration.

A compass calibration needs the vehicle turned (and it must be disarmed, so its thrusters
cannot do it): :class:`HandTurns` sets the plant's attitude at every frame from a script — nose
down to -20°, a full turn and a bit, nose up to +20°, another turn, back level — with the body
rates that go with it, so the gyros and the estimator see the same motion the compass does.
The position is held where the vehicle was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class HandTurns:
    """The script: tilt, turn, tilt, turn, level (all in simulated time)."""

    pitch_deg: float = 20.0  #: nose down to minus this for the first turn, up to it for the second
    yaw_rate_deg_s: float = 30.0  #: "slowly": 12 s a turn
    turn_s: float = 13.0  #: a turn and a bit, so every heading sector fills
    tilt_s: float = 2.0  #: each change of pitch

    @property
    def duration_s(self) -> float:
        """How long the whole script takes, s."""
        return 2 * self.turn_s + 4 * self.tilt_s

    def attitude(self, t_s: float) -> tuple[float, float, float, float]:
        """(pitch, yaw, pitch rate, yaw rate) at ``t_s`` s into the script, rad and rad/s."""
        tilt, turn = self.tilt_s, self.turn_s
        pitch_max, yaw_rate = math.radians(self.pitch_deg), math.radians(self.yaw_rate_deg_s)
        legs = (  # (duration, pitch from, pitch to, turning)
            (tilt, 0.0, -pitch_max, False), (turn, -pitch_max, -pitch_max, True),
            (2 * tilt, -pitch_max, pitch_max, False), (turn, pitch_max, pitch_max, True),
            (tilt, pitch_max, 0.0, False))
        yaw, start = 0.0, 0.0
        for length, p0, p1, turning in legs:
            into = min(max(t_s - start, 0.0), length)
            if t_s < start + length:
                rate = (p1 - p0) / length
                return p0 + rate * into, yaw + (yaw_rate * into if turning else 0.0), \
                    rate, yaw_rate if turning else 0.0
            yaw += yaw_rate * length if turning else 0.0
            start += length
        return 0.0, yaw, 0.0, 0.0

    def apply(self, sim, t_s: float, pos_ned) -> None:
        """Put the plant of ``sim`` in the script's attitude at ``t_s``, held at ``pos_ned``.

        Body rates from the Euler rates at zero roll: p = -ψ̇ sin θ, q = θ̇, r = ψ̇ cos θ.
        """
        pitch, yaw, pitch_rate, yaw_rate = self.attitude(t_s)
        nu = (0.0, 0.0, 0.0, -yaw_rate * math.sin(pitch), pitch_rate,
              yaw_rate * math.cos(pitch))
        sim.plant.reset(pos_ned, (0.0, pitch, yaw), nu)


def turn_by_hand(vehicle, script: HandTurns | None = None) -> None:
    """Step a :class:`rovtest.autotest.AutoTest` (or any Lockstep) through ``script``."""
    script = script or HandTurns()
    pos, start = vehicle.sim.truth().pos_ned, vehicle.t
    while vehicle.t - start < script.duration_s:
        script.apply(vehicle.sim, vehicle.t - start, pos)
        vehicle.step()
