"""The node's change records: ROV_CHANGE in its own tlog, and what a record means.

A board frame's counts are not all the estimator runs on: a parameter may change during a dive
(a PARAM_SET, a calibration's result, an accepted compass calibration, a tool) and a level or
pressure calibration makes the estimator collect samples and restart part of its state.
:class:`ChangeLog` writes each such change into the node's tlog as an ROV_CHANGE record
(``rovlink/dialect/rov.xml``) the moment the node makes it, stamped with the board frame the
node had stepped last: the change acts from the next frame on (:mod:`autopilot.frame`'s rule).
``rov reestimate`` makes the same changes at the same place (:func:`change_of`,
:meth:`autopilot.frame.FrameStepper.apply`), and so gets the node's numbers.

The records go only into the tlog, never onto a link:

- they are only of use beside the board's raw frames, which only the node's own tlog holds (a
  station sees the autopilot's 10 Hz pass-through, not the board's frames);
- the stations already learn the same facts the standard way (PARAM_VALUE, COMMAND_ACK,
  MAG_CAL_REPORT, STATUSTEXT), and their own tlogs are not in the node's order anyway;
- so the ground link's traffic and what stock tools show live stay as they were.  In a tlog
  a stock tool without this dialect skips ROV_CHANGE as an unknown id, like every ROV_* message;
  with it, mavlogdump prints the record.

What is written:

- at the start (when the node first reads its board link, or at the first change if that
  comes earlier), one START record (its value: the number of parameters) and one PARAM record per
  parameter with its value then, so a log says what the node started with;
- PARAM for every accepted change of the registry (:attr:`rovcore.params.ParamRegistry.
  listeners`: every path, including a test or a tool that sets the registry directly);
- LEVEL_START and SURFACE_START when MAV_CMD_PREFLIGHT_CALIBRATION starts a calibration, with
  the number of samples or frames it averages;
- LEVEL_RESULT and SURFACE_RESULT for each :class:`estimator.CalibrationResult`, before its
  PARAM record (value NaN: refused);
- MAG_CAL_ACCEPTED when a compass calibration's offsets are set, before their PARAM records.

Every record carries ``seq``, counting from the START record's 0, so a reader sees a lost one.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from autopilot.frame import LEVEL, PARAM, SURFACE, Change
from rovcore.params import ParamRegistry
from rovlink.protocol import COMP_AUTOPILOT, mavlink
from rovlink.tlog import TlogOnly, TlogWriter

__all__ = ["ChangeLog", "change_of", "KIND_NAMES"]

#: ROV_CHANGE_KIND → a short name, for messages
KIND_NAMES = {mavlink.ROV_CHANGE_START: "start", mavlink.ROV_CHANGE_PARAM: "parameter",
              mavlink.ROV_CHANGE_LEVEL_START: "level calibration",
              mavlink.ROV_CHANGE_SURFACE_START: "pressure calibration",
              mavlink.ROV_CHANGE_LEVEL_RESULT: "level result",
              mavlink.ROV_CHANGE_SURFACE_RESULT: "pressure result",
              mavlink.ROV_CHANGE_MAG_CAL_ACCEPTED: "compass calibration"}
#: a calibration's kind (:class:`estimator.CalibrationResult`) → its result record's kind
RESULT_KIND = {"level": mavlink.ROV_CHANGE_LEVEL_RESULT,
               "surface": mavlink.ROV_CHANGE_SURFACE_RESULT}


class ChangeLog:
    """Writes the node's ROV_CHANGE records (module docstring); without a tlog it does nothing.

    Parameters
    ----------
    tlog : TlogWriter or None
        The node's own tlog (its board link's).
    system_id : int
        The vehicle's MAVLink system id (component: the autopilot).
    params : ParamRegistry
        The node's registry: its values at :meth:`start` go into the start records, and every
        accepted change into a PARAM record.
    frame_us : callable
        Returns the board time of the last frame the node stepped, µs (0 before the first).
    """

    def __init__(self, tlog: TlogWriter | None, system_id: int, params: ParamRegistry,
                 frame_us: Callable[[], int]) -> None:
        self.tlog = tlog
        self.seq = 0  #: records written
        self.started = tlog is None  #: the start records are written (or there is no tlog)
        self._params = params
        self._frame_us = frame_us
        # its own header sequence: the records are on no link, so no link's numbering skips
        self._records = TlogOnly(system_id, COMP_AUTOPILOT)
        if tlog is not None:
            params.listeners.append(self.param)

    def start(self) -> None:
        """Write the start records, once: START and every parameter's value now (the node
        calls it before it reads its board link, so they come before the first frame)."""
        if self.started:
            return
        self.started = True
        params = self._params
        self.write(mavlink.ROV_CHANGE_START, "", float(len(params)))
        for name in params.names:
            self.write(mavlink.ROV_CHANGE_PARAM, name, params[name])

    def write(self, kind: int, name: str = "", value: float = math.nan) -> None:
        """Write one record of ``kind`` (ROV_CHANGE_KIND) into the tlog (the start records
        first, if they are not yet)."""
        if self.tlog is None:
            return
        if not self.started:
            self.start()
        records = self._records
        msg = records.mav.rov_change_encode(self._frame_us(), value, self.seq, kind,
                                            name.encode())
        records.write(self.tlog, msg)
        self.seq += 1

    def param(self, name: str, value: float) -> None:
        """A parameter took ``value`` (a registry listener)."""
        self.write(mavlink.ROV_CHANGE_PARAM, name, value)

    def calibration_started(self, level_samples: int, surface_frames: int) -> None:
        """MAV_CMD_PREFLIGHT_CALIBRATION started these (0: not that one), in the order
        :meth:`autopilot.frame.FrameStepper.calibrate` starts them."""
        if level_samples:
            self.write(mavlink.ROV_CHANGE_LEVEL_START, "", float(level_samples))
        if surface_frames:
            self.write(mavlink.ROV_CHANGE_SURFACE_START, "", float(surface_frames))

    def calibration_finished(self, result) -> None:
        """The estimator finished a calibration (:class:`estimator.CalibrationResult`)."""
        kind = RESULT_KIND[result.kind]
        if result.refused or not result.values:
            self.write(kind, "", math.nan)
        for name, value in result.values.items():
            self.write(kind, name, value)

    def compass_accepted(self, residual_rms_uT: float) -> None:
        """A compass calibration's hard iron is about to be set (its PARAM records follow)."""
        self.write(mavlink.ROV_CHANGE_MAG_CAL_ACCEPTED, "", residual_rms_uT)


def change_of(msg) -> Change | None:
    """What an ROV_CHANGE record asks of a frame stepper (:meth:`autopilot.frame.FrameStepper.
    apply`), or None for a record that only tells (start, a result, a compass calibration)."""
    kind = msg.kind
    if kind == mavlink.ROV_CHANGE_PARAM:
        return Change(PARAM, param_name(msg), msg.value)
    if kind == mavlink.ROV_CHANGE_LEVEL_START:
        return Change(LEVEL, "", msg.value)
    if kind == mavlink.ROV_CHANGE_SURFACE_START:
        return Change(SURFACE, "", msg.value)
    return None


def param_name(msg) -> str:
    """An ROV_CHANGE's param_id as a str, without NUL padding."""
    raw = msg.param_id
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return raw.split("\x00", 1)[0]
