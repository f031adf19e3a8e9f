"""Tlog playback: a recorded session played into the same vehicle states the live views show.

The tlog is read with :class:`rovlink.tlog.TlogReader` (which skips damage and lists it in its
``damage`` report) a few thousand records per call of :meth:`TlogPlayer.load_some`, so a long
log loads while the window stays responsive.  The messages are then fed to a
:class:`~gcs.fleet.Fleet` at their recorded times, relative to the first record, scaled by
the playback speed; the views read that fleet exactly as they read the live one, so a recorded
dive looks as it did live.

Seeking forward feeds the records in between at once; seeking backward resets the fleet and
feeds from the start, without drawing anything on the way, so that everything shown is what
it was at that moment: values, status log, parameters, link loss, and the alarms.  The
alarms are raised here, as the records are fed, and not by the window at the position it
stops at, by the same rules as live (:class:`gcs.alarms.AlarmFeed`): the conditions are
looked at after every record that can change one and at least every :data:`ALARM_CHECK_S` of
log time (which finds a silent link), so a leak that came and went before the moment sought
is in the banner as "cleared", and one that comes after it is not.  The records are stamped
with the time the station read them, and every message is placed at the vehicle's time of it
just as live (:mod:`gcs.vehicle_time`), from the same records.

What the recording ground station itself wrote is not a vehicle's, as live.  It is known by
its system id, taken from the tlog (:meth:`TlogPlayer.load_some`), for it may have been
recorded with another ``--sysid`` than the playing station's: the id of its ROV_STATION_EVENT
records (only the recording station writes them: they are never sent), else of the first GCS
HEARTBEAT (it beats at its first poll, before it has read anything), else the player's own.

- its MANUAL_CONTROL and TIMESYNC requests tell whether it was driving each vehicle (the
  pilot-input alarm's rule) and the link's round trip (:meth:`gcs.fleet.Fleet.sent`);
- its ROV_STATION_EVENT records say what only the station knew: when it stood still (a
  silence over that time was the station's: no LINK LOST; gcs/link.py), its own alarms and the
  acknowledgements — shown in the status log as "the station said: …";
- a damaged stretch of the tlog is a time of which nothing is known: a silence over it is no
  proof of a lost link (the status log says "damaged stretch" there instead).
"""

from __future__ import annotations

import bisect
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from gcs.alarms import AlarmBoard, AlarmFeed
from gcs.fleet import Fleet
from gcs.vehicle import LogLine, VehicleState
from rovlink.protocol import mavlink
from rovlink.tlog import TlogReader

SPEEDS = (0.1, 0.25, 0.5, 1.0, 2.0, 4.0, 10.0, 50.0)
#: While records are fed, the alarm conditions are looked at least this often, log time, s.
#: A tenth of the 1.5 s after which a silent link is an alarm, so a gap is found in time.
ALARM_CHECK_S = 0.1
_STATION_SAID = "the station said: "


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
        The playing station's system id: the recording station's, unless the tlog says
        otherwise (module docstring; :attr:`own_sysid` is then the tlog's).  Its frames are
        not a vehicle's.
    alarms : AlarmBoard, optional
        Where to raise the playback's alarms (see the module docstring); None raises none.
    clock : callable, optional
        The board's clock, s (default ``time.monotonic``, the window's); an alarm raised at
        log time t is stamped as if it had been raised ``position - t`` s ago, so the banner
        orders them as they happened.  That stamp is for the banner's order only: the alarms'
        debounce is measured on the log's time, so the speed, pauses and seeks change nothing
        of what is raised.
    on_log : callable, optional
        ``on_log(state, line)`` for every status-log line of the playback's vehicles the first
        time it is made (not again when a seek backwards replays it): ``rov gcs --log``.
    """

    def __init__(self, path: str | Path, own_sysid: int = 255, alarms: AlarmBoard | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 on_log: Callable[[VehicleState, LogLine], None] | None = None) -> None:
        self.path = Path(path)
        #: the recording station's system id (module docstring)
        self.own_sysid = own_sysid
        #: how it is known: "" (the player's own id), "heartbeat" or "event"
        self._own_from = ""
        self.fleet = Fleet(own_sysid)
        self.alarms = alarms
        self._clock = clock
        #: board clock − log time during this seek, s (the banner's order of the alarms it
        #: raises; never their debounce, which is on log time: gcs.alarms)
        self._board_base = 0.0
        self.feed = (AlarmFeed(alarms, vehicle_name, lambda t: self._board_base + t)
                     if alarms is not None else None)
        if self.feed is not None:
            self.fleet.on_message = self.feed.after
        self._on_log = on_log
        self._new_lines = True  #: the lines made now were not made before (no rewind replay)
        self._furthest = 0  #: records ever fed
        self._furthest_s = -1.0  #: furthest position ever checked, s
        self.fleet.on_log(self._log_line)
        self.rewinds = 0  #: times the fleet was reset to replay from the start
        self._next_check_s = 0.0  #: log time of the next alarm check, s
        self.times: list[float] = []  #: record times, s after the first record
        self.messages: list = []
        #: (start, end) log times, s, of when the recording station stood still (its
        #: ROV_STATION_EVENT records), in order
        self.stalls: list[tuple[float, float]] = []
        #: record index → the damage the reader skipped just before it
        self.damage_before: dict[int, list] = {}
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
            damage = self._reader.damage
            for _ in range(max_records):
                seen = len(damage)
                t, msg = next(self._iter)
                if self._t0 is None:
                    self._t0 = t
                if len(damage) > seen:  # skipped since the record before: between the two
                    self.damage_before[len(self.messages)] = damage[seen:]
                self.times.append(t - self._t0)
                self.messages.append(msg)
                kind = msg.get_type()
                if kind == "ROV_STATION_EVENT":
                    self._recorded_by(msg.get_srcSystem(), "event")
                    if (msg.kind == mavlink.ROV_STATION_STALL
                            and msg.get_srcSystem() == self.own_sysid):
                        self.stalls.append((t - self._t0 - msg.value, t - self._t0))
                elif kind == "HEARTBEAT" and msg.type == mavlink.MAV_TYPE_GCS:
                    self._recorded_by(msg.get_srcSystem(), "heartbeat")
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

    def _recorded_by(self, sysid: int, how: str) -> None:
        """The tlog says who recorded it (module docstring): a station event outweighs a
        heartbeat, the first of each kind counts."""
        if how == self._own_from or self._own_from == "event":
            return
        self._own_from, self.own_sysid = how, sysid
        self.fleet.own_sysid = sysid
        self.fleet.gcs_sysids.add(sysid)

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
        self._board_base = self._clock() - position_s
        route, times, msgs, own = self.fleet.route, self.times, self.messages, self.own_sysid
        feed, damage_before = self.feed, self.damage_before
        for i in range(self._fed, end):
            t, msg = times[i], msgs[i]
            self._new_lines = i >= self._furthest
            ours = msg.get_srcSystem() == own
            if ours:  # before a check: a stall's record comes first after its silence
                self._station_frame(msg, t)
            if i in damage_before:
                self._damaged(i)
            if feed is not None and t >= self._next_check_s:  # a silence ends here
                self._check_all(t)
                self._next_check_s = t + ALARM_CHECK_S
            if not ours:
                route(msg, t)
        self._fed = end
        self._furthest = max(self._furthest, end)
        self.position_s = position_s
        if feed is not None:
            self._new_lines = position_s > self._furthest_s
            self._unknown_at(position_s)
            self._check_all(position_s)
        self._furthest_s = max(self._furthest_s, position_s)
        self._new_lines = True
        return fed

    def _check_all(self, t_s: float) -> None:
        """Raise and clear the alarms of every vehicle as they stood at log time ``t_s``."""
        for state in self.fleet.vehicles.values():
            self.feed.check(state, t_s)

    def _log_line(self, state: VehicleState, line: LogLine) -> None:
        if self._on_log is not None and self._new_lines:
            self._on_log(state, line)

    def _station_frame(self, msg, t_s: float) -> None:
        """A frame the recording station wrote: what it sent (the vehicles' pilot input and
        round trip), or a ROV_STATION_EVENT (module docstring)."""
        if msg.get_type() != "ROV_STATION_EVENT":
            self.fleet.sent(msg, t_s)
            return
        text = msg.text.decode("utf-8", "replace") if isinstance(msg.text, bytes) else msg.text
        text = text.split("\x00", 1)[0]
        states = [s for sysid, s in self.fleet.vehicles.items()
                  if msg.target_system in (0, sysid)]
        for state in states:
            if msg.kind == mavlink.ROV_STATION_STALL:  # said there if the station said it
                state.station_stood_still(t_s - msg.value, t_s, say=bool(text),
                                          who=_STATION_SAID + "it")
            elif msg.kind == mavlink.ROV_STATION_ALARM:
                state.note(state.placed_now(t_s), f"{_STATION_SAID}ALARM {text}",
                           mavlink.MAV_SEVERITY_CRITICAL)
            elif msg.kind == mavlink.ROV_STATION_ACK:
                state.note(state.placed_now(t_s), _STATION_SAID + text,
                           mavlink.MAV_SEVERITY_INFO)

    def _damaged(self, i: int) -> None:
        """Records were lost between record ``i - 1`` and ``i``: nothing is known of that
        time, so a silence over it proves no lost link."""
        start, end = (self.times[i - 1] if i else 0.0), self.times[i]
        skipped = sum(d.length for d in self.damage_before[i])
        for state in self.fleet.vehicles.values():
            state.unknown_until_s = max(state.unknown_until_s, end)
            state.note(start, f"damaged stretch of the tlog ({skipped} bytes skipped) from "
                              f"{start:.2f} s to {end:.2f} s: what the link did there is "
                              "unknown", mavlink.MAV_SEVERITY_WARNING)

    def _unknown_at(self, position_s: float) -> None:
        """At a position inside a silence the station stood still through, or inside a
        damaged stretch, a check there must not call it a lost link either."""
        i = bisect.bisect_right(self.times, position_s)
        if i >= len(self.times) or self.times[i] <= position_s:
            return
        inside_stall = any(a < position_s < b for a, b in self.stalls)
        for state in self.fleet.vehicles.values():
            if inside_stall:
                state.station_stood_s = max(state.station_stood_s, position_s)
            if i in self.damage_before:
                state.unknown_until_s = max(state.unknown_until_s, position_s)

    @property
    def at_end(self) -> bool:
        """Whether every loaded record has been played."""
        return self.loaded and self._fed >= len(self.messages)
