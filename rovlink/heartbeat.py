"""HEARTBEAT sending.

It takes the time as an argument instead of reading a clock, so the same code runs against
wall time and against a lockstep simulator's time.
"""

from __future__ import annotations

from rovlink.protocol import mavlink


class HeartbeatSender:
    """Sends a HEARTBEAT every ``period_s`` seconds when polled.

    Parameters
    ----------
    endpoint : rovlink.endpoint.Endpoint
        Where to send.
    mav_type, autopilot : int
        HEARTBEAT.type and .autopilot (for example MAV_TYPE_SUBMARINE and MAV_AUTOPILOT_GENERIC).
    period_s : float
        Time between heartbeats, s (MAVLink's convention is 1 s).
    """

    def __init__(self, endpoint, mav_type: int, autopilot: int, period_s: float = 1.0) -> None:
        self.endpoint = endpoint
        self.mav_type = mav_type
        self.autopilot = autopilot
        self.period_s = period_s
        self.base_mode = 0
        self.custom_mode = 0
        self.system_status = mavlink.MAV_STATE_STANDBY
        self._next_s: float | None = None

    def poll(self, now_s: float) -> bool:
        """Send a heartbeat if one is due at ``now_s`` (s); return whether one was sent."""
        if self._next_s is not None and now_s < self._next_s:
            return False
        self.endpoint.send(
            self.endpoint.mav.heartbeat_encode(
                self.mav_type, self.autopilot, self.base_mode, self.custom_mode, self.system_status
            )
        )
        self._next_s = now_s + self.period_s if self._next_s is None else max(
            self._next_s + self.period_s, now_s
        )
        return True
