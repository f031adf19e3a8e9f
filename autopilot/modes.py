"""The flight modes, one class each: what a mode needs, who drives it, what flies it.

A mode is a number of the dialect's ROV_CUSTOM_MODE (``rovlink/dialect/rov.xml``: ArduSub's
numbers for the modes we share) and a class here with

- ``holds``: a controller holds the attitude, so the mode needs a healthy estimate to be
  entered, starts its references from where the vehicle is, and lets an onboard generator
  move them.  The dialect says which modes hold (``rovlink.protocol.HOLDING_MODES``), so that
  the stations, which cannot import this module, name the controller with the same modes;
- ``pilot_drives``: the sticks fly the vehicle (the pilot-input failsafe watches them);
- ``manual_input``: HEARTBEAT says MAV_MODE_FLAG_MANUAL_INPUT_ENABLED (else
  STABILIZE_ENABLED);
- ``joystick``: the joystick function (``BTNn_FUNCTION``) that asks for it, if any;
- :meth:`Mode.controller`, the ROV_CONTROLLER that flies it;
- :meth:`Mode.refusal`, why it cannot be entered now ("" if it can);
- :meth:`Mode.run`, one frame of it: the motor codes.

:meth:`autopilot.node.Autopilot.set_mode` is the one way into a mode, for the ground stations,
the joystick's buttons, the failsafes and the tests; only a failsafe forces it past
:meth:`Mode.refusal`. A new mode is a class here, listed in :data:`MODES`, and its entry in
the dialect (a test fails if the two differ).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

from control.manual import motor_codes
from control.types import Output
from rovcore import jsbutton as js
from rovlink.protocol import HOLDING_MODES, MODE_NAMES, mavlink

if TYPE_CHECKING:  # (the node flies the modes; they read it, never import it)
    from autopilot.node import Autopilot
    from rovcore.params import ParamRegistry

__all__ = ["MODES", "MODE_LIST", "AltHold", "Manual", "Mode", "Stabilize", "Surface", "MANUAL",
           "STABILIZE", "ALT_HOLD", "SURFACE"]

MANUAL = mavlink.ROV_MODE_MANUAL
STABILIZE = mavlink.ROV_MODE_STABILIZE
ALT_HOLD = mavlink.ROV_MODE_ALT_HOLD
SURFACE = mavlink.ROV_MODE_SURFACE
CTL_LQ = 1  #: CTL_TYPE of the LQ controller (0: PID)


class Mode:
    """A flight mode (module docstring); the subclasses are the modes."""

    number: ClassVar[int]
    pilot_drives: ClassVar[bool] = False
    manual_input: ClassVar[bool] = False
    joystick: ClassVar[int | None] = None

    @property
    def name(self) -> str:
        """The dialect's name (``"ALT_HOLD"``)."""
        return MODE_NAMES[self.number]

    @property
    def holds(self) -> bool:
        """Whether a controller holds the attitude (module docstring), as the dialect says."""
        return self.number in HOLDING_MODES

    def controller(self, params: ParamRegistry) -> int:
        """The ROV_CONTROLLER that flies this mode under ``params``."""
        raise NotImplementedError

    def refusal(self, healthy: bool, unhealthy_reason: str) -> str:
        """Why the mode cannot be entered with an estimate that is ``healthy`` or not (for
        ``unhealthy_reason``); "" if it can."""
        if self.holds and not healthy:
            return "mode refused: estimator unhealthy: " + unhealthy_reason
        return ""

    def run(self, ap: Autopilot, dt: float) -> Output:
        """One armed frame of the mode, ``dt`` s after the last: the motor codes."""
        raise NotImplementedError


class Manual(Mode):
    """Every motor from the operator: the sticks through the mixer, or the per-motor sliders
    (ROV_MOTOR_MANUAL) while they are fresh."""

    number = MANUAL
    pilot_drives = True
    manual_input = True
    joystick = js.MODE_MANUAL

    def controller(self, params: ParamRegistry) -> int:
        return mavlink.ROV_CONTROLLER_MANUAL

    def run(self, ap: Autopilot, dt: float) -> Output:
        refi, est = ap.refi, ap.est
        motors_fresh = ap.t_s - refi.manual_motors_t_s <= ap.params["FS_PILOT_TIMEOUT"]
        if refi.manual_motors is not None and motors_fresh:
            return motor_codes(ap.vehicle, refi.manual_motors, est.v_bus_v)
        return ap.mixer.step(refi.pilot, est.v_bus_v if est.finite() else math.nan)


class Stabilize(Mode):
    """Pitch and heading held by the decentralized controller; the pilot drives heave and
    translation."""

    number = STABILIZE
    pilot_drives = True
    joystick = js.MODE_STABILIZE

    def controller(self, params: ParamRegistry) -> int:
        return mavlink.ROV_CONTROLLER_PID

    def run(self, ap: Autopilot, dt: float) -> Output:
        refs = ap.refi.current(ap.t_s, ap.est, dt)
        return ap.dec.step(ap.est, refs, ap.refi.pilot, dt, hold_depth=False)


class AltHold(Mode):
    """Depth and attitude held by the controller CTL_TYPE chooses; the sticks move the
    references."""

    number = ALT_HOLD
    joystick = js.MODE_DEPTH_HOLD

    def controller(self, params: ParamRegistry) -> int:
        return (mavlink.ROV_CONTROLLER_LQ if params["CTL_TYPE"] == CTL_LQ
                else mavlink.ROV_CONTROLLER_PID)

    def run(self, ap: Autopilot, dt: float) -> Output:
        refs = ap.refi.current(ap.t_s, ap.est, dt)
        if ap.flying == mavlink.ROV_CONTROLLER_LQ:
            return ap.lq.step(ap.est, refs, dt)
        return ap.dec.step(ap.est, refs, ap.refi.pilot, dt, hold_depth=True)


class Surface(Mode):
    """The emergency action: stop translating, level, rise to the surface."""

    number = SURFACE

    def controller(self, params: ParamRegistry) -> int:
        return mavlink.ROV_CONTROLLER_SURFACE

    def run(self, ap: Autopilot, dt: float) -> Output:
        return ap.surface.step(ap.est, dt)


#: Every mode by its number.
MODES: dict[int, Mode] = {m.number: m for m in (Manual(), Stabilize(), AltHold(), Surface())}
#: The modes, for a refusal of an unknown one (under 50 characters with "no mode N: ").
MODE_LIST = "use " + " ".join(m.name for _, m in sorted(MODES.items()))
