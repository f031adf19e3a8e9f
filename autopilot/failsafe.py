"""Failsafes: what the autopilot does when something goes wrong (SPEC §2.2, §9).

Each failsafe has parameters for enable, timeout or threshold, and action (``failsafe``
group of ``parameters.toml``); the defaults:

=================  ==================================  ======================================
failsafe           trigger (default)                   action (default)
=================  ==================================  ======================================
GCS lost           no GCS HEARTBEAT for                SURFACE: level, then rise; stays in
                   FS_GCS_TIMEOUT (2 s; ArduSub 5 s)   SURFACE until a GCS sets another mode
pilot input lost   armed in MANUAL, no MANUAL_CONTROL  neutral sticks (motors stop)
                   for FS_PILOT_TIMEOUT (1 s)
leak               leak sensor above LEAK_V_WET        STATUSTEXT alarm at once;
                                                       FS_LEAK_ACTION 1 = surface (default)
battery low        lowest pack < FS_BATT_LOW_V         warn
                   (21.8 V)
battery critical   lowest pack < FS_BATT_CRIT_V        FS_BATT_ACTION 1 = surface (default)
                   (21.2 V)
estimator          the estimator reports unhealthy     leave the stabilised modes (to MANUAL,
                                                       neutral) and tell the operator
board silent       no board frame for                  report it; the board's own watchdog
                   FS_BOARD_TIMEOUT (0.2 s, wall)      stops the motors after 20 loops
=================  ==================================  ======================================

While any failsafe is active the HEARTBEAT says MAV_STATE_CRITICAL.
"""

from __future__ import annotations

from dataclasses import dataclass

from rovlink.params import ParamRegistry
from rovlink.protocol import mavlink

GCS_LOST = mavlink.ROV_FS_GCS_LOST
PILOT_LOST = mavlink.ROV_FS_PILOT_LOST
LEAK = mavlink.ROV_FS_LEAK
BATT_LOW = mavlink.ROV_FS_BATT_LOW
BATT_CRIT = mavlink.ROV_FS_BATT_CRIT
EST_UNHEALTHY = mavlink.ROV_FS_EST_UNHEALTHY
BOARD_SILENT = mavlink.ROV_FS_BOARD_SILENT

NAMES = {GCS_LOST: "GCS lost", PILOT_LOST: "pilot input lost", LEAK: "LEAK",
         BATT_LOW: "battery low", BATT_CRIT: "battery critical",
         EST_UNHEALTHY: "estimator unhealthy", BOARD_SILENT: "board silent"}


@dataclass
class Inputs:
    """What the failsafes look at, once per frame."""

    gcs_age_s: float  #: since the last GCS heartbeat (board time)
    pilot_age_s: float  #: since the last MANUAL_CONTROL (board time)
    manual_armed: bool  #: armed in MANUAL mode
    leak: bool
    battery_v: float  #: lowest pack voltage, V
    estimator_healthy: bool
    board_age_s: float  #: since the last board frame (wall clock)


@dataclass(frozen=True)
class Event:
    """A failsafe that started (``on``) or ended."""

    flag: int
    on: bool

    @property
    def text(self) -> str:
        """One line for a STATUSTEXT."""
        return f"FAILSAFE {NAMES[self.flag]}" if self.on else f"{NAMES[self.flag]} cleared"


class Failsafes:
    """Tracks which failsafes are active; the autopilot applies their actions.

    Parameters
    ----------
    params : ParamRegistry
        ``failsafe`` group.
    """

    def __init__(self, params: ParamRegistry) -> None:
        self.params = params
        self.active = 0  #: bitmask of ROV_FAILSAFE flags

    def update(self, x: Inputs) -> list[Event]:
        """Re-evaluate every failsafe; return the ones that changed."""
        p = self.params
        now = 0
        if p["FS_GCS_ENABLE"] and x.gcs_age_s > p["FS_GCS_TIMEOUT"]:
            now |= GCS_LOST
        if p["FS_PILOT_ENABLE"] and x.manual_armed and x.pilot_age_s > p["FS_PILOT_TIMEOUT"]:
            now |= PILOT_LOST
        if p["FS_LEAK_ENABLE"] and x.leak:
            now |= LEAK
        if p["FS_BATT_ENABLE"] and x.battery_v < p["FS_BATT_LOW_V"]:
            now |= BATT_LOW
        if p["FS_BATT_ENABLE"] and x.battery_v < p["FS_BATT_CRIT_V"]:
            now |= BATT_CRIT
        if p["FS_EKF_ENABLE"] and not x.estimator_healthy:
            now |= EST_UNHEALTHY
        if x.board_age_s > p["FS_BOARD_TIMEOUT"]:
            now |= BOARD_SILENT
        changed = now ^ self.active
        self.active = now
        return [Event(flag, bool(now & flag)) for flag in NAMES if changed & flag]

    def wants_surface(self, event: Event) -> bool:
        """Whether this newly active failsafe's action is to surface."""
        p = self.params
        return event.on and (
            event.flag == GCS_LOST
            or (event.flag == LEAK and p["FS_LEAK_ACTION"] >= 1)
            or (event.flag == BATT_CRIT and p["FS_BATT_ACTION"] >= 1))
