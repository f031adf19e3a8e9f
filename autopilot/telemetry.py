"""Telemetry to the ground stations: HEARTBEAT, STATUSTEXT and the streams, each at its rate.

Rates come from the ``telemetry`` parameters (SR_*_HZ) and can be changed per message with
MAV_CMD_SET_MESSAGE_INTERVAL, as ArduPilot does.  The schedule (:class:`StreamSchedule`) runs
on board time, so the same streams come out in lockstep and in real time.  The encoders
(:class:`Telemetry`, mixed into the node) build each message from the last frame's state.
"""

from __future__ import annotations

import math

from rovlink.fastcodec import frame_packer
from rovlink.params import ParamRegistry
from rovlink.protocol import (
    DIALECT_VERSION,
    dialect_fingerprint,
    mavlink,
    pwm_us_of_code,
    statustext_bytes,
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


class Telemetry:
    """The node's messages to the ground stations (mixed into the node, whose state it reads)."""

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """Send a STATUSTEXT to the ground stations (UTF-8, cut to MAVLink's 50 bytes at the
        end of a character: :func:`rovlink.protocol.statustext_bytes`); during a frame, once
        its motor command is sent (the node's ``_frame``)."""
        if self._texts_held is not None:
            self._texts_held.append((text, severity))
        elif self.gcs:
            self.gcs.send(self.gcs.mav.statustext_encode(severity, statustext_bytes(text)))

    def _send_heartbeat(self) -> None:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0) | (
            mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED if self.refi.flight_mode.manual_input
            else mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED)
        state = (mavlink.MAV_STATE_CRITICAL if self.failsafes.active & ~mavlink.ROV_FS_BATT_LOW
                 else mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY)
        # GENERIC, not ARDUPILOTMEGA: pymavlink and MAVProxy name a submarine's modes by
        # ArduSub's table either way, and claiming ArduPilot would make QGroundControl load its
        # ArduSub plugin, which expects ArduSub's whole parameter set (docs/architecture.md).
        # mavlink_version carries the dialect's version, so logs say which mode table they use.
        self.gcs.send(self.gcs.mav.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE,
                                                    mavlink.MAV_AUTOPILOT_GENERIC, base,
                                                    self.refi.mode, state, DIALECT_VERSION))

    def _autopilot_version(self):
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
                                                     0, 0, self.sysid)

    def _forward(self, msg) -> None:
        m = self.gcs.mav
        self.gcs.send(m.distance_sensor_encode(
            msg.time_boot_ms, msg.min_distance, msg.max_distance, msg.current_distance,
            msg.type, msg.id, msg.orientation, msg.covariance, msg.horizontal_fov,
            msg.vertical_fov, list(msg.quaternion), msg.signal_quality))

    def _telemetry(self) -> None:
        if self.t_us // 1_000_000 != self._hb_second:
            self._hb_second = self.t_us // 1_000_000
            self._send_heartbeat()
        for name, value in self.buttons.reports(self.t_s):  # PilotGain, Lights1, ... (ArduSub's)
            self.gcs.send(self.gcs.mav.named_value_float_encode(self._ms, name.encode(), value))
        due = self.schedule.due(self.t_us)
        if self._status_due:
            self._status_due = False
            if mavlink.MAVLINK_MSG_ID_ROV_STATUS not in due:
                due.append(mavlink.MAVLINK_MSG_ID_ROV_STATUS)
        if due and self.frame is not None:
            encoders, send, send_values = self._stream_encoders, self.gcs.send, self.gcs.send_values
            for msg_id in due:
                m = encoders[msg_id]()
                if m.__class__ is tuple:
                    send_values(*m)
                else:
                    send(m)

    def _send_stream(self, msg_id: int) -> None:
        encode = self._stream_encoders.get(msg_id)
        if encode is not None and self.frame is not None:
            m = encode()
            if m.__class__ is tuple:
                self.gcs.send_values(*m)
            else:
                self.gcs.send(m)

    # The stream encoders: each builds its message from the state of the last frame. They are
    # bound once (a table built per frame cost more than the messages it sent). The streams of
    # 10 Hz and more return (packer, *values) for Endpoint.send_values, which skips building
    # a message object; the others return the message.

    @property
    def _ms(self) -> int:
        return self.t_us // 1000 & 0xFFFFFFFF

    def _enc_attitude(self):
        est = self.est
        return (_PACK_ATTITUDE, self._ms, est.roll_rad, est.pitch_rad, est.yaw_rad, est.p_rad_s,
                est.q_rad_s, est.r_rad_s)

    def _enc_attitude_quaternion(self):
        est = self.est
        return (_PACK_ATTITUDE_QUATERNION, self._ms, *est.quat_nb, est.p_rad_s, est.q_rad_s,
                est.r_rad_s)

    def _enc_rov_state(self):
        est, nan = self.est, math.nan
        return (_PACK_ROV_STATE, self.t_us, mavlink.ROV_STATE_ESTIMATE, est.quat_nb,
                (est.p_rad_s, est.q_rad_s, est.r_rad_s), (nan, nan, est.depth_m),
                (nan, nan, est.depth_rate_m_s), (nan, nan, nan))

    def _enc_vfr_hud(self):
        est = self.est
        return (_PACK_VFR_HUD, 0.0, 0.0, int(round(math.degrees(est.yaw_rad))) % 360, 0,
                -est.depth_m, -est.depth_rate_m_s)

    def _enc_local_position(self):
        est, nan = self.est, math.nan
        return _PACK_LOCAL_POSITION, self._ms, nan, nan, est.depth_m, nan, nan, est.depth_rate_m_s

    def _enc_sys_status(self):
        M = mavlink
        health = _SENSORS_PRESENT | M.MAV_SYS_STATUS_GEOFENCE  # no fence: never breached, as
        # ArduPilot reports it (MAVProxy says "fence breach" when the bit is missing)
        if not self.frame.healthy:
            health &= ~M.MAV_SYS_STATUS_AHRS
        if self.failsafes.active & (M.ROV_FS_BATT_LOW | M.ROV_FS_BATT_CRIT):
            health &= ~M.MAV_SYS_STATUS_SENSOR_BATTERY
        return self.gcs.mav.sys_status_encode(
            _SENSORS_PRESENT, _SENSORS_PRESENT, health, 0, _millivolts(self.frame.battery_min_v),
            -1, -1, 0,
            self.counters.board_bad & 0xFFFF, 0, 0, 0, 0)

    def _enc_battery(self):
        packs = [_millivolts(v) for v in self.frame.battery_v]
        mv = packs + [_MV_UNKNOWN] * (10 - len(packs))  # no reading yet: every cell unknown
        return self.gcs.mav.battery_status_encode(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LION, 32767, mv, -1, -1,
            -1, -1)

    def _enc_rov_status(self):
        f, h = self.frame, self.stepper.health
        return self.gcs.mav.rov_status_encode(
            self.t_us, self.refi.mode, int(self.armed), self.failsafes.active, int(f.leak),
            int(self.out.saturated), h.mag_rejected, h.acc_rejected,
            self.gcs.parser.bad_frames & 0xFFFFFFFF, f.battery_min_v, *self.board_outputs,
            self.refi.controller, self.mode_since_ms & 0xFFFFFFFF,
            self.mode_reason.encode("utf-8", "replace")[:40],
            thrusters_field(self.thrusters.states()))

    def _enc_scaled_pressure(self):
        return _PACK_SCALED_PRESSURE, self._ms, self.frame.pressure_pa[0] / 100.0, 0.0, 2500

    def _enc_scaled_pressure2(self):
        return _PACK_SCALED_PRESSURE2, self._ms, self.frame.pressure_pa[1] / 100.0, 0.0, 2500

    def _enc_raw_imu(self):
        imu = self._imu
        return (_PACK_RAW_IMU, imu.time_usec, imu.xacc, imu.yacc, imu.zacc, imu.xgyro, imu.ygyro,
                imu.zgyro, imu.xmag, imu.ymag, imu.zmag, imu.id, imu.temperature)

    def _enc_servo(self):
        codes = self.codes_sent  # what the board was sent (reversed motors mirrored)
        pwm = [pwm_us_of_code(c) for c in codes]
        return (_PACK_SERVO, self.t_us & 0xFFFFFFFF, 0, *pwm, 0, 0, 0)

    def _bind_stream_encoders(self) -> dict:
        """msg id → the bound method that encodes that stream's message now."""
        refi, sysid = self.refi, self.sysid
        return {
            mavlink.MAVLINK_MSG_ID_ATTITUDE: self._enc_attitude,
            mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self._enc_attitude_quaternion,
            mavlink.MAVLINK_MSG_ID_ROV_STATE: self._enc_rov_state,
            mavlink.MAVLINK_MSG_ID_VFR_HUD: self._enc_vfr_hud,
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self._enc_local_position,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self._enc_sys_status,
            mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: self._enc_battery,
            mavlink.MAVLINK_MSG_ID_ROV_STATUS: self._enc_rov_status,
            mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE: self._enc_scaled_pressure,
            mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE2: self._enc_scaled_pressure2,
            mavlink.MAVLINK_MSG_ID_RAW_IMU: self._enc_raw_imu,
            mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: self._enc_servo,
            mavlink.MAVLINK_MSG_ID_ROV_DEC_REF: lambda: refi.dec_ref_message(self.gcs.mav, sysid),
            mavlink.MAVLINK_MSG_ID_ROV_LQ_REF: lambda: refi.lq_ref_message(self.gcs.mav, sysid),
        }
