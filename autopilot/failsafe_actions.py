"""What the node does about the failsafes, and which ground station it obeys (SYSID_MYGCS).

A mixin of :class:`autopilot.node.Autopilot`, whose state it uses.  The failsafes themselves
(triggers, thresholds, which action each parameter value asks for) are in
:mod:`autopilot.failsafe`; here they act on the vehicle.

**SYSID_MYGCS** (default 255, the system id of ``rov gcs``, MAVProxy and QGroundControl), as
in ArduSub: only that station's HEARTBEATs keep the GCS failsafe off, and only its
MANUAL_CONTROL (and our ROV_MOTOR_MANUAL, the per-motor sliders) drive the vehicle; the same
from another system is ignored, counted (``Counters.not_my_gcs``) and said once in ten board
seconds.  Every station may still command, set parameters and watch.  ArduSub also counts
that station's MANUAL_CONTROL as a heartbeat; we count only HEARTBEATs (of MAV_TYPE_GCS), so
"GCS lost" means exactly that its heartbeats stopped.
"""

from __future__ import annotations

import math

from autopilot.failsafe import (
    BATT_CRIT,
    BOARD_SILENT,
    LEAK,
    PILOT_LOST,
    Action,
    Event,
    Inputs,
)
from autopilot.modes import ALT_HOLD, MANUAL, MODES, SURFACE
from control.types import Pilot
from rovlink.protocol import mavlink

LEAK_REMINDER = "Leak Detected"  #: ArduSub's words, which its users look for
LEAK_REPEAT_S = 20.0  #: board s between two leak reminders (ArduSub's 20 s)


class FailsafeActions:
    """The failsafes' actions (mixed into the node)."""

    def __init__(self) -> None:
        self._leak_said_s = -math.inf  #: board time the leak was last said

    def check_failsafes(self) -> None:
        """Feed this frame to the failsafes and act on what started (module docstring of
        :mod:`autopilot.failsafe`)."""
        f, p, refi = self.frame, self.params, self.refi
        pilot_age_s = self.t_s - refi.pilot_t_s
        events = self.failsafes.update(Inputs(
            gcs_age_s=self._gcs_age(), pilot_age_s=pilot_age_s,
            pilot_drives=self.armed and refi.flight_mode.pilot_drives,
            leak=f.leak, battery_v=f.battery_min_v, estimator_healthy=f.healthy,
            gcs_heard=bool(self.my_gcs_heard_s), armed=self.armed,
            t_s=self.t_s, estimator_reason=self._unhealthy_reason))
        for event in events:
            self.status_changed()
            why = self.silence_reason() if event.flag == BOARD_SILENT else ""
            self.statustext(event.text + why, self._severity(event))
            if event.on:
                self._failsafe_act(event)
        if self.failsafes.active & LEAK:
            self._leak_reminder(events)
        for line in self.pack_balance.update(f.battery_v, self.t_s):
            self.statustext(line, mavlink.MAV_SEVERITY_WARNING)
        notices = self.stepper.health.notices
        if notices:  # the estimator's resets and long disturbances, for the pilot
            for line in notices:
                self.statustext(f"EKF: {line}", mavlink.MAV_SEVERITY_WARNING)
            notices.clear()
        if p["FS_PILOT_INPUT"] and pilot_age_s > p["FS_PILOT_TIMEOUT"]:
            refi.pilot = Pilot()  # old sticks are neutral in every mode, never a stuck stick

    def _gcs_age(self) -> float:
        """Board s since SYSID_MYGCS's last heartbeat (since the first frame, if none yet)."""
        ages = [self.t_s - t for t in self.my_gcs_heard_s.values()]
        if ages:
            return min(ages)
        return self.t_s - (self.started_s if self.started_s is not None else self.t_s)

    def _unhealthy_reason(self) -> str:
        """Why this frame's estimate is unhealthy (asked only when a failsafe starts)."""
        return self.stepper.unhealthy_reason(self.frame)

    def _severity(self, event: Event) -> int:
        """The STATUSTEXT severity of a failsafe that starts or ends (module docstring of
        :mod:`autopilot.failsafe`)."""
        if not event.on:  # back to normal: information, whatever it was
            return mavlink.MAV_SEVERITY_INFO
        if event.flag == LEAK:
            return mavlink.MAV_SEVERITY_EMERGENCY
        if event.flag == PILOT_LOST and self.failsafes.action(PILOT_LOST) is Action.WARN:
            # the sticks go neutral and nothing else happens (a pilot without a pad, say):
            # a warning, not the red line of a failsafe that moves the vehicle
            return mavlink.MAV_SEVERITY_WARNING
        return mavlink.MAV_SEVERITY_CRITICAL

    def _leak_reminder(self, events: list[Event]) -> None:
        """While the leak failsafe is up, armed or not, say "Leak Detected" at once and every
        :data:`LEAK_REPEAT_S` board seconds, as ArduSub does, so that a station that came
        late or missed the line still hears it, and ArduSub's users find the words they look
        for; in the frame the failsafe starts it follows the failsafe's own "FAILSAFE LEAK"."""
        if Event(LEAK, True) in events or self.t_s - self._leak_said_s >= LEAK_REPEAT_S:
            self._leak_said_s = self.t_s
            self.statustext(LEAK_REMINDER, mavlink.MAV_SEVERITY_CRITICAL)

    def _failsafe_act(self, event: Event) -> None:
        """Do what the parameters ask for the failsafe that just started."""
        action, mode = self.failsafes.action(event.flag), self.refi.mode
        if action is Action.MANUAL:  # also disarmed: a holding mode needs a healthy estimate
            if MODES[mode].holds:
                self.refi.pilot = Pilot()
                self.set_mode(MANUAL, reason="estimator unhealthy: stabilised modes left",
                              force=True)
            return
        if not self.armed:
            return
        if action is Action.DISARM:
            self.arm(False)
            self.statustext(f"disarmed: {event.text}", mavlink.MAV_SEVERITY_CRITICAL)
        elif action is Action.SURFACE and mode != SURFACE:
            self.set_mode(SURFACE, reason=event.text, force=True)
        elif action is Action.HOLD and mode not in (SURFACE, ALT_HOLD):
            if self.set_mode(ALT_HOLD, reason=event.text):  # refused: no depth to hold, so
                self.set_mode(SURFACE, reason=f"{event.text}, estimator bad", force=True)
        elif action is Action.WARN and event.flag == BATT_CRIT:
            self.statustext("battery critical: surface soon", mavlink.MAV_SEVERITY_CRITICAL)
