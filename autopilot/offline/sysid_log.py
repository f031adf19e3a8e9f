"""Reading a tlog for ``rov sysid``: the motor state by the node's frame stepper, and the motion.

:func:`read_log` walks the tlog once, in order, and fills a
:class:`logtools.sysid.regressors.LogData`:

- **the motor state u~**, board frame by board frame, from the one frame stepper
  (:class:`autopilot.frame.FrameStepper`), so sysid's thrust follows the rules the node and
  ``rov reestimate`` follow (the frame interval from the board's clock, code -> volts at the
  bus voltage measured in the frame before, a stop where the relay is off, the motor lag of
  :class:`rovcore.model.Motors`). A board frame is closed by a RAW_IMU from component
  :data:`rovlink.protocol.COMP_BOARD`; the last ROV_BOARD_ANALOG from the board before it is
  its analog; each ROV_MOTOR_COMMAND of the vehicle is what the stepper is told was sent (it
  drives the motors until the next frame). At each frame the stepper's lagged voltages v give
  u~ = v|v|, recorded at the tlog stamp of that RAW_IMU record: the motion (ROV_STATE) is
  stamped on the same clock (not the board's), and the fit interpolates u~ onto it.
- **the motion**: the ROV_STATEs of source TRUTH and ESTIMATE.
- **the parameters** the motor model reads (``MOTn_DIRECTION``, the bus voltage's scales
  ``ADC_VREF`` and ``BATT_DIVIDER``) are the vehicle's: the log's change records (ROV_CHANGE:
  its start values and every change) are made on each system's stepper where the node made
  them (:class:`autopilot.offline.changes.ChangeReplay`, parameters only: the estimator is not
  stepped, so calibrations are no concern).  A parameter file (``rov sysid --params``) gives
  the start in place of the log's start values, and the logged changes are made on it; values
  the caller pins win throughout.

The vehicle is the system that sent the first ROV_MOTOR_COMMAND; other systems' records are
ignored from then on. Until then each system's board frames step a stepper of its own (so the
vehicle's frame interval and bus voltage are right at its first command), but no motor state is
recorded: whose motors they are is not known yet, and nothing has been sent to them.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from logtools.sysid.regressors import LogData
from rovcore import UserError
from rovcore.params import ParamError, ParamRegistry
from rovcore.vehicle import Vehicle
from rovlink.protocol import COMP_BOARD, BoardFrames, mavlink
from rovlink.tlog import TlogReader

__all__ = ["WANTED_IDS", "read_log"]

#: What sysid reads; everything else in the log is CRC-checked and skipped.
WANTED_IDS = frozenset({mavlink.MAVLINK_MSG_ID_RAW_IMU, mavlink.MAVLINK_MSG_ID_ROV_BOARD_ANALOG,
                        mavlink.MAVLINK_MSG_ID_ROV_STATE, mavlink.MAVLINK_MSG_ID_ROV_MOTOR_COMMAND,
                        mavlink.MAVLINK_MSG_ID_ROV_CHANGE})


class _Board:
    """One system's frame stepper, what makes its log's changes, its board frames."""

    __slots__ = ("changes", "frames", "stepper")

    def __init__(self, stepper, changes) -> None:
        self.stepper = stepper
        self.changes = changes
        self.frames = BoardFrames(required=None)  # refuses what the node refused


def read_log(path: str | Path, pinned: Mapping[str, float] | None = None,
             vehicle: Vehicle | None = None, start: Mapping[str, float] | None = None
             ) -> LogData:
    """Read one vehicle's motor state and ROV_STATEs from a tlog (see the module docstring).

    Damage is skipped (see :class:`rovlink.tlog.TlogReader`) and kept in ``damage``; what the
    log's change records gave, and lacked, is said in ``notes``.

    Parameters
    ----------
    path : str or Path
    pinned : mapping of str to float, optional
        Parameter values (each in its unit) that win over the log's throughout, by name, its
        start and its changes: the board's scales (ADC_VREF, BATT_DIVIDER: the bus voltage) and
        MOTn_DIRECTION are what the frame stepper reads; the others come from the log (its
        start values and changes, or the defaults).
    vehicle : Vehicle, optional
        The motors' code map, dead band and lag (default: the packaged vehicle file); the
        command passes its prior vehicle.
    start : mapping of str to float, optional
        Parameter values (each in its unit) each system's replay starts with, in place of the
        log's start values of the same names (``--params FILE``); the log's changes of them
        are made where the node made them.

    Returns
    -------
    LogData

    Raises
    ------
    rovcore.UserError
        If the file is missing, holds no motor commands, or no board frames after the first,
        or a value of ``pinned`` or ``start`` is refused.
    """
    from autopilot.frame import FrameStepper  # here: `rov --help` need not load the estimator
    from autopilot.offline.changes import ChangeReplay

    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such log file")
    pinned, start = dict(pinned or {}), dict(start or {})
    vehicle = vehicle if vehicle is not None else Vehicle.load()
    reader = TlogReader(path, only=WANTED_IDS)
    system = None  # the vehicle: who sent the first motor command
    boards: dict[int, _Board] = {}
    commands = 0
    t_motor: list[float] = []
    u_tilde: list[list[float]] = []
    states: dict[int, dict[str, list]] = {
        s: {k: [] for k in ("t", "q", "rates", "pos_ned", "vel_ned", "vel_body")}
        for s in (mavlink.ROV_STATE_TRUTH, mavlink.ROV_STATE_ESTIMATE)}

    def board_of(src: int) -> _Board:
        board = boards.get(src)
        if board is None:  # a registry of its own: the log's changes are this system's
            stepper = FrameStepper(ParamRegistry(), vehicle)
            try:
                changes = ChangeReplay(stepper, pinned, estimator=False, start=start)
            except (ParamError, KeyError) as e:
                raise UserError(f"{path}: {e}") from None
            board = boards[src] = _Board(stepper, changes)
        return board

    for t_s, msg in reader:
        src = msg.get_srcSystem()
        if system is not None and src != system:
            continue
        kind = msg.get_type()
        if kind == "RAW_IMU":
            if msg.get_srcComponent() != COMP_BOARD:
                continue  # the autopilot's pass-through to the GCS: not a board frame
            board = board_of(src)
            if not board.frames.close(msg):
                continue
            volts = board.stepper.step_motors(msg.time_usec * 1e-6, board.frames.analog)
            board.changes.stepped(msg.time_usec)
            if system is not None:
                t_motor.append(t_s)
                u_tilde.append([v * abs(v) for v in volts])
        elif kind == "ROV_BOARD_ANALOG":
            if msg.get_srcComponent() == COMP_BOARD:
                board_of(src).frames.take_analog(msg)
        elif kind == "ROV_MOTOR_COMMAND":
            if system is None:
                system = src
            board_of(src).stepper.sent(msg.code, msg.relays)
            commands += 1
        elif kind == "ROV_CHANGE":
            board_of(src).changes.record(msg)
        elif kind == "ROV_STATE" and msg.source in states:
            s = states[msg.source]
            s["t"].append(t_s)
            s["q"].append(list(msg.q))
            s["rates"].append(list(msg.rates))
            s["pos_ned"].append(list(msg.pos_ned))
            s["vel_ned"].append(list(msg.vel_ned))
            s["vel_body"].append(list(msg.vel_body))
    if not commands:
        raise UserError(f"{path}: no ROV_MOTOR_COMMAND records (empty, or not a log of the "
                        "autopilot's board link)")
    if not t_motor:
        raise UserError(f"{path}: no board frames (RAW_IMU from the board, component "
                        f"{COMP_BOARD}) after the first motor command")

    def arrays(s: dict[str, list]) -> dict[str, np.ndarray]:
        shapes = {"t": (-1,), "q": (-1, 4)}
        return {k: np.array(v, dtype=float).reshape(shapes.get(k, (-1, 3))) for k, v in s.items()}

    return LogData(str(path), np.array(t_motor), np.array(u_tilde, dtype=float),
                   arrays(states[mavlink.ROV_STATE_TRUTH]),
                   arrays(states[mavlink.ROV_STATE_ESTIMATE]), list(reader.damage),
                   boards[system].changes.notes())
