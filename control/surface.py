"""Emergency surfacing, the failsafe action (SPEC §2.2): stop, level, rise, then stop the motors.

- no translation: surge and sway demands are zero;
- pitch is held level by a PD on the estimated pitch (SURF_PITCH_KP, SURF_PITCH_KD), and
  the yaw rate is damped, through the same model-based τ and allocation as the LQ mode;
- the vehicle rises at SURF_RATE (m/s) by a P loop on the depth rate (SURF_RATE_K);
- above SURF_DEPTH every motor stops (it is slightly buoyant and floats up the rest).

Roll cannot be controlled: the CB above the CG keeps it upright.  The model-based part is
deliberately small (weight, buoyancy and damping feed-forward), so surfacing still works with
a model that is off.
"""

from __future__ import annotations

from control.lq import LQController
from control.types import Output, References
from rovlink.params import ParamRegistry
from rovlink.state import Estimate
from rovlink.vehicle import Vehicle


class SurfaceController:
    """Level and rise; motors stop at the surface.

    Parameters
    ----------
    params : ParamRegistry
        ``surface`` group.
    vehicle : Vehicle
    """

    def __init__(self, params: ParamRegistry, vehicle: Vehicle) -> None:
        self.params, self.vehicle = params, vehicle
        self._lq = LQController(params, vehicle)  # for its exact linearization and allocation
        self.at_surface = False

    def step(self, est: Estimate, dt: float) -> Output:
        """One step of ``dt`` s of emergency surfacing."""
        stop = [self.vehicle.code_stop] * 5
        if not est.finite():
            return Output(stop, fault="estimate not finite: motors stopped")
        p = self.params
        self.at_surface = est.depth_m < p["SURF_DEPTH"]
        if self.at_surface:
            return Output(stop)
        d_ddot = p["SURF_RATE_K"] * (-p["SURF_RATE"] - est.depth_rate_m_s)
        th_ddot = -p["SURF_PITCH_KP"] * est.pitch_rad - p["SURF_PITCH_KD"] * est.q_rad_s
        psi_ddot = -p["SURF_PITCH_KD"] * est.r_rad_s  # damp the turn, hold no heading
        refs = References(depth=est.depth_m, pitch=0.0, yaw=est.yaw_rad)
        tau6 = self._lq.tau_for(est, refs, [d_ddot, th_ddot, psi_ddot])
        tau = [0.0, 0.0, tau6[2], tau6[4], tau6[5]]  # no surge, no sway
        codes = self._lq.allocator.codes(tau, est.v_bus_v)
        return Output(codes, tau, self._lq.allocator.saturated)
