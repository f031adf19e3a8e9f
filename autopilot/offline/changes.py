"""A log's change records made on a frame stepper where the node made them.

The node's tlog carries an ROV_CHANGE record for every parameter change and calibration
(:mod:`autopilot.changes`), written in the node's order: after the board frame it followed,
before the next.  :class:`ChangeReplay` is told each board frame the replay stepped
(:meth:`ChangeReplay.stepped`) and each record in the order of the log
(:meth:`ChangeReplay.record`), and makes the record's change on the stepper
(:meth:`autopilot.frame.FrameStepper.apply`) at once: between the same two frames as the node,
so the estimator reloads, calibrates and restarts exactly where it did on the vehicle.

- The START record and the PARAM records after it give every parameter the node started with,
  so a replay starts from the vehicle's values, not from today's defaults.
- A parameter file's values (``start``: ``--params FILE``, a full dump or the vehicle's own
  kept file) stand in for the log's first start values of the names it sets: the replay
  starts with them, and the changes logged during the dive are made on them as on the vehicle,
  so a file of the vehicle as it was set up gives the flight, and the end-of-dive file (its
  calibration results) only moves the start.  At a later START (the node started again, on the
  values it kept) those names keep what the replay has: the file's, with the changes since,
  which is what the node kept had it started from the file.  :meth:`ChangeReplay.notes`
  names those whose start differs from the log's.
- A calibration's result is not taken from the log: the replayed estimator finishes the same
  calibration in the same frame (its result is checked against the logged one), and the PARAM
  record that follows sets the logged value as the node set it.
- Values given on the command line (``pinned``: ``--param NAME=VALUE``) win throughout, over the
  start and the changes (how the EKF is tuned offline): a logged change of a pinned parameter
  sets the pinned value again at that place instead (so a calibration of it makes way for the
  command line's value from the next frame on, as the node's change made way for the logged
  one), and :meth:`ChangeReplay.notes` says so.  A sweep's values (``swept``: names among
  ``pinned``) win the same way, and the note names them without the value, so that it reads the
  same for every setting of the sweep.
- What cannot be trusted is said in one line each by :meth:`ChangeReplay.notes`: no records at
  all (a log from before they were written, or not the node's own), records lost (a gap in
  their ``seq``), records after another frame than their stamp, changes this version refuses
  (an unknown parameter, a value out of today's range), calibration results that differ.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from autopilot.changes import RESULT_KIND, change_of, param_name
from autopilot.frame import PARAM, Change, Feedback, FrameStepper
from rovlink.protocol import mavlink

__all__ = ["ChangeReplay"]

_US = 1e-6
_DETAILED = 3  #: parameters of a note given with their values; the others by name only
_LINE_MAX = 300  #: characters of a note that lists parameters: past them, "…" (one line)


class ChangeReplay:
    """Makes a log's changes on ``stepper`` (module docstring).

    Parameters
    ----------
    stepper : FrameStepper
        The replay's stepper; its registry gets ``start`` and then ``pinned`` at once.
    pinned : mapping of str to float, optional
        Parameter values (each in its unit) that win over the log's throughout, by name: its
        start values and every change of them (checked: ParamError if refused).
    estimator : bool
        Whether the replay steps the estimator (``rov reestimate``); without it (sysid's motor
        state) only the parameters are made, and the calibrations are no concern.
    swept : iterable of str
        The names of ``pinned`` that a sweep varies (``rov reestimate --sweep``).
    start : mapping of str to float, optional
        Parameter values (each in its unit) the replay starts with, in place of the log's start
        values of the same names; the log's changes of them are made (checked: ParamError if
        refused).  ``pinned`` wins over it.
    """

    def __init__(self, stepper: FrameStepper, pinned: Mapping[str, float] | None = None,
                 estimator: bool = True, swept: Iterable[str] = (),
                 start: Mapping[str, float] | None = None) -> None:
        self.stepper = stepper
        self.pinned = dict(pinned or {})
        self.swept = frozenset(swept) & self.pinned.keys()
        self.start = {n: v for n, v in (start or {}).items() if n not in self.pinned}
        for name, value in (*self.start.items(), *self.pinned.items()):
            stepper.params.set(name, value)
        self.estimator = estimator
        self.records = 0  #: ROV_CHANGE records read
        self.started = False  #: a START record was read
        self.changes = {"param": 0, "level": 0, "surface": 0, "compass": 0}  #: made, by kind
        self.lost = 0  #: records missing by their seq
        self.out_of_place = 0  #: records stamped with another frame than the one they follow
        self.refused = 0  #: changes this version could not make
        self.results_differ = 0  #: calibration results unlike the log's
        self._next_seq: int | None = None
        self._start_left = 0  #: PARAM records of the start still to come
        self._starts = 0  #: START records read
        self._first_lost = ""
        self._first_refused = ""
        self._first_differ = ""
        #: by name, the (board time µs, value) of the log's records the command line overrode
        self._pinned_logged: dict[str, list[tuple[int, float]]] = {}
        self._start_logged: dict[str, list[tuple[int, float]]] = {}
        self._frame_us = 0  #: board time of the last frame stepped, µs (0: none yet)
        self._last_record_us = 0
        self._own: list = []  #: the replay's calibration results of the last frame, unmatched
        self._own_t_us = 0

    # ---- fed by the replay ---------------------------------------------------------------

    def stepped(self, time_usec: int, feedback: Feedback | None = None) -> None:
        """The replay stepped the board frame of ``time_usec`` (RAW_IMU's, µs); ``feedback``
        is what the estimator gave (its calibrations are checked against the log's)."""
        self._unmatched()
        self._frame_us = time_usec
        if feedback is not None and feedback.calibrations:
            self._own, self._own_t_us = list(feedback.calibrations), time_usec

    def record(self, msg) -> None:
        """An ROV_CHANGE record, in the order of the log: check it and make its change."""
        self.records += 1
        self._check_seq(msg)
        if msg.time_usec != self._frame_us:
            self.out_of_place += 1
        self._last_record_us = msg.time_usec
        kind = msg.kind
        if kind == mavlink.ROV_CHANGE_START:
            self.started = True
            self._starts += 1
            n = msg.value
            self._start_left = int(n) if n == n and 0 <= n <= 1e4 else 0
            return
        start = kind == mavlink.ROV_CHANGE_PARAM and self._start_left > 0
        if start:
            self._start_left -= 1
        if kind in (mavlink.ROV_CHANGE_LEVEL_RESULT, mavlink.ROV_CHANGE_SURFACE_RESULT):
            self._match_result(msg)
            return
        if kind == mavlink.ROV_CHANGE_MAG_CAL_ACCEPTED:
            self.changes["compass"] += 1
            return
        change = change_of(msg)
        if change is None:
            self._refuse(f"record kind {kind} unknown here")
            return
        if change.kind != "param" and not self.estimator:
            return  # a calibration: of the estimator, which this replay does not step
        if change.kind == "param" and change.name in self.pinned:
            self._pinned_logged.setdefault(change.name, []).append((msg.time_usec, change.value))
            self.stepper.params.set(change.name, self.pinned[change.name])  # the same place
            return
        if start and change.name in self.start:
            if self._starts > 1:  # started again on its kept values: the replay has them
                return
            # the file's start value in place of the log's
            self._start_logged.setdefault(change.name, []).append((msg.time_usec, change.value))
            change = Change(PARAM, change.name, self.start[change.name])
        try:
            self.stepper.apply(change)
        except ValueError as e:  # ParamError is one: an unknown name, a value out of range
            self._refuse(str(e))
            return
        if not start:  # the start's values are no change
            self.changes[change.kind] += 1

    def finish(self) -> None:
        """The log ended: results of the last frame that the log lacked count as differing."""
        self._unmatched()

    # ---- what it found -------------------------------------------------------------------

    def notes(self) -> list[str]:
        """One line for what was replayed, and one for each thing that makes the replay
        differ from the flight (module docstring)."""
        if not self.records:
            if not self.estimator:
                return ["no change records in this log (written before the autopilot logged "
                        "them, or not its own tlog): the motor parameters (MOTn_DIRECTION, the "
                        "bus scales) are the defaults and the command line's, throughout"]
            return ["no change records in this log (written before the autopilot logged them, "
                    "or not its own tlog): calibrations and parameter changes during the dive "
                    "are not replayed and parameters start from the defaults and the command "
                    "line, so new-logged also shows their effect"]
        c = self.changes
        made = f"{'the start parameters, ' if self.started else ''}" \
               f"{_n(c['param'], 'parameter change')}"
        if self.estimator:
            made += (f", {_n(c['level'] + c['surface'], 'calibration')} ({c['level']} level, "
                     f"{c['surface']} pressure), {_n(c['compass'], 'compass calibration')}")
        lines = [f"replayed from the log: {made}"]
        if self.lost:
            lines.append(f"{_n(self.lost, 'change record')} lost to damage "
                         f"({self._first_lost}): from there the new estimate may differ from "
                         "the flight's")
        if self.out_of_place:
            lines.append(f"{_n(self.out_of_place, 'change record')} after another board frame "
                         "than the one named (frames lost to damage, or not the autopilot's own "
                         "tlog): made where they stood")
        if self.refused:
            lines.append(f"{_n(self.refused, 'logged change')} could not be made here "
                         f"(first: {self._first_refused}): the new estimate may differ from "
                         "there")
        if self.results_differ and self.estimator:
            lines.append(f"{_n(self.results_differ, 'calibration result')} unlike the log's "
                         f"({self._first_differ}): the logged values were set, as on the "
                         "vehicle")
        started = [n for n in self.start if _differs(self._start_logged, n, self.start[n])]
        if started:
            lines.append(_listing("started from the parameter file, not the log's start, for",
                                  started, lambda n: self._text(n, self.start[n],
                                                                self._start_logged, when=False)))
        wins = [n for n in self.pinned
                if n not in self.swept and _differs(self._pinned_logged, n, self.pinned[n])]
        if wins:
            lines.append(_listing("the command line wins over the log for", wins,
                                  lambda n: self._text(n, self.pinned[n], self._pinned_logged)))
        # every swept name the log set, whether or not this setting's value differs: the note
        # is then the same for all the settings, and a sweep says it once
        swept = [n for n in sorted(self.swept) if n in self._pinned_logged]
        if swept:
            lines.append(_listing("the swept values win over the log's for", swept,
                                  lambda n: self._text(n, None, self._pinned_logged)))
        return lines

    # ---- helpers -------------------------------------------------------------------------

    def _check_seq(self, msg) -> None:
        seq, expected = msg.seq, self._next_seq
        if msg.kind == mavlink.ROV_CHANGE_START and seq == 0:
            expected = 0  # a node started (again: a tlog appended to)
        elif expected is None:
            expected = 0
        if seq > expected:
            if not self.lost:
                which = (f"record {expected}" if seq - 1 == expected
                         else f"records {expected}-{seq - 1}")
                self._first_lost = (f"{which}, between board time "
                                    f"{self._last_record_us * _US:.2f} s and "
                                    f"{msg.time_usec * _US:.2f} s")
            self.lost += seq - expected
        elif seq < expected:  # a repeated or scrambled record
            self.out_of_place += 1
        self._next_seq = max(seq, expected) + 1

    def _match_result(self, msg) -> None:
        if not self.estimator:
            return
        name, value = param_name(msg), msg.value
        own = self._own.pop(0) if self._own else None
        if own is not None and RESULT_KIND[own.kind] == msg.kind and (
                (own.refused and value != value) or own.values.get(name) == value):
            return
        self.results_differ += 1
        if not self._first_differ:
            now = ("none" if own is None else "refused" if own.refused else
                   " ".join(f"{n} {v!r}" for n, v in own.values.items()))
            logged = "refused" if value != value else f"{name} {value!r}"
            self._first_differ = (f"at board time {msg.time_usec * _US:.2f} s the log has "
                                  f"{logged}, the replay {now}")

    def _unmatched(self) -> None:
        """The replay's calibration results that no logged result matched."""
        if self._own and self.records and self.estimator:
            self.results_differ += len(self._own)
            if not self._first_differ:
                own = self._own[0]
                self._first_differ = (f"at board time {self._own_t_us * _US:.2f} s the replay "
                                      f"finished a {own.kind} calibration the log lacks")
        self._own = []

    def _refuse(self, why: str) -> None:
        self.refused += 1
        if not self._first_refused:
            self._first_refused = why

    @staticmethod
    def _text(name: str, value: float | None, logged: dict[str, list[tuple[int, float]]],
              when: bool = True) -> str:
        """``NAME=VALUE (the log: …)``: the given value (none: a sweep's) and the log's, with
        where it had them (``when``: not for start values)."""
        said = ", ".join(f"{v:.6g}" + ("" if not when else " at the start" if t == 0
                                       else f" at {t * _US:.2f} s")
                         for t, v in logged[name][:3])
        more = f" and {len(logged[name]) - 3} more" if len(logged[name]) > 3 else ""
        given = "" if value is None else f"={value:g}"
        return f"{name}{given} (the log: {said}{more})"


def _differs(logged: dict[str, list[tuple[int, float]]], name: str, value: float) -> bool:
    """Whether the log had another value of ``name`` than ``value`` where it was overridden."""
    return any(v != value for _, v in logged.get(name, ()))


def _listing(head: str, names: list[str], text) -> str:
    """One line: ``head``, then every name, the first :data:`_DETAILED` as ``text(name)`` (with
    the values) and the others by name only; if that passes :data:`_LINE_MAX` characters, as
    many as fit and "…" (the count before them says how many there are)."""
    lead = f"{head} {len(names)} parameters: " if len(names) > 1 else f"{head} "
    detailed = [text(n) for n in names[:_DETAILED]]

    def line(k: int) -> str:  # the first k names, "…" for the rest
        plain = ", ".join(names[_DETAILED:k])
        body = "; ".join(detailed[:k]) + (f"; and {plain}" if plain else "")
        return lead + body + ("" if k == len(names) else ", …" if plain else "; …")

    best = line(1)  # at least one name, whatever its length
    for k in range(2, len(names) + 1):
        if len(candidate := line(k)) > _LINE_MAX:
            break
        best = candidate
    return best


def _n(count: int, what: str) -> str:
    """``count`` and ``what``, plural unless one."""
    return f"{count} {what}" + ("" if count == 1 else "s")
