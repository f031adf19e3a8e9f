"""Calibrating the magnetometer: its hard iron, and the motors' interference.

A field that is constant in NED, seen from a rotating body with a constant offset h (hard
iron), lies on a sphere of radius ‖b_earth‖ centred on h. :func:`fit_hard_iron` finds that
centre: first an algebraic (linear) sphere fit, then a robust non-linear least-squares fit of
the distances, with the radius fixed to the Earth field's magnitude when it is known (a torpedo
cannot roll, so the samples cover a band of the sphere and a free radius would trade off against
the vertical offset).

Procedure on the vehicle: turn slowly through 360° at two or three pitch angles (±20°) with the
thrusters at low power (their currents disturb the field), fit, and write the result to
``EKF_MAG_HX``/``HY``/``HZ``.

The motors' currents move the field too (docs/vehicle.md, "Magnetometer"):
:func:`fit_motor_interference` fits, per motor, the offset at full effort from a run with the
vehicle tied down (ArduPilot's compassmot), for ``EKF_MOTn_X``/``Y``/``Z``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

__all__ = ["HardIronFit", "MotorInterferenceFit", "fit_hard_iron", "fit_motor_interference"]


@dataclass(frozen=True)
class HardIronFit:
    """Result of :func:`fit_hard_iron`.

    Attributes
    ----------
    hard_iron_uT : ndarray, shape (3,)
        The offset to subtract from the raw field, body frame, µT.
    radius_uT : float
        The fitted (or imposed) field magnitude, µT.
    residual_rms_uT : float
        RMS of ‖m − h‖ − radius over the samples used, µT.
    samples : int
        Samples used (finite ones).
    """

    hard_iron_uT: np.ndarray
    radius_uT: float
    residual_rms_uT: float
    samples: int


def fit_hard_iron(mag_uT, field_uT: float | None = None) -> HardIronFit:
    """Fit the hard-iron offset of raw magnetometer samples.

    Parameters
    ----------
    mag_uT : array_like, shape (N, 3)
        Raw field samples in the body frame, µT (no hard iron removed). Rows with NaN are
        ignored.
    field_uT : float, optional
        The Earth field's magnitude, µT (``EKF_MAG_B``); fixes the sphere's radius. Default:
        the radius is fitted too.

    Returns
    -------
    HardIronFit

    Raises
    ------
    ValueError
        With fewer than 10 finite samples, or samples that do not span enough directions.
    """
    m = np.asarray(mag_uT, dtype=float).reshape(-1, 3)
    m = m[np.isfinite(m).all(axis=1)]
    if len(m) < 10:
        raise ValueError(f"fit_hard_iron: {len(m)} finite samples, need at least 10")
    # Algebraic fit: |m|² = 2 m·c + k, linear in (c, k).
    A = np.c_[2.0 * m, np.ones(len(m))]
    sol, *_ = np.linalg.lstsq(A, np.einsum("ij,ij->i", m, m), rcond=None)
    centre0 = sol[:3]
    if np.linalg.matrix_rank(A) < 4:
        raise ValueError("fit_hard_iron: the samples do not span enough directions; turn more")
    radius0 = float(np.sqrt(max(sol[3] + centre0 @ centre0, 1e-9)))
    if field_uT is not None:
        def residual(c):
            return np.linalg.norm(m - c, axis=1) - field_uT
        res = least_squares(residual, centre0, loss="soft_l1", f_scale=0.5)
        centre, radius = res.x, float(field_uT)
    else:
        def residual(x):
            return np.linalg.norm(m - x[:3], axis=1) - x[3]
        res = least_squares(residual, np.r_[centre0, radius0], loss="soft_l1", f_scale=0.5)
        centre, radius = res.x[:3], float(res.x[3])
    r = np.linalg.norm(m - centre, axis=1) - radius
    return HardIronFit(np.asarray(centre), radius, float(np.sqrt(np.mean(r * r))), len(m))


@dataclass(frozen=True)
class MotorInterferenceFit:
    """Result of :func:`fit_motor_interference`.

    Attributes
    ----------
    offsets_uT : ndarray, shape (n_motors, 3)
        Per motor, the field offset at full effort, body frame, µT: ``EKF_MOTn_X/Y/Z``
        (rows of motors the data did not run are 0).
    fitted : ndarray of bool, shape (n_motors,)
        Which motors the data ran enough to fit.
    residual_rms_before_uT, residual_rms_after_uT : float
        RMS of the field's difference from the expected one without and with the fit, µT.
    samples : int
    """

    offsets_uT: np.ndarray
    fitted: np.ndarray
    residual_rms_before_uT: float
    residual_rms_after_uT: float
    samples: int


def fit_motor_interference(mag_uT, effort, expected_uT=None,
                           min_effort: float = 0.05) -> MotorInterferenceFit:
    """Fit each motor's compass interference, as ArduPilot's compassmot does.

    The field the compass reads, hard iron removed, is the Earth's field in body axes plus
    Σ_n e_n k_n, e_n the motor's effort (:attr:`rovcore.model.Motors.effort`, proportional to
    its current). Procedure on the vehicle: tie it down (the attitude stays put, so the
    Earth's field in body axes is a constant: leave ``expected_uT`` out and it is fitted), and
    run each motor in turn up to full and back; in the SITL the truth gives ``expected_uT``.

    Parameters
    ----------
    mag_uT : array_like, shape (N, 3)
        The field, hard (and soft) iron removed, µT. Rows with NaN are ignored.
    effort : array_like, shape (N, n_motors)
        Each motor's effort at each sample.
    expected_uT : array_like, shape (N, 3), optional
        The field without motors (R_nbᵀ b_n), µT; default: a constant, fitted.
    min_effort : float
        A motor whose effort never exceeds this is not fitted (its offsets stay 0).

    Returns
    -------
    MotorInterferenceFit

    Raises
    ------
    ValueError
        With fewer samples than unknowns, or when no motor ran.
    """
    m = np.asarray(mag_uT, dtype=float).reshape(-1, 3)
    e = np.asarray(effort, dtype=float)
    if e.ndim != 2 or len(e) != len(m):
        raise ValueError("fit_motor_interference: effort must be (N, n_motors) like mag_uT")
    y = m if expected_uT is None else m - np.asarray(expected_uT, dtype=float).reshape(-1, 3)
    ok = np.isfinite(y).all(axis=1) & np.isfinite(e).all(axis=1)
    y, e = y[ok], e[ok]
    ran = e.max(axis=0, initial=0.0) > min_effort
    if not ran.any():
        raise ValueError("fit_motor_interference: no motor ran; run each up to full power")
    A = e[:, ran]
    if expected_uT is None:
        A = np.c_[np.ones(len(A)), A]
    if len(A) <= A.shape[1]:
        raise ValueError(f"fit_motor_interference: {len(A)} samples, need more than "
                         f"{A.shape[1]}")
    sol, *_ = np.linalg.lstsq(A, y, rcond=None)
    before = y - (y.mean(axis=0) if expected_uT is None else 0.0)
    after = y - A @ sol
    offsets = np.zeros((e.shape[1], 3))
    offsets[ran] = sol[-int(ran.sum()):]
    return MotorInterferenceFit(offsets, ran, float(np.sqrt(np.mean(before ** 2))),
                                float(np.sqrt(np.mean(after ** 2))), len(y))
