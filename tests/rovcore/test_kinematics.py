"""Properties of the rotations and kinematic transforms in rovcore.kinematics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rovcore.kinematics import (
    J_dot_euler,
    J_euler,
    R_nb_euler,
    R_nb_quat,
    R_nb_rows,
    Rx,
    Ry,
    Rz,
    T_euler,
    down_in_body,
    down_in_body_euler,
    euler_from_quat,
    quat_conj,
    quat_dot,
    quat_from_euler,
    quat_mul,
    quat_mul_exp,
    quat_normalize,
    skew,
    wrap_pi,
)

RNG_SEED = 20140101
N_SAMPLES = 50


def random_euler(rng: np.random.Generator) -> tuple[float, float, float]:
    # Keep pitch away from the +-90 deg singularity of T and of the Euler parametrization.
    return (
        rng.uniform(-math.pi, math.pi),
        rng.uniform(-1.4, 1.4),
        rng.uniform(-math.pi, math.pi),
    )


def random_unit_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def quat_exp(rotation_vector: np.ndarray) -> np.ndarray:
    """Unit quaternion of a rotation by |v| about v (exact propagation for constant body rate)."""
    angle = float(np.linalg.norm(rotation_vector))
    if angle == 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    axis = rotation_vector / angle
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def propagate(q: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """Attitude after dt s at constant body rate omega (body-frame increment on the right)."""
    return quat_mul(q, quat_exp(omega * dt))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(RNG_SEED)


def test_skew_is_cross_product(rng):
    for _ in range(N_SAMPLES):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-14)
        np.testing.assert_allclose(skew(a), -skew(a).T)


def test_rotations_are_orthonormal_with_det_one(rng):
    for _ in range(N_SAMPLES):
        phi, theta, psi = random_euler(rng)
        for R in (Rx(phi), Ry(theta), Rz(psi), R_nb_euler(phi, theta, psi)):
            np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-13)
            assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-13)
        R = R_nb_quat(random_unit_quat(rng))
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-13)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-13)


def test_euler_angles_have_the_ned_meaning():
    angle = 0.3
    # Positive yaw turns the nose from north towards east.
    np.testing.assert_allclose(
        R_nb_euler(0, 0, angle) @ [1, 0, 0], [math.cos(angle), math.sin(angle), 0], atol=1e-15
    )
    # Positive pitch lifts the nose: the forward axis gets a negative (upward) down-component.
    np.testing.assert_allclose(
        R_nb_euler(0, angle, 0) @ [1, 0, 0], [math.cos(angle), 0, -math.sin(angle)], atol=1e-15
    )
    # Positive roll lowers the starboard side.
    np.testing.assert_allclose(
        R_nb_euler(angle, 0, 0) @ [0, 1, 0], [0, math.cos(angle), math.sin(angle)], atol=1e-15
    )


def test_R_nb_euler_is_zyx_product(rng):
    phi, theta, psi = random_euler(rng)
    np.testing.assert_allclose(R_nb_euler(phi, theta, psi), Rz(psi) @ Ry(theta) @ Rx(phi))


def test_quaternion_rotation_matches_euler_rotation(rng):
    for _ in range(N_SAMPLES):
        angles = random_euler(rng)
        q = quat_from_euler(*angles)
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(R_nb_quat(q), R_nb_euler(*angles), atol=1e-13)


def test_quaternion_rotates_as_q_v_qconj(rng):
    q, v = random_unit_quat(rng), rng.normal(size=3)
    rotated = quat_mul(quat_mul(q, np.concatenate([[0.0], v])), quat_conj(q))
    np.testing.assert_allclose(rotated[1:], R_nb_quat(q) @ v, atol=1e-13)
    assert rotated[0] == pytest.approx(0.0, abs=1e-13)


def test_euler_quaternion_round_trips(rng):
    for _ in range(N_SAMPLES):
        angles = np.array(random_euler(rng))
        np.testing.assert_allclose(euler_from_quat(quat_from_euler(*angles)), angles, atol=1e-12)
        q = random_unit_quat(rng)
        back = quat_from_euler(*euler_from_quat(q))
        # q and -q are the same rotation.
        assert min(np.linalg.norm(back - q), np.linalg.norm(back + q)) < 1e-12


def test_euler_from_quat_accepts_unnormalized_quaternion(rng):
    angles = np.array(random_euler(rng))
    np.testing.assert_allclose(euler_from_quat(3.7 * quat_from_euler(*angles)), angles, atol=1e-12)


def test_quat_mul_composes_rotations(rng):
    p, q = random_unit_quat(rng), random_unit_quat(rng)
    np.testing.assert_allclose(R_nb_quat(quat_mul(p, q)), R_nb_quat(p) @ R_nb_quat(q), atol=1e-13)
    np.testing.assert_allclose(quat_mul(q, quat_conj(q)), [1, 0, 0, 0], atol=1e-14)


def test_quat_normalize():
    np.testing.assert_allclose(quat_normalize([0.0, 2.0, 0.0, 0.0]), [0, 1, 0, 0])
    # The sign is kept so a filter's quaternion estimate stays continuous.
    np.testing.assert_allclose(quat_normalize([-2.0, 0.0, 0.0, 0.0]), [-1, 0, 0, 0])
    with pytest.raises(ValueError):
        quat_normalize([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        quat_normalize([np.nan, 0.0, 0.0, 1.0])


def test_quat_dot_matches_finite_difference_of_exact_motion(rng):
    h = 1e-5
    for _ in range(N_SAMPLES):
        q, omega = random_unit_quat(rng), rng.normal(size=3)
        numeric = (propagate(q, omega, h) - propagate(q, omega, -h)) / (2 * h)
        np.testing.assert_allclose(quat_dot(q, omega), numeric, atol=1e-8)


def test_quat_dot_gives_R_dot_equal_R_S_omega(rng):
    h = 1e-6
    for _ in range(N_SAMPLES):
        q, omega = random_unit_quat(rng), rng.normal(size=3)
        q_dot = quat_dot(q, omega)
        R_dot = (R_nb_quat(q + h * q_dot) - R_nb_quat(q - h * q_dot)) / (2 * h)
        np.testing.assert_allclose(R_dot, R_nb_quat(q) @ skew(omega), atol=1e-8)


def rodrigues(rotation_vector: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation by |v| about v: I + sin a K + (1 − cos a) K²."""
    angle = float(np.linalg.norm(rotation_vector))
    K = skew(rotation_vector / angle)
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K


def test_quat_mul_exp_turns_the_body_by_the_rotation_vector_at_large_angles(rng):
    for angle in (1e-3, 0.3, 1.0, 2.5, math.pi - 1e-6):
        for _ in range(N_SAMPLES):
            q = random_unit_quat(rng)
            axis = rng.normal(size=3)
            r = angle * axis / np.linalg.norm(axis)
            turned = quat_mul_exp(tuple(q.tolist()), *r.tolist())
            assert len(turned) == 4 and all(type(c) is float for c in turned)
            assert math.fsum(c * c for c in turned) == pytest.approx(1.0, abs=1e-15)
            # a body-axes rotation multiplies R_nb on the right
            np.testing.assert_allclose(R_nb_quat(turned), R_nb_quat(q) @ rodrigues(r),
                                       atol=1e-14)
    yawed = quat_mul_exp((1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 2.0)
    np.testing.assert_allclose(R_nb_quat(yawed), R_nb_euler(0.0, 0.0, 2.0), atol=1e-15)


def test_quat_mul_exp_of_a_small_rotation_follows_quat_dot(rng):
    h = 1e-6
    for _ in range(N_SAMPLES):
        q, omega = random_unit_quat(rng), rng.normal(size=3)
        ahead = np.array(quat_mul_exp(q.tolist(), *(omega * h).tolist()))
        behind = np.array(quat_mul_exp(q.tolist(), *(-omega * h).tolist()))
        np.testing.assert_allclose((ahead - behind) / (2 * h), quat_dot(q, omega), atol=1e-9)


def test_quat_mul_exp_is_exact_for_a_constant_rate_step_after_step(rng):
    """Many steps of ω dt make one of ω N dt (a first-order Exp loses a³/12 a step)."""
    for _ in range(10):
        q, omega = random_unit_quat(rng), rng.normal(size=3) * 3.0
        stepped = tuple(q.tolist())
        for _ in range(100):
            stepped = quat_mul_exp(stepped, *(omega * 0.01).tolist())
        np.testing.assert_allclose(R_nb_quat(stepped),
                                   R_nb_quat(quat_mul_exp(q.tolist(), *omega.tolist())),
                                   atol=1e-12)


def test_quat_mul_exp_is_the_exact_exp_at_every_angle_small_ones_too(rng):
    """Exact to rounding at every angle: under 1e-8 rad Exp's limit (1, r/2) is what the exact
    formula rounds to, and above it nothing is first order (the EKF's corrections, 1e-6 to
    1e-3 rad, once were: 1e-11 rad off at 5e-4)."""
    for angle in (0.0, 1e-300, 1e-12, 5e-9, 1e-8, 1.0000001e-8, 3e-8, 1e-6, 1e-4, 5e-4, 1e-2):
        for _ in range(N_SAMPLES):
            q = random_unit_quat(rng)
            axis = rng.normal(size=3)
            r = angle * axis / np.linalg.norm(axis)
            expected = quat_normalize(quat_mul(q, quat_exp(r)))
            np.testing.assert_allclose(quat_mul_exp(q.tolist(), *r.tolist()), expected,
                                       rtol=0, atol=1e-15)


def test_T_euler_matches_finite_difference_of_euler_angles(rng):
    h = 1e-6
    for _ in range(N_SAMPLES):
        angles = np.array(random_euler(rng))
        omega = rng.normal(size=3)
        q = quat_from_euler(*angles)
        forward = euler_from_quat(propagate(q, omega, h))
        backward = euler_from_quat(propagate(q, omega, -h))
        # Wrap so a step across +-pi in roll or yaw is not read as a jump of 2 pi.
        rate = np.angle(np.exp(1j * (forward - backward))) / (2 * h)
        np.testing.assert_allclose(T_euler(angles[0], angles[1]) @ omega, rate, atol=1e-6)


def test_J_euler_blocks(rng):
    angles = np.array(random_euler(rng))
    eta = np.concatenate([rng.normal(size=3), angles])
    nu = rng.normal(size=6)
    J = J_euler(eta)
    np.testing.assert_allclose(J[:3, :3], R_nb_euler(*angles))
    np.testing.assert_allclose(J[3:, 3:], T_euler(angles[0], angles[1]))
    np.testing.assert_allclose(J[:3, 3:], 0.0)
    np.testing.assert_allclose(J[3:, :3], 0.0)
    np.testing.assert_allclose((J @ nu)[:3], R_nb_euler(*angles) @ nu[:3])


def test_J_dot_matches_finite_difference_along_the_motion(rng):
    h = 1e-6
    for _ in range(N_SAMPLES):
        angles = np.array(random_euler(rng))
        nu = rng.normal(size=6)
        eta = np.concatenate([rng.normal(size=3), angles])
        q = quat_from_euler(*angles)
        # J does not depend on position; only the attitude moves, at the constant body rate.
        J_later, J_earlier = (
            J_euler(np.concatenate([eta[:3], euler_from_quat(propagate(q, nu[3:], dt))]))
            for dt in (h, -h)
        )
        numeric = (J_later - J_earlier) / (2 * h)
        np.testing.assert_allclose(J_dot_euler(eta, nu), numeric, atol=1e-6)


# ---- the float helpers the estimator uses ------------------------------------------------


def edge_angles() -> list[float]:
    pi = math.pi
    return [0.0, -0.0, pi, -pi, 2 * pi, -2 * pi, 3 * pi, -3 * pi, math.nextafter(pi, 0.0),
            math.nextafter(pi, 4.0), math.nextafter(-pi, 0.0), math.nextafter(-pi, -4.0),
            1e-300, -1e-300, 5e-324, 1e6, -1e6, 123456.789]


def test_wrap_pi_lands_in_the_half_open_interval_and_is_idempotent(rng):
    angles = edge_angles() + rng.uniform(-50.0, 50.0, 2000).tolist() + rng.uniform(
        -4.0, 4.0, 2000).tolist()
    for a in angles:
        w = wrap_pi(a)
        assert type(w) is float
        assert -math.pi < w <= math.pi, a
        assert wrap_pi(w) == w, a  # exactly
        # The same direction: a whole number of turns away.
        turns = (a - w) / (2 * math.pi)
        assert abs(turns - round(turns)) < 1e-9 * max(1.0, abs(a)), a
    assert wrap_pi(math.pi) == math.pi and wrap_pi(-math.pi) == math.pi  # the half turn


def test_wrap_pi_is_the_arithmetic_the_estimator_always_used():
    """fmod(a + π, 2π), moved into (0, 2π], less π: the numbers the EKF had, to the bit."""
    for a in edge_angles() + [0.1 * k for k in range(-100, 100)]:
        r = math.fmod(a + math.pi, 2.0 * math.pi)
        if r <= 0.0:
            r += 2.0 * math.pi
        assert wrap_pi(a) == r - math.pi


def test_R_nb_rows_is_R_nb_quat_as_float_rows_and_orthonormal(rng):
    for _ in range(N_SAMPLES):
        q = random_unit_quat(rng)
        rows = R_nb_rows(tuple(q.tolist()))
        assert len(rows) == 3 and all(len(r) == 3 and all(type(x) is float for x in r)
                                      for r in rows)
        R = np.array(rows)
        np.testing.assert_array_equal(R, R_nb_quat(q))  # the same arithmetic, to the bit
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-13)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-13)


def test_down_in_body_is_the_third_row_of_R_nb_to_the_bit_and_NED_down_seen_from_the_body(rng):
    for _ in range(N_SAMPLES):
        q = random_unit_quat(rng)
        k = down_in_body(*q.tolist())
        assert len(k) == 3 and all(type(c) is float for c in k)
        # R_nb_flat writes the same row out inline for the simulator: held equal to the bit
        np.testing.assert_array_equal(k, R_nb_quat(q)[2])
        # and it is what it says: NED down (0, 0, 1) rotated into body axes, q* (0, e_d) q
        seen = quat_mul(quat_mul(quat_conj(q), [0.0, 0.0, 0.0, 1.0]), q)
        np.testing.assert_allclose(k, seen[1:], atol=1e-15)
    # a level vehicle sees down along its z; upside down along −z; nose straight down along x
    assert down_in_body(1.0, 0.0, 0.0, 0.0) == (0.0, 0.0, 1.0)
    assert down_in_body(0.0, 1.0, 0.0, 0.0) == (0.0, 0.0, -1.0)
    nose_down = quat_from_euler(0.0, -math.pi / 2, 0.3).tolist()
    np.testing.assert_allclose(down_in_body(*nose_down), (1.0, 0.0, 0.0), atol=1e-15)


def test_down_in_body_takes_arrays_of_quaternions_with_the_same_numbers(rng):
    qs = rng.normal(size=(N_SAMPLES, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    rows = np.stack(down_in_body(*qs.T), axis=1)
    np.testing.assert_array_equal(rows, [down_in_body(*q) for q in qs.tolist()])


def test_down_in_body_euler_is_the_quaternion_form_at_any_yaw(rng):
    for _ in range(N_SAMPLES):
        phi, theta, psi = random_euler(rng)
        k = down_in_body_euler(phi, theta)
        assert len(k) == 3 and all(type(c) is float for c in k)
        np.testing.assert_allclose(k, R_nb_euler(phi, theta, psi)[2], atol=1e-15)
        np.testing.assert_allclose(k, down_in_body(*quat_from_euler(phi, theta, psi)),
                                   atol=1e-15)
    np.testing.assert_allclose(down_in_body_euler(math.pi, 0.0), (0.0, 0.0, -1.0), atol=1e-15)
    np.testing.assert_allclose(down_in_body_euler(0.0, -math.pi / 2), (1.0, 0.0, 0.0),
                               atol=1e-15)
    np.testing.assert_allclose(down_in_body_euler(math.pi / 2, 0.0), (0.0, 1.0, 0.0),
                               atol=1e-15)


def test_euler_from_quat_of_a_unit_quaternion_is_the_closed_form_to_the_bit(rng):
    """A quaternion kept at unit norm (as the EKF keeps it) is not normalized again: the angles
    are the closed-form ones of its own components, as the EKF writes them inline."""
    for _ in range(N_SAMPLES):
        w, x, y, z = random_unit_quat(rng).tolist()
        expected = (math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
                    math.asin(max(-1.0, min(1.0, 2 * (w * y - x * z)))),
                    math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
        assert tuple(euler_from_quat((w, x, y, z))) == expected
        assert tuple(euler_from_quat(np.array([w, x, y, z]))) == expected
    with pytest.raises(ValueError):
        euler_from_quat([math.nan, 0.0, 0.0, 1.0])
    with pytest.raises(ValueError):
        euler_from_quat([0.0, 0.0, 0.0, 0.0])
