"""Physical properties of the Fossen model in rovcore.model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rovcore import model
from rovcore.dynamics import Dynamics
from rovcore.kinematics import R_nb_euler, R_nb_quat, quat_dot, quat_from_euler, quat_normalize
from rovcore.vehicle import Vehicle

N_SAMPLES = 50
LEVEL = np.eye(3)
AT_REST = np.zeros(6)
MOTORS_OFF = np.zeros(5)


@pytest.fixture(scope="module")
def veh() -> Vehicle:
    return Vehicle.load()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


def random_attitude(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return R_nb_quat(q / np.linalg.norm(q))


def neutral(veh: Vehicle) -> Vehicle:
    """The vehicle ballasted to exactly neutral buoyancy (B = W)."""
    return dataclasses.replace(veh, m=veh.rho * veh.volume)


def one_thruster(veh: Vehicle, name: str, volts: float) -> np.ndarray:
    u = np.zeros(veh.n_thrusters)
    u[veh.thruster_index(name)] = volts
    return u


# --- structure of the matrices ------------------------------------------------------------------


def test_M_is_symmetric_positive_definite(veh):
    M = model.M(veh)
    np.testing.assert_array_equal(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    np.testing.assert_allclose(np.diag(model.M_RB(veh)), [veh.m] * 3 + list(veh.inertia))
    # Fossen's sign convention: M_A = -diag(X_udot, ...) is positive semi-definite.
    np.testing.assert_allclose(np.diag(model.M_A(veh)), -veh.added_mass)
    assert np.all(np.diag(model.M_A(veh)) >= 0)


def test_C_RB_is_skew_symmetric_and_does_no_work(veh, rng):
    for _ in range(N_SAMPLES):
        nu = rng.normal(size=6)
        C = model.C_RB(veh, nu)
        np.testing.assert_allclose(C, -C.T, atol=1e-12)
        scale = veh.m * np.linalg.norm(nu) ** 3
        assert abs(nu @ C @ nu) < 1e-12 * scale


def test_C_RB_nu_is_m_omega_cross_v_and_omega_cross_I_omega(veh, rng):
    nu = rng.normal(size=6)
    v, omega = nu[:3], nu[3:]
    expected = np.concatenate([veh.m * np.cross(omega, v), np.cross(omega, veh.I_g @ omega)])
    np.testing.assert_allclose(model.C_RB(veh, nu) @ nu, expected, atol=1e-12)


def test_C_A_is_skew_symmetric_and_does_no_work(veh, rng):
    for _ in range(N_SAMPLES):
        nu = rng.normal(size=6)
        C = model.C_A(veh, nu)
        np.testing.assert_allclose(C, -C.T, atol=1e-12)
        scale = np.max(-veh.added_mass) * np.linalg.norm(nu) ** 3
        assert abs(nu @ C @ nu) < 1e-12 * scale


def test_C_A_is_fossens_form_for_a_diagonal_added_mass(veh, rng):
    # Distinct non-zero derivatives, so that every entry is checked.
    other = dataclasses.replace(veh, added_mass=[-1.0, -2.0, -3.0, -4.0, -5.0, -6.0])
    Xu, Yv, Zw, Kp, Mq, Nr = other.added_mass
    u, v, w, p, q, r = rng.normal(size=6)
    expected = np.array(
        [
            [0, 0, 0, 0, -Zw * w, Yv * v],
            [0, 0, 0, Zw * w, 0, -Xu * u],
            [0, 0, 0, -Yv * v, Xu * u, 0],
            [0, -Zw * w, Yv * v, 0, -Nr * r, Mq * q],
            [Zw * w, 0, -Xu * u, Nr * r, 0, -Kp * p],
            [-Yv * v, Xu * u, 0, -Mq * q, Kp * p, 0],
        ]
    )
    np.testing.assert_allclose(model.C_A(other, [u, v, w, p, q, r]), expected, atol=1e-14)


def test_D_dissipates_energy(veh, rng):
    for scale in (1e-6, 1e-2, 1.0, 10.0):
        for _ in range(N_SAMPLES):
            nu = scale * rng.normal(size=6)
            assert nu @ model.D(veh, nu) @ nu > 0
    assert np.all(np.diag(model.D(veh, AT_REST)) > 0)


def test_D_is_linear_plus_quadratic(veh):
    nu = np.array([1.0, -2.0, 0.5, 0.1, -0.2, 0.3])
    expected = -(veh.linear_damping + veh.quadratic_damping * np.abs(nu)) * nu
    np.testing.assert_allclose(model.D(veh, nu) @ nu, expected)


# --- restoring forces ---------------------------------------------------------------------------


def test_g_vector_agrees_with_the_closed_form(veh, rng):
    # An off-centre CB as well, so the x_b and y_b terms of the closed form are checked.
    offset = dataclasses.replace(veh, r_b=[0.01, -0.005, -0.02])
    for vehicle in (veh, offset):
        for _ in range(N_SAMPLES):
            phi, theta, psi = rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)
            buoyancy = None if rng.random() < 0.3 else rng.uniform(0, vehicle.B)
            np.testing.assert_allclose(
                model.g_vector(vehicle, R_nb_euler(phi, theta, psi), buoyancy),
                model.g_euler(vehicle, phi, theta, buoyancy),
                atol=1e-10,
            )
            np.testing.assert_allclose(
                model.g_vector(vehicle, R_nb_quat(quat_from_euler(phi, theta, psi)), buoyancy),
                model.g_euler(vehicle, phi, theta, buoyancy),
                atol=1e-10,
            )


def test_level_restoring_force_is_net_buoyancy_only(veh):
    # g is on the left-hand side (M nu_dot + ... + g = tau): net buoyancy B - W > 0 lifts.
    np.testing.assert_allclose(
        model.g_vector(veh, LEVEL), [0, 0, veh.B - veh.W, 0, 0, 0], atol=1e-12
    )
    # Out of the water the buoyancy is gone and only the weight remains.
    np.testing.assert_allclose(model.g_vector(veh, LEVEL, 0.0), [0, 0, -veh.W, 0, 0, 0])


def test_the_submerged_fraction_runs_smoothly_from_out_of_the_water_to_under_it(veh):
    r = veh.diameter / 2
    depths = np.linspace(-2 * r, 2 * r, 401)
    f = np.array([model.submerged_fraction(veh, d) for d in depths])
    assert f[0] == 0.0 and f[-1] == 1.0
    assert model.submerged_fraction(veh, 0.0) == pytest.approx(0.5)  # CG at the waterline
    assert np.all(np.diff(f) >= 0)  # deeper never loses buoyancy
    # Smooth at both ends of the cubic: no step in f, and its slope goes to 0 there.
    for end in (-r, r):
        inside = model.submerged_fraction(veh, end - math.copysign(1e-6, end))
        assert inside == pytest.approx(model.submerged_fraction(veh, end), abs=1e-9)


@pytest.mark.parametrize("fraction, seed", [(0.0, None), (0.2, 1), (0.2, 2), (0.5, 3)])
def test_at_the_floating_depth_buoyancy_equals_weight(veh, fraction, seed):
    v = veh.perturbed(fraction, seed) if fraction else veh
    d_f = model.floating_depth(v)
    assert -v.diameter / 2 < d_f < v.diameter / 2
    assert v.B * model.submerged_fraction(v, d_f) == pytest.approx(v.W, rel=1e-12)
    # m and V are perturbed together, so every such plant floats where the nominal one does.
    assert d_f == pytest.approx(model.floating_depth(veh), abs=1e-12)


def test_a_vehicle_that_does_not_float_has_no_floating_depth(veh):
    with pytest.raises(ValueError, match="does not float"):
        model.floating_depth(neutral(veh))


# --- motion at rest -----------------------------------------------------------------------------


def test_neutral_level_vehicle_at_rest_has_no_acceleration(veh):
    assert model.nu_dot(neutral(veh), LEVEL, AT_REST, np.zeros(6)) == pytest.approx(
        np.zeros(6), abs=1e-12
    )
    assert model.nu_dot(veh, LEVEL, AT_REST, np.zeros(6), buoyancy_N=veh.W) == pytest.approx(
        np.zeros(6), abs=1e-12
    )


def integrate(dynamics: Dynamics, q: np.ndarray, nu: np.ndarray, seconds: float):
    """RK4 on (position, quaternion, nu) with the motors off; returns the final state."""
    dt = 0.01

    def f(state: np.ndarray) -> np.ndarray:
        q, nu = quat_normalize(state[3:7]), state[7:]
        R = R_nb_quat(q)
        return np.concatenate(
            [R @ nu[:3], quat_dot(q, nu[3:]), dynamics.nu_dot(R, nu, np.zeros(6))]
        )

    state = np.concatenate([np.zeros(3), q, nu])
    for _ in range(round(seconds / dt)):
        k1 = f(state)
        k2 = f(state + dt / 2 * k1)
        k3 = f(state + dt / 2 * k2)
        k4 = f(state + dt * k3)
        state = state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return state


def test_neutral_level_vehicle_at_rest_stays_at_rest(veh):
    state = integrate(Dynamics(neutral(veh)), np.array([1.0, 0, 0, 0]), AT_REST, 5.0)
    np.testing.assert_allclose(state[:3], 0.0, atol=1e-12)
    np.testing.assert_allclose(state[3:7], [1, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(state[7:], 0.0, atol=1e-12)


def test_default_vehicle_rises_when_the_motors_stop(veh):
    tau = model.tau_thrusters(veh, MOTORS_OFF)
    acc = model.nu_dot(veh, LEVEL, AT_REST, tau)
    assert acc[2] < 0  # z is down: negative heave acceleration is upwards
    assert acc[2] == pytest.approx((veh.W - veh.B) / (veh.m - veh.added_mass[2]), rel=1e-12)
    np.testing.assert_allclose(acc[[0, 1, 3, 4, 5]], 0.0, atol=1e-12)


def test_tilted_vehicle_rights_itself_and_rises(veh):
    state = integrate(
        Dynamics(veh), quat_from_euler(0.3, -0.2, 1.0), np.zeros(6), seconds=10.0
    )
    R = R_nb_quat(quat_normalize(state[3:7]))
    assert state[2] < -0.5  # rose by more than half a metre
    assert R[2, 2] > math.cos(0.15)  # body z axis back within ~9 deg of vertical


@pytest.mark.parametrize("angle", [0.05, -0.05, 0.5])
def test_roll_and_pitch_are_restoring(veh, angle):
    assert np.sign(model.nu_dot(veh, R_nb_euler(angle, 0, 0), AT_REST, np.zeros(6))[3]) == -np.sign(
        angle
    )
    assert np.sign(model.nu_dot(veh, R_nb_euler(0, angle, 0), AT_REST, np.zeros(6))[4]) == -np.sign(
        angle
    )


# --- thrusters ----------------------------------------------------------------------------------


def test_thrust_is_quadratic_in_voltage(veh):
    np.testing.assert_allclose(
        model.thrust_N(veh, [24.0, -24.0, 12.0, 0.0, -6.0]),
        veh.thruster_C * np.array([576.0, -576.0, 144.0, 0.0, -36.0]),
    )
    assert model.thrust_N(veh, [24.0] * 5)[0] == pytest.approx(50.0, rel=1e-5)


def test_thrust_signs(veh):
    tau = model.tau_thrusters(veh, one_thruster(veh, "T", 24.0))
    assert tau[0] == pytest.approx(50.0, rel=1e-5)
    # The main thruster's only moment is its propeller reaction torque, about x.
    assert tau[3] == pytest.approx(veh.C_Mt * 24.0**2)
    np.testing.assert_allclose(tau[[1, 2, 4, 5]], 0.0, atol=1e-12)

    zf = model.tau_thrusters(veh, one_thruster(veh, "zf", 12.0))
    assert zf[2] > 0 and zf[4] < 0  # fore vertical pushing down: nose down
    zr = model.tau_thrusters(veh, one_thruster(veh, "zr", 12.0))
    assert zr[2] > 0 and zr[4] > 0  # aft vertical pushing down: nose up
    yf = model.tau_thrusters(veh, one_thruster(veh, "yf", 12.0))
    assert yf[1] > 0 and yf[5] > 0  # fore lateral pushing to starboard: nose to starboard
    yr = model.tau_thrusters(veh, one_thruster(veh, "yr", 12.0))
    assert yr[1] > 0 and yr[5] < 0  # aft lateral pushing to starboard: nose to port
    for tau in (zf, zr, yf, yr):
        assert tau[3] == 0.0  # every thrust line crosses the x axis: roll is uncontrollable


def test_fore_vertical_thrust_pitches_the_nose_down(veh):
    tau = model.tau_thrusters(veh, one_thruster(veh, "zf", 24.0))
    assert model.nu_dot(neutral(veh), LEVEL, AT_REST, tau)[4] < 0


def test_thruster_matrix_reproduces_tau(veh, rng):
    dynamics = Dynamics(veh)
    for _ in range(N_SAMPLES):
        u = rng.uniform(-24, 24, size=5)
        tau = model.tau_thrusters(veh, u)
        np.testing.assert_allclose(model.thruster_matrix(veh) @ (u * np.abs(u)), tau, atol=1e-12)
        np.testing.assert_allclose(dynamics.tau(u), tau, atol=1e-12)
        np.testing.assert_allclose(model.C_u(veh) @ (u * np.abs(u)), tau[[0, 1, 2, 4, 5]])


def test_allocation_matrix_is_invertible_and_well_conditioned(veh):
    C_u = model.C_u(veh)
    assert C_u.shape == (5, 5)
    np.testing.assert_allclose(C_u @ np.linalg.inv(C_u), np.eye(5), atol=1e-12)
    assert np.linalg.cond(C_u) < 10


def test_pure_yaw_needs_opposite_lateral_thrusts(veh):
    # Allocating a pure yaw moment: no sway force means equal and opposite lateral thrusts.
    u_tilde = np.linalg.solve(model.C_u(veh), [0, 0, 0, 0, 1.0])
    yf, yr = u_tilde[veh.thruster_index("yf")], u_tilde[veh.thruster_index("yr")]
    assert yf > 0 > yr and yf == pytest.approx(-yr)
    np.testing.assert_allclose(u_tilde[[0, 3, 4]], 0.0, atol=1e-12)


# --- motor codes --------------------------------------------------------------------------------


def test_code_to_volts(veh):
    assert model.code_to_volts(veh, 255) == pytest.approx(24.0)
    assert model.code_to_volts(veh, 0) == pytest.approx(-24.0)
    assert model.code_to_volts(veh, 127) == 0.0
    assert model.code_to_volts(veh, 191) == pytest.approx(24.0 * 64 / 128)
    assert model.code_to_volts(veh, 63) == pytest.approx(-24.0 * 64 / 127)
    assert model.code_to_volts(veh, 255, v_bus=22.0) == pytest.approx(22.0)
    # Dead band: codes 124 ... 130 give no thrust, 131 and 123 do.
    np.testing.assert_array_equal(model.code_to_volts(veh, np.arange(124, 131)), 0.0)
    assert model.code_to_volts(veh, 131) == pytest.approx(24.0 * 4 / 128)
    assert model.code_to_volts(veh, 123) == pytest.approx(-24.0 * 4 / 127)
    assert model.code_to_volts(veh, 129, deadband=False) == pytest.approx(24.0 * 2 / 128)
    # Out of range is clamped; NaN stops the motor.
    assert model.code_to_volts(veh, 400) == pytest.approx(24.0)
    assert model.code_to_volts(veh, float("nan")) == 0.0


def test_volts_to_code(veh):
    codes = np.concatenate([np.arange(0, 124), np.arange(131, 256)])
    np.testing.assert_array_equal(model.volts_to_code(veh, model.code_to_volts(veh, codes)), codes)
    assert model.volts_to_code(veh, 0.0) == 127
    assert model.volts_to_code(veh, 100.0) == 255
    assert model.volts_to_code(veh, -100.0) == 0
    assert model.volts_to_code(veh, float("nan")) == 127  # a NaN never reaches a motor
    assert model.volts_to_code(veh, 11.0, v_bus=22.0) == 191
    assert isinstance(model.volts_to_code(veh, 3.0), int)


# --- equation of motion -------------------------------------------------------------------------


def random_case(veh: Vehicle, rng: np.random.Generator) -> dict:
    current = np.concatenate([rng.normal(size=3) * 0.5, np.zeros(3)])
    return {
        "R_nb": random_attitude(rng),
        "nu": rng.normal(size=6) * [1.5, 0.5, 0.5, 1.0, 0.5, 0.5],
        "tau": rng.normal(size=6) * [50, 50, 50, 0.5, 20, 20],
        "nu_c": None if rng.random() < 0.3 else current,
        "buoyancy_N": None if rng.random() < 0.3 else rng.uniform(0, veh.B),
    }


def test_fast_dynamics_equals_the_readable_model(veh, rng):
    for vehicle in (
        veh,
        veh.perturbed(0.3, seed=5),
        dataclasses.replace(veh, r_b=[0.01, 0.02, -0.03]),
    ):
        dynamics = Dynamics(vehicle)
        for _ in range(200):
            case = random_case(vehicle, rng)
            np.testing.assert_allclose(
                dynamics.nu_dot(**case), model.nu_dot(vehicle, **case), rtol=1e-12, atol=1e-9
            )


def test_fast_dynamics_accepts_sequences(veh):
    dynamics = Dynamics(veh)
    nu, tau = [0.5, 0, 0.1, 0, 0.1, 0], [10.0, 0, 0, 0, 0, 1.0]
    np.testing.assert_allclose(
        dynamics.nu_dot(LEVEL, nu, tau, nu_c=[0.1, 0, 0, 0, 0, 0]),
        model.nu_dot(veh, LEVEL, nu, tau, nu_c=[0.1, 0, 0, 0, 0, 0]),
        atol=1e-12,
    )


def test_vehicle_drifting_with_the_current_stays_at_rest_relative_to_the_water(veh):
    # Neutral, level, moving with a current of 0.4 m/s and yawing: nothing acts on it except the
    # yaw damping, so nu_r stays 0 and the body-frame velocity only rotates: v_dot = -omega x v_c.
    nu_c = np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.0])
    nu = nu_c + [0, 0, 0, 0, 0, 0.5]
    expected_linear = -np.cross(nu[3:], nu_c[:3])
    for f in (
        Dynamics(neutral(veh)).nu_dot,
        lambda *a, **k: model.nu_dot(neutral(veh), *a, **k),
    ):
        acc = f(LEVEL, nu, np.zeros(6), nu_c=nu_c)
        np.testing.assert_allclose(acc[:3], expected_linear, atol=1e-12)
        assert acc[5] < 0  # the yaw rate is damped


def terminal_surge_speed(veh: Vehicle, thrust_N: float) -> float:
    """Steady surge speed where thrust = -X_u u - X_uu u|u| (positive root of the quadratic)."""
    c1, c2 = -veh.linear_damping[0], -veh.quadratic_damping[0]
    return (-c1 + math.sqrt(c1**2 + 4 * c2 * thrust_N)) / (2 * c2)


def test_terminal_surge_speed_at_full_main_thrust(veh):
    u_volts = model.code_to_volts(veh, np.array([255, 127, 127, 127, 127]))
    tau = model.tau_thrusters(veh, u_volts)
    speed = terminal_surge_speed(veh, tau[0])
    assert 2.0 < speed < 3.5  # a plausible top speed for a torpedo ROV of this size
    at_speed = model.nu_dot(veh, LEVEL, [speed, 0, 0, 0, 0, 0], tau, buoyancy_N=veh.W)
    assert at_speed[0] == pytest.approx(0.0, abs=1e-12)
    slower = model.nu_dot(veh, LEVEL, [0.9 * speed, 0, 0, 0, 0, 0], tau, buoyancy_N=veh.W)
    faster = model.nu_dot(veh, LEVEL, [1.1 * speed, 0, 0, 0, 0, 0], tau, buoyancy_N=veh.W)
    assert slower[0] > 0 > faster[0]


def test_terminal_speed_is_reached_in_simulation(veh):
    dynamics = Dynamics(veh)
    tau = dynamics.tau([24.0, 0, 0, 0, 0])
    nu = np.zeros(6)
    dt = 0.01
    for _ in range(6000):  # 60 s, semi-implicit Euler is enough for a first-order surge lag
        nu = nu + dt * dynamics.nu_dot(LEVEL, nu, tau, buoyancy_N=veh.W)
        nu[3:] = 0.0  # hold the attitude: only the surge balance is under test
        nu[1:3] = 0.0
    assert nu[0] == pytest.approx(terminal_surge_speed(veh, tau[0]), rel=1e-3)
