"""LQ control on exact linearization of Fossen's model (SPEC §7.3, eqs. 7.6–7.23).

**Exact (feedback) linearization.**  For a wanted acceleration of the controlled outputs,
the thrust is computed from the same model the simulator integrates (``rovlink.model``):

    τ = M a^b + C(ν) ν + D(ν) ν + g(η),      a^b = J⁻¹(a^n − J̇ ν)            (7.6–7.12)

which turns depth d, pitch θ and yaw ψ into decoupled double integrators η̈_i = a_i^n.  The
surge and sway speeds are not measured onboard (no DVL; n and e drift), so they enter as
feed-forward: ν uses the reference speeds u_ref, v_ref, and the body accelerations u̇ = v̇ = 0;
w follows from the measured depth rate.  Roll is not controllable (K is dropped before the
allocation); its passive stability is enough.

**Per-DOF LQ.**  For J_i = ½∫((η_ri − η_i)² + λ1 η̇_i² + λ2 a_i²) the optimal law is

    a_i = K_p (η_ri − η_i) − K_d η̇_i + K_I ∫(η_ri − η_i),
    K_p = (1/λ2)^½,   K_d = (2 (1/λ2)^½ + λ1/λ2)^½                                 (7.21)

with K_I by the original's rule K_I = K_p/(5 K_d) (7.23) or from T_i = 4 T_d
(K_I = K_p²/(4 K_d)), chosen by LQ_KI_RULE.  The integral only runs while |η_r − η| is
within a bound (conditional integration, LQ_IBND_*).  With LQ_FULL = 1 the gains come instead
from the Riccati equation of the augmented system ξ = (∫e, e, ė), with a weight LQ_QI_* on
the integral state and the derivative penalty Q3 (LQ_Q3_*) as the cross term 2 ė Q3 a,
L = R⁻¹(BᵀS + Nᵀ) (7.16–7.17), solved by ``scipy.linalg.solve_continuous_are``.

Worth knowing: for one DOF, 2 ė Q3 ë = Q3 d(ė²)/dt is a total derivative, so its integral
depends only on the end points and the cross term cannot change the optimal gains (a test
shows it).  What the full LQ changes is the integral gain, which it derives from LQ_QI_*
instead of the rule of thumb (7.23).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_are

from control.allocation import Allocator
from control.types import Output, References
from rovlink import model
from rovlink.kinematics import wrap_pi
from rovlink.params import ParamRegistry
from rovlink.state import Estimate
from rovlink.vehicle import Vehicle

AXES = ("D", "TH", "PSI")  # parameter suffixes: depth, pitch, yaw


@dataclass(frozen=True)
class Gains:
    """Per-DOF gains of a_i = K_p e − K_d η̇ + K_I ∫e (1/s², 1/s, 1/s³)."""

    kp: float
    kd: float
    ki: float


def closed_form_gains(lam1: float, lam2: float, ki_rule: int = 0) -> Gains:
    """Gains of (7.21) for weights λ1 (on η̇², s²) and λ2 (on a², s⁴); K_I by the rule.

    ``ki_rule`` 0: K_I = K_p/(5 K_d) (7.23); 1: T_i = 4 T_d, so K_I = K_p²/(4 K_d).
    """
    kp = math.sqrt(1.0 / lam2)
    kd = math.sqrt(2.0 * kp + lam1 / lam2)
    ki = kp / (5.0 * kd) if ki_rule == 0 else kp * kp / (4.0 * kd)
    return Gains(kp, kd, ki)


def riccati_gains(lam1: float, lam2: float, q3: float = 0.0, q_int: float = 0.0) -> Gains:
    """LQ gains from the Riccati equation for one double integrator.

    State ξ = (∫e, e, ė) with e = η − η_r, input a = ë; cost
    ∫ (q_int (∫e)² + e² + λ1 ė² + λ2 a² + 2 q3 ė a) dt.  With q_int = 0 the integral state is
    left out (its gain is 0) and, with q3 = 0, the result equals :func:`closed_form_gains`.
    """
    if q_int > 0:
        A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
        B = np.array([[0.0], [0.0], [1.0]])
        Q = np.diag([q_int, 1.0, lam1])
        N = np.array([[0.0], [0.0], [q3]])
    else:
        A = np.array([[0.0, 1.0], [0.0, 0.0]])
        B = np.array([[0.0], [1.0]])
        Q = np.diag([1.0, lam1])
        N = np.array([[0.0], [q3]])
    R = np.array([[lam2]])
    S = solve_continuous_are(A, B, Q, R, s=N)
    L = np.linalg.solve(R, B.T @ S + N.T).ravel()
    if q_int > 0:
        return Gains(kp=L[1], kd=L[2], ki=L[0])
    return Gains(kp=L[0], kd=L[1], ki=0.0)


class LQController:
    """Depth, pitch and yaw by LQ on the exactly linearized model.

    Parameters
    ----------
    params : ParamRegistry
        Weights and bounds in the ``lq`` group (re-read when the registry changes).
    vehicle : Vehicle
        The model used for the linearization and the allocation.
    """

    def __init__(self, params: ParamRegistry, vehicle: Vehicle) -> None:
        self.params, self.vehicle = params, vehicle
        self.allocator = Allocator(vehicle)
        self.dyn = model.Dynamics(vehicle)
        self._nu_dot = self.dyn.nu_dot_floats
        self.gains: dict[str, Gains] = {}
        self._ibnd: dict[str, float] = {}  # LQ_IBND_<axis>, read with the gains
        self.integral = {axis: 0.0 for axis in AXES}
        self._version = -1
        self.last_accel = (0.0, 0.0, 0.0)  #: the last wanted (d̈, θ̈, ψ̈), for tests and logs

    def _configure(self) -> None:
        p = self.params
        rule = int(p["LQ_KI_RULE"])
        for axis in AXES:
            lam1, lam2 = p[f"LQ_LAM1_{axis}"], p[f"LQ_LAM2_{axis}"]
            if p["LQ_FULL"] > 0.5:  # the full LQ: integral weight and derivative cross term
                self.gains[axis] = riccati_gains(lam1, lam2, p[f"LQ_Q3_{axis}"],
                                                 p[f"LQ_QI_{axis}"])
            else:
                self.gains[axis] = closed_form_gains(lam1, lam2, rule)
            self._ibnd[axis] = p[f"LQ_IBND_{axis}"]
        self._version = p.version

    def reset(self) -> None:
        """Forget the integrals (on entering the mode)."""
        self.integral = {axis: 0.0 for axis in AXES}

    def accelerations(self, est: Estimate, refs: References, dt: float) -> tuple:
        """The wanted (d̈, θ̈, ψ̈) from the per-DOF laws, m/s² and rad/s²."""
        if self._version != self.params.version:
            self._configure()
        ibnd = self._ibnd
        sphi, cphi, cth = math.sin(est.roll_rad), math.cos(est.roll_rad), math.cos(est.pitch_rad)
        # Euler-angle rates from the body rates, Θ̇ = T(Θ) ω (the pitch and yaw rows).
        theta_dot = cphi * est.q_rad_s - sphi * est.r_rad_s
        psi_dot = (sphi * est.q_rad_s + cphi * est.r_rad_s) / cth
        errors = (refs.depth - est.depth_m, refs.pitch - est.pitch_rad,
                  wrap_pi(refs.yaw - est.yaw_rad))
        rates = (est.depth_rate_m_s, theta_dot, psi_dot)
        out = []
        for axis, e, rate in zip(AXES, errors, rates, strict=True):
            g = self.gains[axis]
            if abs(e) < ibnd[axis]:  # conditional integration: anti-windup
                self.integral[axis] += e * dt
            out.append(g.kp * e - g.kd * rate + g.ki * self.integral[axis])
        self.last_accel = tuple(out)
        return self.last_accel

    def tau_for(self, est: Estimate, refs: References, accel) -> list[float]:
        """Exact linearization: the 6-DOF τ that gives ``accel`` = (d̈, θ̈, ψ̈), N and N m.

        τ = M a^b + C(ν)ν + D(ν)ν + g(η), evaluated as M (a^b − ν̇₀) where ν̇₀ is the model's
        acceleration with no thrust (``Dynamics.nu_dot_floats``, the simulator's own model):
        the same equation, on floats, because this runs every 10 ms on a slow onboard PC.
        """
        d_dd, th_dd, psi_dd = accel
        p_, q_, r_ = est.p_rad_s, est.q_rad_s, est.r_rad_s
        sphi, cphi = math.sin(est.roll_rad), math.cos(est.roll_rad)
        sth, cth = math.sin(est.pitch_rad), math.cos(est.pitch_rad)
        # Third row of R_nb(Θ): the NED down axis in body coordinates.
        R20, R21, R22 = -sth, cth * sphi, cth * cphi
        u, v = refs.u, refs.v
        w = (est.depth_rate_m_s - R20 * u - R21 * v) / R22  # from ḋ = R[2]·(u, v, w)
        # Rotational part: Θ̈ = T ω̇ + Ṫ ω, the pitch and yaw rows; roll is not controlled,
        # so ṗ = 0 is asked and (q̇, ṙ) solve the two rows.
        phi_dot = p_ + (sphi * q_ + cphi * r_) * sth / cth
        theta_dot = cphi * q_ - sphi * r_
        tdot_q = -sphi * phi_dot * q_ - cphi * phi_dot * r_
        tdot_r = ((cphi * phi_dot / cth + sphi * sth * theta_dot / cth**2) * q_
                  + (-sphi * phi_dot / cth + cphi * sth * theta_dot / cth**2) * r_)
        a_th, a_psi = th_dd - tdot_q, psi_dd - tdot_r
        q_dot = cphi * a_th + sphi * cth * a_psi  # the inverse of T's lower-right 2x2 block
        r_dot = -sphi * a_th + cphi * cth * a_psi
        # Translational part: hold u and v (u̇ = v̇ = 0) and give d̈ = R[2]·(v̇ + ω × v).
        cx, cy, cz = q_ * w - r_ * v, r_ * u - p_ * w, p_ * v - q_ * u
        w_dot = (d_dd - (R20 * cx + R21 * cy + R22 * cz)) / R22
        nu = (u, v, w, p_, q_, r_)
        free = self._nu_dot((R20, R21, R22), nu, (0.0,) * 6)
        a_b = (0.0, 0.0, w_dot, 0.0, q_dot, r_dot)
        return [m * (a - f) for m, a, f in zip(self.dyn.M_diag, a_b, free, strict=True)]

    def step(self, est: Estimate, refs: References, dt: float) -> Output:
        """One control step of ``dt`` s: motor codes that steer towards ``refs``."""
        if not est.finite():
            return Output([self.vehicle.code_stop] * 5, fault="estimate not finite: motors stopped")
        accel = self.accelerations(est, refs, dt)
        tau6 = self.tau_for(est, refs, accel)
        tau = [tau6[i] for i in model.CONTROLLED_DOF]
        codes = self.allocator.codes(tau, est.v_bus_v)
        return Output(codes, tau, self.allocator.saturated)
