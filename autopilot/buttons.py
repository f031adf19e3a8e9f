"""Joystick buttons on the vehicle, as ArduSub does them, and the pilot's gain and input hold.

A ground station sends the buttons held as bits of MANUAL_CONTROL (``buttons`` for 0–15,
``buttons2`` for 16–31; QGroundControl and ``rov gcs`` send SDL's button i as bit i).
:class:`Buttons` turns each new press into the function of that button, ``BTNn_FUNCTION``, or
``BTNn_SFUNCTION`` while a button whose function is *shift* is held (ArduSub's numbers and
default map: :mod:`rovcore.jsbutton`), and hands the sticks back with the input hold and the
gain applied.  One place, the vehicle, decides what a button does; remap with the parameters.

**When a button acts**

- A press acts once, on the first message that shows the button held; holding it repeats
  nothing.  (ArduSub repeats arm, disarm and the modes on every message while held; harmless
  there, but a second arm here would restart the controllers from where the vehicle is.)
- A MANUAL_CONTROL that arrives more than ``FS_PILOT_TIMEOUT`` after the one before (the
  message carries no time stamp: its arrival is all there is) acts on its axes but not on its
  buttons: what it holds becomes what is held, so a "pressed" bitmask held through a dropout
  does not press again; the next message acts.  The gap also ends an input hold.
- A button asks what the same request from a ground station would ask (the arming checks,
  the estimator's health for the stabilised modes).  A refusal is said in a STATUSTEXT and
  counted in ``commands_refused``; it moves nothing.  Functions this vehicle lacks cannot be
  set: PARAM_SET refuses them by name.

**The functions this vehicle has** (ArduSub's numbers)

====================================  =========================================================
function                              what it does here
====================================  =========================================================
1 shift                               while held, the other buttons use their BTNn_SFUNCTION
2 arm_toggle, 3 arm, 4 disarm         arm or disarm (pressing arm while armed does nothing)
5, 6, 7 mode_manual, mode_stabilize,  MANUAL, STABILIZE, ALT_HOLD (its controller: CTL_TYPE)
mode_depth_hold
31-33 lights1_cycle, _brighter,       lamp 1 toggled, on, off (our lamps are on/off where
_dimmer; 34-36 lights2_...            ArduSub's lights dim); lamp 2 likewise
41 gain_toggle                        the gain to 50 %, then 100 %, and back, within the
                                      limits below ("#Gain: 50%")
42 gain_inc, 43 gain_dec              the gain one step up or down ("#Gain is 75%")
48 input_hold_set                     hold surge, sway and heave where they are (below)
51-53, 54-56, 57-59 relay_n_on,       motor relay n (its driver's power while armed) on, off,
_off, _toggle                         toggled, said in a STATUSTEXT
====================================  =========================================================

**The gain** (ArduSub's ``JS_GAIN_*``) scales every stick axis, in every mode: in MANUAL full
stick gives that fraction of the thrust the axis can have; in the stabilised modes it scales
what the sticks add to the PID controller's output, or the reference rates they ask of LQ.
It starts at ``JS_GAIN_DEFAULT`` (or, if that lies outside [``JS_GAIN_MIN``, ``JS_GAIN_MAX``],
at ArduSub's middle setting) and steps by (MAX − MIN) / (``JS_GAIN_STEPS`` − 1) within those
limits (with 1 step, a press goes back to the default).  Unlike ArduSub, which re-checks only
at the next press, a change of the limits takes the gain inside them at once.

**Input hold** (ArduSub's ``input_hold_set``): only while armed (here a press while disarmed
is refused; ArduSub ignores it).  A press takes the surge, sway and heave of the message
*before* it (pressing a stick's click moves the stick), each only beyond ArduSub's dead band of
50 (of ±1000 on surge and sway, of the 500 half range on heave), as trims, and says "#Input
Hold Set"; pressed with those three centred it ends the hold ("#Input Hold Disabled").  From the
press until surge, sway and heave are back inside the dead band the trims alone drive those
axes; after that the sticks add to them.  Yaw and pitch are never held.  Disarming ends a hold,
as in ArduSub; here so do arming (a hold never outlives its armed session) and a pilot
dropout (said, as the end of a hold is).

**Reported** as NAMED_VALUE_FLOAT, as ArduSub names them, once a board second and at once on
a change: ``PilotGain`` (the gain, 0.1–1), ``Lights1`` and ``Lights2`` (0 off, 1 on: ArduSub
reports a light's brightness as 0–1, which QGroundControl shows ×100 as a percentage) and
``InputHold`` (0 or 1).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Protocol

from autopilot.modes import MODES
from control.types import Pilot
from rovcore import jsbutton as js
from rovcore.params import ParamRegistry
from rovlink.protocol import mavlink

ALL_BUTTONS = (1 << js.N_BUTTONS) - 1
HOLD_DEADBAND_XY = 0.05  #: ArduSub's 50 of ±1000, on surge and sway (pilot units)
HOLD_DEADBAND_Z = 0.1  #: ArduSub's 50 of z's 500 half range, on heave (pilot units)
TOGGLE_GAINS = (0.5, 1.0)  #: gain_toggle's low and high gain, ArduSub's
LIGHT_ON = 1.0  #: NAMED_VALUE_FLOAT Lights1/2 of a lamp that is on: ArduSub's full brightness
REPORT_PERIOD_S = 1.0  #: every named value is sent at least this often, board s

_MODES = {m.joystick: n for n, m in MODES.items() if m.joystick is not None}  #: function → mode
#: function → (the bit of node.lamps, "on" | "off" | "toggle")
_LAMPS = {js.LIGHTS1_BRIGHTER: (0b01, "on"), js.LIGHTS1_DIMMER: (0b01, "off"),
          js.LIGHTS1_CYCLE: (0b01, "toggle"), js.LIGHTS2_BRIGHTER: (0b10, "on"),
          js.LIGHTS2_DIMMER: (0b10, "off"), js.LIGHTS2_CYCLE: (0b10, "toggle")}
#: function → (relay number 1-3, "on" | "off" | "toggle"); relay n is bit n-1 of node.relays
_RELAYS = {f: (n, how) for n, functions in js.RELAY_FUNCTIONS.items()
           for f, how in zip(functions, ("on", "off", "toggle"), strict=True)}


def gain_limits(params: ParamRegistry) -> tuple[float, float, int]:
    """(smallest gain, largest gain, settings) as ArduSub reads ``JS_GAIN_*`` (the largest
    never below the smallest)."""
    lo = params["JS_GAIN_MIN"]
    return lo, max(lo, params["JS_GAIN_MAX"]), int(params["JS_GAIN_STEPS"])


def start_gain(params: ParamRegistry) -> float:
    """The gain at start: ``JS_GAIN_DEFAULT`` within the limits, or, when it lies outside
    them (by more than 0.01) and there are several settings, ArduSub's middle setting."""
    lo, hi, steps = gain_limits(params)
    default = params["JS_GAIN_DEFAULT"]
    if steps == 1 or lo - 0.01 < default < hi + 0.01:
        return min(hi, max(lo, default))
    return lo + (steps // 2 - 1) * (hi - lo) / (steps - 1)


def _switched(bits: int, bit: int, how: str) -> int:
    if how == "on":
        return bits | bit
    if how == "off":
        return bits & ~bit
    return bits ^ bit


class _Refusals(Protocol):
    commands_refused: int


class ButtonTarget(Protocol):
    """What the buttons act on: the node."""

    armed: bool
    relays: int  #: bit n-1: relay n
    lamps: int  #: bit n-1: lamp n
    counters: _Refusals  #: a refused press is counted

    def arm(self, on: bool) -> tuple[int, str]:
        """Arm or disarm: (MAV_RESULT, why it was refused or "")."""

    def set_mode(self, mode: int, reason: str = "", force: bool = False) -> str:
        """Enter ``mode``: why it was refused, or ""."""

    def statustext(self, text: str, severity: int = ...) -> None: ...


class Buttons:
    """What the pilot's buttons do, and the sticks with the input hold and the gain applied.

    Parameters
    ----------
    params : ParamRegistry
        ``BTNn_FUNCTION``, ``BTNn_SFUNCTION``, ``JS_GAIN_*``, ``FS_PILOT_TIMEOUT``.
    vehicle : ButtonTarget
        What the buttons act on (the node).
    """

    def __init__(self, params: ParamRegistry, vehicle: ButtonTarget) -> None:
        self.params, self.vehicle = params, vehicle
        self.held = 0  #: the buttons the last MANUAL_CONTROL held (bit i: button i)
        self.heard_t_s = -math.inf  #: when the last MANUAL_CONTROL arrived, board s
        self.gain = start_gain(params)  #: the pilot's gain, scales every stick axis
        self.hold = Pilot()  #: input hold trims on surge, sway and heave (pilot units)
        self.hold_engaged = False
        self._centred_since_hold = True  #: surge, sway, heave back in the dead band since
        self._last_sticks = Pilot()  #: the sticks of the last MANUAL_CONTROL
        self._low_gain = False  #: gain_toggle's state: True after it chose the low gain
        self._limits_version = params.version
        self._names = [(f"BTN{b}_FUNCTION", f"BTN{b}_SFUNCTION") for b in range(js.N_BUTTONS)]
        self._sent: dict[str, float] = {}  #: named value → the value last reported
        self._report_second = -1
        self._reported_state: tuple | None = None  #: (gain, lamps, hold) when last reported

    # ---- from the MANUAL_CONTROL branch ------------------------------------------------

    def manual_control(self, sticks: Pilot, buttons: int, t_s: float) -> Pilot:
        """Act on one MANUAL_CONTROL: its buttons (bit i held: button i) and sticks, arrived at
        board time ``t_s`` s; return the sticks for the reference interface, with the input
        hold and the gain applied (each axis within [-1, 1])."""
        fresh = t_s - self.heard_t_s <= self.params["FS_PILOT_TIMEOUT"]
        self.heard_t_s = t_s
        self._keep_gain_within_limits()
        if fresh:
            self._act(buttons & ALL_BUTTONS)
        else:  # after a dropout: what is held now is no press
            self.held = buttons & ALL_BUTTONS
            if self.hold_engaged:
                self.clear_hold()
                self._say("#Input Hold Disabled")
        if not self.vehicle.armed:
            self.clear_hold()
        held = self._held(sticks)
        self._last_sticks = sticks
        g = self.gain
        return Pilot(g * held.surge, g * held.sway, g * held.heave, g * held.pitch,
                     g * held.yaw).clamped()

    def clear_hold(self) -> None:
        """End an input hold, silently (ArduSub does so on disarm): the sticks act alone."""
        self.hold, self.hold_engaged, self._centred_since_hold = Pilot(), False, True

    def function(self, button: int, shifted: bool) -> int:
        """The function of ``button`` (0-31), its shift function if ``shifted``."""
        return int(self.params[self._names[button][shifted]])

    # ---- to the telemetry --------------------------------------------------------------

    def reports(self, t_s: float) -> list[tuple[str, float]]:
        """The NAMED_VALUE_FLOAT (name, value) pairs to send at board time ``t_s`` s: all of
        them once a :data:`REPORT_PERIOD_S`, and any that changed since it was last sent."""
        lamps, second = self.vehicle.lamps, int(t_s // REPORT_PERIOD_S)
        state = (self.gain, lamps & 0b11, self.hold_engaged)
        if second == self._report_second and state == self._reported_state:
            return []  # the common case, every frame: cheap
        self._reported_state = state
        now = {"PilotGain": self.gain, "Lights1": LIGHT_ON if lamps & 0b01 else 0.0,
               "Lights2": LIGHT_ON if lamps & 0b10 else 0.0,
               "InputHold": 1.0 if self.hold_engaged else 0.0}
        if second != self._report_second:
            self._report_second = second
            due = now
        else:
            due = {name: v for name, v in now.items() if self._sent.get(name) != v}
        self._sent.update(due)
        return list(due.items())

    # ---- the buttons -------------------------------------------------------------------

    def _act(self, buttons: int) -> None:
        pressed = buttons & ~self.held
        self.held = buttons
        if not pressed:
            return
        shift = any(buttons >> b & 1 and self.function(b, False) == js.SHIFT
                    for b in range(js.N_BUTTONS))
        for b in range(js.N_BUTTONS):  # in button order, as ArduSub
            if pressed >> b & 1:
                self._press(b, self.function(b, shift))

    def _press(self, button: int, function: int) -> None:
        v = self.vehicle
        if function in (js.DISABLED, js.SHIFT):
            return
        if function in (js.ARM, js.DISARM, js.ARM_TOGGLE):
            on = not v.armed if function == js.ARM_TOGGLE else function == js.ARM
            if on != v.armed:
                result, reason = v.arm(on)
                if result == mavlink.MAV_RESULT_ACCEPTED:
                    self._say(f"{reason} by joystick")
                else:
                    self._refuse(reason)
        elif function in _MODES:
            refused = v.set_mode(_MODES[function], reason="by joystick")
            if refused:
                self._refuse(refused)
        elif function in _LAMPS:
            bit, how = _LAMPS[function]
            v.lamps = _switched(v.lamps, bit, how)
        elif function in _RELAYS:
            n, how = _RELAYS[function]
            v.relays = _switched(v.relays, 1 << (n - 1), how)
            self._say(f"relay {n} {'on' if v.relays >> (n - 1) & 1 else 'off'} by joystick")
        elif function in (js.GAIN_INC, js.GAIN_DEC):
            self._step_gain(+1 if function == js.GAIN_INC else -1)
        elif function == js.GAIN_TOGGLE:
            self._low_gain = not self._low_gain
            lo, hi, _ = gain_limits(self.params)
            self.gain = min(hi, max(lo, TOGGLE_GAINS[0 if self._low_gain else 1]))
            self._say(f"#Gain: {self.gain * 100:.0f}%")
        elif function == js.INPUT_HOLD_SET:
            self._set_hold()
        else:  # only a registry filled around its checks gets here
            self._refuse(f"button {button}: {js.function_name(function)} is not available")

    # ---- gain and hold -----------------------------------------------------------------

    def _step_gain(self, direction: int) -> None:
        lo, hi, steps = gain_limits(self.params)
        if steps == 1:
            gain = self.params["JS_GAIN_DEFAULT"]
        else:
            gain = self.gain + direction * (hi - lo) / (steps - 1)
        self.gain = round(min(hi, max(lo, gain)), 9)  # no float dust in the announcements
        self._say(f"#Gain is {self.gain * 100:.0f}%")

    def _keep_gain_within_limits(self) -> None:
        if self.params.version == self._limits_version:
            return
        self._limits_version = self.params.version
        lo, hi, _ = gain_limits(self.params)
        gain = min(hi, max(lo, self.gain))
        if gain != self.gain:
            self.gain = gain
            self._say(f"#Gain is {gain * 100:.0f}%")

    def _set_hold(self) -> None:
        if not self.vehicle.armed:
            self._refuse("input hold refused: disarmed")
            return
        last, xy, z = self._last_sticks, HOLD_DEADBAND_XY, HOLD_DEADBAND_Z
        self.hold = Pilot(surge=last.surge if abs(last.surge) > xy else 0.0,
                          sway=last.sway if abs(last.sway) > xy else 0.0,
                          heave=last.heave if abs(last.heave) > z else 0.0)
        was_engaged = self.hold_engaged
        self.hold_engaged = bool(self.hold.surge or self.hold.sway or self.hold.heave)
        if self.hold_engaged:
            self._say("#Input Hold Set")
        elif was_engaged:
            self._say("#Input Hold Disabled")
        self._centred_since_hold = not self.hold_engaged

    def _held(self, sticks: Pilot) -> Pilot:
        """The sticks with the input hold: the trims alone until surge, sway and heave were
        centred after the press, then the sticks plus the trims."""
        h = self.hold
        if not self._centred_since_hold:
            self._centred_since_hold = (abs(sticks.surge) < HOLD_DEADBAND_XY
                                        and abs(sticks.sway) < HOLD_DEADBAND_XY
                                        and abs(sticks.heave) < HOLD_DEADBAND_Z)
            return replace(sticks, surge=h.surge, sway=h.sway, heave=h.heave)
        if not self.hold_engaged:
            return sticks
        return replace(sticks, surge=sticks.surge + h.surge, sway=sticks.sway + h.sway,
                       heave=sticks.heave + h.heave)

    # ---- saying ------------------------------------------------------------------------

    def _say(self, text: str) -> None:
        self.vehicle.statustext(text, mavlink.MAV_SEVERITY_INFO)

    def _refuse(self, reason: str) -> None:
        self.vehicle.counters.commands_refused += 1
        self.vehicle.statustext(reason, mavlink.MAV_SEVERITY_WARNING)
