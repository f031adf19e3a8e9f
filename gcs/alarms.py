"""Alarms: raised by a condition, kept until the operator acknowledges them.

A leak must raise an alarm at the surface at once (docs/vehicle.md, "11. Failsafes"); so must
a lost link, a low battery and any active failsafe, each unmistakable within 0.5 s and staying
until acknowledged.
The conditions themselves come from :meth:`gcs.vehicle.VehicleState.alarm_conditions`; the
station's own rules over them are here, in one copy that the live station and a tlog playback
both use (:class:`AlarmFeed`), so a playback raises exactly the alarms the live station raised.

The board (:class:`AlarmBoard`) remembers what was raised and acknowledged:

- a condition that starts raises an alarm (unacknowledged: the banner shows it, the station
  beeps, and the status log says "ALARM …");
- acknowledging stops its flashing and beeping, but a condition that still holds stays in the
  banner, marked "acknowledged", until it ends (an acknowledged leak is still a leak);
- an alarm whose condition has ended stays in the banner, marked "cleared", until acknowledged —
  a leak that lasted 0.2 s must still be seen;
- **every new start of a vehicle's failsafe is a new alarm**, always: a ROV_FAILSAFE bit rising
  in ROV_STATUS, the leak, the vehicle's CRITICAL state, and the station's own (a gamepad
  unplugged).  A second GCS loss 0.5 s after the first ended is news, acknowledged or not: the
  vehicle acted on it again.  Such an alarm is over as soon as its condition ends.
- **debounce, only for a value that flaps around its threshold**: the station's own
  comparisons (:func:`debounced_keys`) — the lowest pack against BATT_LOW_VOLT while the vehicle
  reports no battery failsafe, and the link's silence against LINK_LOST_S.  One that comes
  back within :data:`ALARM_DEBOUNCE_S` of its end is the same alarm (a pack sagging under
  each burst of thrust raises one alarm, not one a second; acknowledged, it stays so), one
  that comes back later is a new alarm; once it stayed away for the debounce it is over.  A
  vehicle's battery failsafe needs none of ours: the vehicle debounces it (its
  BATT_CLR_TIMER, 10 s, in ``autopilot/failsafe.py``), and a marginal link that keeps going
  silent beeps once — the top bar says NO LINK each time, and the vehicle's own GCS-lost
  failsafe, if it acts on it, is a new alarm each time.
- an alarm that is over is said once in the status log ("alarm over: …", NOTICE), at when it
  ended.

The station's own rules (:class:`AlarmFeed`):

- the conditions are looked at after every message that can change one (:data:`WATCHED`) and
  on every tick (live: each 10 ms poll; playback: every ALARM_CHECK_S of log time, for the
  silences), so a failsafe that came and went while messages waited in a buffer is raised
  all the same, live and in playback;
- the vehicle's "pilot input lost" is an alarm only while this station is sending it pilot
  input (:meth:`gcs.vehicle.VehicleState.sending_pilot_input`, from the MANUAL_CONTROL it
  sent, which its tlog holds too): with nothing driving, the silence is the vehicle's
  FS_PILOT_INPUT's business.  Hidden a while by that rule (the station stood still, the pilot
  looked at another tab) and back within ALARM_DEBOUNCE_S for the same start of the vehicle's
  failsafe (:attr:`gcs.vehicle.VehicleState.failsafe_starts`), it is the same alarm: only the
  station's rule flapped, the vehicle's failsafe did not start again;
- an alarm's "ALARM" line is placed at the vehicle's time of the message that raised it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field

from rovlink.protocol import mavlink

#: One of the station's own threshold comparisons (:func:`debounced_keys`) that comes back
#: within this of its end is the same alarm, s.  Longer than a few ROV_STATUS periods (2 Hz)
#: and the sag of a pack under a burst of thrust, so a value flapping around its threshold
#: raises one alarm; short enough that one that returns after it is news to the pilot.
ALARM_DEBOUNCE_S = 5.0
_BATTERY_FAILSAFES = mavlink.ROV_FS_BATT_LOW | mavlink.ROV_FS_BATT_CRIT
PILOT_LOST_ALARM = f"failsafe:{mavlink.ROV_FS_PILOT_LOST}"  #: the vehicle's alarm key
#: Messages after which an alarm condition may have changed (the leak, failsafes and mode in
#: ROV_STATUS, the state in HEARTBEAT, pack voltages, the BATT_LOW_VOLT threshold).
WATCHED = frozenset({"ROV_STATUS", "HEARTBEAT", "SYS_STATUS", "BATTERY_STATUS", "PARAM_VALUE"})


@dataclass
class Alarm:
    """One alarm of one vehicle."""

    vehicle: str  #: who it is about, as the banner names it: "vehicle 1", "playback vehicle 1"
    #: what it is about: "leak", "link", "battery", "battery_critical", "failsafe:<bit>",
    #: "critical", "gamepad"
    key: str
    text: str  #: one line, updated while the condition holds
    raised_s: float  #: when it was raised, s (the board's clock: the banner's order)
    active: bool = True  #: the condition still holds
    acknowledged: bool = False
    #: when its condition last ended, s (on its vehicle's clock, as the debounce is measured:
    #: :meth:`AlarmBoard.apply`; NaN while it holds, -inf once over)
    ended_s: float = math.nan
    #: its condition is one of the station's own threshold comparisons, debounced (as it was
    #: the last time it held)
    debounced: bool = False
    #: which start of the vehicle's failsafe it is about, for one a station's rule can hide a
    #: while (:meth:`AlarmBoard.apply`); None for the others
    episode: object = None


@dataclass
class AlarmChanges:
    """What one :meth:`AlarmBoard.apply` changed."""

    raised: list[Alarm] = field(default_factory=list)  #: new alarms
    ended: list[Alarm] = field(default_factory=list)  #: conditions that ended now
    over: list[Alarm] = field(default_factory=list)  #: ended longer ago than the debounce


class AlarmBoard:
    """Every alarm raised, by (vehicle, key).

    Parameters
    ----------
    debounce_s : float
        A debounced condition that comes back within this of its end is the same alarm
        (module docstring), s.
    """

    def __init__(self, debounce_s: float = ALARM_DEBOUNCE_S) -> None:
        self.debounce_s = debounce_s
        self.alarms: dict[tuple[str, str], Alarm] = {}
        #: ended alarms that were acknowledged (so no longer shown), kept for the debounce
        self._resting: dict[tuple[str, str], Alarm] = {}
        self.serial = 0  #: bumped when the banner has something new to show

    def update(self, vehicle: str, conditions: dict[str, str], now_s: float,
               raised_s: float | None = None, debounced: Collection[str] = (),
               episodes: Mapping[str, object] | None = None) -> list[Alarm]:
        """Apply the conditions that hold now for ``vehicle`` (the arguments of :meth:`apply`,
        with the same units: ``now_s`` and ``raised_s`` in s).

        Returns
        -------
        list of Alarm
            The alarms newly raised (:attr:`AlarmChanges.raised`).
        """
        return self.apply(vehicle, conditions, now_s, raised_s, debounced, episodes).raised

    def apply(self, vehicle: str, conditions: dict[str, str], now_s: float,
              raised_s: float | None = None, debounced: Collection[str] = (),
              episodes: Mapping[str, object] | None = None) -> AlarmChanges:
        """Apply the conditions that hold for ``vehicle``; return what changed (module
        docstring).

        Parameters
        ----------
        vehicle : str
        conditions : dict
            key → text of every condition that holds.
        now_s : float
            When they hold, s, on the clock of ``vehicle``'s conditions: the debounce is
            measured on it (live: the session's time; a playback: the log's, whatever its
            speed, pauses and seeks).  Only the same vehicle's times are ever compared.
        raised_s : float, optional
            The board's clock at ``now_s``, s (default ``now_s``): the banner orders the
            alarms of every vehicle, live and played back, by it.
        debounced : collection of str
            The keys of ``conditions`` that are the station's own threshold comparisons
            (:func:`debounced_keys`); every other one that starts again is a new alarm.
        episodes : mapping, optional
            key → which start of the vehicle's failsafe is on now, for a condition that a
            station's rule can hide a while (the pilot-input alarm's), given whether the rule
            shows it now or not.  Hidden with its failsafe still on, the alarm is not over:
            back within the debounce for the same start, it is the same alarm.
        """
        raised_s = now_s if raised_s is None else raised_s
        episodes = episodes or {}
        out = AlarmChanges()
        for key, text in conditions.items():
            k = (vehicle, key)
            flaps, episode = key in debounced, episodes.get(key)
            alarm = self.alarms.get(k) or self._resting.pop(k, None)
            if alarm is not None and not alarm.active:
                # Back within the debounce (only such ones are not over yet): the same if its
                # value flaps, or if the vehicle's failsafe never started again meanwhile.
                same = flaps or (episode is not None and episode == alarm.episode)
                if same and now_s - alarm.ended_s <= self.debounce_s:
                    alarm.active, alarm.ended_s = True, math.nan
                    self.alarms[k] = alarm
                    self.serial += 1
                else:
                    if math.isfinite(alarm.ended_s):  # still waiting out its debounce: over
                        out.over.append(alarm)
                        alarm.ended_s = -math.inf
                    alarm = None
            if alarm is None:
                alarm = self.alarms[k] = Alarm(vehicle, key, text, raised_s)
                out.raised.append(alarm)
                self.serial += 1
            alarm.debounced = flaps  # the battery: the vehicle's failsafe, or our comparison
            alarm.episode = episode
            if alarm.text != text:  # "LINK LOST: nothing heard for 3.1 s" counts on
                alarm.text = text
                self.serial += 1
        for (who, key), alarm in list(self.alarms.items()):
            if who != vehicle or key in conditions:
                continue
            if alarm.active:
                alarm.active, alarm.ended_s = False, now_s
                out.ended.append(alarm)
                self.serial += 1
        for store in (self.alarms, self._resting):
            for (who, key), alarm in list(store.items()):
                if who != vehicle or alarm.active or not math.isfinite(alarm.ended_s):
                    continue
                # It may yet come back as the same: a value that flaps, or a failsafe of the
                # vehicle that goes on while a station's rule hides it.
                hidden = alarm.episode is not None and episodes.get(key) == alarm.episode
                if not (alarm.debounced or hidden) or now_s - alarm.ended_s > self.debounce_s:
                    out.over.append(alarm)
                    alarm.ended_s = -math.inf  # said once; a return is a new alarm
                    if store is self._resting:
                        del store[(who, key)]
        return out

    def acknowledge(self, vehicle: str | None = None) -> int:
        """Acknowledge every unacknowledged alarm (of ``vehicle`` only, if given); return how
        many."""
        return len(self.acknowledge_all(vehicle))

    def acknowledge_all(self, vehicle: str | None = None) -> list[Alarm]:
        """Acknowledge every unacknowledged alarm (of ``vehicle`` only, if given); return them."""
        done = [a for a in self.alarms.values()
                if not a.acknowledged and (vehicle is None or a.vehicle == vehicle)]
        for alarm in done:
            alarm.acknowledged = True
        self._rest()
        if done:
            self.serial += 1
        return done

    def acknowledge_one(self, vehicle: str, key: str) -> bool:
        """Acknowledge one alarm; return whether there was such an unacknowledged one."""
        alarm = self.alarms.get((vehicle, key))
        if alarm is None or alarm.acknowledged:
            return False
        alarm.acknowledged = True
        self._rest()
        self.serial += 1
        return True

    def _rest(self) -> None:
        # Cleared and acknowledged alarms leave the banner; the debounce still remembers those
        # it may yet join to a return.
        for k, a in list(self.alarms.items()):
            if not a.active and a.acknowledged:
                del self.alarms[k]
                if math.isfinite(a.ended_s):
                    self._resting[k] = a

    def unacknowledged(self) -> list[Alarm]:
        """What the banner shows, oldest first."""
        return sorted((a for a in self.alarms.values() if not a.acknowledged),
                      key=lambda a: a.raised_s)

    def shown(self) -> list[Alarm]:
        """What the banner lists: every unacknowledged alarm, and every acknowledged one whose
        condition still holds."""
        return [a for a in self.alarms.values() if a.active or not a.acknowledged]

    def active(self, vehicle: str) -> list[Alarm]:
        """The alarms of ``vehicle`` whose condition holds now, acknowledged or not."""
        return [a for a in self.alarms.values() if a.vehicle == vehicle and a.active]

    def forget(self, vehicle: str) -> None:
        """Drop every alarm of ``vehicle`` (its tab was closed, a playback ended)."""
        self.alarms = {k: a for k, a in self.alarms.items() if a.vehicle != vehicle}
        self._resting = {k: a for k, a in self._resting.items() if a.vehicle != vehicle}
        self.serial += 1


def vehicle_conditions(state, now_s: float) -> dict[str, str]:
    """The alarms that hold for ``state`` (a :class:`gcs.vehicle.VehicleState`) at ``now_s``
    (s, arrival clock), by the station's rules (module docstring): its own conditions, less the
    vehicle's "pilot input lost" while this station is not sending it pilot input."""
    conditions = state.alarm_conditions(now_s)
    if PILOT_LOST_ALARM in conditions and not state.sending_pilot_input(now_s):
        # This station sends it no pilot input, and says so plainly (the status bar); what
        # the silence does is the vehicle's FS_PILOT_INPUT.  Nor while the vehicle has yet to
        # hear what the station just began to send.
        del conditions[PILOT_LOST_ALARM]
    return conditions


def debounced_keys(state, conditions: dict[str, str]) -> set[str]:
    """The keys of ``conditions`` (of ``state``, a :class:`gcs.vehicle.VehicleState`) that are
    the station's own comparison of a value with a threshold, which can flap around it, and so
    are debounced (module docstring): the link's silence, and the lowest pack while the
    vehicle reports no battery failsafe.  Every other one is a vehicle's failsafe (or the
    station's own event), a new alarm at each start.

    Parameters
    ----------
    state : gcs.vehicle.VehicleState
        The vehicle the conditions are of (its failsafe flags).
    conditions : dict of str to str
        key → text of every condition that holds.

    Returns
    -------
    set of str
        The debounced keys among ``conditions``.
    """
    keys = {"link"} & conditions.keys()
    if "battery" in conditions and not state.failsafes & _BATTERY_FAILSAFES:
        keys.add("battery")
    return keys


class AlarmFeed:
    """Raise one fleet's alarms on a board, by the station's rules (module docstring).

    Parameters
    ----------
    board : AlarmBoard
    name_of : callable
        ``name_of(sysid)`` → the vehicle's name on the board ("vehicle 1").
    board_time : callable
        ``board_time(t_s)`` → the board's clock at the fleet's time ``t_s`` (s): only for
        the order of the banner (the debounce is measured on ``t_s``).
    on_raised : callable, optional
        ``on_raised(state, alarm)`` after an alarm was raised and said (the live station
        writes its own alarms into its tlog).
    """

    def __init__(self, board: AlarmBoard, name_of: Callable[[int], str],
                 board_time: Callable[[float], float],
                 on_raised: Callable[[object, Alarm], None] | None = None) -> None:
        self.board, self.name_of, self.board_time = board, name_of, board_time
        self.on_raised = on_raised
        #: sysid → the station's own conditions for that vehicle ("gamepad": …), kept until
        #: changed, so that every check sees them
        self.extra: dict[int, dict[str, str]] = {}
        self._ended_at: dict[tuple[str, str], float] = {}  #: where each ended condition was

    def after(self, state, msg, t_s: float) -> None:
        """``msg`` was applied to ``state`` at ``t_s`` (s): look if it can change an alarm."""
        if msg.get_type() in WATCHED:
            self.check(state, t_s)

    def check(self, state, t_s: float) -> AlarmChanges:
        """Raise and clear the alarms of ``state``'s vehicle as they stand at ``t_s`` (s);
        say each in its status log, at the vehicle's time."""
        name = self.name_of(state.sysid)
        conditions = vehicle_conditions(state, t_s)
        conditions.update(self.extra.get(state.sysid, {}))
        # Which start of the vehicle's "pilot input lost" is on, shown by the rule or not.
        episodes = ({PILOT_LOST_ALARM: state.failsafe_starts.get(mavlink.ROV_FS_PILOT_LOST)}
                    if state.failsafes & mavlink.ROV_FS_PILOT_LOST else None)
        # The debounce on the fleet's own time (a playback's log time), the banner's order on
        # the board's clock; the station's own conditions (extra) are events, never debounced.
        changes = self.board.apply(name, conditions, t_s, self.board_time(t_s),
                                   debounced_keys(state, conditions), episodes)
        if changes.raised or changes.ended or changes.over:
            placed = state.placed_now(t_s)
            for alarm in changes.raised:
                state.note(placed, f"ALARM {alarm.text}", mavlink.MAV_SEVERITY_CRITICAL)
                if self.on_raised is not None:
                    self.on_raised(state, alarm)
            for alarm in changes.ended:
                self._ended_at[(name, alarm.key)] = placed
            for alarm in changes.over:
                at = self._ended_at.pop((name, alarm.key), placed)
                state.note(at, f"alarm over: {alarm.text}", mavlink.MAV_SEVERITY_NOTICE)
        return changes
