"""The reference interface: the one place that holds the mode and every reference.

It sits between communication and control (docs/vehicle.md, "Reference interface"):

- the autopilot hands it what arrives from the surface — mode changes, ``ROV_DEC_REF`` and
  ``ROV_LQ_REF``, the operator's sticks (MANUAL_CONTROL) and per-motor commands;
- the controllers ask it for the references of this frame (:meth:`ReferenceInterface.current`);
- the autopilot reports its content back to the surface (:meth:`dec_ref_message`,
  :meth:`lq_ref_message`).

**Plug-in point for autonomy.**  A trajectory generator is any callable
``generator(t_s, estimate, references) -> References``; set it with :meth:`set_generator` and
it is asked every frame in the stabilised modes, after the operator's input, so onboard
trajectory generation (the SAUC-E goal) plugs in here without touching the links or the
controllers.  Whatever it returns is clamped to the limits like any other reference.

**Modes** are ArduSub's numbers (ROV_CUSTOM_MODE), each a class of :mod:`autopilot.modes`,
which says what it holds and which controller flies it (:attr:`ReferenceInterface.controller`
asks it). STABILIZE is always flown by the PID controller, with its depth loop off: the LQ
design holds depth as one of its states and has no attitude-only form.

With LQ the sticks move the references (yaw and pitch at up to REF_RATE_MAX, depth at up to
REF_SPEED_MAX, surge and sway speed feed-forward directly); the PID controller adds the sticks
itself (docs/vehicle.md, "Decentralized controller"), so they pass through untouched.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

from autopilot.modes import MANUAL, MODES, Mode
from control.config import RefLimits
from control.types import Pilot, References
from rovcore.kinematics import wrap_pi
from rovcore.params import ParamRegistry
from rovcore.state import Estimate
from rovlink.protocol import mavlink

Generator = Callable[[float, Estimate, References], References]


class ReferenceInterface:
    """Mode, references and operator input, with their limits.

    Parameters
    ----------
    params : ParamRegistry
        The ``ref`` group gives the limits.
    """

    def __init__(self, params: ParamRegistry) -> None:
        self.params = params
        self.mode = MANUAL
        self.refs = References()
        self.pilot = Pilot()
        self.pilot_t_s = -math.inf  #: when the last MANUAL_CONTROL arrived, board time s
        self.manual_motors: list[float] | None = None  #: per-motor thrust fractions
        self.manual_motors_t_s = -math.inf
        self.generator: Generator | None = None
        self._limits, self._limits_version = RefLimits.from_params(params), params.version

    @property
    def limits(self) -> RefLimits:
        """The references' limits, as the registry has them now (rebuilt when it changed)."""
        if self._limits_version != self.params.version:
            self._limits = RefLimits.from_params(self.params)
            self._limits_version = self.params.version
        return self._limits

    # ---- from the surface ----------------------------------------------------------------

    def set_mode(self, mode: int, est: Estimate | None) -> None:
        """Enter ``mode``; a stabilised mode starts from where the vehicle is, so nothing jumps."""
        if MODES[mode].holds and est is not None and est.finite():
            self.refs = References(depth=max(0.0, est.depth_m), pitch=0.0, yaw=est.yaw_rad)
        self.mode = mode

    def set_dec_ref(self, msg) -> list[str]:
        """Take a ROV_DEC_REF; return one message per value that had to be clamped."""
        flags = msg.flags
        refs = replace(self.refs, pitch=msg.pitch, yaw=msg.yaw, depth=msg.depth, d_dot=msg.d_dot,
                       u=msg.n_dot, v=msg.e_dot,
                       pitch_rate=msg.pitch_rate if flags & mavlink.ROV_DEC_REF_PITCH_IS_RATE
                       else None,
                       yaw_rate=msg.yaw_rate if flags & mavlink.ROV_DEC_REF_YAW_IS_RATE else None)
        self.refs, notes = refs.clamped(self.limits)
        return notes

    def set_lq_ref(self, msg) -> list[str]:
        """Take a ROV_LQ_REF; return one message per value that had to be clamped."""
        refs = replace(self.refs, depth=msg.d, pitch=msg.theta, yaw=msg.psi, u=msg.u, v=msg.v,
                       pitch_rate=None, yaw_rate=None)
        self.refs, notes = refs.clamped(self.limits)
        return notes

    def set_pilot(self, pilot: Pilot, t_s: float) -> None:
        """The operator's sticks at board time ``t_s``."""
        self.pilot, self.pilot_t_s = pilot.clamped(), t_s

    def set_manual_motors(self, thrust, t_s: float) -> None:
        """Per-motor thrust fractions from the GCS sliders at board time ``t_s``."""
        self.manual_motors = [0.0 if not math.isfinite(f) else max(-1.0, min(1.0, f))
                              for f in thrust]
        self.manual_motors_t_s = t_s

    def set_generator(self, generator: Generator | None) -> None:
        """Install (or remove, with None) an onboard trajectory generator."""
        self.generator = generator

    # ---- to the controllers --------------------------------------------------------------

    @property
    def flight_mode(self) -> Mode:
        """The current mode's class (:mod:`autopilot.modes`)."""
        return MODES[self.mode]

    @property
    def controller(self) -> int:
        """The ROV_CONTROLLER that flies the current mode."""
        return MODES[self.mode].controller(self.params)

    def current(self, t_s: float, est: Estimate, dt: float) -> References:
        """The references for this frame (sticks applied with LQ, generator asked)."""
        if self.controller == mavlink.ROV_CONTROLLER_LQ and est.finite():
            lim, s, r = self.limits, self.pilot, self.refs
            rate, speed = lim.rate_max_rad_s, lim.speed_max_m_s
            if s.heave:
                r.depth = max(0.0, min(lim.depth_max_m, r.depth + s.heave * speed * dt))
            if s.yaw:
                r.yaw = wrap_pi(r.yaw + s.yaw * rate * dt)
            if s.pitch:
                pmax = lim.pitch_max_rad
                r.pitch = max(-pmax, min(pmax, r.pitch + s.pitch * rate * dt))
            r.u, r.v = s.surge * speed, s.sway * speed
        if self.generator is not None and MODES[self.mode].holds:
            self.refs, _ = self.generator(t_s, est, self.refs).clamped(self.limits)
        return self.refs

    # ---- back to the surface -------------------------------------------------------------

    def dec_ref_message(self, mav, system_id: int):
        """ROV_DEC_REF with what the decentralized controller is given now."""
        r = self.refs
        flags = (mavlink.ROV_DEC_REF_PITCH_IS_RATE if r.pitch_rate is not None else 0) | (
            mavlink.ROV_DEC_REF_YAW_IS_RATE if r.yaw_rate is not None else 0)
        return mav.rov_dec_ref_encode(system_id, 0, flags, r.pitch, r.yaw, r.pitch_rate or 0.0,
                                      r.yaw_rate or 0.0, r.u, r.v, r.d_dot, r.depth)

    def lq_ref_message(self, mav, system_id: int):
        """ROV_LQ_REF with what the LQ controller is given now (n, e are not estimated: NaN)."""
        r = self.refs
        return mav.rov_lq_ref_encode(system_id, 0, math.nan, math.nan, r.depth, r.pitch, r.yaw,
                                     r.u, r.v)
