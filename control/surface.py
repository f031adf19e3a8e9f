"""Emergency surfacing, the failsafe action (SPEC §2.2): stop, level, rise, brake, float.

- no translation: surge and sway demands are zero;
- pitch is held level by a PD on the estimated pitch (SURF_PITCH_KP, SURF_PITCH_KD), and
  the yaw rate is damped, through the same model-based τ and allocation as the LQ mode;
- the vehicle rises at SURF_RATE (m/s) up to SURF_DEPTH (no closer than MIN_BRAKE_M to d_f);
  from there the rate reference falls linearly with the depth, to zero at the floating depth
  d_f, where buoyancy and weight balance with the motors stopped
  (:func:`rovlink.model.floating_depth`);
- the heave channel follows that reference by a P loop on the depth rate (SURF_RATE_K) plus
  the reference's own derivative; so the depth error d − d_f has two real poles, at
  −SURF_RATE/(SURF_DEPTH − d_f) and −SURF_RATE_K, and does not overshoot d_f;
- once within SURF_STOP_DZ of d_f and nearly still, every motor stops and the vehicle floats
  there; should it sink deeper than where braking starts again, it rises again.

Stopping the motors before the vehicle is still would not do: near the surface the hull is a
stiff spring above d_f (the buoyancy it loses as it breaks the surface) and a weak one below
(B − W, 2 N), with little damping, so a vehicle let go at speed bobs for many seconds.

Roll cannot be controlled: the CB above the CG keeps it upright.  The model-based part is
small (weight, buoyancy with the hull's submerged fraction, damping), so surfacing still
works with a model that is off.
"""

from __future__ import annotations

from control.lq import LQController
from control.types import Output, References
from rovlink import model
from rovlink.params import ParamRegistry
from rovlink.state import Estimate
from rovlink.vehicle import Vehicle

#: The shortest braking distance, m: with SURF_DEPTH set at or above d_f the ramp's slope
#: would be infinite or of the wrong sign.
MIN_BRAKE_M = 0.05


class SurfaceController:
    """Level, rise, brake onto the floating depth; motors stop there.

    Parameters
    ----------
    params : ParamRegistry
        ``surface`` group.
    vehicle : Vehicle
        Its model gives the floating depth and the exact linearization.
    """

    def __init__(self, params: ParamRegistry, vehicle: Vehicle) -> None:
        self.params, self.vehicle = params, vehicle
        self._lq = LQController(params, vehicle)  # for its exact linearization and allocation
        self.floating_depth_m = model.floating_depth(vehicle)  #: d_f, m
        self.at_surface = False  #: floating with the motors stopped

    def reset(self) -> None:
        """Start rising again (on entering the mode)."""
        self.at_surface = False

    @property
    def brake_start_m(self) -> float:
        """Where braking starts, m: SURF_DEPTH, but no closer than :data:`MIN_BRAKE_M` below
        d_f; stopped, the motors stay off up to this depth (the one border of both)."""
        return self.floating_depth_m + max(self.params["SURF_DEPTH"] - self.floating_depth_m,
                                           MIN_BRAKE_M)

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
        rate = self.params["SURF_RATE"]
        if depth_m >= top:
            return -rate, 0.0
        slope = rate / (top - d_f)
        return -slope * (depth_m - d_f), -slope

    def step(self, est: Estimate, dt: float) -> Output:
        """One step of ``dt`` s of emergency surfacing."""
        stop = [self.vehicle.code_stop] * 5
        if not est.finite():
            return Output(stop, fault="estimate not finite: motors stopped")
        p = self.params
        d, d_dot = est.depth_m, est.depth_rate_m_s
        if self.at_surface:
            # pushed under: rise again; not SURF_DEPTH itself, which may be above d_f
            self.at_surface = d <= self.brake_start_m
        else:  # near d_f and nearly still: no faster than the ramp asks SURF_STOP_DZ from it
            d_f, dz = self.floating_depth_m, p["SURF_STOP_DZ"]
            self.at_surface = (abs(d - d_f) <= dz
                               and abs(d_dot) <= -self.rate_reference(d_f + dz)[0])
        if self.at_surface:
            return Output(stop)
        rate_ref, slope = self.rate_reference(d)
        # d/dt ḋ_ref = slope·ḋ: with it the rate error e = ḋ − ḋ_ref obeys ė = −SURF_RATE_K·e.
        d_ddot = slope * d_dot + p["SURF_RATE_K"] * (rate_ref - d_dot)
        th_ddot = -p["SURF_PITCH_KP"] * est.pitch_rad - p["SURF_PITCH_KD"] * est.q_rad_s
        psi_ddot = -p["SURF_PITCH_KD"] * est.r_rad_s  # damp the turn, hold no heading
        refs = References(depth=d, pitch=0.0, yaw=est.yaw_rad)
        buoyancy = self.vehicle.B * model.submerged_fraction(self.vehicle, d)
        tau6 = self._lq.tau_for(est, refs, [d_ddot, th_ddot, psi_ddot], buoyancy)
        tau = [0.0, 0.0, tau6[2], tau6[4], tau6[5]]  # no surge, no sway
        codes = self._lq.allocator.codes(tau, est.v_bus_v)
        return Output(codes, tau, self._lq.allocator.saturated)
