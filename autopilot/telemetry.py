"""Telemetry to the ground stations: HEARTBEAT, STATUSTEXT and the streams, each at its rate.

Rates come from the ``telemetry`` parameters (SR_*_HZ) and can be changed per message with
MAV_CMD_SET_MESSAGE_INTERVAL, as ArduPilot does.  The schedule (:class:`StreamSchedule`) runs
on board time, so the same streams come out in lockstep and in real time.  The encoders
(:class:`Telemetry`) build each message from a :class:`Status`, the node's state as the frame
left it, and never read the node itself.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from rovcore.params import ParamRegistry
from rovcore.state import Estimate
from rovlink.endpoint import Endpoint
from rovlink.fastcodec import frame_packer
from rovlink.protocol import (
    DIALECT_VERSION,
    dialect_fingerprint,
    mavlink,
    pwm_us_of_code,
    thrusters_field,
)

# The streams of 10 Hz and more, packed without building message objects.
_PACK_ATTITUDE = frame_packer(mavlink.MAVLink_attitude_message)
_PACK_ATTITUDE_QUATERNION = frame_packer(mavlink.MAVLink_attitude_quaternion_message)
_PACK_ROV_STATE = frame_packer(mavlink.MAVLink_rov_state_message)
_PACK_VFR_HUD = frame_packer(mavlink.MAVLink_vfr_hud_message)
_PACK_LOCAL_POSITION = frame_packer(mavlink.MAVLink_local_position_ned_message)
_PACK_SERVO = frame_packer(mavlink.MAVLink_servo_output_raw_message)
_PACK_SCALED_PRESSURE = frame_packer(mavlink.MAVLink_scaled_pressure_message)
_PACK_SCALED_PRESSURE2 = frame_packer(mavlink.MAVLink_scaled_pressure2_message)
_PACK_RAW_IMU = frame_packer(mavlink.MAVLink_raw_imu_message)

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
        # The earliest _next_us of any stream: before it nothing is due, and due() returns at
        # once (about every other frame at the default rates). -1: not known, scan.
        self._earliest_us = -1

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
        self._earliest_us = -1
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
            self._earliest_us = -1
        elif 0 <= self._earliest_us and t_us < self._earliest_us:
            return []
        out = []
        next_us = self._next_us
        earliest = None
        for msg_id, period in self._periods.items():
            nxt = next_us.get(msg_id)
            if nxt is None or t_us >= nxt:
                out.append(msg_id)
                # Keep the phase (no drift) but never schedule into the past after a pause.
                nxt = next_us[msg_id] = max((nxt or t_us) + period, t_us + period // 2)
            if earliest is None or nxt < earliest:
                earliest = nxt
        self._earliest_us = -1 if earliest is None else earliest
        return out


def software_version() -> tuple[int, int, int]:
    """This package's version (major, minor, patch), (0, 0, 0) when not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        parts = version("rov-stack").split(".")
        return tuple((int(p) if p.isdigit() else 0) for p in (parts + ["0", "0"])[:3])
    except PackageNotFoundError:
        return (0, 0, 0)


_MV_UNKNOWN = 65535  #: MAVLink's UINT16_MAX: a voltage not known


#: SYS_STATUS sensor bits of this vehicle: the IMU, magnetometer, pressure, the estimator
#: (AHRS), the battery monitor and the motor outputs
_SENSORS_PRESENT = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
                    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                    | mavlink.MAV_SYS_STATUS_AHRS | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
                    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)


def _millivolts(v: float) -> int:
    """A voltage as MAVLink's uint16 mV; unknown (NaN, no reading yet) as UINT16_MAX."""
    return int(min(65534, v * 1000)) if v == v else _MV_UNKNOWN


@dataclass(slots=True)
class Status:
    """What the telemetry says of the node, taken once its frame's motor command is sent (the
    node's ``status()``): the encoders read this, never the node."""

    t_us: int  #: board time of the frame, µs
    mode: int  #: ROV_CUSTOM_MODE
    controller: int  #: ROV_CONTROLLER flying
    manual_input: bool  #: the mode's MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    armed: bool
    failsafes: int  #: ROV_FAILSAFE bits active
    est: Estimate
    frame: object  #: the frame stepper's Feedback (None before the first frame)
    imu: object  #: the frame's RAW_IMU, as the board sent it
    codes_sent: list[int]  #: the motor command's codes (reversed motors mirrored)
    saturated: bool  #: the controller asked for more than the thrusters give
    board_outputs: tuple[int, int, int]  #: (relays, lamps, state) as the board reports them
    board_bad: int  #: board frames damaged or unpaired
    gcs_bad: int  #: ground-station frames that did not parse
    mode_since_ms: int  #: board time the mode was entered, ms
    mode_reason: str
    thrusters: tuple[str, ...]  #: each thruster's verdict, in motor order
    mag_rejected: int  #: magnetometer samples the estimator rejected
    acc_rejected: int  #: accelerometer samples the estimator rejected


class Telemetry:
    """The node's messages to the ground stations: HEARTBEAT, the streams, AUTOPILOT_VERSION and
    the SONAR forwarded.

    Parameters
    ----------
    gcs : Endpoint
        The link to the ground stations.
    params : ParamRegistry
        ``telemetry`` group (the stream rates).
    references : object
        Encodes ROV_DEC_REF and ROV_LQ_REF: ``dec_ref_message(mav, sysid)`` and
        ``lq_ref_message(mav, sysid)`` (the node's ReferenceInterface).
    sysid : int
        The vehicle's system id (AUTOPILOT_VERSION's uid, the references' target).
    origin : tuple of float, optional
        Latitude and longitude, deg, of the pool map's (0, 0) on the water surface: the
        GPS_GLOBAL_ORIGIN and the HOME_POSITION (:meth:`global_origin`, :meth:`home`).
    """

    def __init__(self, gcs: Endpoint, params: ParamRegistry, references, sysid: int,
                 origin: tuple[float, float] = (0.0, 0.0)) -> None:
        self.gcs = gcs
        self.origin = origin
        self.schedule = StreamSchedule(params)
        self.status_due = True  #: a ROV_STATUS goes out with the next frame's streams
        self._hb_second = -1
        self._sysid = sysid
        refs = references
        # Bound once (a table built per frame cost more than the messages it sent). The streams
        # of 10 Hz and more return (packer, *values) for Endpoint.send_values, which skips
        # building a message object; the others return the message.
        self._encoders = {
            mavlink.MAVLINK_MSG_ID_ATTITUDE: _enc_attitude,
            mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _enc_attitude_quaternion,
            mavlink.MAVLINK_MSG_ID_ROV_STATE: _enc_rov_state,
            mavlink.MAVLINK_MSG_ID_VFR_HUD: _enc_vfr_hud,
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _enc_local_position,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: lambda s: _enc_sys_status(gcs.mav, s),
            mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: lambda s: _enc_battery(gcs.mav, s),
            mavlink.MAVLINK_MSG_ID_ROV_STATUS: lambda s: _enc_rov_status(gcs.mav, s),
            mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE: _enc_scaled_pressure,
            mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE2: _enc_scaled_pressure2,
            mavlink.MAVLINK_MSG_ID_RAW_IMU: _enc_raw_imu,
            mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: _enc_servo,
            mavlink.MAVLINK_MSG_ID_ROV_DEC_REF: lambda s: refs.dec_ref_message(gcs.mav, sysid),
            mavlink.MAVLINK_MSG_ID_ROV_LQ_REF: lambda s: refs.lq_ref_message(gcs.mav, sysid),
        }

    def is_stream(self, msg_id: int) -> bool:
        """Whether ``msg_id`` is one of the streams (MAV_CMD_REQUEST_MESSAGE can ask for it)."""
        return msg_id in self._encoders

    def send_frame(self, status: Status, named_values: Iterable[tuple[str, float]]) -> None:
        """A frame's telemetry: the HEARTBEAT once a board second, the NAMED_VALUE_FLOATs
        (PilotGain, Lights1, ..., ArduSub's names), and the streams due."""
        gcs, ms = self.gcs, _ms(status)
        if status.t_us // 1_000_000 != self._hb_second:
            self._hb_second = status.t_us // 1_000_000
            self.heartbeat(status)
        for name, value in named_values:
            gcs.send(gcs.mav.named_value_float_encode(ms, name.encode(), value))
        due = self.schedule.due(status.t_us)
        if self.status_due:
            self.status_due = False
            if mavlink.MAVLINK_MSG_ID_ROV_STATUS not in due:
                due.append(mavlink.MAVLINK_MSG_ID_ROV_STATUS)
        if due and status.frame is not None:
            encoders, send, send_values = self._encoders, gcs.send, gcs.send_values
            for msg_id in due:
                m = encoders[msg_id](status)
                if m.__class__ is tuple:
                    send_values(*m)
                else:
                    send(m)

    def encode(self, msg_id: int, status: Status):
        """Stream ``msg_id``'s message for ``status``: a message, or for the streams of 10 Hz
        and more (packer, *values) as :meth:`rovlink.endpoint.Endpoint.send_values` takes."""
        return self._encoders[msg_id](status)

    def send_stream(self, msg_id: int, status: Status) -> bool:
        """Send stream ``msg_id`` now (MAV_CMD_REQUEST_MESSAGE); False before the first
        frame, which it needs."""
        if status.frame is None:
            return False
        m = self._encoders[msg_id](status)
        if m.__class__ is tuple:
            self.gcs.send_values(*m)
        else:
            self.gcs.send(m)
        return True

    def heartbeat(self, status: Status) -> None:
        """Send a HEARTBEAT: the mode, armed or not, and MAV_STATE_CRITICAL while a failsafe
        (but a low battery) is active."""
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            mavlink.MAV_MODE_FLAG_SAFETY_ARMED if status.armed else 0) | (
            mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED if status.manual_input
            else mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED)
        state = (mavlink.MAV_STATE_CRITICAL if status.failsafes & ~mavlink.ROV_FS_BATT_LOW
                 else mavlink.MAV_STATE_ACTIVE if status.armed else mavlink.MAV_STATE_STANDBY)
        # GENERIC, not ARDUPILOTMEGA: pymavlink and MAVProxy name a submarine's modes by
        # ArduSub's table either way, and claiming ArduPilot would make QGroundControl load its
        # ArduSub plugin, which expects ArduSub's whole parameter set (docs/architecture.md).
        # mavlink_version carries the dialect's version, so logs say which mode table they use.
        self.gcs.send(self.gcs.mav.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE,
                                                    mavlink.MAV_AUTOPILOT_GENERIC, base,
                                                    status.mode, state, DIALECT_VERSION))

    def autopilot_version(self):
        """AUTOPILOT_VERSION: what this vehicle can do, and which software and dialect it runs.

        The capabilities are the protocol features it serves (float parameters, MAVLink 2,
        flight termination); the software version is the package's, as
        major.minor.patch in the high bytes with FIRMWARE_VERSION_TYPE_DEV; the custom version
        holds the first 8 bytes of the dialect's fingerprint, so a ground station can tell
        two builds of the dialect apart; uid is the system id.
        """
        caps = (mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2)
        major, minor, patch = software_version()
        sw = major << 24 | minor << 16 | patch << 8 | mavlink.FIRMWARE_VERSION_TYPE_DEV
        custom = list(bytes.fromhex(dialect_fingerprint()[:16]))
        return self.gcs.mav.autopilot_version_encode(caps, sw, 0, 0, 0, custom, [0] * 8, [0] * 8,
                                                     0, 0, self._sysid)

    def global_origin(self):
        """GPS_GLOBAL_ORIGIN: the map's (0, 0) on the water surface, whose altitude is taken
        as 0 m (a pool's height above the sea is no use under water)."""
        lat, lon = (round(v * 1e7) for v in self.origin)
        return self.gcs.mav.gps_global_origin_encode(lat, lon, 0)

    def home(self):
        """HOME_POSITION: the map's origin, where stock stations put home on their map (this
        vehicle's local frame is the map's, so home is at x = y = z = 0)."""
        lat, lon = (round(v * 1e7) for v in self.origin)
        return self.gcs.mav.home_position_encode(lat, lon, 0, 0.0, 0.0, 0.0,
                                                 [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0)

    def forward(self, msg) -> None:
        """Pass a DISTANCE_SENSOR of the board's (the SONAR) on, as it came."""
        m = self.gcs.mav
        self.gcs.send(m.distance_sensor_encode(
            msg.time_boot_ms, msg.min_distance, msg.max_distance, msg.current_distance,
            msg.type, msg.id, msg.orientation, msg.covariance, msg.horizontal_fov,
            msg.vertical_fov, list(msg.quaternion), msg.signal_quality))


# The stream encoders: each builds its message from a Status.

def _ms(s: Status) -> int:
    return s.t_us // 1000 & 0xFFFFFFFF


def _enc_attitude(s: Status):
    est = s.est
    return (_PACK_ATTITUDE, _ms(s), est.roll_rad, est.pitch_rad, est.yaw_rad, est.p_rad_s,
            est.q_rad_s, est.r_rad_s)


def _enc_attitude_quaternion(s: Status):
    est = s.est
    return (_PACK_ATTITUDE_QUATERNION, _ms(s), *est.quat_nb, est.p_rad_s, est.q_rad_s,
            est.r_rad_s)


def _enc_rov_state(s: Status):
    est, nan = s.est, math.nan
    return (_PACK_ROV_STATE, s.t_us, mavlink.ROV_STATE_ESTIMATE, est.quat_nb,
            (est.p_rad_s, est.q_rad_s, est.r_rad_s), (nan, nan, est.depth_m),
            (nan, nan, est.depth_rate_m_s), (nan, nan, nan))


def _enc_vfr_hud(s: Status):
    est = s.est
    return (_PACK_VFR_HUD, 0.0, 0.0, int(round(math.degrees(est.yaw_rad))) % 360, 0,
            -est.depth_m, -est.depth_rate_m_s)


def _enc_local_position(s: Status):
    est, nan = s.est, math.nan
    return _PACK_LOCAL_POSITION, _ms(s), nan, nan, est.depth_m, nan, nan, est.depth_rate_m_s


def _enc_sys_status(mav, s: Status):
    M = mavlink
    health = _SENSORS_PRESENT | M.MAV_SYS_STATUS_GEOFENCE  # no fence: never breached, as
    # ArduPilot reports it (MAVProxy says "fence breach" when the bit is missing)
    if not s.frame.healthy:
        health &= ~M.MAV_SYS_STATUS_AHRS
    if s.failsafes & (M.ROV_FS_BATT_LOW | M.ROV_FS_BATT_CRIT):
        health &= ~M.MAV_SYS_STATUS_SENSOR_BATTERY
    return mav.sys_status_encode(
        _SENSORS_PRESENT, _SENSORS_PRESENT, health, 0, _millivolts(s.frame.battery_min_v),
        -1, -1, 0, s.board_bad & 0xFFFF, 0, 0, 0, 0)


def _enc_battery(mav, s: Status):
    packs = [_millivolts(v) for v in s.frame.battery_v]
    mv = packs + [_MV_UNKNOWN] * (10 - len(packs))  # no reading yet: every cell unknown
    return mav.battery_status_encode(
        0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LION, 32767, mv, -1, -1,
        -1, -1)


def _enc_rov_status(mav, s: Status):
    f = s.frame
    return mav.rov_status_encode(
        s.t_us, s.mode, int(s.armed), s.failsafes, int(f.leak), int(s.saturated),
        s.mag_rejected, s.acc_rejected, s.gcs_bad & 0xFFFFFFFF, f.battery_min_v,
        *s.board_outputs, s.controller, s.mode_since_ms & 0xFFFFFFFF,
        s.mode_reason.encode("utf-8", "replace")[:40], thrusters_field(s.thrusters))


def _enc_scaled_pressure(s: Status):
    return _PACK_SCALED_PRESSURE, _ms(s), s.frame.pressure_pa[0] / 100.0, 0.0, 2500


def _enc_scaled_pressure2(s: Status):
    return _PACK_SCALED_PRESSURE2, _ms(s), s.frame.pressure_pa[1] / 100.0, 0.0, 2500


def _enc_raw_imu(s: Status):
    imu = s.imu
    return (_PACK_RAW_IMU, imu.time_usec, imu.xacc, imu.yacc, imu.zacc, imu.xgyro, imu.ygyro,
            imu.zgyro, imu.xmag, imu.ymag, imu.zmag, imu.id, imu.temperature)


def _enc_servo(s: Status):
    pwm = [pwm_us_of_code(c) for c in s.codes_sent]
    return (_PACK_SERVO, s.t_us & 0xFFFFFFFF, 0, *pwm, 0, 0, 0)
