"""The onboard autopilot: board link ↔ frame stepper ↔ reference interface ↔ controllers ↔ GCS.

**The board is the clock.**  Every board frame (ROV_BOARD_ANALOG, then RAW_IMU, which closes
it) gives one step of the frame stepper (:mod:`autopilot.frame`: motor model and estimator),
one controller step and one ROV_MOTOR_COMMAND back.  Failsafe
timers and telemetry run on the board's time, so the same code runs in lockstep with the SITL
and in real time with the APM board; only "board silent" is measured on the wall clock.

**What the board says** (a STATUSTEXT on the board link) goes on to the ground stations with
its severity, as ArduPilot passes on its components' texts, marked ``"board: "`` (cut to
MAVLink's 50 characters).  The real firmware sends none; the real-time SITL says when it falls
behind real time (:func:`rovlink.protocol.sim_lag_text`), and a "board silent" that starts or
ends within 2 × SIM_LAG_REPORT_S wall seconds of such a report says why: ``"board silent for
0.3 s: SITL behind real time"``.

**Towards the ground stations** (UDP; any number of GCSs; ``rov autopilot --help``):

- HEARTBEAT, MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_GENERIC, custom_mode = ROV_CUSTOM_MODE
  (ArduSub's numbers: MANUAL 19, STABILIZE 0, ALT_HOLD 2, SURFACE 9; the controller flying is
  in ROV_STATUS), MAV_STATE_CRITICAL while a failsafe is active;
- streams at their SR_*_HZ rates (:mod:`autopilot.telemetry`), changed with SET_MESSAGE_INTERVAL;
  DISTANCE_SENSOR from the SONAR forwarded as it comes; STATUSTEXT for every event;
  NAMED_VALUE_FLOAT PilotGain, Lights1, Lights2 and InputHold, as ArduSub names them;
- commands (each answered by a COMMAND_ACK whose result says why it was refused, with a
  STATUSTEXT giving the reason in words): MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_DO_SET_MODE
  (and SET_MODE), MAV_CMD_DO_SET_RELAY (instances 0–2 the motor relays, 3–4 the lamps),
  MAV_CMD_NAV_RETURN_TO_LAUNCH (emergency: SURFACE), MAV_CMD_DO_FLIGHTTERMINATION (stop the
  motors and disarm), MAV_CMD_SET_MESSAGE_INTERVAL, MAV_CMD_REQUEST_MESSAGE (any stream, and
  AUTOPILOT_VERSION with the capabilities), MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
  MAV_CMD_GET_HOME_POSITION and MAV_CMD_REQUEST_MESSAGE of HOME_POSITION or GPS_GLOBAL_ORIGIN
  (the pool map's ``[origin]``, where stock stations put the vehicle's local frame),
  MAV_CMD_PREFLIGHT_CALIBRATION (level, pressure), MAV_CMD_DO_MOTOR_TEST (one motor, disarmed,
  :mod:`autopilot.motor_test`), MAV_CMD_DO_START_MAG_CAL / _ACCEPT_ / _CANCEL_ (the hard iron,
  with MAG_CAL_PROGRESS and MAG_CAL_REPORT as ArduPilot sends them, :mod:`autopilot.mag_cal`);
- RC_CHANNELS_OVERRIDE (MAVProxy's `rc` and joystick module), flown as the same sticks by
  ArduSub's channel map;
- TIMESYNC requests, answered as ArduPilot does, with the board time of the last frame as our
  clock (:meth:`autopilot.gcs_messages.GcsMessages._timesync`; MAVProxy's ``ping``);
- MAVLink FTP: refused at once (:mod:`autopilot.ftp`), so MAVProxy falls back to the PARAM
  protocol without a timeout;
- MANUAL_CONTROL (x surge, y sway, z 0–1000 with 500 neutral and > 500 up as in ArduSub,
  r yaw, s pitch; the buttons act on the vehicle through BTNn_FUNCTION, and the pilot's gain
  scales the sticks, as in ArduSub: :mod:`autopilot.buttons`), ROV_MOTOR_MANUAL (per-motor),
  ROV_DEC_REF and ROV_LQ_REF (references), and the PARAM protocol for every parameter;
- the onboard logs (:mod:`autopilot.onboard_logs`, ``rov autopilot --log-dir DIR``; with
  ROV_CHANGE records of every parameter change and calibration, written to the tlog only:
  :mod:`autopilot.changes`):
  LOG_REQUEST_LIST, LOG_REQUEST_DATA, LOG_REQUEST_END and LOG_ERASE (disarmed only), answered
  with LOG_ENTRY and LOG_DATA, a bounded number per :meth:`Autopilot.process_gcs` call;
- optional MAVLink 2 signing with a key file: unsigned or wrongly signed frames are then
  refused and counted.

Motors move only while armed; disarmed, the motor relays are off and every code is 127 — but
for a motor test, which spins one motor, disarmed, while the GCS that asked for it is heard.
Every code sent goes through ``MOTn_DIRECTION`` (a reversed thruster's code is mirrored about
127), whichever mode or test produced it.

This module holds the node and its frame loop, arming and modes; what arrives from the ground
stations is handled in :mod:`autopilot.gcs_messages`, what goes to them in
:mod:`autopilot.telemetry`, the parameter file in :mod:`autopilot.persistence` and the signing
set-up in :mod:`rovlink.signing`; the failsafes act in :mod:`autopilot.failsafe_actions`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from autopilot.buttons import Buttons
from autopilot.changes import ChangeLog
from autopilot.failsafe import Failsafes, PackBalance
from autopilot.failsafe_actions import FailsafeActions
from autopilot.frame import Feedback, FrameStepper
from autopilot.gcs_messages import ACCEPTED, DENIED, GcsMessages
from autopilot.mag_cal import CompassCalibration
from autopilot.modes import MODE_LIST, MODES, SURFACE
from autopilot.motor_test import MotorTest
from autopilot.onboard_logs import LogFolder, OnboardLogs
from autopilot.persistence import ParamFile
from autopilot.reference import ReferenceInterface
from autopilot.telemetry import Status, Telemetry
from control.config import DecConfig, LqConfig, SurfaceConfig
from control.decentralized import DecentralizedController
from control.lq import LQController
from control.manual import ManualMixer
from control.surface import SurfaceController
from control.types import Output
from estimator.thrusters import DEAD, OK, REVERSED, ThrusterHealth, ThrusterVerdict, TrimWatch
from rovcore.params import ParamError, ParamRegistry
from rovcore.state import Estimate
from rovcore.vehicle import Vehicle
from rovcore.world import World
from rovlink.endpoint import Endpoint
from rovlink.fastcodec import frame_packer
from rovlink.param_server import ParamServer
from rovlink.protocol import (
    MOTOR_STOP_CODE,
    SIM_LAG_REPORT_S,
    BoardFrames,
    board_status_ok,
    is_sim_lag_text,
    mavlink,
    mode_name,
    motor_command_check,
    statustext_bytes,
)

RELAYS_ALL = 0b111
BOARD_TEXT_PREFIX = "board: "  #: before every STATUSTEXT of the board's, forwarded
#: A simulator lag report explains a silent board for this long after it, wall s: two report
#: intervals, so that a lag that goes on (one report per interval) keeps explaining.
SIM_LAG_EXPLAINS_S = 2 * SIM_LAG_REPORT_S
SIM_LAG_REASON = "SITL behind real time"  #: why the board went silent, when a report says so

# Goes out every frame: packed without building a message object.
_PACK_MOTOR_COMMAND = frame_packer(mavlink.MAVLink_rov_motor_command_message)


@dataclass
class Counters:
    """What the autopilot counted (reported in ROV_STATUS and by the benchmarks)."""

    frames: int = 0
    commands_refused: int = 0
    references_clamped: int = 0
    board_bad: int = 0
    not_my_gcs: int = 0  #: pilot input from a system other than SYSID_MYGCS, ignored
    board_texts: int = 0  #: the board's STATUSTEXTs, forwarded to the ground stations
    control_errors: int = 0  #: frames whose mode raised (stop codes sent instead)


class Autopilot(GcsMessages, FailsafeActions):
    """The onboard node (see the module docstring).

    Parameters
    ----------
    board : Endpoint
        Link to the APM board or the SITL (our identity: system id, component 1).
    gcs : Endpoint, optional
        Link to the ground stations (the same identity).
    params : ParamRegistry, optional
        Every parameter; default values from ``rovcore/parameters.toml``.
    vehicle : Vehicle, optional
        The model for the LQ controller and the allocation.
    param_file : path, optional
        Where parameter changes are kept (PARAM_SET, calibrations), as ArduPilot keeps them in
        EEPROM: the values that differ from the defaults, written at most once a board second
        after a change. Load it at the next start (``rov autopilot --params FILE``).
    log_folder : LogFolder, optional
        The numbered tlogs served to the ground stations (:mod:`autopilot.onboard_logs`);
        without one, a log list is empty.
    wall_clock : callable, optional
        The wall clock "board silent" is measured on, s (``time.monotonic``; tests give a
        clock of their own).
    pool_map : World, optional
        The pool the vehicle is in (default: the packaged pool, ``rovcore/worlds/pool.toml``).
    """

    def __init__(self, board: Endpoint, gcs: Endpoint | None = None,
                 params: ParamRegistry | None = None, vehicle: Vehicle | None = None,
                 param_file: str | Path | None = None,
                 log_folder: LogFolder | None = None,
                 wall_clock: Callable[[], float] = time.monotonic,
                 pool_map: World | None = None) -> None:
        self.board, self.gcs = board, gcs
        #: The pool's map, for what will place the vehicle in it (``rov autopilot --map``)
        self.pool_map = pool_map or World.load()
        self.params = params or ParamRegistry()
        self.vehicle = vehicle or Vehicle.load()
        self.sysid = board.system_id
        self.refi = ReferenceInterface(self.params)
        self.stepper = FrameStepper(self.params, self.vehicle)  #: counts → feedback
        self.dec = DecentralizedController.from_params(self.params, self.vehicle)
        self.lq = LQController.from_params(self.params, self.vehicle)
        self.surface = SurfaceController.from_params(self.params, self.vehicle)
        self.mixer = ManualMixer(self.vehicle)
        self._controllers_version = self.params.version  #: the registry's, of their configs
        self.failsafes = Failsafes(self.params)
        self.pack_balance = PackBalance()  #: a pack that falls away from the others is said
        self.buttons = Buttons(self.params, self)  #: the pilot's buttons, gain, input hold
        #: board s of the last HEARTBEAT of each component of SYSID_MYGCS: the GCS failsafe's
        #: (whose FS_GCS_TIMEOUT the failsafe table reads)
        self.my_gcs_heard_s: dict[tuple[int, int], float] = {}
        #: board s of the last HEARTBEAT of each ground station (system id), SYSID_MYGCS's or not
        self.stations_heard_s: dict[int, float] = {}
        self.param_server = ParamServer(self.params, gcs) if gcs else None
        self.onboard_logs = (OnboardLogs(log_folder, gcs, self.refuse_input, self.statustext)
                             if gcs else None)
        self.armed = False
        self.relays = RELAYS_ALL  #: motor relays to power while armed
        self.lamps = 0
        self.counters = Counters()
        self.t_s = 0.0  #: board time of the last frame, s
        self.t_us = 0
        self.started_s: float | None = None  #: board time of the first frame, s
        self.wall_clock = wall_clock  #: what "board silent" is measured on, s
        self._last_frame_wall = self.wall_clock()
        self._silent_report_s = 0.0  #: wall s of the last HEARTBEAT sent for a silent board
        self._sim_lag_wall = -math.inf  #: wall time of the last simulator lag report
        self._analog = None  #: the ROV_BOARD_ANALOG of the frame being stepped
        self._board_frames = BoardFrames()  #: pairs and checks them (docs/link.md)
        self._imu = None
        self.frame: Feedback | None = None  #: the last frame's SI values and estimate
        self.est = Estimate()
        self.out = Output([MOTOR_STOP_CODE] * 5)
        self.flying = self.refi.controller  #: the ROV_CONTROLLER of the last frame
        self.mode_reason = "start"  #: why the vehicle is in its mode (ROV_STATUS.mode_reason)
        self.mode_since_ms = 0  #: board time it was entered, ms
        self.codes_sent = [MOTOR_STOP_CODE] * 5  #: the last ROV_MOTOR_COMMAND's codes
        self._seq = 0
        self._texts_held: list[tuple[str, int]] | None = None  #: a frame's, until its command
        self._control_failures = 0  #: frames in a row whose mode raised
        self._control_error_said_s = -math.inf
        GcsMessages.__init__(self)
        FailsafeActions.__init__(self)
        self._kept: ParamFile | None = None
        self.param_file = param_file
        #: (relays, lamps, state) as the board reports them; state 0 unknown, 1 running,
        #: 2 its watchdog holds everything off
        self.board_outputs = (0, 0, 0)
        #: HEARTBEAT, the streams and the rest towards the ground stations (None without them)
        self.telemetry = (Telemetry(gcs, self.params, self.refi, self.sysid,
                                    self.pool_map.origin) if gcs else None)
        self.motor_test = MotorTest(self)  #: MAV_CMD_DO_MOTOR_TEST: disarmed, one motor
        #: each thruster's effectiveness from the motion it causes; verdicts said once
        self.thrusters = ThrusterHealth(self.vehicle)
        self.trim = TrimWatch(self.vehicle)  #: a lasting change of the heave held, said once
        self.mag_cal = CompassCalibration(self)  #: MAV_CMD_DO_START/ACCEPT/CANCEL_MAG_CAL
        #: the set-up commands the GCS handlers dispatch: command → handler(msg)
        self.setup_commands = {**self.motor_test.commands, **self.mag_cal.commands}
        tlog = getattr(board, "tlog", None) or getattr(gcs, "tlog", None)
        #: the change records of the tlog: every parameter change and calibration, stamped with
        #: the last frame stepped (:mod:`autopilot.changes`), for ``rov reestimate``
        self.changes = ChangeLog(tlog, self.sysid, self.params, lambda: self.t_us)

    @property
    def calibrating(self) -> bool:
        """A calibration collects data (level, pressure or compass): no arming, no motor test."""
        return self.stepper.ekf.calibrating or self.mag_cal.collecting

    @property
    def param_file(self) -> Path | None:
        """Where parameter changes are kept (see the class docstring), or None."""
        return self._kept.path if self._kept is not None else None

    @param_file.setter
    def param_file(self, path: str | Path | None) -> None:
        self._kept = ParamFile(path, self.params) if path else None

    # ---- links -------------------------------------------------------------------------

    def process_board(self, timeout_s: float = 0.0) -> int:
        """Handle what the board sent (waiting up to ``timeout_s`` s); return frames stepped."""
        frames = 0
        bad_before = self.board.parser.bad_frames
        if not self.changes.started:  # before the first board frame is logged
            self.changes.start()
        # each message logged as it is handled: the tlog has a frame's motor command and change
        # records before the next frame, even when one read brought several frames
        for msg in self.board.recv_each(timeout_s):
            kind = msg.get_type()
            if kind == "RAW_IMU":
                if not self._board_frames.close(msg):
                    self.counters.board_bad += 1  # damage, or its ANALOG was lost: not stepped
                    continue
                self._imu, self._analog = msg, self._board_frames.analog
                self._frame()
                frames += 1
            elif kind == "ROV_BOARD_ANALOG":
                self._board_frames.take_analog(msg)
            elif kind == "ROV_BOARD_STATUS":
                if not board_status_ok(msg):
                    self.counters.board_bad += 1
                    continue
                self._board_status(msg)
            elif kind == "DISTANCE_SENSOR" and self.telemetry:
                self.telemetry.forward(msg)
            elif kind == "STATUSTEXT":
                self._board_text(msg)
        self.counters.board_bad += self.board.parser.bad_frames - bad_before
        return frames

    @property
    def _board_cut_motors(self) -> bool:
        """Whether the board says its watchdog tripped: every motor is off."""
        return self.board_outputs[2] == 2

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
            self.status_changed()

    def _board_text(self, msg) -> None:
        """Pass what the board said on to the ground stations, marked as the board's (module
        docstring), and note a simulator lag report as the reason of a silence to come."""
        text = msg.text.split("\x00", 1)[0]
        if is_sim_lag_text(text):
            self._sim_lag_wall = self.wall_clock()
        self.counters.board_texts += 1
        self.statustext(BOARD_TEXT_PREFIX + text, min(int(msg.severity),
                                                      mavlink.MAV_SEVERITY_DEBUG))

    def process_gcs(self, timeout_s: float = 0.0) -> None:
        """Handle what the ground stations sent."""
        if not self.gcs:
            return
        for msg in self.gcs.recv(timeout_s):
            try:
                self.handle_gcs_message(msg)
            except Exception as e:  # a bad command must never stop the vehicle's loop
                self.counters.commands_refused += 1
                self.statustext(f"refused {msg.get_type()}: {type(e).__name__}",
                                mavlink.MAV_SEVERITY_WARNING)
        if self.onboard_logs is not None:
            self.onboard_logs.service()  # a bounded number of LOG_DATA a call

    def run(self, duration_s: float | None = None) -> None:
        """Serve both links in real time until interrupted (or for ``duration_s`` wall s)."""
        end = None if duration_s is None else self.wall_clock() + duration_s
        while end is None or self.wall_clock() < end:
            self.process_board(timeout_s=0.02)
            self.process_gcs()
            self.check_board_silence()

    # ---- what the ground stations hear ----------------------------------------------------

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """Send a STATUSTEXT to the ground stations (UTF-8, cut to MAVLink's 50 bytes at the
        end of a character: :func:`rovlink.protocol.statustext_bytes`); during a frame, once
        its motor command is sent (:meth:`_frame`)."""
        if self._texts_held is not None:
            self._texts_held.append((text, severity))
        elif self.gcs:
            self.gcs.send(self.gcs.mav.statustext_encode(severity, statustext_bytes(text)))

    def status_changed(self) -> None:
        """Something ROV_STATUS carries changed: it goes out with the next frame's streams."""
        if self.telemetry:
            self.telemetry.status_due = True

    def status(self) -> Status:
        """The node's state as its telemetry says it (:class:`autopilot.telemetry.Status`)."""
        health, flight_mode = self.stepper.health, self.refi.flight_mode
        return Status(
            t_us=self.t_us, mode=flight_mode.number, controller=self.refi.controller,
            manual_input=flight_mode.manual_input, armed=self.armed,
            failsafes=self.failsafes.active, est=self.est, frame=self.frame, imu=self._imu,
            codes_sent=self.codes_sent, saturated=self.out.saturated,
            board_outputs=self.board_outputs, board_bad=self.counters.board_bad,
            gcs_bad=self.gcs.parser.bad_frames if self.gcs else 0,
            mode_since_ms=self.mode_since_ms, mode_reason=self.mode_reason,
            thrusters=self.thrusters.states(), mag_rejected=health.mag_rejected,
            acc_rejected=health.acc_rejected)

    # ---- the frame pipeline ------------------------------------------------------------

    def _frame(self) -> None:
        """One board frame, in the order of its real-time contract (docs/architecture.md):
        estimate, failsafes and control, the motor command; then what the frame said
        (STATUSTEXT) and the telemetry; last what may block, the parameter file."""
        self._texts_held = []
        try:
            self._frame_to_command()
        finally:
            held, self._texts_held = self._texts_held, None
            for text, severity in held:
                self.statustext(text, severity)
        if self.telemetry:
            self.telemetry.send_frame(self.status(), self.buttons.reports(self.t_s))
        if self._kept is not None and self.params.version != self._kept.version:
            self._keep_params()

    def _frame_to_command(self) -> None:
        imu = self._imu
        self.t_us = imu.time_usec
        t_s = imu.time_usec * 1e-6
        if self.started_s is None:
            self.started_s = t_s
        elif t_s - self.t_s > self.params["FS_BOARD_TIMEOUT"]:
            # The board's clock ran on while none of its frames came: lost on the way (in
            # lockstep too, where the wall-clock "board silent" failsafe cannot see it).
            self.statustext(f"board frames resumed after a {t_s - self.t_s:.1f} s gap",
                            mavlink.MAV_SEVERITY_WARNING)
        self._last_frame_wall = self.wall_clock()
        self.counters.frames += 1
        stepper = self.stepper
        self.frame = stepper.step(t_s, (imu.xacc, imu.yacc, imu.zacc),
                                  (imu.xgyro, imu.ygyro, imu.zgyro),
                                  (imu.xmag, imu.ymag, imu.zmag), self._analog)
        self.t_s, dt = t_s, self.frame.dt_s
        self.est = self.frame.estimate
        self.check_failsafes()
        self._thruster_health(t_s)
        for result in self.frame.calibrations:  # taken with the frame by the stepper
            self._apply_calibration(result)
        self.mag_cal.step((imu.xmag, imu.ymag, imu.zmag))
        try:
            self.out = self._control(dt)
            self._control_failures = 0
        except Exception as e:  # a bug in a mode must not end the node (docs/architecture.md)
            self.out = self._control_failed(e)
        codes = self.out.codes if self.armed else [MOTOR_STOP_CODE] * 5
        relays = self.relays if self.armed else 0
        test = self.motor_test.output()  # disarmed, one motor at the GCS's code
        if test is not None:
            codes, relays = test
        codes = self.codes_sent = stepper.directions.wire(codes)  # MOTn_DIRECTION, all modes
        if self._board_cut_motors:  # the model (the thrust the EKF and the thruster check
            stepper.stop()          # use) has them off too
        else:
            stepper.sent(codes, relays)
        self._seq = (self._seq + 1) & 0xFFFF
        self.board.send_values(_PACK_MOTOR_COMMAND, self._seq, codes, relays, self.lamps,
                               motor_command_check(self._seq, codes, relays, self.lamps))

    def _control_failed(self, error: Exception) -> Output:
        """A frame whose mode raised: stop codes (the vehicle floats: B > W), counted and said
        (once a board second); after CONTROL_FAILURES_TO_SURFACE in a row, SURFACE, whose
        controller is another. If SURFACE itself fails, the stop codes go on: the vehicle
        floats up, and the board link, the telemetry and the failsafes stay alive."""
        self.counters.control_errors += 1
        self._control_failures += 1
        mode = self.refi.flight_mode
        if self.t_s - self._control_error_said_s >= 1.0:
            self._control_error_said_s = self.t_s
            self.statustext(f"{mode.name} failed: {type(error).__name__}: {error}"[:50],
                            mavlink.MAV_SEVERITY_CRITICAL)
        if self._control_failures >= CONTROL_FAILURES_TO_SURFACE and mode.number != SURFACE:
            self.set_mode(SURFACE, reason=f"{mode.name} failed", force=True)
            self._control_failures = 0
        return Output([MOTOR_STOP_CODE] * 5)

    def _thruster_health(self, t_s: float) -> None:
        """Judge the thrusters while they push in the water (armed, deeper than
        THRUSTERS_JUDGED_BELOW_M: in the air, or with the hull breaking the surface, the
        model's motion is not the vehicle's), and not while the board's watchdog has cut the
        motors (they are off, not faulty: with the model still driving them, a link gap of
        16 s had all four judged dead, for good, and the vehicle floated at the surface after
        the link came back); say each new verdict."""
        est, health = self.est, self.thrusters
        if not (self.armed and est.depth_m > THRUSTERS_JUDGED_BELOW_M) or self._board_cut_motors:
            health.pause()
            self.trim.reset()
            return
        health.step(t_s, self.stepper.motors.volts, self.stepper.ekf.acc_m_s2, est)
        new = health.take_new()
        if new or health.trying & self.trim.heave_motors:  # the heave held is the motors'
            self.trim.reset()  # only while they push as modelled: a dead one on trial gives none
        else:
            trim = self.trim.step(t_s, self.stepper.motors.volts, est.depth_rate_m_s)
            if trim:
                self.statustext(trim, mavlink.MAV_SEVERITY_WARNING)
        news = [v for v in new if v.news]  # (a dead one's trial, and its finding it still
        for verdict in news:               # dead, change the allocation silently)
            self.statustext(thruster_line(verdict), mavlink.MAV_SEVERITY_WARNING)
            self.status_changed()  # ROV_STATUS.thrusters says it too, for the alarm
        if new:
            flown_around = health.flown_around()
            given_up = self._fly_with(effectiveness(flown_around, self.vehicle.n_thrusters))
            faulty = [v.name for v in flown_around.values()]
            if news:
                self.statustext(fly_around_line(faulty, given_up) if faulty else
                                "Flying on all thrusters again", mavlink.MAV_SEVERITY_WARNING)

    def _fly_with(self, h=None) -> tuple[int, ...]:
        """Every mode's allocation flies with thruster effectiveness ``h`` (None: as
        modelled); the DOF given up."""
        for allocator in (self.lq.allocator, self.surface.allocator, self.mixer.allocator):
            given_up = allocator.fly_with(h)
        return given_up

    def _configure_controllers(self) -> None:
        """The controllers' configs from the registry as it is now: a parameter changed (a
        PARAM_SET, a calibration, a tool) takes effect at this frame's step."""
        p = self.params
        self.dec.configure(DecConfig.from_params(p))
        self.lq.configure(LqConfig.from_params(p))
        self.surface.configure(SurfaceConfig.from_params(p))
        self._controllers_version = p.version

    def _control(self, dt: float) -> Output:
        if self._controllers_version != self.params.version:
            self._configure_controllers()
        if not self.armed:
            return Output([MOTOR_STOP_CODE] * 5)
        mode = self.refi.flight_mode
        if mode.holds and self.refi.controller != self.flying:
            self._start_controller(reason="CTL_TYPE changed")  # in ALT_HOLD: take over smoothly
        return mode.run(self, dt)

    def _keep_params(self) -> None:
        """Write the changed parameters to :attr:`param_file` (once a board second at most)."""
        problem = self._kept.keep(self.t_s)
        if problem:  # a full disk must not stop the vehicle: say so, keep flying
            self.statustext(f"params not saved: {problem}"[:50], mavlink.MAV_SEVERITY_WARNING)

    def set_param(self, name: str, value: float) -> str:
        """Set a parameter along the path PARAM_SET takes (range check, PARAM_VALUE to the
        ground stations, then kept in the param file); return why it was refused, or ""."""
        if self.param_server is not None:
            return self.param_server.set(name, value)
        try:
            self.params.set(name, value)
        except ParamError as e:
            return str(e)
        return ""

    def _apply_calibration(self, result) -> None:
        """A calibration the estimator finished: set and keep its values, and say so."""
        self.changes.calibration_finished(result)
        if result.refused:
            self.statustext(result.refused[:50], mavlink.MAV_SEVERITY_WARNING)
            return
        problems = [p for p in (self.set_param(n, v) for n, v in result.values.items()) if p]
        text = (f"calibration refused: {problems[0]}" if problems else "calibrated: " + " ".join(
            f"{n}={v:.4g}" for n, v in result.values.items()))
        self.statustext(text[:50], mavlink.MAV_SEVERITY_WARNING if problems else
                        mavlink.MAV_SEVERITY_INFO)

    def check_board_silence(self) -> None:
        """Report a silent board, and keep the GCS informed on the wall clock meanwhile.

        Telemetry normally runs on board frames; with none arriving, a HEARTBEAT and
        ROV_STATUS still go out once a second so a GCS sees "board silent", not "link lost".
        Its start is said here (CRITICAL), its end by the failsafes at the first frame back
        (INFO), each with the reason when the simulator reported falling behind real time
        shortly before (module docstring, :meth:`silence_reason`).
        """
        now = self.wall_clock()
        silent_s = now - self._last_frame_wall
        if self.failsafes.board_silence(silent_s) is not None:
            self.statustext(f"board silent for {silent_s:.1f} s{self.silence_reason()}",
                            mavlink.MAV_SEVERITY_CRITICAL)
            self._silent_report_s = 0.0
        if not self.failsafes.active & mavlink.ROV_FS_BOARD_SILENT:
            return
        if self.telemetry and now - self._silent_report_s >= 1.0:
            self._silent_report_s = now
            status = self.status()
            self.telemetry.heartbeat(status)
            self.telemetry.send_stream(mavlink.MAVLINK_MSG_ID_ROV_STATUS, status)

    def silence_reason(self) -> str:
        """Why the board is (or was) silent, as the end of a STATUSTEXT: ``": SITL behind real
        time"`` within SIM_LAG_EXPLAINS_S wall s of the simulator's lag report, else ""."""
        if self.wall_clock() - self._sim_lag_wall <= SIM_LAG_EXPLAINS_S:
            return f": {SIM_LAG_REASON}"
        return ""

    # ---- modes and arming --------------------------------------------------------------

    def set_mode(self, mode: int, reason: str = "", force: bool = False) -> str:
        """The one way into a mode (:mod:`autopilot.modes`), for the ground stations, the
        joystick, the failsafes and the tests: each gets the mode's checks, which only a
        failsafe may ``force`` past. A holding mode starts from the current depth and heading.

        Returns why the mode was refused, "" if it is flown now.
        """
        flight_mode = MODES.get(mode)
        if flight_mode is None:
            return f"no mode {mode}: " + MODE_LIST
        if not force:  # before the first frame there is no estimate to hold on
            healthy = self.frame is not None and self.frame.healthy
            refused = flight_mode.refusal(healthy, "no frames yet" if self.frame is None
                                          else self.stepper.unhealthy_reason(self.frame))
            if refused:
                return refused
        if mode == self.refi.mode:
            return ""
        self.refi.set_mode(mode, self.est)
        # latched, and sent in every ROV_STATUS: a station that missed the STATUSTEXT (stalled,
        # started late, lost datagrams) still shows why the vehicle is in this mode
        self.mode_reason, self.mode_since_ms = reason or "set", int(self.t_us // 1000)
        self._start_controller(reason)
        return ""

    def _start_controller(self, reason: str) -> None:
        """Start the controller of the current mode from where the vehicle is, and say which
        one flies ("mode ALT_HOLD LQ: by GCS")."""
        self.refi.set_mode(self.refi.mode, self.est)
        self.dec.reset(self.est)
        self.lq.reset()
        self.surface.reset()
        self.flying = self.refi.controller
        self.status_changed()
        self.statustext(f"mode {mode_name(self.refi.mode, self.flying)}"
                        + (f": {reason}" if reason else ""), mavlink.MAV_SEVERITY_NOTICE)

    def arm(self, on: bool, force: bool = False) -> tuple[int, str]:
        """Arm or disarm; return (MAV_RESULT, reason)."""
        self.buttons.clear_hold()  # an input hold never outlives the armed session it was set in
        if not on:
            self.armed = False
            self.status_changed()
            return ACCEPTED, "disarmed"
        self.motor_test.stop("arming")
        if not force:
            if self.frame is None:
                return DENIED, "arming refused: no board frames yet"
            if not self.frame.healthy:
                return DENIED, ("arming refused: estimator unhealthy: "
                                + self.stepper.unhealthy_reason(self.frame))
            if self.frame.leak:
                return DENIED, "arming refused: leak"
            if self.calibrating:
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "arming refused: calibrating"
        self.armed = True
        self.thrusters.reset()  # a new dive: judged afresh, and flown on all of them
        self._fly_with(None)
        self.dec.reset(self.est)
        self.lq.reset()
        self.surface.reset()
        self.flying = self.refi.controller
        if self.refi.flight_mode.holds:
            self.refi.set_mode(self.refi.mode, self.est)  # hold where it is when armed
        self.status_changed()
        return ACCEPTED, "armed"


#: frames in a row whose mode raised before the vehicle surfaces (0.1 s at 100 Hz): one bad
#: frame is ridden out on stop codes, a mode that keeps failing is left for SURFACE
CONTROL_FAILURES_TO_SURFACE = 10

#: m: thrusters are judged only with the CG deeper than this (the hull well under water)
THRUSTERS_JUDGED_BELOW_M = 0.5


#: the names of τ's DOF (X, Y, Z, M, N) for the pilot
DOF_NAMES = ("surge", "sway", "heave", "pitch", "yaw")
#: the effectiveness the allocation takes for a weak thruster at least (its h is noisy)
WEAK_H_MIN = 0.3


def effectiveness(verdicts: dict[int, ThrusterVerdict], n: int) -> list[float]:
    """Per motor, what the allocation takes it to give: 0 dead, -1 reversed, a weak one's h.

    Examples
    --------
    >>> effectiveness({3: ThrusterVerdict(3, "zf", "dead", 0.05, 9.0)}, 5)
    [1.0, 1.0, 1.0, 0.0, 1.0]
    """
    h = [1.0] * n
    for i, v in verdicts.items():
        h[i] = 0.0 if v.verdict == DEAD else -1.0 if v.verdict == REVERSED else \
            min(1.0, max(WEAK_H_MIN, v.h))
    return h


def fly_around_line(names, given_up) -> str:
    """The STATUSTEXT when the allocation changes for faulty thrusters (50 characters at most).

    Examples
    --------
    >>> fly_around_line(["zf"], (3,))
    'Flying around zf: pitch given up'
    >>> fly_around_line(["yr"], ())
    'Flying around yr: all DOF kept'
    """
    lost = ", ".join(DOF_NAMES[d] for d in given_up)
    return f"Flying around {', '.join(names)}: " + (f"{lost} given up" if lost else "all DOF kept")


def thruster_line(verdict: ThrusterVerdict) -> str:
    """The STATUSTEXT of a thruster verdict (at most 50 characters).

    Examples
    --------
    >>> thruster_line(ThrusterVerdict(3, "zf", "reversed", -0.9, 12.0))
    'Thruster zf reversed: check MOT4_DIRECTION'
    >>> thruster_line(ThrusterVerdict(4, "zr", "weak", 0.52, 12.0))
    'Thruster zr weak: 52% of its thrust'
    """
    if verdict.verdict == OK:
        return f"Thruster {verdict.name} pushes as modelled again"
    if verdict.verdict == REVERSED:
        return f"Thruster {verdict.name} reversed: check MOT{verdict.index + 1}_DIRECTION"
    share = max(0, round(100 * verdict.h))
    if verdict.verdict == DEAD:
        return f"Thruster {verdict.name} dead: {share}% of its thrust"
    return f"Thruster {verdict.name} weak: {share}% of its thrust"
