"""The onboard autopilot: board link ↔ estimator ↔ reference interface ↔ controllers ↔ GCS.

**The board is the clock.**  Every board frame (ROV_BOARD_ANALOG, then RAW_IMU, which closes
it) gives one estimator step, one controller step and one ROV_MOTOR_COMMAND back.  Failsafe
timers and telemetry run on the board's time, so the same code runs in lockstep with the SITL
and in real time with the APM board; only "board silent" is measured on the wall clock.

**Towards the ground stations** (UDP; any number of GCSs; ``rov autopilot --help``):

- HEARTBEAT, MAV_TYPE_SUBMARINE, custom_mode = ROV_CUSTOM_MODE, MAV_STATE_CRITICAL while a
  failsafe is active;
- streams at their SR_*_HZ rates (:mod:`autopilot.telemetry`), changed with SET_MESSAGE_INTERVAL;
  DISTANCE_SENSOR from the SONAR forwarded as it comes; STATUSTEXT for every event;
- commands (each answered by a COMMAND_ACK whose result says why it was refused, with a
  STATUSTEXT giving the reason in words): MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_DO_SET_MODE
  (and SET_MODE), MAV_CMD_DO_SET_RELAY (instances 0–2 the motor relays, 3–4 the lamps),
  MAV_CMD_NAV_RETURN_TO_LAUNCH (emergency: SURFACE), MAV_CMD_DO_FLIGHTTERMINATION (stop the
  motors and disarm), MAV_CMD_SET_MESSAGE_INTERVAL, MAV_CMD_REQUEST_MESSAGE;
- MANUAL_CONTROL (x surge, y sway, z 0–1000 with 500 neutral and > 500 up as in ArduSub,
  r yaw, s pitch), ROV_MOTOR_MANUAL (per-motor), ROV_DEC_REF and ROV_LQ_REF (references), and
  the PARAM protocol for every parameter;
- optional MAVLink 2 signing with a key file: unsigned or wrongly signed frames are then
  refused and counted.

Motors move only while armed; disarmed, the motor relays are off and every code is 127.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

from autopilot.failsafe import BATT_CRIT, EST_UNHEALTHY, LEAK, PILOT_LOST, Failsafes, Inputs
from autopilot.persistence import save_changed_params
from autopilot.reference import (
    MANUAL,
    MODE_NAMES,
    STABILIZE_DEC,
    STABILIZE_LQ,
    SURFACE,
    ReferenceInterface,
)
from autopilot.telemetry import StreamSchedule
from control.decentralized import DecentralizedController
from control.lq import LQController
from control.manual import ManualMixer, motor_codes
from control.surface import SurfaceController
from control.types import Estimate, Output, Pilot
from estimator.ekf import AttitudeDepthEKF
from rovlink.endpoint import Endpoint
from rovlink.fastcodec import frame_packer
from rovlink.heartbeat import LinkMonitor
from rovlink.model import Motors
from rovlink.param_server import ParamServer
from rovlink.params import ParamRegistry, write_param_file
from rovlink.protocol import MOTOR_RELAY, MOTOR_STOP_CODE, mavlink
from rovlink.vehicle import Vehicle

RELAYS_ALL = 0b111

# What goes out every frame or every other, packed without building message objects.
_PACK_MOTOR_COMMAND = frame_packer(mavlink.MAVLink_rov_motor_command_message)
_PACK_ATTITUDE = frame_packer(mavlink.MAVLink_attitude_message)
_PACK_ATTITUDE_QUATERNION = frame_packer(mavlink.MAVLink_attitude_quaternion_message)
_PACK_ROV_STATE = frame_packer(mavlink.MAVLink_rov_state_message)
_PACK_VFR_HUD = frame_packer(mavlink.MAVLink_vfr_hud_message)
_PACK_LOCAL_POSITION = frame_packer(mavlink.MAVLink_local_position_ned_message)
_PACK_SERVO = frame_packer(mavlink.MAVLink_servo_output_raw_message)
ARM_FORCE_MAGIC = 21196  # MAVLink's param2 for "force", as ArduPilot uses it
ACCEPTED, DENIED, UNSUPPORTED, FAILED = (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED,
                                         mavlink.MAV_RESULT_UNSUPPORTED, mavlink.MAV_RESULT_FAILED)


@dataclass(slots=True)
class BoardFrame:
    """One board frame in SI, with the estimate made from it."""

    t_s: float  #: board time, s
    estimate: Estimate  #: what the controllers get
    q: tuple[float, float, float, float]  #: attitude (w, x, y, z), body → NED
    pressure_pa: tuple[float, float]  #: absolute, aft and bow ports
    battery_v: list[float]  #: the six packs, V
    battery_min_v: float
    leak: bool
    healthy: bool  #: the estimator is aligned, finite and confident enough to stabilise on


class BoardEstimator:
    """The estimator as the autopilot uses it: board counts in, a :class:`BoardFrame` out.

    Healthy means: aligned, every output finite, depth known, and roll and pitch
    uncertainties below EST_MAX_TILT_SD (the estimator would steer blind otherwise).
    """

    def __init__(self, params: ParamRegistry) -> None:
        self.params = params
        self.ekf = AttitudeDepthEKF(params)
        self._version = -1

    @property
    def health(self):
        """The EKF's health counters (:class:`estimator.ekf.Health`)."""
        return self.ekf.health

    def step(self, t_s, acc, gyro, mag, pressure, battery, leak,
             surge_force_N: float | None = None, motor_effort=None) -> BoardFrame:
        """Step the EKF on one frame of counts (with the thrusters' surge force, N, and each
        motor's effort, if known); convert the analog channels."""
        p, ekf = self.params, self.ekf
        if self._version != p.version:  # the scales, read once per registry change
            self._version = p.version
            self._volts_per_count = p["ADC_VREF"] / 1023.0
            self._pack_v_per_count = self._volts_per_count * p["BATT_DIVIDER"]
            self._tilt_sd = math.radians(p["EST_MAX_TILT_SD"])
            self._leak_wet_v = p["LEAK_V_WET"]
        ekf.step_counts(t_s, acc, gyro, mag, pressure, surge_force_N, motor_effort)
        e = ekf.estimate()
        k = self._pack_v_per_count
        packs = [c * k for c in battery]
        est = Estimate(e.roll_rad, e.pitch_rad, e.yaw_rad, e.p_rad_s, e.q_rad_s, e.r_rad_s,
                       e.depth_m, e.depth_rate_m_s, max(packs) if packs else math.nan)
        tilt_sd = self._tilt_sd
        healthy = (ekf.health.aligned and est.finite() and e.roll_sd_rad < tilt_sd
                   and e.pitch_sd_rad < tilt_sd)
        pa = ekf.convert.pressure(pressure)
        return BoardFrame(t_s, est, e.quat_nb, (pa[0], pa[1]), packs,
                          min(packs) if packs else math.nan,
                          leak * self._volts_per_count > self._leak_wet_v, healthy)


@dataclass
class Counters:
    """What the autopilot counted (reported in ROV_STATUS and by the benchmarks)."""

    frames: int = 0
    commands_refused: int = 0
    references_clamped: int = 0
    board_bad: int = 0


class Autopilot:
    """The onboard node (see the module docstring).

    Parameters
    ----------
    board : Endpoint
        Link to the APM board or the SITL (our identity: system id, component 1).
    gcs : Endpoint, optional
        Link to the ground stations (the same identity).
    params : ParamRegistry, optional
        Every parameter; default values from ``rovlink/parameters.toml``.
    vehicle : Vehicle, optional
        The model for the LQ controller and the allocation.
    param_file : path, optional
        Where parameter changes are kept (PARAM_SET, calibrations), as ArduPilot keeps them in
        EEPROM: the values that differ from the defaults, written at most once a board second
        after a change. Load it at the next start (``rov autopilot --params FILE``).
    """

    def __init__(self, board: Endpoint, gcs: Endpoint | None = None,
                 params: ParamRegistry | None = None, vehicle: Vehicle | None = None,
                 param_file: str | Path | None = None) -> None:
        self.board, self.gcs = board, gcs
        self.params = params or ParamRegistry()
        self.vehicle = vehicle or Vehicle.load()
        self.sysid = board.system_id
        self.refi = ReferenceInterface(self.params)
        self.estimator = BoardEstimator(self.params)
        self.dec = DecentralizedController(self.params, self.vehicle)
        self.lq = LQController(self.params, self.vehicle)
        self.surface = SurfaceController(self.params, self.vehicle)
        self.mixer = ManualMixer(self.params, self.vehicle)
        self.failsafes = Failsafes(self.params)
        self.schedule = StreamSchedule(self.params)
        self.gcs_monitor = LinkMonitor(timeout_s=self.params["FS_GCS_TIMEOUT"])
        self.param_server = ParamServer(self.params, gcs) if gcs else None
        self.armed = False
        self.relays = RELAYS_ALL  #: motor relays to power while armed
        self.lamps = 0
        self.counters = Counters()
        self.t_s = 0.0  #: board time of the last frame, s
        self.t_us = 0
        self._start_s: float | None = None
        self._last_frame_wall = time.monotonic()
        self._analog = None  #: the last ROV_BOARD_ANALOG
        self._imu = None
        self.frame: BoardFrame | None = None  #: the last frame's SI values
        self.est = Estimate()
        self.out = Output([MOTOR_STOP_CODE] * 5)
        self._seq = 0
        self._last_dt = 0.01
        self._status_due = True
        self._hb_second = -1
        self._calibrating = False
        self.param_file = Path(param_file) if param_file else None
        self._params_saved = (self.params.version, -1.0)  # (version, board time) last saved
        #: (relays, lamps, state) as the board reports them; state 0 unknown, 1 running,
        #: 2 its watchdog holds everything off
        self.board_outputs = (0, 0, 0)
        self.motors = Motors(self.vehicle)  #: what the motors do: the estimator's known inputs
        self._sent_codes = [MOTOR_STOP_CODE] * 5  #: codes last sent, a stop where relays are off
        self._stream_encoders = self._bind_stream_encoders()

    # ---- links -------------------------------------------------------------------------

    def process_board(self, timeout_s: float = 0.0) -> int:
        """Handle what the board sent (waiting up to ``timeout_s`` s); return frames stepped."""
        frames = 0
        bad_before = self.board.parser.bad_frames
        for msg in self.board.recv(timeout_s):
            kind = msg.get_type()
            if kind == "RAW_IMU":
                self._imu = msg
                self._frame()
                frames += 1
            elif kind == "ROV_BOARD_ANALOG":
                self._analog = msg
            elif kind == "ROV_BOARD_STATUS":
                self._board_status(msg)
            elif kind == "DISTANCE_SENSOR" and self.gcs:
                self._forward(msg)
        self.counters.board_bad += self.board.parser.bad_frames - bad_before
        return frames

    def _board_status(self, msg) -> None:
        """What the board says its outputs are: reported to the GCS, and a watchdog trip is an
        alarm (the board cut everything: we went quiet for 20 of its loops). A board starts
        tripped, until our first command: that is no alarm."""
        state = (msg.relays, msg.lamps, 2 if msg.watchdog_tripped else 1)
        if state != self.board_outputs:
            if state[2] == 2 and self.board_outputs[2] == 1:  # not the boot state: a trip
                self.statustext("board watchdog tripped: motors, relays, lamps off",
                                mavlink.MAV_SEVERITY_CRITICAL)
            self.board_outputs = state
            self._status_due = True

    def process_gcs(self, timeout_s: float = 0.0) -> None:
        """Handle what the ground stations sent."""
        if not self.gcs:
            return
        for msg in self.gcs.recv(timeout_s):
            try:
                self._gcs_message(msg)
            except Exception as e:  # a bad command must never stop the vehicle's loop
                self.counters.commands_refused += 1
                self.statustext(f"refused {msg.get_type()}: {type(e).__name__}",
                                mavlink.MAV_SEVERITY_WARNING)

    def run(self, duration_s: float | None = None) -> None:
        """Serve both links in real time until interrupted (or for ``duration_s`` wall s)."""
        end = None if duration_s is None else time.monotonic() + duration_s
        while end is None or time.monotonic() < end:
            self.process_board(timeout_s=0.02)
            self.process_gcs()
            self._check_board_silence()

    # ---- the frame pipeline ------------------------------------------------------------

    def _frame(self) -> None:
        imu, analog = self._imu, self._analog
        self.t_us = imu.time_usec
        t_s = imu.time_usec * 1e-6
        if self._start_s is None:
            self._start_s = t_s
        dt = t_s - self.t_s if self.counters.frames else 0.01
        dt = dt if 0 < dt < 0.5 else self._last_dt
        self._last_dt, self.t_s = dt, t_s
        self._last_frame_wall = time.monotonic()
        self.counters.frames += 1

        pressure = list(analog.pressure) if analog is not None else [0, 0]
        battery = list(analog.battery) if analog is not None else [0] * 6
        leak = analog.leak if analog is not None else 0
        # The surge force of what we commanded last frame, which drove the motors until now.
        v_bus = self.frame.estimate.v_bus if self.frame is not None else self.vehicle.v_bus
        surge_N = self.motors.update(self._sent_codes, v_bus if v_bus == v_bus else
                                           self.vehicle.v_bus, dt)
        self.frame = self.estimator.step(
            t_s, (imu.xacc, imu.yacc, imu.zacc), (imu.xgyro, imu.ygyro, imu.zgyro),
            (imu.xmag, imu.ymag, imu.zmag), pressure, battery, leak, surge_N,
            self.motors.effort)
        self.est = self.frame.estimate
        self._failsafes()
        if self._calibrating:
            self._check_calibration()
        if self.param_file is not None and self.params.version != self._params_saved[0]:
            self._keep_params()
        self.out = self._control(dt)
        codes = self.out.codes if self.armed else [MOTOR_STOP_CODE] * 5
        relays = self.relays if self.armed else 0
        self._sent_codes = [c if relays >> r & 1 else MOTOR_STOP_CODE
                            for c, r in zip(codes, MOTOR_RELAY, strict=True)]
        self._seq = (self._seq + 1) & 0xFFFF
        self.board.send_values(_PACK_MOTOR_COMMAND, self._seq, codes, relays, self.lamps)
        if self.gcs:
            self._telemetry()

    def _control(self, dt: float) -> Output:
        mode, refi, est = self.refi.mode, self.refi, self.est
        if not self.armed:
            return Output([MOTOR_STOP_CODE] * 5)
        if mode == SURFACE:
            return self.surface.step(est, dt)
        if mode == MANUAL:
            motors_fresh = self.t_s - refi.manual_motors_t_s <= self.params["FS_PILOT_TIMEOUT"]
            if refi.manual_motors is not None and motors_fresh:
                return motor_codes(self.vehicle, refi.manual_motors, est.v_bus)
            return self.mixer.step(refi.pilot, est.v_bus if est.finite() else math.nan)
        refs = refi.current(self.t_s, est, dt)
        if mode == STABILIZE_LQ:
            return self.lq.step(est, refs, dt)
        return self.dec.step(est, refs, refi.pilot, dt)

    def _failsafes(self) -> None:
        f = self.frame
        gcs_age = self._gcs_age()
        events = self.failsafes.update(Inputs(
            gcs_age_s=gcs_age,
            pilot_age_s=self.t_s - self.refi.pilot_t_s,
            manual_armed=self.armed and self.refi.mode == MANUAL,
            leak=f.leak, battery_v=f.battery_min_v, estimator_healthy=f.healthy,
            board_age_s=0.0))
        for event in events:
            self._status_due = True
            severity = mavlink.MAV_SEVERITY_EMERGENCY if event.flag == LEAK else (
                mavlink.MAV_SEVERITY_CRITICAL if event.on else mavlink.MAV_SEVERITY_INFO)
            self.statustext(event.text, severity)
            if self.armed and self.failsafes.wants_surface(event) and self.refi.mode != SURFACE:
                self.set_mode(SURFACE, reason=event.text)
            if event.on and event.flag == EST_UNHEALTHY and self.refi.mode in (
                    STABILIZE_DEC, STABILIZE_LQ):
                self.refi.pilot = Pilot()
                self.set_mode(MANUAL, reason="estimator unhealthy: stabilised modes left")
            if event.on and event.flag == BATT_CRIT and not self.failsafes.wants_surface(event):
                self.statustext("battery critical: surface soon", mavlink.MAV_SEVERITY_CRITICAL)
        if self.failsafes.active & PILOT_LOST:
            self.refi.pilot = Pilot()  # neutral sticks, never a stuck stick

    def _keep_params(self) -> None:
        """Write the changed parameters to :attr:`param_file` (once a board second at most)."""
        if self.t_s - self._params_saved[1] < 1.0:
            return
        self._params_saved = (self.params.version, self.t_s)
        try:
            save_changed_params(self.params, self.param_file)
        except OSError as e:  # a full disk must not stop the vehicle: say so, keep flying
            self.statustext(f"params not saved: {e.strerror or e}"[:50],
                            mavlink.MAV_SEVERITY_WARNING)

    def _gcs_age(self) -> float:
        ages = [self.t_s - t for (sys, comp), t in self.gcs_monitor.last_heard_s.items()]
        if ages:
            return min(ages)
        return self.t_s - (self._start_s if self._start_s is not None else self.t_s)

    def _check_board_silence(self) -> None:
        """Report a silent board, and keep the GCS informed on the wall clock meanwhile.

        Telemetry normally runs on board frames; with none arriving, a HEARTBEAT and
        ROV_STATUS still go out once a second so a GCS sees "board silent", not "link lost".
        """
        now = time.monotonic()
        silent_s = now - self._last_frame_wall
        if silent_s <= self.params["FS_BOARD_TIMEOUT"]:
            self.failsafes.active &= ~mavlink.ROV_FS_BOARD_SILENT
            return
        if not self.failsafes.active & mavlink.ROV_FS_BOARD_SILENT:
            self.failsafes.active |= mavlink.ROV_FS_BOARD_SILENT
            self.statustext(f"board silent for {silent_s:.1f} s", mavlink.MAV_SEVERITY_CRITICAL)
            self._silent_report_s = 0.0
        if self.gcs and now - getattr(self, "_silent_report_s", 0.0) >= 1.0:
            self._silent_report_s = now
            self._send_heartbeat()
            if self.frame is not None:
                self._send_stream(mavlink.MAVLINK_MSG_ID_ROV_STATUS)

    # ---- modes and arming --------------------------------------------------------------

    def set_mode(self, mode: int, reason: str = "") -> None:
        """Change mode (a stabilised mode starts from the current depth and heading)."""
        if mode == self.refi.mode:
            return
        self.refi.set_mode(mode, self.est)
        self.dec.reset(self.est)
        self.lq.reset()
        self._status_due = True
        self.statustext(f"mode {MODE_NAMES[mode]}" + (f": {reason}" if reason else ""),
                        mavlink.MAV_SEVERITY_NOTICE)

    def arm(self, on: bool, force: bool = False) -> tuple[int, str]:
        """Arm or disarm; return (MAV_RESULT, reason)."""
        if not on:
            self.armed = False
            self._status_due = True
            return ACCEPTED, "disarmed"
        if not force:
            if self.frame is None:
                return DENIED, "arming refused: no board frames yet"
            if not self.frame.healthy:
                return DENIED, "arming refused: estimator unhealthy"
            if self.frame.leak:
                return DENIED, "arming refused: leak"
            if self._calibrating:
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "arming refused: calibrating"
        self.armed = True
        self.dec.reset(self.est)
        self.lq.reset()
        if self.refi.mode in (STABILIZE_DEC, STABILIZE_LQ):
            self.refi.set_mode(self.refi.mode, self.est)  # hold where it is when armed
        self._status_due = True
        return ACCEPTED, "armed"

    # ---- from the ground stations ------------------------------------------------------

    def _gcs_message(self, msg) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS:
                self.gcs_monitor.heard((msg.get_srcSystem(), msg.get_srcComponent()), self.t_s)
            return
        if self.param_server and self.param_server.handle(msg):
            return
        target = getattr(msg, "target_system", getattr(msg, "target", 0))
        if target not in (0, self.sysid):
            return  # for another vehicle
        if kind == "COMMAND_LONG":
            self._command_long(msg)
        elif kind == "SET_MODE":
            self._ack(mavlink.MAV_CMD_DO_SET_MODE, *self._mode_request(msg.custom_mode))
        elif kind == "MANUAL_CONTROL":
            heave = -(msg.z - 500) / 500.0  # ArduSub: z 0..1000, 500 neutral, > 500 up
            pitch = msg.s / 1000.0 if msg.enabled_extensions & 0x01 else 0.0
            self.refi.set_pilot(Pilot(msg.x / 1000.0, msg.y / 1000.0, heave, pitch,
                                      msg.r / 1000.0), self.t_s)
        elif kind == "ROV_MOTOR_MANUAL":
            self.refi.set_manual_motors(list(msg.thrust), self.t_s)
        elif kind in ("ROV_DEC_REF", "ROV_LQ_REF"):
            notes = (self.refi.set_dec_ref(msg) if kind == "ROV_DEC_REF"
                     else self.refi.set_lq_ref(msg))
            for note in notes:
                self.counters.references_clamped += 1
                self.statustext(f"ref {note}", mavlink.MAV_SEVERITY_WARNING)

    def _command_long(self, msg) -> None:
        cmd, p1, p2 = msg.command, msg.param1, msg.param2
        if not all(math.isfinite(v) for v in (p1, p2, msg.param3, msg.param4)):
            self._ack(cmd, DENIED, "refused: a parameter is not finite")
            return
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if p1 not in (0.0, 1.0):
                self._ack(cmd, DENIED, "arm: param1 must be 1 (arm) or 0 (disarm)")
                return
            self._ack(cmd, *self.arm(p1 == 1.0, force=p2 == ARM_FORCE_MAGIC))
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            if not int(p1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                self._ack(cmd, DENIED, "set mode: use a custom mode (MANUAL, STABILIZE_DEC, ...)")
                return
            self._ack(cmd, *self._mode_request(p2))
        elif cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.set_mode(SURFACE, reason="emergency command")
            self._ack(cmd, ACCEPTED, "")
        elif cmd == mavlink.MAV_CMD_DO_FLIGHTTERMINATION:
            if p1 >= 0.5:
                self.armed = False
                self.statustext("TERMINATED: motors stopped, disarmed",
                                mavlink.MAV_SEVERITY_EMERGENCY)
            self._ack(cmd, ACCEPTED, "")
        elif cmd == mavlink.MAV_CMD_DO_SET_RELAY:
            self._relay(cmd, p1, p2)
        elif cmd == mavlink.MAV_CMD_PREFLIGHT_CALIBRATION:
            self._ack(cmd, *self._calibration(msg))
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            ok = self.schedule.set_interval(int(p1), p2)
            self._ack(cmd, ACCEPTED if ok else UNSUPPORTED,
                      "" if ok else f"message {int(p1)} is not a stream of this vehicle")
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            if int(p1) in self._stream_encoders and self.frame is not None:
                self._send_stream(int(p1))
                self._ack(cmd, ACCEPTED, "")
            elif int(p1) in self._stream_encoders:
                self._ack(cmd, mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "no board frames yet")
            else:
                self._ack(cmd, UNSUPPORTED, f"message {int(p1)} cannot be requested")
        else:
            self._ack(cmd, UNSUPPORTED, f"command {cmd} is not supported")

    def _mode_request(self, custom_mode: float) -> tuple[int, str]:
        mode = int(custom_mode) if math.isfinite(custom_mode) else -1
        if mode not in MODE_NAMES or mode != custom_mode:
            return DENIED, f"no mode {custom_mode:g}; modes are 0..3"
        if mode in (STABILIZE_DEC, STABILIZE_LQ) and self.frame is not None and \
                not self.frame.healthy:
            return DENIED, "mode refused: estimator unhealthy"
        self.set_mode(mode, reason="by GCS")
        return ACCEPTED, ""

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
        ekf, frames_per_s = self.estimator.ekf, max(1, round(1.0 / self._last_dt))
        if level:
            ekf.calibrate_level(2 * frames_per_s)
        if pressure:
            ekf.calibrate_surface(frames_per_s)
        self._calibrating = True
        self.statustext("calibrating: keep the vehicle still, upright and at the surface"
                        if pressure else "calibrating level: keep the vehicle still and upright")
        return ACCEPTED, ""

    def _check_calibration(self) -> None:
        if self._calibrating and not self.estimator.ekf.calibrating:
            self._calibrating = False
            h, p = self.estimator.health, self.params
            text = (h.last_reset_reason if "refused" in h.last_reset_reason else
                    f"calibrated: EKF_ACC_BY={p['EKF_ACC_BY']:.3f} EKF_P_ATM={p['EKF_P_ATM']:.0f}")
            self.statustext(text[:50])

    def _relay(self, cmd: int, instance: float, setting: float) -> None:
        index = int(instance)
        if index != instance or not 0 <= index <= 4 or setting not in (0.0, 1.0):
            self._ack(cmd, DENIED, "relay: instance 0-2 motors, 3-4 lamps; setting 0 or 1")
            return
        if index < 3:
            self.relays = self.relays | (1 << index) if setting else self.relays & ~(1 << index)
        else:
            bit = 1 << (index - 3)
            self.lamps = self.lamps | bit if setting else self.lamps & ~bit
        self._ack(cmd, ACCEPTED, "")

    def _ack(self, command: int, result: int, reason: str) -> None:
        if result != ACCEPTED:
            self.counters.commands_refused += 1
            if reason:
                self.statustext(reason, mavlink.MAV_SEVERITY_WARNING)
        if self.gcs:
            self.gcs.send(self.gcs.mav.command_ack_encode(command, result))

    # ---- to the ground stations --------------------------------------------------------

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """Send a STATUSTEXT to the ground stations (cut to MAVLink's 50 characters)."""
        if self.gcs:
            self.gcs.send(self.gcs.mav.statustext_encode(severity, text[:50].encode()))

    def _send_heartbeat(self) -> None:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0) | (
            mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED if self.refi.mode == MANUAL
            else mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED)
        state = (mavlink.MAV_STATE_CRITICAL if self.failsafes.active & ~mavlink.ROV_FS_BATT_LOW
                 else mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY)
        self.gcs.send(self.gcs.mav.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE,
                                                    mavlink.MAV_AUTOPILOT_GENERIC, base,
                                                    self.refi.mode, state))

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
    # 25 Hz and more return (packer, *values) for Endpoint.send_values, which skips building
    # a message object; the others return the message.

    @property
    def _ms(self) -> int:
        return self.t_us // 1000 & 0xFFFFFFFF

    def _enc_attitude(self):
        est = self.est
        return _PACK_ATTITUDE, self._ms, est.roll, est.pitch, est.yaw, est.p, est.q, est.r

    def _enc_attitude_quaternion(self):
        est = self.est
        return (_PACK_ATTITUDE_QUATERNION, self._ms, *self.frame.q, est.p, est.q, est.r)

    def _enc_rov_state(self):
        est, nan = self.est, math.nan
        return (_PACK_ROV_STATE, self.t_us, mavlink.ROV_STATE_ESTIMATE, self.frame.q,
                (est.p, est.q, est.r), (nan, nan, est.depth), (nan, nan, est.depth_rate),
                (nan, nan, nan))

    def _enc_vfr_hud(self):
        est = self.est
        return (_PACK_VFR_HUD, 0.0, 0.0, int(round(math.degrees(est.yaw))) % 360, 0, -est.depth,
                -est.depth_rate)

    def _enc_local_position(self):
        est, nan = self.est, math.nan
        return _PACK_LOCAL_POSITION, self._ms, nan, nan, est.depth, nan, nan, est.depth_rate

    def _enc_sys_status(self):
        return self.gcs.mav.sys_status_encode(
            0, 0, 0, 0, int(min(65534, self.frame.battery_min_v * 1000)), -1, -1, 0,
            self.counters.board_bad & 0xFFFF, 0, 0, 0, 0)

    def _enc_battery(self):
        mv = [int(min(65534, v * 1000)) for v in self.frame.battery_v] + [65535] * 4
        return self.gcs.mav.battery_status_encode(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LION, 32767, mv, -1, -1,
            -1, -1)

    def _enc_rov_status(self):
        f, h = self.frame, self.estimator.health
        return self.gcs.mav.rov_status_encode(
            self.t_us, self.refi.mode, int(self.armed), self.failsafes.active, int(f.leak),
            int(self.out.saturated), h.mag_rejected, h.acc_rejected,
            self.gcs.parser.bad_frames & 0xFFFFFFFF, f.battery_min_v, *self.board_outputs)

    def _enc_scaled_pressure(self):
        return self.gcs.mav.scaled_pressure_encode(self._ms, self.frame.pressure_pa[0] / 100.0,
                                                   0.0, 2500)

    def _enc_scaled_pressure2(self):
        return self.gcs.mav.scaled_pressure2_encode(self._ms, self.frame.pressure_pa[1] / 100.0,
                                                    0.0, 2500)

    def _enc_raw_imu(self):
        imu = self._imu
        return self.gcs.mav.raw_imu_encode(
            imu.time_usec, imu.xacc, imu.yacc, imu.zacc, imu.xgyro, imu.ygyro, imu.zgyro,
            imu.xmag, imu.ymag, imu.zmag, imu.id, imu.temperature)

    def _enc_servo(self):
        codes = self.out.codes if self.armed else [MOTOR_STOP_CODE] * 5
        pwm = [int(round(1500 + 400 * (c - 127) / 128)) for c in codes]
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
