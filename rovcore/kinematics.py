"""Rotations and kinematics in Fossen's notation (Handbook of Marine Craft Hydrodynamics, 2011).

Frames: NED earth frame {n}, body frame {b} (x forward, y starboard, z down, origin at the CG).
``R_nb`` maps body vectors to NED: v^n = R_nb v^b. Euler angles are the zyx convention,
R_nb = Rz(psi) Ry(theta) Rx(phi). Quaternions are Hamilton, ordered (w, x, y, z), and rotate body
to NED: v^n = q (0, v^b) q*.

Kinematics: eta_dot = J(eta) nu with eta = (n, e, d, phi, theta, psi), nu = (u, v, w, p, q, r) and
J = diag(R_nb, T); for the quaternion q_dot = 1/2 q (x) (0, omega). Angles in rad, rates in rad/s.

Most functions take and return numpy arrays. :func:`wrap_pi`, :func:`R_nb_rows`,
:func:`down_in_body`, :func:`down_in_body_euler` and :func:`quat_mul_exp` are plain float
arithmetic instead, and
:func:`euler_from_quat` computes on floats: the estimator and the controllers call them every
frame, where numpy's per-call overhead at size 3 costs more than the arithmetic. Each is the
stack's one definition (no private copies).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "wrap_pi",
    "skew",
    "Rx",
    "Ry",
    "Rz",
    "R_nb_euler",
    "T_euler",
    "J_euler",
    "J_dot_euler",
    "R_nb_quat",
    "R_nb_flat",
    "R_nb_rows",
    "down_in_body",
    "down_in_body_euler",
    "quat_mul",
    "quat_conj",
    "quat_dot",
    "quat_mul_exp",
    "quat_from_euler",
    "euler_from_quat",
    "quat_normalize",
]


_PI = math.pi
_TWO_PI = 2.0 * math.pi
#: |‖q‖² − 1| up to which :func:`euler_from_quat` takes q as unit (a few rounding errors).
_UNIT_NORM2_TOL = 1e-12
#: Rotation angle², rad², up to which :func:`quat_mul_exp` takes Exp's limit: below 2e-8 rad
#: the exact cos(a/2) and sin(a/2)/a round to 1 and 1/2 anyway, so it only keeps a zero
#: rotation from dividing by zero.
_EXP_LIMIT_ANGLE2 = 1e-16


def wrap_pi(angle: float) -> float:
    """An angle wrapped to (−π, π].

    Parameters
    ----------
    angle : float
        Any finite angle, rad.

    Returns
    -------
    float
        The same direction in (−π, π], rad; π (not −π) for the half turn. Idempotent,
        ``wrap_pi(wrap_pi(a)) == wrap_pi(a)`` exactly, though an angle already in range may
        come back one rounding of ``a + π`` away from itself.
    """
    a = math.fmod(angle + _PI, _TWO_PI)
    if a <= 0.0:
        a += _TWO_PI
    return a - _PI


def skew(a: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix S(a) with S(a) b = a x b.

    Parameters
    ----------
    a : array_like, shape (3,)

    Returns
    -------
    ndarray, shape (3, 3)
    """
    a1, a2, a3 = a
    return np.array([[0.0, -a3, a2], [a3, 0.0, -a1], [-a2, a1, 0.0]])


def Rx(phi: float) -> np.ndarray:
    """Rotation by `phi` (rad) about the x axis, shape (3, 3)."""
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def Ry(theta: float) -> np.ndarray:
    """Rotation by `theta` (rad) about the y axis, shape (3, 3)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def Rz(psi: float) -> np.ndarray:
    """Rotation by `psi` (rad) about the z axis, shape (3, 3)."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def R_nb_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body-to-NED rotation from zyx Euler angles, R_nb = Rz(psi) Ry(theta) Rx(phi).

    Parameters
    ----------
    phi, theta, psi : float
        Roll, pitch, yaw, rad.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    return Rz(psi) @ Ry(theta) @ Rx(phi)


def T_euler(phi: float, theta: float) -> np.ndarray:
    """Euler-angle rate transform, (phi_dot, theta_dot, psi_dot) = T (p, q, r).

    Singular at theta = +-pi/2.

    Parameters
    ----------
    phi, theta : float
        Roll and pitch, rad.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, tth = math.cos(theta), math.tan(theta)
    return np.array(
        [
            [1.0, sphi * tth, cphi * tth],
            [0.0, cphi, -sphi],
            [0.0, sphi / cth, cphi / cth],
        ]
    )


def J_euler(eta: np.ndarray) -> np.ndarray:
    """Kinematic transform J(eta) = diag(R_nb, T), eta_dot = J(eta) nu.

    Parameters
    ----------
    eta : array_like, shape (6,)
        (n, e, d) in m and (phi, theta, psi) in rad.

    Returns
    -------
    ndarray, shape (6, 6)
    """
    phi, theta, psi = eta[3], eta[4], eta[5]
    J = np.zeros((6, 6))
    J[:3, :3] = R_nb_euler(phi, theta, psi)
    J[3:, 3:] = T_euler(phi, theta)
    return J


def J_dot_euler(eta: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Time derivative of J(eta) along the motion, dJ/dt = diag(R_nb S(omega), T_dot).

    Used by the exact linearization a^b = J^-1 (a^n - J_dot nu).

    Parameters
    ----------
    eta : array_like, shape (6,)
        Position (m) and Euler angles (rad).
    nu : array_like, shape (6,)
        Body velocities (m/s) and rates (rad/s).

    Returns
    -------
    ndarray, shape (6, 6)
    """
    phi, theta, psi = eta[3], eta[4], eta[5]
    omega = np.asarray(nu[3:6], dtype=float)
    phi_dot, theta_dot, _ = T_euler(phi, theta) @ omega
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, tth = math.cos(theta), math.tan(theta)
    # dT/dphi and dT/dtheta of the entries of T; d(1/cos)/dtheta = tan/cos, d(tan)/dtheta = 1/cos^2.
    dT_dphi = np.array(
        [
            [0.0, cphi * tth, -sphi * tth],
            [0.0, -sphi, -cphi],
            [0.0, cphi / cth, -sphi / cth],
        ]
    )
    dT_dtheta = np.array(
        [
            [0.0, sphi / cth**2, cphi / cth**2],
            [0.0, 0.0, 0.0],
            [0.0, sphi * tth / cth, cphi * tth / cth],
        ]
    )
    J_dot = np.zeros((6, 6))
    # R_dot = R S(omega) because omega is expressed in the body frame.
    J_dot[:3, :3] = R_nb_euler(phi, theta, psi) @ skew(omega)
    J_dot[3:, 3:] = dT_dphi * phi_dot + dT_dtheta * theta_dot
    return J_dot


def R_nb_flat(qw: float, qx: float, qy: float, qz: float) -> tuple[float, ...]:
    """Body-to-NED rotation of a unit quaternion, row major, as 9 floats: the one formula.

    The simulator runs it several times a step, so it is plain float arithmetic;
    :func:`R_nb_rows` and :func:`R_nb_quat` give the same numbers as rows and as an array.

    Parameters
    ----------
    qw, qx, qy, qz : float
        Hamilton quaternion (w, x, y, z), unit norm.

    Returns
    -------
    tuple of 9 float
        R_nb row by row; the last three are NED down in body axes, :func:`down_in_body`
        written out (a call per step would cost the simulator more than the arithmetic).
    """
    return (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy),
            2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx),
            2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy))


def R_nb_quat(q: np.ndarray) -> np.ndarray:
    """Body-to-NED rotation matrix of a unit quaternion (:func:`R_nb_flat` as an array).

    Parameters
    ----------
    q : array_like, shape (4,)
        Hamilton quaternion (w, x, y, z), unit norm.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    return np.array(R_nb_flat(*q)).reshape(3, 3)


def R_nb_rows(q) -> tuple[tuple[float, float, float], ...]:
    """Body-to-NED rotation of a unit quaternion as three row tuples of floats
    (:func:`R_nb_flat` by rows; cheaper than numpy for one 3-vector).

    Parameters
    ----------
    q : sequence of 4 float
        Hamilton quaternion (w, x, y, z), unit norm.

    Returns
    -------
    tuple of 3 tuple of 3 float
        The rows of R_nb; the third is NED down in body axes.
    """
    r = R_nb_flat(*q)
    return (r[0:3], r[3:6], r[6:9])


def down_in_body(qw, qx, qy, qz):
    """NED down in body axes of a unit quaternion: the third row of R_nb, the one formula.

    Gravity's direction as the body sees it; its components are also d's sensitivity to the
    body velocities, ḋ = k · (u, v, w). :func:`R_nb_flat` writes the same row out inline (it
    runs several times a simulator step; a test holds the two equal to the bit).

    Parameters
    ----------
    qw, qx, qy, qz : float or ndarray
        Hamilton quaternion (w, x, y, z), body → NED, unit norm; arrays of N quaternions'
        components give arrays of N (the same arithmetic, element by element).

    Returns
    -------
    tuple of 3 float or 3 ndarray
        (k_x, k_y, k_z), dimensionless, a unit vector.
    """
    return (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy))


def down_in_body_euler(phi: float, theta: float) -> tuple[float, float, float]:
    """NED down in body axes from roll and pitch: the third row of R_nb_euler (any yaw).

    Parameters
    ----------
    phi, theta : float
        Roll and pitch, rad.

    Returns
    -------
    tuple of 3 float
        (−sin θ, cos θ sin φ, cos θ cos φ), dimensionless, a unit vector.
    """
    cth = math.cos(theta)
    return (-math.sin(theta), cth * math.sin(phi), cth * math.cos(phi))


def quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p (x) q of quaternions (w, x, y, z), shape (4,)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (w, -x, -y, -z); the inverse of a unit quaternion."""
    return np.array([q[0], -q[1], -q[2], -q[3]], dtype=float)


def quat_dot(q: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Quaternion derivative q_dot = 1/2 q (x) (0, omega).

    Parameters
    ----------
    q : array_like, shape (4,)
        Body-to-NED quaternion (w, x, y, z).
    omega : array_like, shape (3,)
        Body angular rate (p, q, r), rad/s.

    Returns
    -------
    ndarray, shape (4,)
        dq/dt, 1/s.
    """
    return 0.5 * quat_mul(q, np.array([0.0, omega[0], omega[1], omega[2]]))


def quat_mul_exp(q, rx: float, ry: float, rz: float) -> tuple[float, float, float, float]:
    """q ⊗ Exp(r): the attitude q turned by the rotation vector r, in body axes.

    The estimator's one attitude step, on floats: its prediction (r = ω dt, exact for a
    rate constant over dt) and its correction (r = δθ, the error state).

    Parameters
    ----------
    q : sequence of 4 float
        Hamilton quaternion (w, x, y, z), body → NED.
    rx, ry, rz : float
        Rotation vector in body axes, rad: the axis times the angle.

    Returns
    -------
    tuple of 4 float
        The product scaled to unit norm, so that rounding does not build up step after step.
    """
    a2 = rx * rx + ry * ry + rz * rz
    if a2 > _EXP_LIMIT_ANGLE2:
        a = math.sqrt(a2)
        c, s = math.cos(0.5 * a), math.sin(0.5 * a) / a
    else:
        c, s = 1.0, 0.5
    ex, ey, ez = rx * s, ry * s, rz * s
    qw, qx, qy, qz = q
    w, x, y, z = (qw * c - qx * ex - qy * ey - qz * ez,
                  qw * ex + qx * c + qy * ez - qz * ey,
                  qw * ey - qx * ez + qy * c + qz * ex,
                  qw * ez + qx * ey - qy * ex + qz * c)
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    return (w * n, x * n, y * n, z * n)


def quat_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """Unit quaternion of zyx Euler angles: q = qz(psi) (x) qy(theta) (x) qx(phi).

    Parameters
    ----------
    phi, theta, psi : float
        Roll, pitch, yaw, rad.

    Returns
    -------
    ndarray, shape (4,)
        (w, x, y, z) with R_nb_quat(q) == R_nb_euler(phi, theta, psi).
    """
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def euler_from_quat(q) -> np.ndarray:
    """Zyx Euler angles of a quaternion, as an array: :func:`euler_floats` (see there)."""
    return np.array(euler_floats(q))


def euler_floats(q) -> tuple[float, float, float]:
    """Zyx Euler angles of a quaternion.

    The one quaternion-to-Euler conversion of the stack; the estimator's :meth:`estimate`
    writes the same formula out inline (a test holds them equal to the bit).

    Parameters
    ----------
    q : sequence of 4 float
        (w, x, y, z), any non-zero norm. A quaternion within rounding of unit norm
        (|‖q‖² − 1| ≤ 1e-12, as a filter keeps it) is used as it is, so the angles are exactly
        the closed-form ones of its components; any other is normalized first.

    Returns
    -------
    tuple of 3 float
        (phi, theta, psi) in rad; phi, psi in (-pi, pi], theta in [-pi/2, pi/2]. At
        theta = +-pi/2 only phi -+ psi is defined (a tuple of Python floats: cheaper per
        frame than the array of :func:`euler_from_quat`, with the same values).

    Raises
    ------
    ValueError
        If q has zero or non-finite norm.
    """
    w, x, y, z = q
    n2 = w * w + x * x + y * y + z * z
    if not abs(n2 - 1.0) <= _UNIT_NORM2_TOL:  # also for NaN and inf
        n = math.sqrt(n2)
        if not math.isfinite(n) or n == 0.0:
            raise ValueError(f"cannot normalize quaternion {q!r}")
        w, x, y, z = w / n, x / n, y / n, z / n  # floats: a MAVLink float32 q, every frame
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    # Clip: rounding can push |sin(theta)| a hair over 1 near the gimbal-lock attitude.
    theta = math.asin(max(-1.0, min(1.0, 2 * (w * y - x * z))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Quaternion scaled to unit norm (sign kept, so a filter's estimate stays continuous).

    Raises
    ------
    ValueError
        If q has zero or non-finite norm.
    """
    q = np.asarray(q, dtype=float)
    norm = float(np.linalg.norm(q))
    if not math.isfinite(norm) or norm == 0.0:
        raise ValueError(f"cannot normalize quaternion {q!r}")
    return q / norm
