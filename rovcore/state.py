"""The vehicle's state as the estimator gives it and the controllers use it: one type.

The estimator fills it once per board frame and the controllers read it as it is; nothing
copies it field by field into another class.  Like PX4's uORB messages, every field says its
unit and its frame, and the names match the simulator's ground truth (ROV_STATE), so an
estimate and the truth compare directly.
"""

from __future__ import annotations

import math
from typing import NamedTuple

__all__ = ["Estimate"]


class Estimate(NamedTuple):
    """The state at one board frame.

    An immutable named tuple: a frozen dataclass costs several µs more per frame to build.

    Attributes
    ----------
    t_s : float
        Board time of the frame, s.
    quat_nb : tuple of 4 float
        Attitude (w, x, y, z), rotates body vectors into NED.
    roll_rad, pitch_rad, yaw_rad : float
        Zyx Euler angles, rad; yaw to true north in (−π, π].
    p_rad_s, q_rad_s, r_rad_s : float
        Body rates (gyro minus estimated bias), rad/s.
    depth_m : float
        Depth of the centre of gravity below the surface, m (NaN before any pressure).
    depth_rate_m_s : float
        Its rate, m/s (positive descending).
    surge_m_s : float
        Forward speed through the water, m/s (as estimated for the dynamic pressure).
    gyro_bias_rad_s, acc_bias_m_s2 : tuple of 3 float
        Estimated sensor biases.
    roll_sd_rad, pitch_sd_rad, yaw_sd_rad, depth_sd_m : float
        1-sigma uncertainties from the covariance.
    v_bus_v : float
        Battery bus voltage, V (the highest pack: they feed the bus through diodes); what
        the controllers scale their motor codes by. NaN when not measured.
    """

    t_s: float = 0.0
    quat_nb: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    p_rad_s: float = 0.0
    q_rad_s: float = 0.0
    r_rad_s: float = 0.0
    depth_m: float = 0.0
    depth_rate_m_s: float = 0.0
    surge_m_s: float = 0.0
    gyro_bias_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    acc_bias_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    roll_sd_rad: float = 0.0
    pitch_sd_rad: float = 0.0
    yaw_sd_rad: float = 0.0
    depth_sd_m: float = 0.0
    v_bus_v: float = 24.0

    @classmethod
    def of(cls, roll_rad: float = 0.0, pitch_rad: float = 0.0, yaw_rad: float = 0.0,
           p_rad_s: float = 0.0, q_rad_s: float = 0.0, r_rad_s: float = 0.0,
           depth_m: float = 0.0, depth_rate_m_s: float = 0.0, v_bus_v: float = 24.0,
           t_s: float = 0.0) -> Estimate:
        """An estimate from the values the controllers read, in that order (for tests,
        benchmarks and the truth); the quaternion follows from the angles, the
        uncertainties are 0."""
        from rovcore.kinematics import quat_from_euler

        q = tuple(float(c) for c in quat_from_euler(roll_rad, pitch_rad, yaw_rad))
        return cls(t_s, q, roll_rad, pitch_rad, yaw_rad, p_rad_s, q_rad_s, r_rad_s, depth_m,
                   depth_rate_m_s, v_bus_v=v_bus_v)

    def finite(self) -> bool:
        """Whether every field the controllers use is a finite number (a NaN must never
        reach a motor)."""
        # A sum is finite only if every term is (inf - inf is NaN): one test, every frame.
        return math.isfinite(self.roll_rad + self.pitch_rad + self.yaw_rad + self.p_rad_s
                             + self.q_rad_s + self.r_rad_s + self.depth_m + self.depth_rate_m_s
                             + self.v_bus_v)
