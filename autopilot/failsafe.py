"""Failsafes: what the autopilot does when something goes wrong (docs/vehicle.md,
"11. Failsafes").

Each failsafe has a trigger with its threshold and an action chosen by a parameter, with
ArduSub's names and action numbers where ArduSub has the same failsafe (``failsafe`` group of
``parameters.toml``); our defaults keep the specification's behaviour:

=================  ======================================  ======================================
failsafe           trigger (our default)                   action parameter: values (our default)
=================  ======================================  ======================================
GCS lost           no HEARTBEAT from the GCS SYSID_MYGCS   FS_GCS_ENABLE: 0 off, 1 warn only,
                   (255) for FS_GCS_TIMEOUT (2 s), armed,  2 disarm, 3 ALT_HOLD, 4 SURFACE (4);
                   once a GCS was heard (ArduSub's rule)   SURFACE lasts until a GCS sets a mode
pilot input lost   armed in MANUAL or STABILIZE, no        FS_PILOT_INPUT: 0 off, 1 warn and
                   MANUAL_CONTROL for FS_PILOT_TIMEOUT     neutral sticks, 2 disarm (1)
                   (1 s)
leak               leak sensor above LEAK_V_WET            FS_LEAK_ENABLE: 0 off (no alarm),
                                                           1 warn only, 2 SURFACE (2)
battery low        lowest pack < BATT_LOW_VOLT (21.8 V;    BATT_FS_LOW_ACT: 0 or 1 warn,
                   0 = off); ends once it has read at or   2 disarm, 3 SURFACE (0)
                   above for BATT_CLR_TIMER (10 s)
battery critical   lowest pack < BATT_CRT_VOLT (21.2 V;    BATT_FS_CRT_ACT: the same values (3)
                   0 = off); ends as battery low does
estimator          the estimate is not to be flown on: not FS_EKF_ACTION: 0 off, 1 warn only,
                   aligned, not finite, tilt uncertainty   2 disarm, 3 leave ALT_HOLD and
                   > EST_MAX_TILT_SD, or the estimator     STABILIZE for MANUAL, neutral sticks
                   distrusts itself (a lock-out reset it,  (3); the reason is said with it and
                   no pressure, depth uncertain)           kept until it ends
board silent       no board frame for FS_BOARD_TIMEOUT     warn, with the reason when the SITL
                   (0.2 s, wall clock); ends at the first  just said it fell behind real time
                   frame back                              (``autopilot.node``); the board's own
                                                           watchdog stops the motors after 20
                                                           loops
=================  ======================================  ======================================

Every failsafe that starts or ends is a STATUSTEXT, and while any but "battery low" is active
the HEARTBEAT says MAV_STATE_CRITICAL.  Its name is the dialect's (ROV_FAILSAFE; the stations
show the same: ``rovlink.protocol.FAILSAFE_NAMES``).  One that starts is said as
``FAILSAFE <name>`` at
CRITICAL (a leak at EMERGENCY; pilot input lost at WARNING when FS_PILOT_INPUT only warns: its
sticks go neutral, nothing else happens); one that ends as ``<name> cleared`` at INFO, whatever
it was, since the vehicle is back to normal.  While the leak failsafe lasts, armed or not, the
vehicle also says ``Leak Detected`` (CRITICAL, ArduSub's words) right after its ``FAILSAFE
LEAK`` and every 20 board seconds, as ArduSub does at once and every 20 s: a station that
connects to a vehicle waiting in the water hears of it too (ROV_STATUS carries the leak sensor
in any case, even with FS_LEAK_ENABLE 0, which raises no alarm).

The actions act once, when the failsafe starts, and only while armed (but FS_EKF_ACTION 3,
which also keeps a disarmed vehicle out of the holding modes).  A failsafe never takes the
vehicle out of SURFACE, and ALT_HOLD never out of ALT_HOLD: so disarm wins over surfacing, and
surfacing over holding, as in ArduSub.

Where we differ from ArduSub, and why:

- **Pilot input** is watched only where the sticks fly the vehicle (MANUAL, and STABILIZE's
  heave).  ALT_HOLD holds on its own and may be flown by references alone (ROV_DEC_REF,
  ROV_LQ_REF), with no MANUAL_CONTROL at all; there silence is no failsafe.  Yet old sticks
  read as neutral in every mode (unless FS_PILOT_INPUT is 0), so a stick that stopped while
  deflected cannot keep moving the LQ references.  FS_PILOT_INPUT 2 thus never disarms at depth
  in ALT_HOLD, and the default (1) never disarms at all.
- **FS_EKF_ACTION 3** is ours: leave the holding modes for MANUAL with neutral sticks (what the
  vehicle always did).  Its trigger is our estimator's health (``EST_MAX_TILT_SD`` and the rest
  of :mod:`autopilot.frame`), not ArduSub's EKF variances, so there is no ``FS_EKF_THRESH``:
  its number (0.8, a normalised variance) would mean nothing here.  It acts at once, where
  ArduSub waits 2 s.
- **FS_GCS_ENABLE 3** needs a healthy estimator to hold depth; without one it surfaces (ArduSub
  disarms when it cannot enter its depth hold).
- **The battery** is the lowest of the six packs, and acts at once (ArduPilot waits
  BATT_LOW_TIMER, 10 s, of readings all below before it starts one).  BATT_FS_*_ACT 0 and 1
  both warn: ArduPilot's 0 (none) also says so.  ArduPilot never ends a battery failsafe; ours
  ends, but only after BATT_CLR_TIMER (ours, 10 s by default) of readings all at or above the
  threshold, so that a pack at the threshold (one ADC count, 29 mV, up and down; sag under
  thrust) starts it once and not every frame.  BATT_CLR_TIMER 0 ends it at the first good
  reading (which lets a noisy pack flap, one STATUSTEXT per flip).

Not a failsafe, but said with them: a pack that falls away from the other five
(:class:`PackBalance`), which no threshold on the lowest pack sees while it is still above it.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from rovcore.params import ParamRegistry
from rovlink.protocol import FAILSAFE_NAMES, mavlink

GCS_LOST = mavlink.ROV_FS_GCS_LOST
PILOT_LOST = mavlink.ROV_FS_PILOT_LOST
LEAK = mavlink.ROV_FS_LEAK
BATT_LOW = mavlink.ROV_FS_BATT_LOW
BATT_CRIT = mavlink.ROV_FS_BATT_CRIT
EST_UNHEALTHY = mavlink.ROV_FS_EST_UNHEALTHY
BOARD_SILENT = mavlink.ROV_FS_BOARD_SILENT



class Action(enum.Enum):
    """What the autopilot does when a failsafe starts (besides saying so)."""

    WARN = "warn only"
    DISARM = "disarm"
    HOLD = "ALT_HOLD"  #: hold the depth where it is
    SURFACE = "SURFACE"  #: level and rise
    MANUAL = "MANUAL"  #: leave the holding modes for MANUAL, neutral sticks


_BATTERY_ACTIONS = {0: Action.WARN, 1: Action.WARN, 2: Action.DISARM, 3: Action.SURFACE}

#: flag → (the parameter that chooses, its value → action); value 0 of an enable turns the
#: failsafe off in :meth:`Failsafes.update` and never reaches this table.
ACTIONS: dict[int, tuple[str | None, dict[int, Action]]] = {
    GCS_LOST: ("FS_GCS_ENABLE", {1: Action.WARN, 2: Action.DISARM, 3: Action.HOLD,
                                 4: Action.SURFACE}),
    PILOT_LOST: ("FS_PILOT_INPUT", {1: Action.WARN, 2: Action.DISARM}),
    LEAK: ("FS_LEAK_ENABLE", {1: Action.WARN, 2: Action.SURFACE}),
    BATT_LOW: ("BATT_FS_LOW_ACT", _BATTERY_ACTIONS),
    BATT_CRIT: ("BATT_FS_CRT_ACT", _BATTERY_ACTIONS),
    EST_UNHEALTHY: ("FS_EKF_ACTION", {1: Action.WARN, 2: Action.DISARM, 3: Action.MANUAL}),
    BOARD_SILENT: (None, {}),
}


@dataclass
class Inputs:
    """What the failsafes look at, once per frame."""

    gcs_age_s: float  #: since the last heartbeat of SYSID_MYGCS (board time)
    pilot_age_s: float  #: since the last MANUAL_CONTROL (board time)
    pilot_drives: bool  #: armed in a mode the sticks fly (MANUAL, STABILIZE)
    leak: bool
    battery_v: float  #: lowest pack voltage, V
    estimator_healthy: bool
    gcs_heard: bool = True  #: a heartbeat of SYSID_MYGCS came since the start
    armed: bool = True
    t_s: float = 0.0  #: board time of this frame, s (the battery failsafes' BATT_CLR_TIMER)
    #: why the estimator is unhealthy (asked only when it is; see FrameStepper.unhealthy_reason)
    estimator_reason: object = None


@dataclass(frozen=True)
class Event:
    """A failsafe that started (``on``) or ended."""

    flag: int
    on: bool
    why: str = field(default="", compare=False)  #: its reason, when it has one

    @property
    def text(self) -> str:
        """One line for a STATUSTEXT."""
        if not self.on:
            return f"{FAILSAFE_NAMES[self.flag]} cleared"
        return f"FAILSAFE {FAILSAFE_NAMES[self.flag]}" + (f": {self.why}" if self.why else "")


class Failsafes:
    """Tracks which failsafes are active and which action each asks for; the autopilot applies
    them (:mod:`autopilot.failsafe_actions`).

    Parameters
    ----------
    params : ParamRegistry
        ``failsafe`` group.
    """

    def __init__(self, params: ParamRegistry) -> None:
        self.params = params
        self.active = 0  #: bitmask of ROV_FAILSAFE flags
        #: flag → the reason it started with, kept while it lasts (the estimator's only)
        self.reasons: dict[int, str] = {}
        #: battery flag → board time since which the lowest pack has been at or above that
        #: failsafe's voltage while it is active, s (None: not since the last low reading)
        self._battery_good_since: dict[int, float | None] = {BATT_LOW: None, BATT_CRIT: None}

    def update(self, x: Inputs) -> list[Event]:
        """Re-evaluate every failsafe; return the ones that changed."""
        p = self.params
        now = 0
        # ArduSub's rule: no GCS failsafe before a GCS was ever heard, and none that starts while
        # disarmed (a vehicle on the bench with its station closed is no emergency); one that
        # started armed lasts until the GCS is heard again.
        silent = x.gcs_heard and x.gcs_age_s > p["FS_GCS_TIMEOUT"]
        if p["FS_GCS_ENABLE"] and silent and (x.armed or self.active & GCS_LOST):
            now |= GCS_LOST
        if p["FS_PILOT_INPUT"] and x.pilot_drives and x.pilot_age_s > p["FS_PILOT_TIMEOUT"]:
            now |= PILOT_LOST
        if p["FS_LEAK_ENABLE"] and x.leak:
            now |= LEAK
        now |= self._battery(BATT_LOW, p["BATT_LOW_VOLT"], x)
        now |= self._battery(BATT_CRIT, p["BATT_CRT_VOLT"], x)
        if p["FS_EKF_ACTION"] and not x.estimator_healthy:
            now |= EST_UNHEALTHY
        # BOARD_SILENT is not in ``now``: a frame is the board heard (:meth:`board_silence`)
        changed = now ^ self.active
        self.active = now
        if not changed:  # the common case: nothing to scan
            return []
        if changed & now & EST_UNHEALTHY:  # latched: the reason it started with
            reason = x.estimator_reason() if callable(x.estimator_reason) else x.estimator_reason
            self.reasons[EST_UNHEALTHY] = reason or ""
        elif changed & EST_UNHEALTHY:
            self.reasons.pop(EST_UNHEALTHY, None)
        return [Event(flag, bool(now & flag), self.reasons.get(flag, "") if now & flag else "")
                for flag in FAILSAFE_NAMES if changed & flag]

    def board_silence(self, board_age_s: float) -> Event | None:
        """The board-silence failsafe, on the wall clock between frames (a silent board
        brings no frame to :meth:`update` on, so the other failsafes wait).

        Parameters
        ----------
        board_age_s : float
            Wall time since the last board frame, s.

        Returns
        -------
        Event or None
            Its start, once, when ``board_age_s`` passes FS_BOARD_TIMEOUT; the next frame's
            :meth:`update` ends it.
        """
        if self.active & BOARD_SILENT or board_age_s <= self.params["FS_BOARD_TIMEOUT"]:
            return None
        self.active |= BOARD_SILENT
        return Event(BOARD_SILENT, True)

    def _battery(self, flag: int, threshold_v: float, x: Inputs) -> int:
        """``flag`` if the battery failsafe ``flag`` is (still) active this frame, else 0.

        It starts at the first reading of the lowest pack below ``threshold_v``, and ends only
        once the pack has read at or above it for BATT_CLR_TIMER board seconds without a
        reading below: a pack hovering at the threshold (noise, one ADC count up and down,
        sag under thrust) gives one start, not one per frame.  A threshold of 0 V turns the
        failsafe off at once; a NaN reading (none yet) neither starts it nor counts as good.
        """
        if threshold_v <= 0:
            self._battery_good_since[flag] = None
            return 0
        if x.battery_v < threshold_v:
            self._battery_good_since[flag] = None
            return flag
        if not self.active & flag:
            return 0
        if not x.battery_v >= threshold_v:  # NaN: no news, and not a good reading
            self._battery_good_since[flag] = None
            return flag
        since = self._battery_good_since[flag]
        if since is None:
            since = self._battery_good_since[flag] = x.t_s
        if x.t_s - since >= self.params["BATT_CLR_TIMER"] - 1e-9:  # not a rounding short
            self._battery_good_since[flag] = None
            return 0
        return flag

    def action(self, flag: int) -> Action:
        """The action the parameters choose for failsafe ``flag`` now."""
        name, table = ACTIONS[flag]
        return table.get(int(self.params[name]), Action.WARN) if name else Action.WARN


#: V: a pack this far under the median of the others is said. Six packs in parallel read alike
#: (within a few of the ADC's 29 mV counts); one that loses a cell, or its contact, falls away,
#: long before the lowest pack reaches BATT_LOW_VOLT.
PACK_IMBALANCE_V = 1.0
PACK_IMBALANCE_S = 1.0  #: s it must last to be said (a sag under a thrust step is shorter)


class PackBalance:
    """Watches the six packs against each other: a pack that falls away from the others is
    said once, with its voltage, and once again when it is back within half the margin."""

    def __init__(self) -> None:
        self._low_since: dict[int, float] = {}
        self._said: set[int] = set()

    def update(self, packs, t_s: float) -> list[str]:
        """The lines to say for the packs' voltages ``packs`` (V) at board time ``t_s`` (s)."""
        lines: list[str] = []
        if len(packs) < 3 or not all(v == v for v in packs):
            return lines
        for i, v in enumerate(packs):
            others = sorted(packs[:i] + packs[i + 1:])
            n = len(others)
            median = 0.5 * (others[(n - 1) // 2] + others[n // 2])
            if v < median - PACK_IMBALANCE_V:
                since = self._low_since.setdefault(i, t_s)
                if i not in self._said and t_s - since >= PACK_IMBALANCE_S - 1e-9:
                    self._said.add(i)
                    lines.append(f"Battery pack {i + 1} at {v:.1f} V, {median - v:.1f} V "
                                 "under the others")
            else:
                self._low_since.pop(i, None)
                if i in self._said and v >= median - 0.5 * PACK_IMBALANCE_V:
                    self._said.discard(i)
                    lines.append(f"Battery pack {i + 1} back in line at {v:.1f} V")
        return lines
