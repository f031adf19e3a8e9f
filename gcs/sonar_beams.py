"""What the SONAR's DISTANCE_SENSOR messages say to the station: which beam, its bearing, its
latest range.  The fixed beams are named by MAVLink's orientation codes; a scanning head's
beam (orientation CUSTOM) by the quaternion that turns body x to its axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rovcore.kinematics import R_nb_flat
from rovlink.protocol import mavlink

#: DISTANCE_SENSOR orientation of a fixed horizontal beam → its yaw from the bow, deg
SONAR_BEAMS = {getattr(mavlink, f"MAV_SENSOR_ROTATION_YAW_{a}"): a for a in range(45, 360, 45)}
SONAR_BEAMS[mavlink.MAV_SENSOR_ROTATION_NONE] = 0
SONAR_DOWN = mavlink.MAV_SENSOR_ROTATION_PITCH_270  #: the down beam (an altimeter)


@dataclass
class SonarBeam:
    """The latest range of one SONAR beam."""

    range_m: float  #: m; inf when nothing is within range
    max_m: float  #: the sensor's maximum range, m
    t_s: float  #: when it arrived, s
    bearing_deg: float = 0.0  #: a scanning head's: from the bow, to starboard, deg
    width_deg: float = 0.0  #: a scanning head's: its full width across, deg


def beam_bearing_deg(quaternion) -> float | None:
    """The bearing (from the bow, to starboard, 0..360 deg) of a DISTANCE_SENSOR's beam
    whose ``quaternion`` (w, x, y, z) turns body x to its axis; None when the beam is more
    than 45° from level (not a beam to draw from above) or the quaternion is not a rotation
    (all zeros: "invalid")."""
    w, x, y, z = (float(v) for v in quaternion)
    if not 0.9 < w * w + x * x + y * y + z * z < 1.1:
        return None
    R = R_nb_flat(w, x, y, z)
    ahead_x, ahead_y, ahead_z = R[0], R[3], R[6]  # body x turned: the beam's axis
    if abs(ahead_z) > math.hypot(ahead_x, ahead_y):
        return None
    return math.degrees(math.atan2(ahead_y, ahead_x)) % 360.0
