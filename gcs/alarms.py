"""Alarms: raised by a condition, kept until the operator acknowledges them.

SPEC §2.2: a leak must raise an alarm at the surface at once; issue 7 adds a lost link, a low
battery and any active failsafe, each "unmistakable within 0.5 s, staying until acknowledged".
The conditions themselves come from :meth:`gcs.vehicle.VehicleState.alarm_conditions`, evaluated
on every network poll (every 10 ms); this board only remembers what was raised and acknowledged:

- a condition that starts raises an alarm (unacknowledged: the banner shows it);
- acknowledging stops its flashing and beeping, but a condition that still holds stays in the
  banner, marked "acknowledged", until it ends (an acknowledged leak is still a leak);
- an alarm whose condition has ended stays in the banner, marked "cleared", until acknowledged —
  a leak that lasted 0.2 s must still be seen;
- a condition that ends and starts again raises a new alarm.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Alarm:
    """One alarm of one vehicle."""

    vehicle: str  #: who it is about, as the banner names it: "vehicle 1", "playback vehicle 1"
    key: str  #: what it is about: "leak", "link", "battery", "failsafe:<bit>", "critical"
    text: str  #: one line, updated while the condition holds
    raised_s: float  #: when it was raised, s (wall clock of the board's caller)
    active: bool = True  #: the condition still holds
    acknowledged: bool = False


class AlarmBoard:
    """Every alarm raised, by (system id, key)."""

    def __init__(self) -> None:
        self.alarms: dict[tuple[str, str], Alarm] = {}
        self.serial = 0  #: bumped when the banner has something new to show

    def update(self, vehicle: str, conditions: dict[str, str], now_s: float) -> list[Alarm]:
        """Apply the conditions that hold now for ``vehicle``; return the alarms newly raised."""
        raised = []
        for key, text in conditions.items():
            alarm = self.alarms.get((vehicle, key))
            if alarm is None or not alarm.active and alarm.acknowledged:
                alarm = self.alarms[(vehicle, key)] = Alarm(vehicle, key, text, now_s)
                raised.append(alarm)
                self.serial += 1
            elif not alarm.active:  # came back before it was acknowledged: the same alarm
                alarm.active = True
                self.serial += 1
            if alarm.text != text:  # "LINK LOST: nothing heard for 3.1 s" counts on
                alarm.text = text
                self.serial += 1
        for (who, key), alarm in self.alarms.items():
            if who == vehicle and alarm.active and key not in conditions:
                alarm.active = False
                self.serial += 1
        return raised

    def acknowledge(self, vehicle: str | None = None) -> int:
        """Acknowledge every unacknowledged alarm (of ``vehicle`` only, if given); return how
        many."""
        n = 0
        for alarm in self.alarms.values():
            if not alarm.acknowledged and (vehicle is None or alarm.vehicle == vehicle):
                alarm.acknowledged = True
                n += 1
        # Cleared and acknowledged alarms are finished: forget them.
        self.alarms = {k: a for k, a in self.alarms.items() if a.active or not a.acknowledged}
        if n:
            self.serial += 1
        return n

    def acknowledge_one(self, vehicle: str, key: str) -> bool:
        """Acknowledge one alarm; return whether there was such an unacknowledged one."""
        alarm = self.alarms.get((vehicle, key))
        if alarm is None or alarm.acknowledged:
            return False
        alarm.acknowledged = True
        if not alarm.active:
            del self.alarms[(vehicle, key)]
        self.serial += 1
        return True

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
        self.serial += 1
