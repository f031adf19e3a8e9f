"""LQ gains, exact linearization, anti-windup, bad input."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from control.config import LqConfig
from control.lq import (
    MAX_POLE_RAD_S,
    ExactLinearization,
    LQController,
    RiccatiError,
    closed_form_gains,
    rate_weighted_gains,
    riccati_gains,
)
from control.types import References
from rovcore import model
from rovcore.kinematics import R_nb_euler, T_euler
from rovcore.params import ParamError, ParamRegistry
from rovcore.state import Estimate
from rovcore.vehicle import Vehicle

VEH = Vehicle.load()
DEFAULTS = LqConfig.from_params(ParamRegistry())


@pytest.mark.parametrize("lam1, lam2", [(1.0, 0.2), (0.2, 0.02), (0.0, 1.0), (5.0, 0.5)])
def test_gains_match_the_closed_form_and_the_riccati_solution(lam1, lam2):
    g = closed_form_gains(lam1, lam2)
    assert g.kp == pytest.approx(math.sqrt(1 / lam2))
    assert g.kd == pytest.approx(math.sqrt(2 * math.sqrt(1 / lam2) + lam1 / lam2))
    assert g.ki == pytest.approx(g.kp / (5 * g.kd))
    assert closed_form_gains(lam1, lam2, 1).ki == pytest.approx(g.kp**2 / (4 * g.kd))
    r = riccati_gains(lam1, lam2)
    assert (r.kp, r.kd) == pytest.approx((g.kp, g.kd), rel=1e-9)


def test_full_lq_is_stable_and_its_cross_term_is_a_total_derivative():
    plain, cross = riccati_gains(1.0, 0.2, 0.0, 0.1), riccati_gains(1.0, 0.2, 0.3, 0.1)
    # 2 ė Q3 ë integrates to boundary terms: the same optimal gains with or without it.
    assert (cross.kp, cross.kd, cross.ki) == pytest.approx((plain.kp, plain.kd, plain.ki))
    # The integral weight does change them, against the closed form's K_I rule.
    closed = closed_form_gains(1.0, 0.2)
    assert plain.ki > 0 and plain.ki != pytest.approx(closed.ki)
    roots = np.roots([1.0, plain.kd, plain.kp, plain.ki])  # all in the left half plane
    assert np.all(roots.real < 0)


def test_lq_full_switch_selects_the_riccati_gains():
    lq = LQController(DEFAULTS, VEH)
    closed = lq.gains["D"]
    assert closed == closed_form_gains(DEFAULTS.lam1[0], DEFAULTS.lam2[0], DEFAULTS.ki_rule)
    lq.configure(replace(DEFAULTS, full=True))
    assert lq.gains["D"].ki == pytest.approx(riccati_gains(
        DEFAULTS.lam1[0], DEFAULTS.lam2[0], 0.0, DEFAULTS.q_int[0]).ki)
    assert lq.gains["D"].ki != pytest.approx(closed.ki)


@pytest.mark.parametrize("q_int", [0.0, 0.5])
def test_the_rate_weighted_design_is_optimal_and_tends_to_the_static_law(q_int):
    lam1, lam2 = 0.1, 0.05
    g = rate_weighted_gains(lam1, lam2, 0.01, q_int)
    n = 4 if q_int else 3
    L = np.array([g.l_int, g.l_e, g.l_rate, g.l_a][4 - n:])
    A, B = np.eye(n, k=1), np.eye(n)[:, -1:]
    assert np.all(np.linalg.eigvals(A - B @ L[None, :]).real < 0)
    if not q_int:
        assert g.l_int == 0.0
    # The cost of v = −Lξ from ξ0 is ξ0ᵀ S ξ0; nudging any gain only raises it (a minimum).
    Q = np.diag([q_int, 1.0, lam1, lam2][4 - n:])

    def cost(gains):
        Acl = A - B @ gains[None, :]
        # ∫ ξᵀ(Q + Lᵀ ρ L)ξ dt = ξ0ᵀ P ξ0 with Aclᵀ P + P Acl = −(Q + Lᵀ ρ L)
        from scipy.linalg import solve_continuous_lyapunov
        P = solve_continuous_lyapunov(Acl.T, -(Q + 0.01 * np.outer(gains, gains)))
        x0 = np.eye(n)[1 if q_int else 0]  # a unit depth error
        return x0 @ P @ x0

    best = cost(L)
    for i in range(n):
        for d in (-0.02, 0.02):
            nudged = L.copy()
            nudged[i] *= 1 + d
            assert cost(nudged) > best
    # As ρ → 0 the acceleration tends to the static law's, a = −(l_e e + l_rate ė)/l_a.
    static = closed_form_gains(lam1, lam2)
    misses = []
    for rho in (1e-2, 1e-3, 1e-4):
        r = rate_weighted_gains(lam1, lam2, rho)
        misses.append((abs(r.l_e / r.l_a - static.kp), abs(r.l_rate / r.l_a - static.kd)))
    assert misses[0][0] > misses[1][0] > misses[2][0] and misses[2][0] < 0.15 * static.kp
    assert misses[0][1] > misses[1][1] > misses[2][1] and misses[2][1] < 0.1 * static.kd


def test_the_rate_weighted_law_integrates_its_acceleration_and_forgets_it_on_reset():
    lq = LQController(replace(DEFAULTS, rho=(0.1, 0.0, 0.0)), VEH)
    g = rate_weighted_gains(DEFAULTS.lam1[0], DEFAULTS.lam2[0], 0.1, DEFAULTS.q_int[0])
    est, refs = Estimate(depth_m=1.0), References(depth=1.2)  # 0.2 m above the reference
    first = lq.accelerations(est, refs, 0.01)[0]
    # One frame: a = 0 + (l_int·∫e + l_e·e)·dt, with ∫e = e·dt (the error is within LQ_IBND_D).
    assert first == pytest.approx((g.l_int * 0.2 * 0.01 + g.l_e * 0.2) * 0.01)
    for _ in range(50):
        last = lq.accelerations(est, refs, 0.01)[0]
    assert last > 10 * first  # it keeps growing towards the error: the acceleration is a state
    lq.reset()
    assert lq.accelerations(est, refs, 0.01)[0] == pytest.approx(first)


def test_weights_without_a_usable_solution_are_refused_by_the_registry():
    params = ParamRegistry()
    LQController.from_params(params, VEH)  # installs the registry's validator
    with pytest.raises(ParamError, match=r"LQ_RHO_D = 1e-09 refused.*raise rho"):
        params.set("LQ_RHO_D", 1e-9)  # poles far beyond what a 10 ms frame can integrate
    assert params["LQ_RHO_D"] == 0.0
    with pytest.raises(RiccatiError, match=f"<= {MAX_POLE_RAD_S:g} rad/s"):
        rate_weighted_gains(0.1, 0.05, 1e-9, 0.1)
    with pytest.raises(RiccatiError):
        rate_weighted_gains(100.0, 100.0, 1e-15, 100.0)  # no finite solution at all
    assert params.set("LQ_RHO_D", 0.5) == 0.5  # a usable one is taken


def test_a_config_without_a_usable_solution_keeps_the_gains_in_use_but_never_starts():
    unsolvable = replace(DEFAULTS, rho=(1e-9, 0.0, 0.0))
    with pytest.raises(RiccatiError, match="raise rho"):
        LQController(unsolvable, VEH)
    lq = LQController(DEFAULTS, VEH)
    before = dict(lq.gains)
    lq.configure(unsolvable)
    assert lq.gains == before and lq.config == DEFAULTS
    lq.configure(replace(DEFAULTS, rho=(0.5, 0.0, 0.0)))  # a usable one is taken
    assert lq.gains["D"] != before["D"] and lq.config.rho[0] == 0.5


def exact_tau(est, refs, accel):
    """τ from the readable model matrices, for comparison."""
    return np.array(ExactLinearization(VEH).tau_for(est, refs, accel))


def test_fast_tau_equals_the_readable_model():
    est = Estimate.of(0.1, -0.2, 0.5, 0.05, -0.03, 0.02, 2.0, 0.1)
    refs = References(u=0.4, v=0.1)
    accel = (0.3, -0.5, 0.2)
    tau = exact_tau(est, refs, accel)
    # Reconstruct the same ν and a^b and use the matrices of rovcore.model.
    R = R_nb_euler(est.roll_rad, est.pitch_rad, est.yaw_rad)
    w = (est.depth_rate_m_s - R[2, 0] * refs.u - R[2, 1] * refs.v) / R[2, 2]
    nu = np.array([refs.u, refs.v, w, est.p_rad_s, est.q_rad_s, est.r_rad_s])
    tau_m = tau - model.M(VEH) @ np.zeros(6)
    # With that τ the readable model must produce the wanted d̈, θ̈, ψ̈.
    nu_dot = model.nu_dot(VEH, R, nu, tau_m)
    p, q, r = est.p_rad_s, est.q_rad_s, est.r_rad_s
    Rdot = R @ np.array([[0, -r, q], [r, 0, -p], [-q, p, 0]])
    d_dd = R[2] @ nu_dot[:3] + Rdot[2] @ nu[:3]
    h = 1e-6
    T = T_euler(est.roll_rad, est.pitch_rad)
    euler_dot = T @ nu[3:]
    T2 = T_euler(est.roll_rad + h * euler_dot[0], est.pitch_rad + h * euler_dot[1])
    euler_dd = T @ nu_dot[3:] + (T2 - T) / h @ nu[3:]
    assert d_dd == pytest.approx(accel[0], abs=1e-6)
    assert euler_dd[1:] == pytest.approx(accel[1:], abs=1e-4)
    assert nu_dot[0] == pytest.approx(0.0, abs=1e-9) and nu_dot[1] == pytest.approx(0, abs=1e-9)


def test_exact_linearization_makes_the_designed_double_integrator():
    """Closed loop on the exact model (no allocation) versus the designed linear response."""
    config = replace(DEFAULTS, integral_bound=(0.0, *DEFAULTS.integral_bound[1:]))
    lq = LQController(config, VEH)  # no depth integral: compare with the pure PD design
    refs = References(depth=2.0)
    g = closed_form_gains(config.lam1[0], config.lam2[0])

    def f(t, x):
        R = R_nb_euler(*x[3:6])
        nu = x[6:]
        euler_dot = T_euler(x[3], x[4]) @ nu[3:]
        vel = R @ nu[:3]
        est = Estimate.of(x[3], x[4], x[5], nu[3], nu[4], nu[5], x[2], vel[2])
        accel = lq.accelerations(est, refs, 0.0)
        tau = np.array(lq.linearization.tau_for(est, refs, accel))
        return np.concatenate([vel, euler_dot, model.nu_dot(VEH, R, nu, tau)])

    x0 = np.zeros(12)
    x0[2] = 0.5
    sol = solve_ivp(f, (0, 8), x0, max_step=0.02, rtol=1e-8, atol=1e-10)
    lin = solve_ivp(lambda t, y: [y[1], -g.kp * (y[0] - 2.0) - g.kd * y[1]], (0, 8), [0.5, 0.0],
                    t_eval=sol.t, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(sol.y[2] - lin.y[0])) < 1e-4
    assert np.max(np.abs(sol.y[4])) < 1e-6  # pitch stays level


def test_conditional_integration_stops_outside_the_bound():
    lq = LQController(DEFAULTS, VEH)
    est = Estimate(depth_m=0.0)
    for _ in range(1000):
        lq.accelerations(est, References(depth=5.0), 0.01)  # 5 m error > LQ_IBND_D
    assert lq.integral["D"] == 0.0
    for _ in range(100):
        lq.accelerations(est, References(depth=0.2), 0.01)
    assert lq.integral["D"] == pytest.approx(0.2, rel=1e-6)


def test_a_nan_estimate_stops_the_motors():
    lq = LQController(DEFAULTS, VEH)
    out = lq.step(Estimate(depth_m=math.nan), References(depth=1.0), 0.01)
    assert out.codes == [127] * 5 and "not finite" in out.fault
