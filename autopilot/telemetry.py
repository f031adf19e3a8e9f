"""Telemetry streams to the ground stations, each at its own rate.

Rates come from the ``telemetry`` parameters (SR_*_HZ) and can be changed per message with
MAV_CMD_SET_MESSAGE_INTERVAL, as ArduPilot does.  The schedule runs on board time, so the
same streams come out in lockstep and in real time.
"""

from __future__ import annotations

from rovlink.params import ParamRegistry
from rovlink.protocol import mavlink

#: message id → the parameter that sets its default rate
STREAMS = {
    mavlink.MAVLINK_MSG_ID_ATTITUDE: "SR_ATTITUDE_HZ",
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: "SR_ATTITUDE_HZ",
    mavlink.MAVLINK_MSG_ID_ROV_STATE: "SR_ATTITUDE_HZ",
    mavlink.MAVLINK_MSG_ID_VFR_HUD: "SR_DEPTH_HZ",
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: "SR_DEPTH_HZ",
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: "SR_STATUS_HZ",
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: "SR_STATUS_HZ",
    mavlink.MAVLINK_MSG_ID_ROV_STATUS: "SR_STATUS_HZ",
    mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE: "SR_SENSORS_HZ",
    mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE2: "SR_SENSORS_HZ",
    mavlink.MAVLINK_MSG_ID_RAW_IMU: "SR_SENSORS_HZ",
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: "SR_MOTORS_HZ",
    mavlink.MAVLINK_MSG_ID_ROV_DEC_REF: "SR_REFS_HZ",
    mavlink.MAVLINK_MSG_ID_ROV_LQ_REF: "SR_REFS_HZ",
}


class StreamSchedule:
    """Which streams are due at a given board time.

    Parameters
    ----------
    params : ParamRegistry
    """

    def __init__(self, params: ParamRegistry) -> None:
        self.params = params
        self.interval_us: dict[int, int] = {}  #: SET_MESSAGE_INTERVAL overrides, µs (-1 = off)
        self._next_us: dict[int, int] = {}
        self._periods: dict[int, int] = {}  # cache of period_us, valid for _version
        self._version = -1

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """Apply a SET_MESSAGE_INTERVAL: µs between messages, -1 off, 0 default.

        Returns False if the message is not one of the streams.
        """
        if msg_id not in STREAMS:
            return False
        if interval_us == 0:
            self.interval_us.pop(msg_id, None)
        else:
            self.interval_us[msg_id] = -1 if interval_us < 0 else int(interval_us)
        self._next_us.pop(msg_id, None)
        self._version = -1
        return True

    def period_us(self, msg_id: int) -> int:
        """Current period of a stream, µs; -1 when it is off."""
        if msg_id in self.interval_us:
            return self.interval_us[msg_id]
        hz = self.params[STREAMS[msg_id]]
        return -1 if hz <= 0 else int(1e6 / hz)

    def due(self, t_us: int) -> list[int]:
        """Stream ids to send at board time ``t_us``."""
        if self._version != self.params.version:  # the rates changed: re-read them once
            self._periods = {m: self.period_us(m) for m in STREAMS}
            self._periods = {m: p for m, p in self._periods.items() if p >= 0}
            self._version = self.params.version
        out = []
        for msg_id, period in self._periods.items():
            nxt = self._next_us.get(msg_id)
            if nxt is None or t_us >= nxt:
                out.append(msg_id)
                # Keep the phase (no drift) but never schedule into the past after a pause.
                self._next_us[msg_id] = max((nxt or t_us) + period, t_us + period // 2)
        return out
