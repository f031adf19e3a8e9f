"""Tlog playback: a recorded session played into the same vehicle states the live views show.

The tlog is read with :class:`rovlink.tlog.TlogReader` (which skips damage and lists it in its
``damage`` report) a few thousand records per call of :meth:`TlogPlayer.load_some`, so a long
log loads while the window stays responsive.  The messages are then fed to a
:class:`~gcs.vehicle.Fleet` at their recorded times, relative to the first record, scaled by
the playback speed; the views read that fleet exactly as they read the live one, so a recorded
dive looks as it did live.

Seeking forward feeds the records in between at once; seeking backward resets the fleet and
feeds from the start, without drawing anything on the way, so that everything shown is what
it was at that moment: values, status log, parameters, link loss, and the alarms.  The
alarms are raised here, as the records are fed, and not by the window at the position it
stops at: the conditions (:meth:`~gcs.vehicle.VehicleState.alarm_conditions`) are looked at
after every record that can change one (ROV_STATUS, HEARTBEAT, the battery, a parameter) and
at least every :data:`ALARM_CHECK_S` of log time (which finds a silent link), so a leak that
came and went before the moment sought is in the banner as "cleared", and one that comes
after it is not.  Messages sent by the ground station itself (its system id, or any
HEARTBEAT of type GCS) are in the log too and are skipped, as they are live.
"""

from __future__ import annotations

import bisect
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from gcs.alarms import AlarmBoard
from gcs.vehicle import Fleet
from rovlink.protocol import mavlink
from rovlink.tlog import TlogReader

SPEEDS = (0.1, 0.25, 0.5, 1.0, 2.0, 4.0, 10.0, 50.0)
#: While records are fed, the alarm conditions are looked at least this often, log time, s.
#: A tenth of the 1.5 s after which a silent link is an alarm, so a gap is found in time.
ALARM_CHECK_S = 0.1
#: Messages after which an alarm condition may have changed (the leak, failsafes and
#: mode in ROV_STATUS, the state in HEARTBEAT, pack voltages, the BATT_LOW_VOLT threshold).
_ALARM_MESSAGES = frozenset({"ROV_STATUS", "HEARTBEAT", "SYS_STATUS", "BATTERY_STATUS",
                             "PARAM_VALUE"})


def vehicle_name(sysid: int) -> str:
    """How the alarm banner names a vehicle of a playback ("playback vehicle 1")."""
    return f"playback vehicle {sysid}"


class TlogPlayer:
    """Play one tlog (see the module docstring).

    Parameters
    ----------
    path : path
        The tlog.
    own_sysid : int
        The recording station's system id: its frames are not a vehicle.
    alarms : AlarmBoard, optional
        Where to raise the playback's alarms (see the module docstring); None raises none.
    clock : callable, optional
        The board's clock, s (default ``time.monotonic``, the window's); an alarm raised at
        log time t is stamped as if it had been raised ``position - t`` s ago, so the banner
        orders them as they happened.
    """

    def __init__(self, path: str | Path, own_sysid: int = 255, alarms: AlarmBoard | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.path = Path(path)
        self.fleet = Fleet(own_sysid)
        self.alarms = alarms
        self._clock = clock
        self.rewinds = 0  #: times the fleet was reset to replay from the start
        self._next_check_s = 0.0  #: log time of the next alarm check, s
        self.times: list[float] = []  #: record times, s after the first record
        self.messages: list = []
        self.error: str | None = None  #: why nothing can be played (unreadable, empty)
        self.loaded = False
        self.position_s = 0.0  #: playback time, s after the first record
        self.speed = 1.0
        self.playing = False
        self._t0: float | None = None
        self._fed = 0  #: records given to the fleet so far
        self._reader = TlogReader(self.path)
        self._iter: Iterator | None = None
        if not self.path.is_file():
            self.error = f"cannot open {self.path}: no such file"
            self.loaded = True

    # ---- loading -------------------------------------------------------------------------

    def load_some(self, max_records: int = 5000) -> bool:
        """Read up to ``max_records`` more records; return True when the whole file is in."""
        if self.loaded:
            return True
        try:
            if self._iter is None:
                self._iter = iter(self._reader)
            for _ in range(max_records):
                t, msg = next(self._iter)
                if self._t0 is None:
                    self._t0 = t
                self.times.append(t - self._t0)
                self.messages.append(msg)
        except StopIteration:
            self.loaded = True
        except OSError as e:
            self.error = f"cannot read {self.path}: {e.strerror or e}"
            self.loaded = True
        if self.loaded and not self.messages and self.error is None:
            self.error = (f"{self.path.name}: no MAVLink records found — is it a tlog? "
                          f"({self.damage_text()})" if self._reader.damage
                          else f"{self.path.name}: the file is empty")
        return self.loaded

    @property
    def damage(self) -> list:
        """The reader's damage report (stretches skipped)."""
        return self._reader.damage

    def damage_text(self, most: int = 3) -> str:
        """The damage as one line ("" when the log is intact)."""
        d = self.damage
        if not d:
            return ""
        shown = "; ".join(str(x) for x in d[:most])
        more = f"; and {len(d) - most} more" if len(d) > most else ""
        skipped = sum(x.length for x in d)
        return f"{len(d)} damaged stretch{'es' if len(d) > 1 else ''} ({skipped} bytes) " \
               f"skipped: {shown}{more}"

    @property
    def t0_s(self) -> float:
        """Stamp of the first record, s since the epoch (0 before one is loaded): the
        playback's position on the tlog's clock is ``t0_s + position_s``."""
        return self._t0 if self._t0 is not None else 0.0

    @property
    def duration_s(self) -> float:
        """Length of what has loaded, s."""
        return self.times[-1] if self.times else 0.0

    @property
    def records(self) -> int:
        """Records loaded."""
        return len(self.messages)

    # ---- playing -------------------------------------------------------------------------

    def play(self) -> None:
        """Play from the current position (from the start again when at the end)."""
        if self.loaded and self.position_s >= self.duration_s:
            self.seek(0.0)
        self.playing = True

    def pause(self) -> None:
        """Stop advancing."""
        self.playing = False

    def set_speed(self, speed: float) -> None:
        """Playback speed, × real time (must be > 0)."""
        if not speed > 0:
            raise ValueError("playback speed must be > 0")
        self.speed = speed

    def advance(self, wall_dt_s: float) -> int:
        """Move on by ``wall_dt_s`` wall seconds × speed if playing; return records fed."""
        if not self.playing:
            return 0
        target = self.position_s + wall_dt_s * self.speed
        if self.loaded and target >= self.duration_s:
            target = self.duration_s
            self.playing = False
        return self.seek(target)

    def seek(self, position_s: float) -> int:
        """Jump to ``position_s`` (s after the first record); return records fed.

        Backwards, the vehicles and their alarms are rebuilt from the start of the log up to
        there (module docstring); forwards, the records in between are fed as when playing.
        """
        position_s = max(0.0, min(position_s, self.duration_s))
        end = bisect.bisect_right(self.times, position_s)
        if end < self._fed:  # backwards: replay from the start
            self.fleet.reset()
            if self.alarms is not None:
                for sysid in self.fleet.vehicles:
                    self.alarms.forget(vehicle_name(sysid))
            self._fed = 0
            self._next_check_s = 0.0
            self.rewinds += 1
        fed = end - self._fed
        route, times, msgs = self.fleet.route, self.times, self.messages
        if self.alarms is None:
            for i in range(self._fed, end):
                route(msgs[i], times[i])
        else:
            check, watched = self._check_alarms, _ALARM_MESSAGES
            for i in range(self._fed, end):
                t, msg = times[i], msgs[i]
                if t >= self._next_check_s:  # before the record: a silence ends here
                    check(t, position_s)
                    self._next_check_s = t + ALARM_CHECK_S
                if route(msg, t) is not None and msg.get_type() in watched:
                    check(t, position_s)
        self._fed = end
        self.position_s = position_s
        if self.alarms is not None:
            self._check_alarms(position_s, position_s)
        return fed

    def _check_alarms(self, t_s: float, position_s: float) -> None:
        """Raise and clear the alarms of every vehicle as they stood at log time ``t_s``."""
        raised_s = self._clock() - (position_s - t_s)
        for sysid, state in self.fleet.vehicles.items():
            for alarm in self.alarms.update(vehicle_name(sysid), state.alarm_conditions(t_s),
                                            raised_s):
                state.note(t_s, f"ALARM {alarm.text}", mavlink.MAV_SEVERITY_CRITICAL)

    @property
    def at_end(self) -> bool:
        """Whether every loaded record has been played."""
        return self.loaded and self._fed >= len(self.messages)
