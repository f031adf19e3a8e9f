"""A tlog read into what ``rov report`` shows (:mod:`logtools.report`):
:func:`extract` gives a :class:`DiveData`, its series in s after the log's first record.

Where each signal comes from (see ``autopilot/node.py``):

==========================  ================================================================
depth, attitude estimate    ROV_STATE with source ESTIMATE (q, pos_ned[2]); without it,
                            ATTITUDE for the angles and LOCAL_POSITION_NED.z or -VFR_HUD.alt
                            for the depth
ground truth                ROV_STATE with source TRUTH (written by the SITL)
references                  ROV_LQ_REF (d, theta, psi), else ROV_DEC_REF (depth, pitch, yaw)
motor codes                 ROV_MOTOR_COMMAND code[0..4], else SERVO_OUTPUT_RAW servo1..5
mode, armed                 the vehicle's HEARTBEAT (custom_mode, SAFETY_ARMED) and ROV_STATUS
events                      STATUSTEXT
thruster activity           ROV_MOTOR_COMMAND (one per board frame): code[0..4] of the frames
                            whose relays power the motor drivers (armed, or a motor test)
thruster energy             ROV_SIM_POWER (motor currents, bus voltage; the SITL sends it on its
                            truth channel and lockstep tlogs carry it), in those frames
==========================  ================================================================

The thruster activity (:mod:`logtools.activity`: each thruster's code standard deviation, mean
step per frame and reversals per minute beyond the dead band) is taken over the board frames
whose motor command powered the drivers (relays not all off), as if they were one window;
the energy, in Wh per minute of those frames, only where the log has the SITL's motor
currents (a real vehicle's log has none: the line is left out, not guessed).  Both go in the
page's table and in what ``rov report`` prints; the motor panel's legend gives each code's
spread.  For a lockstep flight of :mod:`autopilot.evaluate.manoeuvres` measured whole these
are the figures of the run's own metrics.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from logtools import activity
from rovcore import UserError
from rovcore.kinematics import euler_from_quat
from rovcore.vehicle import Vehicle
from rovlink.protocol import (
    DIALECT_VERSION,
    code_of_pwm,
    current_mode,
    dialect_version_of,
    mavlink,
    mode_name,
)
from rovlink.tlog import Damage, TlogReader

#: STATUSTEXT severities counted as alarms: WARNING and worse (MAV_SEVERITY, 0 = emergency).
ALARM_SEVERITY = mavlink.MAV_SEVERITY_WARNING
_GCS_SYSID = 255
_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


@dataclass
class Series:
    """Samples of one signal.

    ``t`` is in s after the log's first record; ``v`` has one row per sample (shape (n,) or
    (n, k)), in the unit its field of :class:`DiveData` names.
    """

    t: np.ndarray
    v: np.ndarray
    source: str = ""  #: the message it came from

    def __len__(self) -> int:
        return len(self.t)

    @classmethod
    def empty(cls, width: int = 0) -> Series:
        """No samples (of ``width`` columns, 0 for a 1-D signal)."""
        return cls(np.zeros(0), np.zeros((0, width)) if width else np.zeros(0))


@dataclass
class StatusLine:
    """One STATUSTEXT."""

    t_s: float  #: s after the log's first record
    severity: int  #: MAV_SEVERITY, 0 emergency … 7 debug
    text: str

    @property
    def alarm(self) -> bool:
        """WARNING or worse."""
        return self.severity <= ALARM_SEVERITY


@dataclass
class DiveData:
    """Everything the report shows, extracted from one tlog by :func:`extract`."""

    path: Path
    records: int  #: valid records in the log
    start_unix_s: float  #: stamp of the first record, s since the epoch
    duration_s: float  #: first to last record, s
    sysid: int | None  #: the vehicle reported
    other_sysids: list[int]  #: further vehicles in the log, not reported
    depth: Series  #: estimated depth, m (down positive)
    attitude: Series  #: estimated roll, pitch, yaw, rad, shape (n, 3)
    depth_truth: Series  #: m
    attitude_truth: Series  #: rad, shape (n, 3)
    ref: Series  #: reference depth m, pitch rad, yaw rad, shape (n, 3); NaN where not given
    motors: Series  #: motor codes 0–255 (127 stop) in MOTOR_NAMES order, shape (n, 5)
    #: (mode, armed 0/1, controller) samples, shape (n, 3): today's ROV_CUSTOM_MODE numbers
    #: whatever dialect version recorded the log; controller is ROV_CONTROLLER or -1 unknown
    modes: Series
    #: ROV_MOTOR_COMMAND's relay bits, shape (n,): 0 while the motor drivers are unpowered
    relays: Series = field(default_factory=Series.empty)
    #: the SITL's five motor currents, A, then the bus voltage, V: shape (n, 6); empty
    #: without ROV_SIM_POWER (any log of a real vehicle)
    power: Series = field(default_factory=lambda: Series.empty(6))
    texts: list[StatusLine] = field(default_factory=list)
    damage: list[Damage] = field(default_factory=list)
    unknown: int = 0  #: records of message ids this dialect does not know
    stills_note: str | None = None  #: why stills asked for are missing (write_report)

    @property
    def alarms(self) -> list[StatusLine]:
        """The STATUSTEXTs of severity WARNING or worse."""
        return [s for s in self.texts if s.alarm]

    def max_depth(self, truth: bool = False) -> float:
        """Deepest estimated (or true) depth, m; NaN if there is none."""
        d = (self.depth_truth if truth else self.depth).v
        d = d[np.isfinite(d)]
        return float(d.max()) if d.size else math.nan

    def time_in_modes(self) -> dict[str, float]:
        """Seconds spent in each mode, and ``"armed"`` seconds, from the mode samples.

        Each sample holds until the next one, the last until the end of the log; the time
        before the first sample is ``"unknown"``.
        """
        out: dict[str, float] = {}
        t, v = self.modes.t, self.modes.v
        if not len(t):
            return {"unknown": self.duration_s}
        ends = np.append(t[1:], max(self.duration_s, t[-1]))
        spans = ends - t
        if t[0] > 0:
            out["unknown"] = float(t[0])
        names = np.array([mode_name(m, c) for m, c in v[:, [0, 2]].astype(int)])
        for name in dict.fromkeys(names):
            out[str(name)] = float(spans[names == name].sum())
        out["armed"] = float(spans[v[:, 1] > 0].sum())
        return out

    def powered_at(self, t: np.ndarray) -> np.ndarray:
        """Mask over the times ``t`` (s): True where the last motor command at or before it
        powered the motor drivers (a sample stamped with a command belongs to it)."""
        r = self.relays
        i = np.searchsorted(r.t, t, side="right") - 1
        return (i >= 0) & (r.v[np.maximum(i, 0)] != 0) if len(r) else np.zeros(len(t), bool)

    def activity(self) -> activity.Activity | None:
        """The thrusters' activity in the frames that powered them (see the module
        docstring), with the energy where the log has the SITL's currents; None without two
        such ROV_MOTOR_COMMANDs (PWM at a stream rate has no per-frame steps)."""
        m = self.motors
        if m.source != "ROV_MOTOR_COMMAND":
            return None
        on = self.relays.v != 0  # one relay sample per command
        if on.sum() < 2:
            return None
        dt = float(np.median(np.diff(m.t)))  # the board frame
        energy = None
        p = self.power
        if len(p):
            # Each sample holds until the next (the last for the typical spacing), over the
            # whole log, so that a gap while unpowered counts for nothing.
            last = float(np.median(np.diff(p.t))) if len(p) > 1 else dt
            hold = np.diff(p.t, append=p.t[-1] + last)
            p_on = self.powered_at(p.t)
            energy = activity.energy_wh(p.v[p_on, :5], p.v[p_on, 5], hold[p_on])
        veh = vehicle_file()
        return activity.activity(m.v[on], dt, veh.code_stop, veh.deadband_codes, energy)


class _Rows:
    """What one system id sent, as rows of floats, before they become arrays."""

    def __init__(self) -> None:
        self.state, self.truth = [], []  # (t, qw, qx, qy, qz, depth)
        self.attitude, self.lpos, self.hud = [], [], []
        self.lq, self.dec = [], []
        self.command, self.servo = [], []
        self.power = []  # (t, five motor currents, bus voltage)
        self.modes = []  # (t, custom_mode as sent, armed, controller or -1)
        self.dialect_version = DIALECT_VERSION  # the vehicle HEARTBEAT's mavlink_version
        self.texts: list[StatusLine] = []
        self.vehicle = False  # sent a vehicle HEARTBEAT or an estimate


def _collect(rows: _Rows, t: float, msg, msg_id: int) -> None:
    """Keep what the report needs of one message from the vehicle."""
    M = mavlink
    if msg_id == M.MAVLINK_MSG_ID_ROV_STATE:
        row = (t, *msg.q, msg.pos_ned[2])
        if msg.source == M.ROV_STATE_TRUTH:
            rows.truth.append(row)
        else:
            rows.state.append(row)
            rows.vehicle = True
    elif msg_id == M.MAVLINK_MSG_ID_ATTITUDE:
        rows.attitude.append((t, msg.roll, msg.pitch, msg.yaw))
    elif msg_id == M.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        rows.lpos.append((t, msg.z))
    elif msg_id == M.MAVLINK_MSG_ID_VFR_HUD:
        rows.hud.append((t, -msg.alt))
    elif msg_id == M.MAVLINK_MSG_ID_ROV_LQ_REF:
        rows.lq.append((t, msg.d, msg.theta, msg.psi))
    elif msg_id == M.MAVLINK_MSG_ID_ROV_DEC_REF:
        # In rate mode the angle field is not a reference: leave a gap, not a false line.
        pitch = math.nan if msg.flags & M.ROV_DEC_REF_PITCH_IS_RATE else msg.pitch
        yaw = math.nan if msg.flags & M.ROV_DEC_REF_YAW_IS_RATE else msg.yaw
        rows.dec.append((t, msg.depth, pitch, yaw))
    elif msg_id == M.MAVLINK_MSG_ID_ROV_MOTOR_COMMAND:
        rows.command.append((t, *msg.code, msg.relays))
    elif msg_id == M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW:
        rows.servo.append((t, msg.servo1_raw, msg.servo2_raw, msg.servo3_raw, msg.servo4_raw,
                           msg.servo5_raw))
    elif msg_id == M.MAVLINK_MSG_ID_HEARTBEAT:
        # Components that are not an autopilot (the board) send MAV_AUTOPILOT_INVALID.
        if msg.autopilot != M.MAV_AUTOPILOT_INVALID and msg.type != M.MAV_TYPE_GCS:
            if not rows.vehicle or msg.type == M.MAV_TYPE_SUBMARINE:
                rows.dialect_version = dialect_version_of(msg)
            rows.modes.append((t, msg.custom_mode, 1 if msg.base_mode & _ARMED else 0, -1))
            rows.vehicle = True
    elif msg_id == M.MAVLINK_MSG_ID_ROV_SIM_POWER:
        rows.power.append((t, *msg.motor_current, msg.bus_voltage))
    elif msg_id == M.MAVLINK_MSG_ID_ROV_STATUS:
        # Logs before dialect version 4 have no controller field: pymavlink reads it as 0.
        rows.modes.append((t, msg.mode, msg.armed, msg.controller))
    elif msg_id == M.MAVLINK_MSG_ID_STATUSTEXT:
        rows.texts.append(StatusLine(t, msg.severity, _text(msg.text)))


_WANTED = frozenset(getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in (
    "ROV_STATE", "ATTITUDE", "LOCAL_POSITION_NED", "VFR_HUD", "ROV_LQ_REF", "ROV_DEC_REF",
    "ROV_MOTOR_COMMAND", "SERVO_OUTPUT_RAW", "HEARTBEAT", "ROV_STATUS", "STATUSTEXT",
    "ROV_SIM_POWER"))


@functools.cache
def vehicle_file() -> Vehicle:
    """The vehicle file's stop code and dead band, which the reversals count against."""
    return Vehicle.load()


def _text(text) -> str:
    if isinstance(text, bytes | bytearray):
        text = text.decode("utf-8", "replace")
    return text.rstrip("\x00")


def _array(rows: list, width: int, source: str) -> Series:
    if not rows:
        return Series.empty(width)
    a = np.asarray(rows, dtype=float)
    return Series(a[:, 0], a[:, 1] if width == 0 else a[:, 1:], source)


def _euler_rows(q: np.ndarray) -> np.ndarray:
    """(n, 4) quaternions → (n, 3) roll, pitch, yaw in rad; NaN for an unusable quaternion."""
    out = np.full((len(q), 3), math.nan)
    for i, qi in enumerate(q):
        try:
            out[i] = euler_from_quat(qi)
        except ValueError:  # zero or NaN quaternion (an estimator not aligned yet)
            pass
    return out


def extract(path: str | Path, sysid: int | None = None) -> DiveData:
    """Read a tlog into the series the report shows.

    Parameters
    ----------
    path : path
        The tlog.
    sysid : int, optional
        The vehicle to report; default the first that sent a vehicle HEARTBEAT or an
        estimate (or, failing that, any system id but a ground station's).

    Returns
    -------
    DiveData
        Times in s after the log's first record; depth in m, angles in rad.

    Raises
    ------
    UserError
        The file is missing or holds no valid MAVLink record, or ``sysid`` is not in it.
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"cannot open {path}: no such file")
    reader = TlogReader(path)
    per_sys: dict[int, _Rows] = {}
    t0 = t_last = None
    try:
        for t, msg in reader:
            if t0 is None:
                t0 = t
            t_last = t
            sys_id = msg.get_srcSystem()
            rows = per_sys.get(sys_id)
            if rows is None:
                rows = per_sys[sys_id] = _Rows()
            msg_id = msg.get_msgId()
            if msg_id in _WANTED:
                _collect(rows, t - t0, msg, msg_id)
    except OSError as e:
        raise UserError(f"cannot read {path}: {e.strerror}") from None
    if t0 is None:
        raise UserError(f"no valid MAVLink record in {path}; is it a tlog?")
    vehicles = [s for s, r in per_sys.items() if r.vehicle]
    if not vehicles:
        vehicles = [s for s in per_sys if s != _GCS_SYSID]
    if sysid is None:
        sysid = vehicles[0] if vehicles else None
    elif sysid not in per_sys:
        raise UserError(f"no system {sysid} in {path}; it has {sorted(per_sys)}")
    rows = per_sys.get(sysid, _Rows()) if sysid is not None else _Rows()
    return _dive_data(path, reader, rows, t0, t_last - t0, sysid,
                      [s for s in vehicles if s != sysid])


def _dive_data(path: Path, reader: TlogReader, rows: _Rows, t0: float, duration: float,
               sysid: int | None, others: list[int]) -> DiveData:
    state = _array(rows.state, 5, "ROV_STATE")
    truth = _array(rows.truth, 5, "ROV_STATE (truth)")
    if len(state):
        depth = Series(state.t, state.v[:, 4], "ROV_STATE")
        attitude = Series(state.t, _euler_rows(state.v[:, :4]), "ROV_STATE")
    else:
        attitude = _array(rows.attitude, 3, "ATTITUDE")
        depth = (_array(rows.lpos, 0, "LOCAL_POSITION_NED") if rows.lpos
                 else _array(rows.hud, 0, "VFR_HUD"))
    relays = Series.empty()
    if rows.command:
        command = _array(rows.command, 6, "ROV_MOTOR_COMMAND")
        motors = Series(command.t, command.v[:, :5], command.source)
        relays = Series(command.t, command.v[:, 5], command.source)
    else:
        motors = _array(rows.servo, 5, "SERVO_OUTPUT_RAW")
        motors.v = code_of_pwm(motors.v)
    return DiveData(
        path=path, records=reader.count, start_unix_s=t0, duration_s=duration, sysid=sysid,
        other_sysids=others, depth=depth, attitude=attitude,
        depth_truth=Series(truth.t, truth.v[:, 4], truth.source) if len(truth)
        else Series.empty(),
        attitude_truth=Series(truth.t, _euler_rows(truth.v[:, :4]), truth.source)
        if len(truth) else Series.empty(3),
        ref=_array(rows.lq, 3, "ROV_LQ_REF") if rows.lq else _array(rows.dec, 3, "ROV_DEC_REF"),
        motors=motors, modes=_modes(rows), relays=relays,
        power=_array(rows.power, 6, "ROV_SIM_POWER"),
        texts=rows.texts, damage=list(reader.damage), unknown=reader.unknown)


def _modes(rows: _Rows) -> Series:
    """The mode samples in today's numbering, the controller carried over from the last
    ROV_STATUS of the same mode (a HEARTBEAT does not say it)."""
    out, controller, last_mode = [], -1, None
    for t, custom_mode, armed, said in rows.modes:
        mode, implied = current_mode(int(custom_mode), rows.dialect_version)
        if rows.dialect_version > 3 and said >= 0:
            controller = int(said)
        elif implied is not None:
            controller = implied
        elif mode != last_mode:
            controller = -1
        last_mode = mode
        out.append((t, mode, armed, controller))
    return _array(out, 3, "HEARTBEAT/ROV_STATUS")
