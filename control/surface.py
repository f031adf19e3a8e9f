"""Emergency surfacing, the failsafe action (docs/vehicle.md, "Emergency surfacing"): stop,
level, rise, brake, float.

- no translation: surge and sway demands are zero;
- pitch is held level by a PD on the estimated pitch (SURF_PITCH_KP, SURF_PITCH_KD), and
  the yaw rate is damped, through the same model-based τ and allocation as the LQ mode;
- the vehicle rises at SURF_RATE (m/s) up to SURF_DEPTH (no closer than MIN_BRAKE_M to d_f);
  from there the rate reference falls linearly with the depth, to zero at the floating depth
  d_f, where buoyancy and weight balance with the motors stopped
  (:func:`rovcore.model.floating_depth`);
- the heave channel follows that reference by a P loop on the depth rate (SURF_RATE_K) plus
  the reference's own derivative; so the depth error d − d_f has two real poles, at
  −SURF_RATE/(SURF_DEPTH − d_f) and −SURF_RATE_K, and does not overshoot d_f;
- once nearly still (no faster than the larger of what the ramp asks SURF_STOP_DZ from d_f
  and MIN_STILL_M_S) where the ramp asks no more than that, every motor stops and the vehicle
  floats there; should it sink deeper than where braking starts again, it rises again.  With
  the defaults that place is SURF_STOP_DZ from d_f; with a gentle ramp (SURF_DEPTH far below
  d_f, where MIN_STILL_M_S is the larger) it is farther: 6 cm with SURF_DEPTH at 2 m;
- nearly still for SURF_STOP_S while braking but not near d_f, it is held against its float
  line: the depth estimate reads deep (an air pressure off by 200 Pa is 2 cm; a pressure
  calibration on deck, 13 cm), and pushing on would lift the hull out for good.  It lets go
  of the thrust over one heave period at the float line (:attr:`release_s`), so that the hull
  settles back into the water without bobbing; the thrust is zero by then, and the motors
  stay stopped as above.

Stopping the motors before the vehicle is still would not do: near the surface the hull is a
stiff spring above d_f (the buoyancy it loses as it breaks the surface) and a weak one below
(B − W, 2 N), with little damping, so a vehicle let go at speed bobs for many seconds.

Roll cannot be controlled: the CB above the CG keeps it upright.  The model-based part is
small (weight, buoyancy with the hull's submerged fraction, damping), so surfacing still
works with a model that is off.
"""

from __future__ import annotations

import math

from control.allocation import Allocator
from control.config import SurfaceConfig
from control.lq import ExactLinearization
from control.types import Output, References
from rovcore import model
from rovcore.params import ParamRegistry
from rovcore.state import Estimate
from rovcore.vehicle import Vehicle

#: The shortest braking distance, m: with SURF_DEPTH set at or above d_f the ramp's slope
#: would be infinite or of the wrong sign.
MIN_BRAKE_M = 0.05
#: "Nearly still" is at least this slow, m/s: held still, the estimated depth rate wanders by
#: a few mm/s (with SURF_DEPTH at 2 m, k·SURF_STOP_DZ alone would be 1.6 mm/s).
MIN_STILL_M_S = 0.01


class SurfaceController:
    """Level, rise, brake onto the floating depth; motors stop there.

    Parameters
    ----------
    config : SurfaceConfig
        Rates and gains; :meth:`configure` changes them.
    vehicle : Vehicle
        Its model gives the floating depth and the exact linearization.
    """

    def __init__(self, config: SurfaceConfig, vehicle: Vehicle) -> None:
        self.config, self.vehicle = config, vehicle
        self.linearization = ExactLinearization(vehicle)  # the LQ mode's, with this buoyancy
        self.allocator = Allocator(vehicle)  #: what it flies through: :meth:`Allocator.fly_with` it
        self.floating_depth_m = model.floating_depth(vehicle)  #: d_f, m
        self.at_surface = False  #: floating with the motors stopped
        self.still_s = 0.0  #: how long braking, nearly still and asked to rise faster, s
        self.releasing_s: float | None = None  #: how long it has been letting go, s
        self.release_s = heave_period_s(vehicle)  #: the time it takes to let go, s

    @classmethod
    def from_params(cls, params: ParamRegistry, vehicle: Vehicle) -> SurfaceController:
        """A controller with the registry's values now (a snapshot: the node calls
        :meth:`configure` when the registry changes)."""
        return cls(SurfaceConfig.from_params(params), vehicle)

    def configure(self, config: SurfaceConfig) -> None:
        """Surface with ``config`` from the next step on."""
        self.config = config

    def reset(self) -> None:
        """Start rising again (on entering the mode)."""
        self.at_surface, self.still_s, self.releasing_s = False, 0.0, None

    @property
    def brake_start_m(self) -> float:
        """Where braking starts, m: SURF_DEPTH, but no closer than :data:`MIN_BRAKE_M` below
        d_f; stopped, the motors stay off up to this depth (the one border of both)."""
        return self.floating_depth_m + max(self.config.brake_depth_m - self.floating_depth_m,
                                           MIN_BRAKE_M)

    @property
    def still_m_s(self) -> float:
        """How slow is nearly still, m/s: what the ramp asks SURF_STOP_DZ from d_f, but no
        less than :data:`MIN_STILL_M_S`.  The motors stop where the ramp asks no more."""
        return max(-self.rate_reference(self.floating_depth_m + self.config.stop_dz_m)[0],
                   MIN_STILL_M_S)

    def rate_reference(self, depth_m: float) -> tuple[float, float]:
        """The wanted depth rate at ``depth_m`` and its slope.

        Returns
        -------
        (float, float)
            ḋ_ref in m/s (negative: up) and ∂ḋ_ref/∂d in 1/s: −SURF_RATE deeper than
            SURF_DEPTH, then −SURF_RATE·(d − d_f)/(SURF_DEPTH − d_f) (SURF_DEPTH − d_f at
            least :data:`MIN_BRAKE_M`).
        """
        d_f, top = self.floating_depth_m, self.brake_start_m
        rate = self.config.rate_m_s
        if depth_m >= top:
            return -rate, 0.0
        slope = rate / (top - d_f)
        return -slope * (depth_m - d_f), -slope

    def step(self, est: Estimate, dt: float) -> Output:
        """One step of ``dt`` s of emergency surfacing."""
        stop = [self.vehicle.code_stop] * 5
        if not est.finite():
            return Output(stop, fault="estimate not finite: motors stopped")
        c = self.config
        d, d_dot = est.depth_m, est.depth_rate_m_s
        rate_ref, slope = self.rate_reference(d)
        if self.at_surface:
            # pushed under: rise again; not SURF_DEPTH itself, which may be above d_f
            self.at_surface = d <= self.brake_start_m
        elif d > self.brake_start_m:  # not braking (pushed under while letting go): rise
            self.still_s, self.releasing_s = 0.0, None
        else:
            v = self.still_m_s
            slow = abs(d_dot) <= v
            # Asked up, not going: held against its float line by an estimate that reads deep.
            self.still_s = self.still_s + dt if slow and rate_ref < -v else 0.0
            if self.releasing_s is not None:
                self.releasing_s += dt
            elif self.still_s >= c.stop_s:
                self.releasing_s = 0.0  # let go
            self.at_surface = (slow and abs(rate_ref) <= v) or (
                self.releasing_s is not None and self.releasing_s >= self.release_s)
        if self.at_surface:
            self.still_s, self.releasing_s = 0.0, None
            return Output(stop)
        # d/dt ḋ_ref = slope·ḋ: with it the rate error e = ḋ − ḋ_ref obeys ė = −SURF_RATE_K·e.
        d_ddot = slope * d_dot + c.rate_k * (rate_ref - d_dot)
        th_ddot = -c.pitch_kp * est.pitch_rad - c.pitch_kd * est.q_rad_s
        psi_ddot = -c.pitch_kd * est.r_rad_s  # damp the turn, hold no heading
        refs = References(depth=d, pitch=0.0, yaw=est.yaw_rad)
        buoyancy = self.vehicle.B * model.submerged_fraction(self.vehicle, d)
        tau6 = self.linearization.tau_for(est, refs, [d_ddot, th_ddot, psi_ddot], buoyancy)
        tau = [0.0, 0.0, tau6[2], tau6[4], tau6[5]]  # no surge, no sway
        if self.releasing_s is not None:  # from all of it to none, smoothly
            share = 0.5 * (1.0 + math.cos(math.pi * self.releasing_s / self.release_s))
            tau = [share * x for x in tau]
        codes = self.allocator.codes(tau, est.v_bus_v)
        return Output(codes, tau, self.allocator.saturated)


def heave_period_s(vehicle: Vehicle) -> float:
    """The period of the vehicle's heave oscillation floating at rest at d_f, s.

    2π·√((m − Z_ẇ)/k), with k = B·f′(d_f) the stiffness of the buoyancy B·f(d) the hull keeps
    (:func:`rovcore.model.submerged_fraction`) at the floating depth: about 2.8 s.  A force
    taken away smoothly over this long leaves the floating hull nearly still.

    Parameters
    ----------
    vehicle : Vehicle

    Returns
    -------
    float
        s.
    """
    d_f, h = model.floating_depth(vehicle), 1e-4
    k = vehicle.B * (model.submerged_fraction(vehicle, d_f + h)
                     - model.submerged_fraction(vehicle, d_f - h)) / (2 * h)  # N/m
    return 2 * math.pi * math.sqrt((vehicle.m - vehicle.added_mass[2]) / k)
