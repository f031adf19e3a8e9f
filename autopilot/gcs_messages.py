"""What the ground stations send the node: commands, modes, sticks, references, calibrations.

A mixin of :class:`autopilot.node.Autopilot`; every command is answered by a COMMAND_ACK whose
result says why it was refused, with a STATUSTEXT that gives the reason in words.  The
parameters (PARAM_*) go to :class:`rovlink.param_server.ParamServer`, the log requests (LOG_*)
to :class:`autopilot.onboard_logs.OnboardLogs`; the set-up commands (motor test, compass
calibration) to their modules, :mod:`autopilot.motor_test` and :mod:`autopilot.mag_cal`,
through the node's ``setup_commands``.
"""

from __future__ import annotations

import math

from autopilot.ftp import nak_for
from autopilot.modes import MODE_LIST, SURFACE
from autopilot.onboard_logs import LOG_REQUESTS
from control.types import Pilot
from rovlink.protocol import COMP_AUTOPILOT, mavlink

UNSUPPORTED_QUIET_S = 10.0  #: board s before the same refusal is said again
_HOME = mavlink.MAVLINK_MSG_ID_HOME_POSITION
_GLOBAL_ORIGIN = mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN
ARM_FORCE_MAGIC = 21196  # MAVLink's param2 for "force", as ArduPilot uses it
ACCEPTED, DENIED, UNSUPPORTED, FAILED = (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED,
                                         mavlink.MAV_RESULT_UNSUPPORTED, mavlink.MAV_RESULT_FAILED)


class GcsMessages:
    """Handling of ground-station messages (mixed into the node, whose state it uses)."""

    def __init__(self) -> None:
        self._input_refused_s = -math.inf  #: board time of the last "refused" STATUSTEXT
        self._refusals_said: dict[tuple[int, str], float] = {}  #: (command, reason) → board s

    def handle_gcs_message(self, msg) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS:
                sysid = msg.get_srcSystem()
                self.stations_heard_s[sysid] = self.t_s  # any station's (a motor test's asker)
                if sysid == self.params["SYSID_MYGCS"]:  # only its beats count for the failsafe
                    self.my_gcs_heard_s[(sysid, msg.get_srcComponent())] = self.t_s
            return
        if self.param_server:
            refused = self.param_server.refused
            if self.param_server.handle(msg):  # a refused PARAM_SET counts as any refusal
                self.counters.commands_refused += self.param_server.refused - refused
                return
        target = getattr(msg, "target_system", getattr(msg, "target", 0))
        if target not in (0, self.sysid):
            return  # for another vehicle
        if kind == "COMMAND_LONG":
            if msg.target_component not in (0, COMP_AUTOPILOT):
                return  # for another component of this vehicle (its camera: component 100)
            self._command_long(msg)
        elif kind == "SET_MODE":
            self._ack(msg, mavlink.MAV_CMD_DO_SET_MODE, *self._mode_request(msg.custom_mode))
        elif kind == "MANUAL_CONTROL":
            if self._not_my_gcs(msg):  # only SYSID_MYGCS flies
                return
            pitch_on = msg.enabled_extensions & 0x01
            bad = _manual_control_problem(msg.x, msg.y, msg.z, msg.r, msg.s if pitch_on else 0)
            if bad:  # dropped whole: the sticks stay as they were, and go neutral if it lasts
                self.refuse_input(f"MANUAL_CONTROL refused: {bad}")
                return
            heave = -(msg.z - 500) / 500.0  # ArduSub: z 0..1000, 500 neutral, > 500 up
            pitch = msg.s / 1000.0 if pitch_on else 0.0
            sticks = Pilot(msg.x / 1000.0, msg.y / 1000.0, heave, pitch, msg.r / 1000.0)
            buttons = msg.buttons | msg.buttons2 << 16  # ArduSub's 32 buttons
            self.refi.set_pilot(self.buttons.manual_control(sticks, buttons, self.t_s), self.t_s)
        elif kind == "RC_CHANNELS_OVERRIDE":  # MAVProxy's `rc` and joystick module
            if self._not_my_gcs(msg):
                return
            sticks, bad = rc_override_sticks(msg)
            if bad:
                self.refuse_input(f"RC override refused: {bad}")
            elif sticks is not None:  # the buttons stay as the last MANUAL_CONTROL held them
                self.refi.set_pilot(self.buttons.manual_control(sticks, self.buttons.held,
                                                                self.t_s), self.t_s)
        elif kind == "FILE_TRANSFER_PROTOCOL":  # no files here: refuse at once (autopilot/ftp.py)
            reply = nak_for(msg.payload)
            if reply is not None and self.gcs:
                self.gcs.send(self.gcs.mav.file_transfer_protocol_encode(
                    0, msg.get_srcSystem(), msg.get_srcComponent(), reply))
        elif kind == "TIMESYNC":
            self._timesync(msg)
        elif kind in LOG_REQUESTS and self.onboard_logs is not None:
            self.onboard_logs.handle(msg, self.armed)
        elif kind == "ROV_MOTOR_MANUAL":
            if self._not_my_gcs(msg):
                return
            self.refi.set_manual_motors(list(msg.thrust), self.t_s)
        elif kind in ("ROV_DEC_REF", "ROV_LQ_REF"):
            notes = (self.refi.set_dec_ref(msg) if kind == "ROV_DEC_REF"
                     else self.refi.set_lq_ref(msg))
            for note in notes:
                self.counters.references_clamped += 1
                self.statustext(f"ref {note}", mavlink.MAV_SEVERITY_WARNING)

    def _timesync(self, msg) -> None:
        """Answer a TIMESYNC request as ArduPilot does: a request has tc1 = 0; the answer has
        tc1 = our time, ns, and the asker's ts1 as it came, on the GCS link (all its stations
        hear it; each knows its own ts1).  Answers (tc1 ≠ 0) are ignored: we ask nothing.

        Our time is the **board time** of the last frame (RAW_IMU's ``time_usec``), the
        clock every timer, stream and stamp of this node runs on (``time_boot_ms`` of
        ATTITUDE, ROV_STATE's ``time_usec``): in lockstep the simulated time, in real time
        the board's own clock.  So a station's offset from the exchange maps our stamps to its
        clock; its round trip (now − ts1, on its own clock) is the link's latency whatever our
        clock is.  It steps once a frame (10 ms) and stands still while the board is silent.
        Before the first frame it is 0, sent as 1 ns, since tc1 = 0 would read as a request.
        """
        if msg.tc1 != 0 or not self.gcs:
            return
        tc1_ns = max(1, self.t_us * 1000)
        self.gcs.send(self.gcs.mav.timesync_encode(tc1_ns, msg.ts1))

    def _command_long(self, msg) -> None:
        cmd, p1, p2 = msg.command, msg.param1, msg.param2
        if not all(math.isfinite(v) for v in (p1, p2, msg.param3, msg.param4)):
            self._ack(msg, cmd, DENIED, "refused: a parameter is not finite")
            return
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if p1 not in (0.0, 1.0):
                self._ack(msg, cmd, DENIED, "arm: param1 must be 1 (arm) or 0 (disarm)")
                return
            self._ack(msg, cmd, *self.arm(p1 == 1.0, force=p2 == ARM_FORCE_MAGIC))
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            if not int(p1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                self._ack(msg, cmd, DENIED, "set mode: use a custom mode (MANUAL, ALT_HOLD, ...)")
                return
            self._ack(msg, cmd, *self._mode_request(p2))
        elif cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.set_mode(SURFACE, reason="emergency command")
            self._ack(msg, cmd, ACCEPTED, "")
        elif cmd == mavlink.MAV_CMD_DO_FLIGHTTERMINATION:
            if p1 >= 0.5:
                self.motor_test.stop("terminated")
                self.arm(False)
                self.statustext("TERMINATED: motors stopped, disarmed",
                                mavlink.MAV_SEVERITY_EMERGENCY)
            self._ack(msg, cmd, ACCEPTED, "")
        elif cmd == mavlink.MAV_CMD_DO_SET_RELAY:
            self._relay(msg, cmd, p1, p2)
        elif cmd == mavlink.MAV_CMD_PREFLIGHT_CALIBRATION:
            self._ack(msg, cmd, *self._calibration(msg))
        elif cmd in self.setup_commands:  # motor test, compass calibration (their modules)
            self._ack(msg, cmd, *self.setup_commands[cmd](msg))
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            ok = self.telemetry.schedule.set_interval(int(p1), p2)
            self._ack(msg, cmd, ACCEPTED if ok else UNSUPPORTED,
                      "" if ok else f"message {int(p1)} is not a stream of this vehicle")
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES or (
                cmd == mavlink.MAV_CMD_REQUEST_MESSAGE
                and int(p1) == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION):
            if cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES and p1 != 1.0:
                self._ack(msg, cmd, DENIED, "capabilities: param1 must be 1")
                return
            self._ack(msg, cmd, ACCEPTED, "")  # ACK first, then the message, as ArduPilot does
            if self.telemetry:
                self.gcs.send(self.telemetry.autopilot_version())
        elif cmd == mavlink.MAV_CMD_GET_HOME_POSITION or (
                cmd == mavlink.MAV_CMD_REQUEST_MESSAGE and int(p1) in (_HOME, _GLOBAL_ORIGIN)):
            self._ack(msg, cmd, ACCEPTED, "")  # where the map is on Earth: known from the start
            if self.telemetry:
                origin = cmd == mavlink.MAV_CMD_REQUEST_MESSAGE and int(p1) == _GLOBAL_ORIGIN
                self.gcs.send(self.telemetry.global_origin() if origin else self.telemetry.home())
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            stream = self.telemetry is not None and self.telemetry.is_stream(int(p1))
            if stream and self.telemetry.send_stream(int(p1), self.status()):
                self._ack(msg, cmd, ACCEPTED, "")
            elif stream:
                self._ack(msg, cmd, mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "no board frames yet")
            else:
                self._ack(msg, cmd, UNSUPPORTED, f"message {int(p1)} cannot be requested")
        else:
            self._ack(msg, cmd, UNSUPPORTED, f"command {cmd} is not supported")

    def _mode_request(self, custom_mode: float, by: str = "GCS") -> tuple[int, str]:
        mode = int(custom_mode) if math.isfinite(custom_mode) else -1
        if mode != custom_mode:
            return DENIED, f"no mode {custom_mode:g}: " + MODE_LIST
        refused = self.set_mode(mode, reason=f"by {by}")
        return (DENIED, refused) if refused else (ACCEPTED, "")

    def _calibration(self, msg) -> tuple[int, str]:
        """MAV_CMD_PREFLIGHT_CALIBRATION: param5 = 2 levels (QGC's "level horizon"), param3 = 1
        calibrates p_atm (the "pressure" calibration); both only while disarmed and at rest."""
        level, pressure = msg.param5 == 2, msg.param3 == 1
        others = (msg.param1, msg.param2, msg.param4, msg.param6, msg.param7)
        if not (level or pressure) or any(others) or msg.param5 not in (0, 2) or \
                msg.param3 not in (0, 1):
            return UNSUPPORTED, "calibration: only level (param5=2) and pressure (param3=1)"
        if self.armed:
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "calibration: disarm first"
        frames_per_s = max(1, round(1.0 / self.stepper.dt_s))
        level_samples, surface_frames = 2 * frames_per_s if level else 0, \
            frames_per_s if pressure else 0
        self.stepper.calibrate(level_samples, surface_frames)
        self.changes.calibration_started(level_samples, surface_frames)
        self.statustext("calibrating: hold still, floating at the surface"
                        if pressure else "calibrating level: hold the vehicle still, upright")
        return ACCEPTED, ""

    def _relay(self, msg, cmd: int, instance: float, setting: float) -> None:
        index = int(instance)
        if index != instance or not 0 <= index <= 4 or setting not in (0.0, 1.0):
            self._ack(msg, cmd, DENIED, "relay: instance 0-2 motors, 3-4 lamps; setting 0 or 1")
            return
        if index < 3:
            self.relays = self.relays | (1 << index) if setting else self.relays & ~(1 << index)
        else:
            bit = 1 << (index - 3)
            self.lamps = self.lamps | bit if setting else self.lamps & ~bit
        self._ack(msg, cmd, ACCEPTED, "")

    def _not_my_gcs(self, msg) -> bool:
        """Whether ``msg`` (pilot input) comes from a system other than SYSID_MYGCS; such input
        is ignored, counted and said once in UNSUPPORTED_QUIET_S board seconds per sender."""
        sender, mine = msg.get_srcSystem(), int(self.params["SYSID_MYGCS"])
        if sender == mine:
            return False
        self.counters.not_my_gcs += 1
        key = (msg.get_msgId(), f"from {sender}")
        if self.t_s - self._refusals_said.get(key, -math.inf) >= UNSUPPORTED_QUIET_S:
            self._refusals_said[key] = self.t_s
            self.statustext(f"{msg.get_type()} from {sender} ignored: SYSID_MYGCS {mine}",
                            mavlink.MAV_SEVERITY_WARNING)
        return True

    def refuse_input(self, reason: str) -> None:
        """Count a refused stream input and say why, once a board second at most (a pad that
        sends garbage at 25 Hz must not flood the ground station)."""
        self.counters.commands_refused += 1
        if self.t_s - self._input_refused_s >= 1.0:
            self._input_refused_s = self.t_s
            self.statustext(reason, mavlink.MAV_SEVERITY_WARNING)

    def _ack(self, msg, command: int, result: int, reason: str) -> None:
        """COMMAND_ACK of ``command`` to the station that sent ``msg`` (with two stations on
        the link, each must know whose command was answered); a refusal is counted and its
        reason said."""
        if result != ACCEPTED:
            self.counters.commands_refused += 1
            # Every refusal is ACKed and counted; its reason is said once per UNSUPPORTED_QUIET_S
            # per command and reason: stock ground stations poll what we do not support
            # (MAVProxy asks for the home position every few seconds).
            said = self._refusals_said.get((command, reason), -math.inf)
            if reason and self.t_s - said >= UNSUPPORTED_QUIET_S:
                self._refusals_said[(command, reason)] = self.t_s
                self.statustext(reason, mavlink.MAV_SEVERITY_WARNING)
        if self.gcs:
            self.gcs.send(self.gcs.mav.command_ack_encode(command, result, 0, 0,
                                                          msg.get_srcSystem(),
                                                          msg.get_srcComponent()))


#: RC_CHANNELS_OVERRIDE as ArduSub reads it (its default RCMAP): channel → stick, the sign
#: that makes our Pilot's sense (+ heave pushes down, so throttle up is negative heave).
RC_STICKS = (("pitch", "chan1_raw", 1), ("heave", "chan3_raw", -1), ("yaw", "chan4_raw", 1),
             ("surge", "chan5_raw", 1), ("sway", "chan6_raw", 1))
RC_NEUTRAL_US, RC_HALF_RANGE_US = 1500, 400  #: 1100..1900 µs is full deflection
RC_RELEASED = (0, 65535)  #: "released" and "ignore this channel": the stick is neutral


def rc_override_sticks(msg) -> tuple[Pilot | None, str]:
    """The sticks an RC_CHANNELS_OVERRIDE gives, and why it is refused ("" if it is not).

    Returns
    -------
    (Pilot or None, str)
        None when every stick channel is released (nothing to fly); a channel outside
        800-2200 µs refuses the whole message.
    """
    axes, any_set = {}, False
    for axis, field, sign in RC_STICKS:
        us = getattr(msg, field)
        if us in RC_RELEASED:
            axes[axis] = 0.0
            continue
        if not 800 <= us <= 2200:
            return None, f"ch{field[4:-4]}={us} us not in 800-2200"
        any_set = True
        axes[axis] = sign * max(-1.0, min(1.0, (us - RC_NEUTRAL_US) / RC_HALF_RANGE_US))
    return (Pilot(**axes) if any_set else None), ""


def _manual_control_problem(x: int, y: int, z: int, r: int, s: int) -> str:
    """Why a MANUAL_CONTROL's axes are out of ArduSub's ranges (x, y, r, s within ±1000, z
    within 0..1000), or ""."""
    for name, value, lo in (("x", x, -1000), ("y", y, -1000), ("z", z, 0), ("r", r, -1000),
                            ("s", s, -1000)):
        if not lo <= value <= 1000:
            return f"{name}={value} not in [{lo}, 1000]"
    return ""
