"""What the ground station knows about each vehicle, built from nothing but MAVLink messages.

:class:`VehicleState` is fed every message of one system id with :meth:`VehicleState.apply` and
keeps the latest values (SI inside: m, s, rad, V), short histories for the plots
(:class:`~gcs.ringbuffer.RingBuffer`), the status log, the parameters, link statistics
(:class:`gcs.linkstats.LinkStats`) and the alarm conditions.  :class:`gcs.fleet.Fleet` routes
messages to one state per system id.  Nothing here knows Qt or sockets, so live telemetry and
tlog playback fill the same objects and the widgets cannot tell them apart ("a recorded dive
looks exactly as it did live").

Times are whatever clock the caller passes, in s: the receive time for a live link, the tlog's
record stamp for playback — both relative to the session's start, so plots stay in float range.
That time is the message's *arrival*, and the link's liveness goes by it (NO LINK, LINK LOST,
the heartbeat's age).  What a message says is *placed* at when the vehicle sent it, by its own
clock (:mod:`gcs.vehicle_time`): histories, the status log and ``--log`` lines, so what waited
in a buffer while the station stood still is shown where it happened, not where it was read.

Where the vehicle's values come from (``rovlink/dialect/rov.xml``, ``autopilot/node.py``):

===============================  ============================================================
HEARTBEAT                        mode (custom_mode, ROV_CUSTOM_MODE), armed (SAFETY_ARMED),
                                 system_status (CRITICAL while a failsafe is active)
ATTITUDE                         roll, pitch, yaw (rad), rates p, q, r (rad/s)
ROV_STATE (source ESTIMATE)      depth = pos_ned[2], depth rate = vel_ned[2]; falls back to
                                 VFR_HUD (alt = −depth) or LOCAL_POSITION_NED when absent
ROV_DEC_REF, ROV_LQ_REF          the references in use (angles rad, depth m, speeds m/s)
SERVO_OUTPUT_RAW                 motor codes: PWM = 1500 + 400·(code − 127)/128 µs, servo1..5
                                 = T, yf, yr, zf, zr
BATTERY_STATUS                   the six pack voltages (mV; UINT16_MAX = no pack)
ROV_STATUS                       mode, armed, failsafes (ROV_FAILSAFE bits), leak, saturated,
                                 estimator rejections, lowest pack voltage, and the relays,
                                 lamps and watchdog state the board reports
SCALED_PRESSURE, _2              absolute pressure (hPa)
DISTANCE_SENSOR                  SONAR beams by orientation (cm; max + 1 = nothing in range);
                                 a scanning head's (orientation CUSTOM) by the bearing of its
                                 quaternion (``sitl/sonar.py`` says what it sends)
STATUSTEXT, COMMAND_ACK          the status log; COMMAND_ACK also the last result per command
PARAM_VALUE                      :class:`gcs.params.ParamTable`
MAG_CAL_PROGRESS, MAG_CAL_REPORT the compass calibration (``autopilot/mag_cal.py``): status,
                                 completion %, then the result, ArduPilot's offsets (mG, added
                                 to the raw field: hard iron = -ofs / 10 µT) and fitness (mG)
VIDEO_STREAM_INFORMATION         the camera's stream (its uri, udp://0.0.0.0:PORT); the
                                 camera's own HEARTBEAT (component 100) says it is there
===============================  ============================================================
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable
from dataclasses import dataclass

from gcs.linkstats import LinkStats
from gcs.params import ParamTable
from gcs.ringbuffer import RingBuffer
from gcs.sonar_beams import SonarBeam, beam_bearing_deg
from gcs.vehicle_time import VehicleClock, vehicle_time_s
from rovlink.protocol import (
    COMP_AUTOPILOT,
    DIALECT_VERSION,
    FAILSAFE_NAMES,
    MOTOR_NAMES,
    N_BATTERY,
    code_of_pwm,
    current_mode,
    dialect_version_of,
    mavlink,
    mode_name,
    thruster_states,
)

#: A vehicle not heard from for this long has lost its link, s.  Telemetry streams at up to
#: 50 Hz and HEARTBEAT at 1 Hz, so 1.5 s of silence is already one heartbeat missed plus margin.
LINK_LOST_S = 1.5
LINK_BACK_S = 3.0  #: a heartbeat after a silence longer than this is announced, s
#: After the station itself stood still (its process stopped or starved), its link readers
#: stood still too and take a moment to read what queued meanwhile: no LINK LOST in that time.
RESUME_GRACE_S = 0.5
#: The station standing still longer than this is said in the status log, s (shorter ones are
#: only given their grace: gcs/link.py STALL_GAP_S).
STALL_NOTE_S = 1.0
#: This station is *sending* pilot input to a vehicle while its MANUAL_CONTROL (25 Hz) follow
#: each other closer than this, s; a longer gap (the source let go, the station stood still)
#: ends the run.
PILOT_SENDING_GAP_S = 0.5
#: After this station starts sending pilot input to a vehicle (a source chosen, a pad plugged
#: in, another tab), the vehicle's "pilot input lost" from before is no alarm for this long,
#: s: its failsafe ends when the first MANUAL_CONTROL arrives, and says so one round trip later.
PILOT_ALARM_GRACE_S = 1.0
#: TIMESYNC requests older than this without an answer are forgotten, s (a vehicle that does
#: not answer any more is not "late" for ever).
TIMESYNC_FORGET_S = 10.0
START_REASON = "start"  #: ROV_STATUS.mode_reason of the mode an autopilot starts in
#: How long the plots can look back, s.
HISTORY_S = 300.0
#: Capacity of the histories, samples: HISTORY_S at up to ~100 Hz streams.
HISTORY_SAMPLES = 32768
LOG_LINES = 2000  #: status-log lines kept per vehicle
#: A compass calibration whose MAG_CAL_PROGRESS (2 Hz) has not come for this long is no
#: longer collecting (cancelled, or the link is gone), s.
MAG_CAL_STALE_S = 1.5
MG_PER_UT = 10.0  #: 1 gauss = 100 µT

SEVERITY_NAMES = ("EMERGENCY", "ALERT", "CRITICAL", "ERROR", "WARNING", "NOTICE", "INFO", "DEBUG")
_UINT16_MAX = 65535
_BATT_FLAGS = mavlink.ROV_FS_BATT_LOW | mavlink.ROV_FS_BATT_CRIT
_CRITICAL_STATES = (mavlink.MAV_STATE_CRITICAL, mavlink.MAV_STATE_EMERGENCY)
_NAN = math.nan


def _from_autopilot(msg) -> bool:
    """Whether ``msg`` comes from the vehicle's autopilot: component 1, or a component that
    says it is the submarine (its HEARTBEAT's type).  Only these count for the link state
    (NO LINK, the link alarm); the camera (component 100) and others do not."""
    if msg.get_srcComponent() == COMP_AUTOPILOT:
        return True
    return msg.get_type() == "HEARTBEAT" and msg.type == mavlink.MAV_TYPE_SUBMARINE


@dataclass(frozen=True)
class LogLine:
    """One status-log line."""

    t_s: float  #: session time, s
    severity: int  #: MAV_SEVERITY (0 emergency … 7 debug)
    text: str
    source: str = "vehicle"  #: "vehicle" for STATUSTEXT, "gcs" for what this station notes

    @property
    def severity_name(self) -> str:
        """EMERGENCY, …, INFO, DEBUG."""
        return SEVERITY_NAMES[self.severity] if 0 <= self.severity < 8 else str(self.severity)


class VehicleState:
    """Everything the ground station knows about one vehicle (see the module docstring).

    Parameters
    ----------
    sysid : int
        The vehicle's MAVLink system id.
    """

    def __init__(self, sysid: int) -> None:
        self.sysid = sysid
        self.params = ParamTable()
        self.link = LinkStats()
        self.log: collections.deque[LogLine] = collections.deque(maxlen=LOG_LINES)
        self.att_hist = RingBuffer(HISTORY_SAMPLES, 6)  #: roll, pitch, yaw (deg), p, q, r (deg/s)
        self.depth_hist = RingBuffer(HISTORY_SAMPLES, 2)  #: depth (m), depth rate (m/s)
        self.ref_hist = RingBuffer(HISTORY_SAMPLES // 4, 3)  #: depth (m), pitch, yaw (deg) refs
        self.motor_hist = RingBuffer(HISTORY_SAMPLES, len(MOTOR_NAMES))  #: codes 0–255
        #: bumped by every :meth:`reset`, so a view can tell that what it drew is of an older
        #: replay (a playback seek backwards) and start afresh
        self.generation = 0
        self.clock = VehicleClock()  #: the vehicle's time on the station's clock
        #: called with (state, line) for every status-log line (``rov gcs --log`` writes them)
        self.on_log: Callable[[VehicleState, LogLine], None] | None = None
        self.reset()

    def reset(self) -> None:
        """Back to knowing nothing (a replay from the start); the objects stay the same."""
        self.generation += 1
        self.t_first_s: float | None = None  #: first message, s
        self.t_last_s: float | None = None  #: last message of the autopilot, s
        self.t_heartbeat_s: float | None = None  #: last HEARTBEAT of the autopilot, s
        #: where the newest message of the autopilot was placed (its vehicle time), s
        self.t_data_s: float | None = None
        #: the arrival of the message being applied, s (handlers of liveness read it)
        self.arrival_s = 0.0
        self.clock.reset()
        #: (start, end) of this station's runs of MANUAL_CONTROL to the vehicle, s
        self.pilot_sent: tuple[float, float] | None = None
        self._timesync_out: dict[int, float] = {}  #: ts1 of a request → when it was sent, s
        self.rtt_s = _NAN  #: the last round trip by TIMESYNC, s (NaN: never answered)
        self._rtt_request_s = -math.inf  #: when the request it answered was sent, s
        #: when the station found it had stood still, s (gcs/link.py): a silence that spans it
        #: was the station's, not the vehicle's
        self.station_stood_s = -math.inf
        self.station_stood_from_s = -math.inf  #: when that latest standing still began, s
        self.station_stood_total_s = 0.0  #: how long the station stood still in all, s
        self._stood_at_heartbeat_s = 0.0  #: that total at the last heartbeat, s
        #: the end of the latest stretch of which nothing is known (a tlog's damage), s: a
        #: silence counts from there, since what was lost in it may have been the vehicle's
        self.unknown_until_s = -math.inf
        self.mav_type: int | None = None
        self.base_mode = 0
        self.custom_mode: int | None = None
        self.system_status: int | None = None
        self.armed: bool | None = None
        self.mode: int | None = None  #: ROV_CUSTOM_MODE in today's numbering, even from old logs
        self.status_time_usec: int | None = None  #: the last ROV_STATUS's board time
        #: why the vehicle is in its mode, as it latched it ("FAILSAFE GCS lost"; "" unknown)
        self.mode_reason = ""
        self._announced_mode: tuple | None = None  #: (mode, reason, since) last announced
        #: ROV_CONTROLLER flying (ROV_STATUS; in logs before dialect 4, what the mode said)
        self.controller: int | None = None
        #: the vehicle HEARTBEAT's mavlink_version: which mode table its numbers are from
        self.dialect_version = DIALECT_VERSION
        self.roll = self.pitch = self.yaw = _NAN  #: rad
        self.p = self.q = self.r = _NAN  #: rad/s
        self.depth = self.depth_rate = _NAN  #: m, m/s (down)
        self.truth_depth = _NAN  #: from a ROV_STATE with source TRUTH (the SITL), m
        self.dec_ref = None  #: the last ROV_DEC_REF message
        self.lq_ref = None  #: the last ROV_LQ_REF message
        self.motor_codes: list[int] | None = None
        self.battery_v = [_NAN] * N_BATTERY  #: V per pack
        self.battery_min_v = _NAN  #: lowest pack, V
        self.leak = False
        self.failsafes = 0  #: ROV_FAILSAFE bits
        #: each motor's thruster health since arming (rovlink.protocol.THRUSTER_STATES)
        self.thrusters: tuple[str, ...] = ("ok",) * len(MOTOR_NAMES)
        #: ROV_FAILSAFE bit → how many times it rose (so far in this replay): which start of
        #: that failsafe of the vehicle is the one active now
        self.failsafe_starts: dict[int, int] = {}
        self.saturated = False
        #: (relays, lamps, board state) the board reports: state 0 unknown, 1 running,
        #: 2 its watchdog holds everything off
        self.board_outputs = (0, 0, 0)
        self.mag_rejected = self.acc_rejected = self.gcs_refused = 0
        self.pressure_hpa = [_NAN, _NAN]
        #: NAMED_VALUE_FLOAT by name, as the vehicle last reported it (PilotGain, Lights1, ...)
        self.named_values: dict[str, float] = {}
        self.raw_imu = None
        self.sonar: dict[int, SonarBeam] = {}
        #: a scanning head's latest range at each bearing (key: tenths of a degree)
        self.sonar_scan: dict[int, SonarBeam] = {}
        self.sonar_pings = 0  #: the scanning head's ranges received, so a view can tell new
        self.log_serial = 0  #: lines ever logged, so a view can tell which are new
        self.odd_messages = 0  #: messages a handler could not read
        self.acks: dict[int, tuple[int, float]] = {}  #: command → (MAV_RESULT, s) of its last ACK
        self.mag_cal_progress = None  #: the last MAG_CAL_PROGRESS
        self.mag_cal_progress_t_s = -math.inf
        #: LOG_ENTRY and LOG_DATA not yet taken by the tab's log panel (it drains them)
        self.log_messages: collections.deque = collections.deque(maxlen=4096)
        self.mag_cal_report = None  #: the last MAG_CAL_REPORT
        self.mag_cal_report_t_s = -math.inf
        #: last HEARTBEAT of the vehicle's camera (component 100, MAV_COMP_ID_CAMERA), s
        self.camera_heartbeat_s: float | None = None
        #: the camera's last VIDEO_STREAM_INFORMATION (its uri says where the stream goes)
        self.video_stream = None
        self.video_stream_t_s = -math.inf  #: when it came, s
        self.log.clear()
        self.params.clear()
        self.link.clear()
        for buf in (self.att_hist, self.depth_hist, self.ref_hist, self.motor_hist):
            buf.clear()
        self._rov_state_t_s = -math.inf  #: last ROV_STATE estimate, s

    # ---- input -------------------------------------------------------------------------

    def apply(self, msg, t_s: float) -> float:
        """Take one message of this vehicle, received at ``t_s`` (s); return where it is
        placed (the vehicle's time of it, on the same clock: module docstring)."""
        if self.t_first_s is None:
            self.t_first_s = t_s
        autopilot = _from_autopilot(msg)
        if autopilot:  # a live camera must not hide a dead autopilot (NO LINK)
            self.t_last_s = t_s
        # Only the autopilot's times are the vehicle's clock (a camera keeps its own).
        placed = self.clock.place(vehicle_time_s(msg) if autopilot else None, t_s)
        if autopilot and (self.t_data_s is None or placed > self.t_data_s):
            self.t_data_s = placed
        self.arrival_s = t_s
        self.link.heard(msg, t_s)
        handler = self._HANDLERS.get(msg.get_type())
        if handler is None:
            return placed
        try:
            handler(self, msg, placed)
        except (TypeError, ValueError, AttributeError, IndexError, OverflowError) as e:
            # A message we cannot make sense of must never stop the station; say it once.
            self.odd_messages += 1
            if self.odd_messages == 1:
                self.note(placed, f"ignored a {msg.get_type()} it could not read: {e}",
                          mavlink.MAV_SEVERITY_WARNING)
        return placed

    def placed_now(self, now_s: float) -> float:
        """Where ``now_s`` (arrival clock, s) is on the vehicle's time: the place of a message
        without a time of its own arriving now (an alarm raised now is noted there)."""
        return self.clock.place(None, now_s)

    def sent(self, msg, t_s: float) -> None:
        """Take one message this station sent to the vehicle (or to every vehicle) at ``t_s``
        (s): its MANUAL_CONTROL (whether it is driving the vehicle) and its TIMESYNC requests
        (the round trip).  Live, :class:`gcs.link.GcsLink` calls it as it sends; a playback,
        for the station's own frames in the tlog."""
        kind = msg.get_type()
        if kind == "MANUAL_CONTROL":
            run = self.pilot_sent
            if run is None or t_s - run[1] > PILOT_SENDING_GAP_S or t_s < run[1]:
                self.pilot_sent = (t_s, t_s)
            else:
                self.pilot_sent = (run[0], t_s)
        elif kind == "TIMESYNC" and msg.tc1 == 0:
            out = self._timesync_out
            for ts1 in [k for k, sent_s in out.items() if t_s - sent_s > TIMESYNC_FORGET_S]:
                del out[ts1]
            out[msg.ts1] = t_s

    def station_stood_still(self, start_s: float, end_s: float, say: bool = True,
                            who: str = "this station") -> bool:
        """The station stood still from ``start_s`` to ``end_s`` (s): a silence over that time
        was the station's (no LINK LOST, no NO VIDEO just after).  Said in the status log, at
        its start, when ``say``, it lasted more than STALL_NOTE_S and the vehicle had been heard
        before it began (before that the station had nothing to be late with); return whether
        it was said."""
        if end_s >= self.station_stood_s:
            self.station_stood_s, self.station_stood_from_s = end_s, start_s
        self.station_stood_total_s += max(0.0, end_s - start_s)
        if not (say and end_s - start_s > STALL_NOTE_S and self.t_first_s is not None
                and self.t_first_s < start_s):
            return False
        self.note(start_s, f"{who} stood still for {end_s - start_s:.1f} s: what the vehicle "
                           "sent meanwhile is shown at its own time", mavlink.MAV_SEVERITY_WARNING)
        return True

    def sending_pilot_input(self, now_s: float) -> bool:
        """Whether this station has been sending the vehicle pilot input for at least
        PILOT_ALARM_GRACE_S and still is (its last MANUAL_CONTROL within
        PILOT_SENDING_GAP_S): only then is the vehicle's "pilot input lost" news."""
        run = self.pilot_sent
        return (run is not None and now_s - run[1] <= PILOT_SENDING_GAP_S
                and now_s - run[0] >= PILOT_ALARM_GRACE_S)

    def round_trip_s(self, now_s: float) -> float:
        """The link's round trip by TIMESYNC, s: the last one measured, or longer while the
        answer to a later request is overdue (NaN while the vehicle never answered)."""
        if not math.isfinite(self.rtt_s):
            return _NAN
        waiting = [t for t in self._timesync_out.values() if t > self._rtt_request_s]
        overdue = now_s - min(waiting) if waiting else 0.0
        return max(self.rtt_s, overdue)

    def data_age_s(self, now_s: float) -> float:
        """How old the newest data of the autopilot is at ``now_s``, s, by the vehicle's time of
        it (inf before any): what waited in a buffer, or a silent link, makes it old."""
        return math.inf if self.t_data_s is None else max(0.0, now_s - self.t_data_s)

    def data_lag_s(self) -> float:
        """How late the newest data arrived, s: its arrival less the vehicle's time of it (0
        before any).  A silent link is not late (NO LINK says that); a buffer or a queue on
        the way is."""
        if self.t_data_s is None or self.t_last_s is None:
            return 0.0
        return max(0.0, self.t_last_s - self.t_data_s)

    def note(self, t_s: float, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """Add a line of the ground station's own to the status log."""
        self._log(LogLine(t_s, severity, text, "gcs"))

    def _log(self, line: LogLine) -> None:
        self.log.append(line)
        self.log_serial += 1
        if self.on_log is not None:
            self.on_log(self, line)

    def _announce_mode(self, t_s: float, since_ms: int | None) -> None:
        """Say in the status log when the mode changes, with the reason the vehicle latched
        ("vehicle 1 in SURFACE: FAILSAFE GCS lost"): a station that missed the vehicle's
        STATUSTEXT (stalled, started late) still shows why."""
        key = (self.mode, self.controller, self.mode_reason, since_ms)
        if self.mode is None or key == self._announced_mode:
            return
        self._announced_mode = key
        why = f": {self.mode_reason}" if self.mode_reason else ""
        chosen_by_none = self.mode_reason.startswith(("FAILSAFE", "estimator"))
        severity = (mavlink.MAV_SEVERITY_CRITICAL if self.mode == mavlink.ROV_MODE_SURFACE
                    or chosen_by_none else mavlink.MAV_SEVERITY_NOTICE)
        self.note(t_s, f"vehicle {self.sysid} in {self.mode_name}{why}", severity)

    def _heartbeat(self, m, t_s: float) -> None:
        if m.type == mavlink.MAV_TYPE_GCS:
            return
        arrival = self.arrival_s  # the link's liveness goes by arrival
        if m.get_srcComponent() == mavlink.MAV_COMP_ID_CAMERA:
            self.camera_heartbeat_s = arrival  # gcs/camera.py asks it where its video goes
            return  # for discovery only: the camera's beat says nothing of the autopilot
        if not _from_autopilot(m):
            return  # another component: alive, but not the one with the mode
        back_after_s = (arrival - self.t_heartbeat_s if self.t_heartbeat_s is not None
                        else 0.0)
        # what of the silence was the station's own standing still
        stood_s = self.station_stood_total_s - self._stood_at_heartbeat_s
        self.t_heartbeat_s, self._stood_at_heartbeat_s = arrival, self.station_stood_total_s
        self.mav_type, self.base_mode, self.system_status = m.type, m.base_mode, m.system_status
        self.custom_mode, self.dialect_version = m.custom_mode, dialect_version_of(m)
        self.armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        if m.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self._set_mode(m.custom_mode, None)
            if m.autopilot != mavlink.MAV_AUTOPILOT_GENERIC:  # not ours (ArduSub): no
                self._announce_mode(t_s, None)  # ROV_STATUS will say it with its reason
        if back_after_s - stood_s > LINK_BACK_S:  # said with the state it came back in, at
            # when it was heard (a late link's heartbeat is old, the news of it is not)
            self.note(arrival, f"vehicle {self.sysid} heard again after {back_after_s:.0f} s: "
                           f"{self.mode_name}, {'ARMED' if self.armed else 'disarmed'}",
                      mavlink.MAV_SEVERITY_WARNING)

    def _set_mode(self, custom_mode: int, controller: int | None) -> None:
        """Take a mode as sent, in the numbering of the vehicle's dialect version."""
        mode, implied = current_mode(custom_mode, self.dialect_version)
        if mode != self.mode:
            self.controller = None
        self.mode = mode
        if implied is not None:
            self.controller = implied
        elif controller is not None and self.dialect_version > 3:
            self.controller = controller

    def _attitude(self, m, t_s: float) -> None:
        self.roll, self.pitch, self.yaw = m.roll, m.pitch, m.yaw
        self.p, self.q, self.r = m.rollspeed, m.pitchspeed, m.yawspeed
        d = math.degrees
        self.att_hist.append(t_s, (d(m.roll), d(m.pitch), d(m.yaw), d(m.rollspeed),
                                   d(m.pitchspeed), d(m.yawspeed)))

    def _rov_state(self, m, t_s: float) -> None:
        if m.source == mavlink.ROV_STATE_TRUTH:
            self.truth_depth = m.pos_ned[2]
            return
        self._rov_state_t_s = t_s
        self._set_depth(m.pos_ned[2], m.vel_ned[2], t_s)

    def _vfr_hud(self, m, t_s: float) -> None:
        if t_s - self._rov_state_t_s > 1.0:  # only when the richer ROV_STATE is not streaming
            self._set_depth(-m.alt, -m.climb, t_s)

    def _local_position(self, m, t_s: float) -> None:
        if t_s - self._rov_state_t_s > 1.0:
            self._set_depth(m.z, m.vz, t_s)

    def _set_depth(self, depth: float, rate: float, t_s: float) -> None:
        self.depth, self.depth_rate = depth, rate
        self.depth_hist.append(t_s, (depth, rate))

    def _dec_ref(self, m, t_s: float) -> None:
        self.dec_ref = m
        if self.controller != mavlink.ROV_CONTROLLER_LQ:
            self.ref_hist.append(t_s, (m.depth, math.degrees(m.pitch), math.degrees(m.yaw)))

    def _lq_ref(self, m, t_s: float) -> None:
        self.lq_ref = m
        if self.controller == mavlink.ROV_CONTROLLER_LQ:
            self.ref_hist.append(t_s, (m.d, math.degrees(m.theta), math.degrees(m.psi)))

    def _servo(self, m, t_s: float) -> None:
        pwm = (m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw, m.servo5_raw)
        self.motor_codes = [code_of_pwm(p) for p in pwm]
        self.motor_hist.append(t_s, self.motor_codes)

    def _battery(self, m, t_s: float) -> None:
        mv = list(m.voltages)[:N_BATTERY]
        self.battery_v = [_NAN if v in (_UINT16_MAX, 0) else v / 1000.0 for v in mv]
        packs = [v for v in self.battery_v if math.isfinite(v)]
        if packs and not math.isfinite(self.battery_min_v):
            self.battery_min_v = min(packs)

    def _sys_status(self, m, t_s: float) -> None:
        if m.voltage_battery not in (_UINT16_MAX, 0):
            self.battery_min_v = m.voltage_battery / 1000.0

    def _rov_status(self, m, t_s: float) -> None:
        reason = m.mode_reason
        if isinstance(reason, bytes):
            reason = reason.decode("utf-8", errors="replace")
        reason = reason.split("\x00", 1)[0]  # "" from an older autopilot
        if self.status_time_usec is not None:
            # The board's clock began again (the whole vehicle restarted), or the autopilot
            # alone restarted under a board that ran on: its mode is latched anew "at start".
            how = (" (its clock began again)" if m.time_usec + 1_000_000 < self.status_time_usec
                   else "" if reason == START_REASON and self.mode_reason not in ("", START_REASON)
                   else None)
            if how is not None:
                self.note(t_s, f"autopilot {self.sysid} restarted{how}: "
                               f"{mode_name(*current_mode(m.mode, self.dialect_version))}, "
                               f"{'ARMED' if m.armed else 'disarmed'}",
                          mavlink.MAV_SEVERITY_WARNING)
        self.status_time_usec = m.time_usec
        self._set_mode(m.mode, m.controller)
        self.mode_reason = reason
        self._announce_mode(t_s, m.mode_since_ms)
        self.armed = bool(m.armed)
        rose = m.failsafes & ~self.failsafes
        for bit in FAILSAFE_NAMES:
            if rose & bit:
                self.failsafe_starts[bit] = self.failsafe_starts.get(bit, 0) + 1
        self.failsafes, self.leak, self.saturated = m.failsafes, bool(m.leak), bool(m.saturated)
        self.mag_rejected, self.acc_rejected = m.mag_rejected, m.acc_rejected
        self.gcs_refused = m.gcs_refused
        # Extension fields: an older autopilot's frame leaves them 0, "not reported".
        self.board_outputs = (m.relays, m.lamps, m.board_state)
        self.thrusters = thruster_states(m.thrusters)
        if math.isfinite(m.battery_v):
            self.battery_min_v = m.battery_v

    def _pressure(self, m, t_s: float) -> None:
        self.pressure_hpa[0] = m.press_abs

    def _pressure2(self, m, t_s: float) -> None:
        self.pressure_hpa[1] = m.press_abs

    def _raw_imu(self, m, t_s: float) -> None:
        self.raw_imu = m

    def _distance(self, m, t_s: float) -> None:
        cm = m.current_distance
        nothing = cm > m.max_distance or cm < m.min_distance
        range_m = math.inf if nothing else cm / 100.0
        if m.orientation != mavlink.MAV_SENSOR_ROTATION_CUSTOM:
            self.sonar[m.orientation] = SonarBeam(range_m, m.max_distance / 100.0,
                                                  self.arrival_s)
            return
        bearing = beam_bearing_deg(m.quaternion)
        if bearing is not None:
            self.sonar_scan[round(bearing * 10) % 3600] = SonarBeam(
                range_m, m.max_distance / 100.0, self.arrival_s, bearing,
                math.degrees(m.horizontal_fov))
            self.sonar_pings += 1

    def _statustext(self, m, t_s: float) -> None:
        text = m.text
        if isinstance(text, bytes):
            text = text.decode("utf-8", errors="replace")
        self._log(LogLine(t_s, int(m.severity), text.split("\x00", 1)[0]))

    def _command_ack(self, m, t_s: float) -> None:
        self.acks[m.command] = (m.result, self.arrival_s)

    # What is compared with the station's now (is it fresh?) keeps its arrival.
    def _mag_cal_progress(self, m, t_s: float) -> None:
        self.mag_cal_progress, self.mag_cal_progress_t_s = m, self.arrival_s

    def _mag_cal_report(self, m, t_s: float) -> None:
        self.mag_cal_report, self.mag_cal_report_t_s = m, self.arrival_s

    def _named_value(self, m, t_s: float) -> None:
        name = m.name.decode("ascii", errors="replace") if isinstance(m.name, bytes) else m.name
        if math.isfinite(m.value):
            self.named_values[name.split("\x00", 1)[0]] = m.value

    def _param_value(self, m, t_s: float) -> None:
        self.params.last_s = self.arrival_s  # gcs/link.py asks again after a silence of them
        result = self.params.on_param_value(m)
        if result is not None and not result.accepted:
            self.note(t_s, f"{result.name}: vehicle kept {result.got:g} (asked {result.asked:g})",
                      mavlink.MAV_SEVERITY_WARNING)

    def _log_message(self, m, t_s: float) -> None:
        self.log_messages.append(m)

    def _video_stream(self, m, t_s: float) -> None:
        self.video_stream, self.video_stream_t_s = m, self.arrival_s

    def _timesync(self, m, t_s: float) -> None:
        if m.tc1 == 0 or not _from_autopilot(m):
            return  # a request (the vehicle's own), or another component's answer
        sent_s = self._timesync_out.pop(m.ts1, None)
        if sent_s is None:
            return  # not an answer to this station's request (another station's)
        self.rtt_s, self._rtt_request_s = self.arrival_s - sent_s, sent_s
        for ts1 in [k for k, s in self._timesync_out.items() if s < sent_s]:
            del self._timesync_out[ts1]  # older ones unanswered: lost on the way

    _HANDLERS = {
        "HEARTBEAT": _heartbeat, "ATTITUDE": _attitude, "ROV_STATE": _rov_state,
        "VFR_HUD": _vfr_hud, "LOCAL_POSITION_NED": _local_position, "ROV_DEC_REF": _dec_ref,
        "ROV_LQ_REF": _lq_ref, "SERVO_OUTPUT_RAW": _servo, "BATTERY_STATUS": _battery,
        "SYS_STATUS": _sys_status, "ROV_STATUS": _rov_status, "SCALED_PRESSURE": _pressure,
        "SCALED_PRESSURE2": _pressure2, "RAW_IMU": _raw_imu, "DISTANCE_SENSOR": _distance,
        "STATUSTEXT": _statustext, "PARAM_VALUE": _param_value, "COMMAND_ACK": _command_ack,
        "MAG_CAL_PROGRESS": _mag_cal_progress, "MAG_CAL_REPORT": _mag_cal_report,
        "LOG_ENTRY": _log_message, "LOG_DATA": _log_message,
        "NAMED_VALUE_FLOAT": _named_value, "VIDEO_STREAM_INFORMATION": _video_stream,
        "TIMESYNC": _timesync,
    }

    # ---- derived -----------------------------------------------------------------------

    @property
    def mode_name(self) -> str:
        """The mode as a word, with the controller flying it ("ALT_HOLD LQ"; "?" until known)."""
        return "?" if self.mode is None else mode_name(self.mode, self.controller)

    def refs_in_use(self) -> dict[str, float]:
        """The references of the controller in use: depth (m), pitch, yaw (rad), u, v (m/s).

        Empty until a reference message arrived.  Rates replace angles in the decentralized
        mode when its flags say so (keys ``pitch_rate``, ``yaw_rate`` in rad/s).
        """
        lq = self.controller == mavlink.ROV_CONTROLLER_LQ or (self.controller is None
                                                              and self.dec_ref is None)
        if lq and self.lq_ref is not None:
            m = self.lq_ref
            return {"depth": m.d, "pitch": m.theta, "yaw": m.psi, "u": m.u, "v": m.v}
        m = self.dec_ref
        if m is None:
            return {}
        out = {"depth": m.depth, "pitch": m.pitch, "yaw": m.yaw, "u": m.n_dot, "v": m.e_dot}
        if m.flags & mavlink.ROV_DEC_REF_PITCH_IS_RATE:
            out["pitch_rate"] = m.pitch_rate
        if m.flags & mavlink.ROV_DEC_REF_YAW_IS_RATE:
            out["yaw_rate"] = m.yaw_rate
        return out

    def mag_cal_collecting(self, now_s: float) -> bool:
        """Whether the vehicle is collecting for a compass calibration now: its progress is
        fresh and newer than its last report."""
        return (now_s - self.mag_cal_progress_t_s <= MAG_CAL_STALE_S
                and self.mag_cal_progress_t_s > self.mag_cal_report_t_s)

    def mag_cal_hard_iron_uT(self) -> tuple[float, float, float] | None:
        """The hard iron of the last MAG_CAL_REPORT in EKF_MAG_HX/HY/HZ's sense, µT (ArduPilot
        reports offsets added to the raw field, in mG), or None."""
        r = self.mag_cal_report
        if r is None:
            return None
        return (-r.ofs_x / MG_PER_UT, -r.ofs_y / MG_PER_UT, -r.ofs_z / MG_PER_UT)

    def heartbeat_age_s(self, now_s: float) -> float:
        """Seconds since the last HEARTBEAT (inf if none yet)."""
        return math.inf if self.t_heartbeat_s is None else now_s - self.t_heartbeat_s

    def silent_s(self, now_s: float) -> float:
        """Seconds since the autopilot's last message (inf if none yet): the link's age."""
        return math.inf if self.t_last_s is None else now_s - self.t_last_s

    def battery_low_v(self) -> float:
        """The low-battery threshold, V: the vehicle's BATT_LOW_VOLT if reported, else the
        default (0: the vehicle watches no voltage, and neither does the banner)."""
        v = self.params.values.get("BATT_LOW_VOLT")
        if v is None:
            d = self.params.defs.get("BATT_LOW_VOLT")
            v = d.default if d is not None else 21.8
        return v

    def alarm_conditions(self, now_s: float) -> dict[str, str]:
        """The alarms that hold now: key → one line for the banner.

        Keys: ``leak``, ``link``, ``thruster:<name>`` (thruster health's verdict on a motor),
        ``battery`` (the vehicle's battery-low failsafe, or the
        lowest pack under BATT_LOW_VOLT), ``battery_critical`` (the vehicle's battery-critical
        failsafe: an alarm of its own, for it makes the vehicle surface by default and must
        not pass as a new text of a BATTERY LOW already acknowledged), ``failsafe:<bit>`` for
        every other active failsafe, and ``critical`` when the heartbeat says CRITICAL and the
        vehicle gives no details (no ROV_STATUS).
        """
        out: dict[str, str] = {}
        fs = self.failsafes
        if self.leak or fs & mavlink.ROV_FS_LEAK:
            out["leak"] = "LEAK: water inside the hull"
        if self.t_last_s is not None and now_s - self.station_stood_s > RESUME_GRACE_S:
            silent = now_s - max(self.t_last_s, self.unknown_until_s)
            if silent > LINK_LOST_S:
                after = (" after a damaged stretch of the tlog"
                         if self.unknown_until_s > self.t_last_s else "")
                out["link"] = f"LINK LOST: nothing heard for {silent:.1f} s{after}"
        low_v = self.battery_low_v()
        volts = f"{self.battery_min_v:.1f} V" if math.isfinite(self.battery_min_v) else "?"
        if (fs & mavlink.ROV_FS_BATT_LOW
                or (math.isfinite(self.battery_min_v) and self.battery_min_v < low_v)):
            out["battery"] = f"BATTERY LOW: lowest pack {volts}"
        if fs & mavlink.ROV_FS_BATT_CRIT:
            out["battery_critical"] = f"BATTERY CRITICAL: lowest pack {volts}"
        for bit, name in FAILSAFE_NAMES.items():
            if fs & bit and not bit & (_BATT_FLAGS | mavlink.ROV_FS_LEAK):
                out[f"failsafe:{bit}"] = f"FAILSAFE: {name}"
        for i, (name, health) in enumerate(zip(MOTOR_NAMES, self.thrusters, strict=True)):
            if health == "reversed":
                out[f"thruster:{name}"] = (f"THRUSTER {name} REVERSED: wired backwards? "
                                           f"check MOT{i + 1}_DIRECTION")
            elif health != "ok":
                out[f"thruster:{name}"] = f"THRUSTER {name} {health.upper()}"
        # A vehicle that sends ROV_STATUS details every failsafe above; its 1 Hz heartbeat
        # lags a cleared failsafe, so its CRITICAL alone is no news.  Others (a real ArduSub)
        # have only the heartbeat to say it.
        if (not fs and self.status_time_usec is None and self.system_status in _CRITICAL_STATES
                and "link" not in out):
            out["critical"] = "Vehicle reports a CRITICAL state"
        return out
