"""LQ control on exact linearization of Fossen's model (docs/vehicle.md,
"LQ controller with exact linearization").

**Exact (feedback) linearization.**  For a wanted acceleration of the controlled outputs,
the thrust is computed from the same model the simulator integrates (``rovcore.model``):

    τ = M a^b + C(ν) ν + D(ν) ν + g(η),      a^b = J⁻¹(a^n − J̇ ν)

which turns depth d, pitch θ and yaw ψ into decoupled double integrators η̈_i = a_i^n.  The
surge and sway speeds are not measured onboard (no DVL; n and e drift), so they enter as
feed-forward: ν uses the reference speeds u_ref, v_ref, and the body accelerations u̇ = v̇ = 0;
w follows from the measured depth rate.  Roll is not controllable (K is dropped before the
allocation); its passive stability is enough.

**Per-DOF LQ.**  For J_i = ½∫((η_ri − η_i)² + λ1 η̇_i² + λ2 a_i²) the optimal law is

    a_i = K_p (η_ri − η_i) − K_d η̇_i + K_I ∫(η_ri − η_i),
    K_p = (1/λ2)^½,   K_d = (2 (1/λ2)^½ + λ1/λ2)^½

with K_I by the original's rule K_I = K_p/(5 K_d) or from T_i = 4 T_d
(K_I = K_p²/(4 K_d)), chosen by LQ_KI_RULE.  The integral only runs while |η_r − η| is
within a bound (conditional integration, LQ_IBND_*).  With LQ_FULL = 1 the gains come instead
from the Riccati equation of the augmented system ξ = (∫e, e, ė), with a weight LQ_QI_* on
the integral state and the derivative penalty Q3 (LQ_Q3_*) as the cross term 2 ė Q3 a,
L = R⁻¹(BᵀS + Nᵀ), solved by ``scipy.linalg.solve_continuous_are``.

**The wanted acceleration as a state** (LQ_RHO_* > 0).  Noise on the estimate (the pressure
sensor's counts, the gyro's noise) goes straight through K_p and K_d into the thrust, and the
square-root map from thrust to voltage magnifies it near zero: the thrusters hum.  With a weight
ρ on the *rate* of the acceleration, each DOF's state becomes ξ = (∫e, e, ė, a) with input
v = ȧ and cost ∫ (q_I (∫e)² + e² + λ1 ė² + λ2 a² + ρ v²) dt:

    A = [[0 1 0 0], [0 0 1 0], [0 0 0 1], [0 0 0 0]],  B = (0, 0, 0, 1)ᵀ,
    Q = diag(q_I, 1, λ1, λ2),  R = ρ,  L = R⁻¹ Bᵀ S,   v = −L ξ,   a ← a + v dt

so the controller integrates its own output: above the loop's bandwidth the noise's gain falls
as 1/ω instead of staying at K_d, and the Riccati design counts the lag this costs (unlike a
filter added after the gains).  q_I = 0 drops the integral state.  ρ = 0 is the static law above.

Worth knowing: for one DOF, 2 ė Q3 ë = Q3 d(ė²)/dt is a total derivative, so its integral
depends only on the end points and the cross term cannot change the optimal gains (a test
shows it).  What the full LQ changes is the integral gain, which it derives from LQ_QI_*
instead of the rule of thumb K_p/(5 K_d).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_are

from control.allocation import Allocator, ReversalGuard
from control.config import AXES, LqConfig
from control.types import Output, References
from rovcore import model
from rovcore.dynamics import Dynamics
from rovcore.kinematics import down_in_body_euler, wrap_pi
from rovcore.params import ParamError, ParamRegistry
from rovcore.state import Estimate
from rovcore.vehicle import Vehicle

#: Fastest closed-loop pole a ρ > 0 design may have, rad/s: a = ∫ȧ is integrated once per
#: 10 ms frame, which follows poles well below the 100 Hz loop's 628 rad/s, not near it.
MAX_POLE_RAD_S = 30.0


class RiccatiError(ValueError):
    """Weights for which the Riccati equation has no stabilizing solution."""


@dataclass(frozen=True)
class RateGains:
    """Gains of v = ȧ = −(l_int ∫e + l_e e + l_rate ė + l_a a), e = η − η_r (1/s⁴ … 1/s)."""

    l_int: float
    l_e: float
    l_rate: float
    l_a: float


@dataclass(frozen=True)
class Gains:
    """Per-DOF gains of a_i = K_p e − K_d η̇ + K_I ∫e (1/s², 1/s, 1/s³)."""

    kp: float
    kd: float
    ki: float


def closed_form_gains(lam1: float, lam2: float, ki_rule: int = 0) -> Gains:
    """Closed-form per-DOF gains for weights λ1 (on η̇², s²) and λ2 (on a², s⁴); K_I by the rule.

    ``ki_rule`` 0: K_I = K_p/(5 K_d), the original's rule; 1: T_i = 4 T_d, so K_I = K_p²/(4 K_d).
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


def rate_weighted_gains(lam1: float, lam2: float, rho: float, q_int: float = 0.0) -> RateGains:
    """LQ gains for one double integrator whose acceleration ``a`` is a state (module docstring).

    Parameters
    ----------
    lam1 : float
        Weight on ė², s².
    lam2 : float
        Weight on a², s⁴.
    rho : float
        Weight on ȧ², s⁶ (> 0).
    q_int : float
        Weight on (∫e)², 1/s²; 0 leaves the integral state out (``l_int`` = 0).

    Raises
    ------
    RiccatiError
        If no stabilizing solution exists or it is not finite (the weights are too extreme).
    """
    n = 4 if q_int > 0 else 3
    A = np.eye(n, k=1)
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    Q = np.diag([q_int, 1.0, lam1, lam2][4 - n:])
    try:
        S = solve_continuous_are(A, B, Q, np.array([[rho]]))
        L = (B.T @ S).ravel() / rho
        poles = np.linalg.eigvals(A - B @ L[None, :])
    except (ValueError, np.linalg.LinAlgError, ZeroDivisionError) as e:
        raise RiccatiError(f"no LQ solution for lambda1={lam1:g}, lambda2={lam2:g}, "
                           f"rho={rho:g}, q_I={q_int:g}: {e}") from None
    if not (np.all(np.isfinite(L)) and np.all(poles.real < 0)):
        raise RiccatiError(f"no stabilizing LQ solution for lambda1={lam1:g}, "
                           f"lambda2={lam2:g}, rho={rho:g}, q_I={q_int:g}")
    fastest = float(np.abs(poles).max())
    if fastest > MAX_POLE_RAD_S:
        raise RiccatiError(f"rho={rho:g} with lambda1={lam1:g}, lambda2={lam2:g}, q_I={q_int:g} "
                           f"puts a pole at {fastest:.0f} rad/s, faster than the 100 Hz loop "
                           f"follows (<= {MAX_POLE_RAD_S:g} rad/s): raise rho or lambda2")
    L = L.tolist()
    l_e, l_rate, l_a = L[-3:]
    return RateGains(L[0] if n == 4 else 0.0, l_e, l_rate, l_a)


def design(config: LqConfig) -> dict[str, Gains | RateGains]:
    """Per-axis gains (:class:`Gains` or :class:`RateGains`) for ``config``'s weights, by axis.

    Raises
    ------
    RiccatiError
        If an axis's weights have no stabilizing solution.
    """
    c = config
    gains = {}
    for i, axis in enumerate(AXES):
        lam1, lam2, rho = c.lam1[i], c.lam2[i], c.rho[i]
        if rho > 0:  # the acceleration as a state, weighted by its rate
            gains[axis] = rate_weighted_gains(lam1, lam2, rho, c.q_int[i])
        elif c.full:  # the full LQ: integral weight and derivative cross term
            gains[axis] = riccati_gains(lam1, lam2, c.q3[i], c.q_int[i])
        else:
            gains[axis] = closed_form_gains(lam1, lam2, c.ki_rule)
    return gains


def refuse_unsolvable(params: ParamRegistry, name: str, value: float) -> None:
    """Registry validator: refuse an ``LQ_*`` value whose weights have no usable LQ solution
    (:meth:`LQController.from_params` installs it)."""
    if not name.startswith("LQ_"):
        return
    try:
        design(LqConfig.from_params({**params.values, name: value}))
    except RiccatiError as e:
        raise ParamError(f"{name} = {value:g} refused, the gains in use stay: {e}") from None


class ExactLinearization:
    """The thrust that gives wanted accelerations, from the model the simulator integrates.

    Parameters
    ----------
    vehicle : Vehicle
        Its Fossen model (:class:`rovcore.dynamics.Dynamics`).
    """

    def __init__(self, vehicle: Vehicle) -> None:
        self.dyn = Dynamics(vehicle)
        self._nu_dot = self.dyn.nu_dot_floats

    def tau_for(self, est: Estimate, refs: References, accel,
                buoyancy_N: float | None = None) -> list[float]:
        """Exact linearization: the 6-DOF τ that gives ``accel`` = (d̈, θ̈, ψ̈), N and N m.

        τ = M a^b + C(ν)ν + D(ν)ν + g(η), evaluated as M (a^b − ν̇₀) where ν̇₀ is the model's
        acceleration with no thrust (``Dynamics.nu_dot_floats``, the simulator's own model):
        the same equation, on floats, because this runs every 10 ms on a slow onboard PC.
        ``buoyancy_N`` is the B in g(η), N (default ρgV, fully submerged).
        """
        d_dd, th_dd, psi_dd = accel
        p_, q_, r_ = est.p_rad_s, est.q_rad_s, est.r_rad_s
        sphi, cphi = math.sin(est.roll_rad), math.cos(est.roll_rad)
        sth, cth = math.sin(est.pitch_rad), math.cos(est.pitch_rad)
        R20, R21, R22 = down_in_body_euler(est.roll_rad, est.pitch_rad)  # third row of R_nb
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
        free = self._nu_dot((R20, R21, R22), nu, (0.0,) * 6, None, buoyancy_N)
        a_b = (0.0, 0.0, w_dot, 0.0, q_dot, r_dot)
        return [m * (a - f) for m, a, f in zip(self.dyn.M_diag, a_b, free, strict=True)]


class LQController:
    """Depth, pitch and yaw by LQ on the exactly linearized model.

    Parameters
    ----------
    config : LqConfig
        Weights and bounds; :meth:`configure` changes them.
    vehicle : Vehicle
        The model used for the linearization and the allocation.

    Raises
    ------
    RiccatiError
        If ``config``'s weights have no stabilizing solution.
    """

    def __init__(self, config: LqConfig, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.allocator = Allocator(vehicle)
        self.guard = ReversalGuard(vehicle.n_thrusters)
        self.linearization = ExactLinearization(vehicle)
        self.gains: dict[str, Gains | RateGains] = {}
        self.integral = {axis: 0.0 for axis in AXES}
        self.accel_state = {axis: 0.0 for axis in AXES}  #: a of the ρ > 0 laws, m/s², rad/s²
        self.last_accel = (0.0, 0.0, 0.0)  #: the last wanted (d̈, θ̈, ψ̈), for tests and logs
        self.configure(config)

    @classmethod
    def from_params(cls, params: ParamRegistry, vehicle: Vehicle) -> LQController:
        """A controller with the registry's weights now (a snapshot: the node calls
        :meth:`configure` when the registry changes), and the registry refusing from now on
        weights with no solution (:func:`refuse_unsolvable`)."""
        if refuse_unsolvable not in params.validators:
            params.validators.append(refuse_unsolvable)
        return cls(LqConfig.from_params(params), vehicle)

    def configure(self, config: LqConfig) -> None:
        """Fly with ``config`` from the next step on; integrals and accelerations are kept.

        Weights with no solution keep the gains in use (the registry's validator refuses
        them; this is the backstop), but a controller never starts on none: it raises
        RiccatiError then.
        """
        try:
            self.gains = design(config)
        except RiccatiError:
            if not self.gains:
                raise
            return
        self.config = config

    def reset(self) -> None:
        """Forget the integrals and the wanted accelerations (on entering the mode)."""
        self.integral = {axis: 0.0 for axis in AXES}
        self.accel_state = {axis: 0.0 for axis in AXES}
        self.guard.reset()

    def accelerations(self, est: Estimate, refs: References, dt: float) -> tuple:
        """The wanted (d̈, θ̈, ψ̈) from the per-DOF laws, m/s² and rad/s²."""
        ibnd = self.config.integral_bound
        sphi, cphi, cth = math.sin(est.roll_rad), math.cos(est.roll_rad), math.cos(est.pitch_rad)
        # Euler-angle rates from the body rates, Θ̇ = T(Θ) ω (the pitch and yaw rows).
        theta_dot = cphi * est.q_rad_s - sphi * est.r_rad_s
        psi_dot = (sphi * est.q_rad_s + cphi * est.r_rad_s) / cth
        errors = (refs.depth - est.depth_m, refs.pitch - est.pitch_rad,
                  wrap_pi(refs.yaw - est.yaw_rad))
        rates = (est.depth_rate_m_s, theta_dot, psi_dot)
        out = []
        for axis, e, rate, bound in zip(AXES, errors, rates, ibnd, strict=True):
            g = self.gains[axis]
            if abs(e) < bound:  # conditional integration: anti-windup
                self.integral[axis] += e * dt
            if type(g) is Gains:
                out.append(g.kp * e - g.kd * rate + g.ki * self.integral[axis])
            else:  # ȧ = −L ξ with ξ = (∫(η − η_r), η − η_r, η̇, a): e here is η_r − η
                a = self.accel_state[axis]
                a += (g.l_int * self.integral[axis] + g.l_e * e - g.l_rate * rate
                      - g.l_a * a) * dt
                self.accel_state[axis] = a
                out.append(a)
        self.last_accel = tuple(out)
        return self.last_accel

    def step(self, est: Estimate, refs: References, dt: float) -> Output:
        """One control step of ``dt`` s: motor codes that steer towards ``refs``."""
        if not est.finite():
            return Output([self.vehicle.code_stop] * 5, fault="estimate not finite: motors stopped")
        accel = self.accelerations(est, refs, dt)
        tau6 = self.linearization.tau_for(est, refs, accel)
        tau = [tau6[i] for i in model.CONTROLLED_DOF]
        codes = self.allocator.codes(tau, est.v_bus_v)
        codes = self.guard.apply(self.vehicle, codes, self.config.reversal_hysteresis_codes)
        return Output(codes, tau, self.allocator.saturated)
