"""The decentralized controller of the original design (docs/vehicle.md,
"Decentralized controller").

- PID on the **pitch rate** and the **yaw rate** (body q and r from the gyro) against rate
  references; an angle reference becomes a rate reference through a P loop
  (DEC_PITCH_P, DEC_YAW_P), unless the reference gives the rate itself;
- P on **depth** (DEC_DEPTH_KP), with the depth rate ż as an option (DEC_DEPTH_KD, the
  original's suggestion to investigate), and an optional integral (DEC_DEPTH_KI, 0 = the
  original's pure P);
- a **switch**: while the operator commands up or down (|heave| > DEC_HEAVE_DB) the depth
  loop is off, and the depth reference follows the vehicle, so letting go holds the new depth;
- the operator's translation commands are **added** to the controller outputs;
- the rear motors are scaled by **α_r** (DEC_ALPHA_R) for their longer lever arms.

Outputs are thrust fractions f ∈ [-1, 1] per motor (f = F/F_max).  Thrust is quadratic in the
motor voltage, so the voltage is V_bus·sign(f)·√|f|: the loops then see a linear actuator and
their gains mean the same at every operating point.  Signs: + heave pushes down, + pitch
noses up (fore vertical up, aft vertical down), + yaw turns the nose to starboard.
"""

from __future__ import annotations

from control.allocation import volts_of_fraction, volts_to_codes
from control.config import DecConfig
from control.pid import PID
from control.types import Output, Pilot, References
from rovcore.kinematics import wrap_pi
from rovcore.params import ParamRegistry
from rovcore.state import Estimate
from rovcore.vehicle import Vehicle

T, YF, YR, ZF, ZR = range(5)


class DecentralizedController:
    """PID on pitch and yaw rate, P on depth, mixed straight onto the five motors.

    Parameters
    ----------
    config : DecConfig
        The gains; :meth:`configure` changes them.
    vehicle : Vehicle
        Code range and stop code.
    """

    def __init__(self, config: DecConfig, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.pitch_pid = PID(0.0)
        self.yaw_pid = PID(0.0)
        self.depth_integral = 0.0
        self.depth_hold: float | None = None  # depth the loop holds after the operator let go
        self.depth_loop_on = True
        self._ref_depth_seen: float | None = None
        self.u_filtered = [0.0, 0.0]  #: the (yaw, depth) loops' outputs after DEC_OUT_TAU
        self.configure(config)

    @classmethod
    def from_params(cls, params: ParamRegistry, vehicle: Vehicle) -> DecentralizedController:
        """A controller with the registry's gains now (a snapshot: it does not follow the
        registry; the node calls :meth:`configure` when the registry changes)."""
        return cls(DecConfig.from_params(params), vehicle)

    def configure(self, config: DecConfig) -> None:
        """Fly with ``config`` from the next step on; integrals and filters are kept."""
        self.config = c = config
        self.pitch_pid.kp, self.pitch_pid.ki, self.pitch_pid.kd = (
            c.pitch_rate_kp, c.pitch_rate_ki, c.pitch_rate_kd)
        self.yaw_pid.kp, self.yaw_pid.ki, self.yaw_pid.kd = (
            c.yaw_rate_kp, c.yaw_rate_ki, c.yaw_rate_kd)
        for pid in (self.pitch_pid, self.yaw_pid):
            pid.out_limit, pid.i_limit = 1.0, c.i_limit

    def reset(self, est: Estimate | None = None) -> None:
        """Forget integrals and the held depth (on entering the mode)."""
        self.pitch_pid.reset()
        self.yaw_pid.reset()
        self.depth_integral = 0.0
        self.depth_hold = None if est is None else est.depth_m
        self._ref_depth_seen = None
        self.u_filtered = [0.0, 0.0]

    def step(self, est: Estimate, refs: References, pilot: Pilot, dt: float,
             hold_depth: bool = True) -> Output:
        """One control step of ``dt`` s: motor codes for the estimate, references and sticks.

        ``hold_depth`` False keeps the depth loop off, so the operator's heave alone moves the
        vehicle vertically (ArduSub's STABILIZE: attitude held, depth not).
        """
        if not est.finite():
            return Output([self.vehicle.code_stop] * 5, fault="estimate not finite: motors stopped")
        c = self.config
        pilot = pilot.clamped()
        max_rate = c.rate_max_rad_s

        pitch_rate_ref = refs.pitch_rate if refs.pitch_rate is not None else (
            c.pitch_p * (refs.pitch - est.pitch_rad))
        yaw_rate_ref = refs.yaw_rate if refs.yaw_rate is not None else (
            c.yaw_p * wrap_pi(refs.yaw - est.yaw_rad))
        pitch_rate_ref = _clip(pitch_rate_ref + pilot.pitch * max_rate, max_rate)
        yaw_rate_ref = _clip(yaw_rate_ref + pilot.yaw * max_rate, max_rate)
        u_pitch = self.pitch_pid.update(pitch_rate_ref, est.q_rad_s, dt)
        u_yaw = self.yaw_pid.update(yaw_rate_ref, est.r_rad_s, dt)

        # The depth loop, and the switch that turns it off while the operator moves vertically.
        if refs.depth != self._ref_depth_seen:  # a new reference from the surface wins
            self.depth_hold, self._ref_depth_seen = refs.depth, refs.depth
        self.depth_loop_on = hold_depth and abs(pilot.heave) <= c.heave_deadband
        u_depth = 0.0
        if not self.depth_loop_on or self.depth_hold is None:
            self.depth_hold = est.depth_m  # follow the vehicle; hold where the operator lets go
            self.depth_integral = 0.0
        else:
            e = self.depth_hold - est.depth_m
            u_depth = c.depth_kp * e
            if c.depth_use_rate:
                u_depth -= c.depth_kd * (est.depth_rate_m_s - refs.d_dot)
            ki = c.depth_ki
            if ki > 0 and abs(u_depth + self.depth_integral) < 1.0:  # conditional integration
                self.depth_integral = _clip(self.depth_integral + ki * e * dt, c.i_limit)
            u_depth += self.depth_integral

        # A first-order low-pass on the yaw and depth loops' outputs (not on the pilot's): the
        # gyro's and the depth rate's noise reach the thrusters through K_p and K_d otherwise.
        # Not on pitch: there its lag cost overshoot (1.6 % -> 9.8 % on a 10 deg step) for
        # little quiet, the vertical thrusters being well off the stop code.
        tau = c.out_tau_s
        if tau > 0.0:
            k = dt / (tau + dt)
            uf = self.u_filtered
            uf[0] += k * (u_yaw - uf[0])
            uf[1] += k * (u_depth - uf[1])
            u_yaw, u_depth = uf
        alpha = c.alpha_r
        heave = u_depth + pilot.heave
        f = [0.0] * 5
        f[T] = pilot.surge
        f[YF] = pilot.sway + u_yaw
        f[YR] = alpha * (pilot.sway - u_yaw)
        f[ZF] = heave - u_pitch
        f[ZR] = alpha * (heave + u_pitch)
        saturated = any(abs(x) > 1.0 for x in f)
        v_bus = est.v_bus_v
        volts = [volts_of_fraction(x, v_bus) for x in f]
        # No reversal guard here (control.allocation.ReversalGuard): the rate loops' integrators
        # wind through the dead zone it makes and limit-cycle.
        return Output(volts_to_codes(self.vehicle, volts, v_bus), saturated=saturated)

def _clip(x: float, limit: float) -> float:
    return max(-limit, min(limit, x))
