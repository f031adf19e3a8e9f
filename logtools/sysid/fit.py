"""The fit: bounded, weighted linear least squares of y = Phi theta, and its statistics.

:func:`fit` chooses what a kind of motion can identify (:func:`fitted_names`), solves for it
(:func:`_solve`), puts back at the prior what the logs leave undetermined and returns a
:class:`SysidResult`; :func:`summary_lines` says how well it went. The reasons behind the
choices (weights, bounds, what is identifiable): :mod:`logtools.sysid`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import lsq_linear

from logtools.sysid.regressors import (
    ROWS,
    LogData,
    parameter_names,
    parameter_units,
    parameter_vector,
    prepare,
    with_parameters,
)
from rovcore import UserError
from rovcore.model import code_to_volts
from rovcore.vehicle import DOF_NAMES, Vehicle

__all__ = ["MAX_REL_STD", "MIN_SAMPLES", "DofStats", "SysidResult", "fit", "fitted_names",
           "summary_lines"]

ROW_UNITS = ("N",) * 3 + ("N m",) * 3  #: unit of each row of the equation, in DOF order

# Coefficients that each kind of motion can identify (names; thrusters by C_<name>).
_ESTIMATE_FITS = {"Z_wdot", "M_qdot", "N_rdot", "Z_w", "M_q", "N_r", "Z_ww", "M_qq", "N_rr"}

MIN_SAMPLES = 200
#: A fitted coefficient whose 1-sigma exceeds this fraction of its value is left at the prior.
MAX_REL_STD = 0.5


@dataclass
class DofStats:
    """How well one row of the equation is fitted.

    Attributes
    ----------
    dof : str
        "surge", ..., "yaw".
    unit : str
        "N" or "N m".
    n : int
        Samples.
    r2 : float
        Coefficient of determination of y by Phi theta.
    rms_residual : float
        RMS of y - Phi theta, N or N m.
    rms_y : float
        RMS of y about its mean, N or N m (the size of what was explained).
    """

    dof: str
    unit: str
    n: int
    r2: float
    rms_residual: float
    rms_y: float


@dataclass
class SysidResult:
    """Fitted coefficients with their uncertainty and the fit statistics.

    Attributes
    ----------
    names, units : list of str
        Every coefficient, in :func:`~logtools.sysid.regressors.parameter_names` order.
    prior : ndarray
        Values of the vehicle file the fit started from.
    value : ndarray
        Fitted values (the prior where held).
    std : ndarray
        1-sigma standard errors (NaN where held).
    fitted : ndarray of bool
        Which coefficients were fitted.
    at_bound : ndarray of bool
        Fitted values that ended on a sign bound (the data wanted the other sign).
    dof : list of DofStats
        Per used row of the equation.
    condition : float
        Condition number of the column-scaled, weighted regressor matrix.
    motion : str
        "truth" or "estimate".
    logs : list of str
        The log files.
    n_samples : int
    vehicle : Vehicle
        The prior vehicle with the fitted values put in.
    not_excited : list of str
        Coefficients this motion could identify but these logs did not excite (held).
    warnings : list of str
        What in the logs may bias this fit.
    undetermined : list of str
        Coefficients the logs left undetermined (1-sigma over :data:`MAX_REL_STD` of the
        value): kept at the prior's value, the others fitted without them.
    """

    names: list[str]
    units: list[str]
    prior: np.ndarray
    value: np.ndarray
    std: np.ndarray
    fitted: np.ndarray
    at_bound: np.ndarray
    dof: list[DofStats]
    condition: float
    motion: str
    logs: list[str]
    n_samples: int
    vehicle: Vehicle
    not_excited: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    undetermined: list[str] = field(default_factory=list)

    def coefficient(self, name: str) -> float:
        """Fitted (or held) value of the coefficient ``name``."""
        return float(self.value[self.names.index(name)])


def fitted_names(vehicle: Vehicle, motion: str, hold: tuple[str, ...] = ()) -> list[str]:
    """Coefficients a fit on ``motion`` estimates (see :mod:`logtools.sysid`)."""
    names = parameter_names(vehicle)
    prior = parameter_vector(vehicle)
    chosen = []
    for name, value in zip(names, prior, strict=True):
        if name in hold or value == 0.0:
            continue  # the vehicle file says the effect is absent: keep it so
        if motion == "estimate" and name not in _ESTIMATE_FITS:
            continue
        chosen.append(name)
    return chosen


def fit(vehicle: Vehicle, logs: list[LogData], motion: str = "truth",
        window_s: float | None = None, skip_s: float = 2.0, hold: tuple[str, ...] = (),
        method: str = "hann") -> SysidResult:
    """Fit the hydrodynamic and thrust coefficients to logs (see :mod:`logtools.sysid`).

    Parameters
    ----------
    vehicle : Vehicle
        The prior: known mass, inertia, buoyancy, geometry, motor settings; its coefficients
        are the starting values and stay where not fitted.
    logs : list of LogData
        Or anything with its attributes: :func:`~logtools.sysid.regressors.prepare`
        reads ``t_motor``, ``u_tilde``, ``truth`` and ``estimate``; the fit itself ``path``
        and, for estimated motion, ``u_tilde`` (whether the main thruster ran).
    motion : {"truth", "estimate"}
    window_s : float, optional
        Filter window, s (default :data:`~logtools.sysid.regressors.DEFAULT_WINDOW_S`).
    skip_s : float
        Seconds at the start of each log not used.
    hold : tuple of str
        Coefficient names to keep at the prior's value.
    method : {"hann", "savgol"}
        The filter (see :mod:`logtools.sysid`).

    Returns
    -------
    SysidResult

    Raises
    ------
    rovcore.UserError
        If the logs hold too few usable samples of that motion.
    """
    if motion not in ROWS:
        raise ValueError(f"motion must be 'truth' or 'estimate', got {motion!r}")
    names = parameter_names(vehicle)
    unknown = [h for h in hold if h not in names]
    if unknown:
        raise UserError(f"--hold: no coefficient {unknown[0]}; the names are {', '.join(names)}")
    samples = prepare(vehicle, logs, motion, window_s, skip_s, method)
    n = samples.t.size
    if n < MIN_SAMPLES:
        raise UserError(f"only {n} usable samples of {motion} motion in the logs (need "
                        f"{MIN_SAMPLES}); a log of a dive with the motors running, below "
                        f"{vehicle.diameter:g} m depth, is needed")
    prior = parameter_vector(vehicle)
    rows = list(ROWS[motion])
    chosen = fitted_names(vehicle, motion, hold)
    # A coefficient whose term stays negligible in these logs (C_Mt without the main thruster,
    # say) cannot be fitted from them: keep it at the prior's value and say so.
    Phi_rows = samples.Phi[:, rows]
    size_y = float(np.linalg.norm(samples.y[:, rows]))
    not_excited = [c for c in chosen if abs(prior[names.index(c)]) * float(
        np.linalg.norm(Phi_rows[:, :, names.index(c)])) < 1e-4 * size_y]
    chosen = [c for c in chosen if c not in not_excited]
    if not chosen:
        raise UserError(f"nothing to fit: the logs do not excite any coefficient that {motion} "
                        "motion can identify")
    # Fit; a coefficient the data leave undetermined (1-sigma over MAX_REL_STD of its value)
    # is put back to the prior's value and the rest fitted again without it.
    undetermined: list[str] = []
    while True:
        cols = np.array([names.index(c) for c in chosen])
        theta, std_fit, resid, Y, condition, at_bound_fit = _solve(
            samples.y[:, rows], Phi_rows, prior, cols)
        loose = [c for c, th, sd in zip(chosen, theta, std_fit, strict=True)
                 if sd > MAX_REL_STD * max(abs(th), abs(prior[names.index(c)]))]
        if not loose or len(loose) == len(chosen):
            break
        worst = max(loose, key=lambda c: std_fit[chosen.index(c)]
                    / max(abs(theta[chosen.index(c)]), abs(prior[names.index(c)])))
        undetermined.append(worst)  # one at a time: the others may firm up without it
        chosen = [c for c in chosen if c != worst]

    value = prior.copy()
    value[cols] = theta
    std = np.full(len(names), np.nan)
    std[cols] = std_fit
    fitted = np.zeros(len(names), bool)
    fitted[cols] = True
    at_bound = np.zeros(len(names), bool)
    at_bound[cols] = at_bound_fit

    stats = []
    for j, i in enumerate(rows):
        yi = Y[:, j]
        ss_tot = float(np.sum((yi - yi.mean()) ** 2))
        ss_res = float(np.sum(resid[:, j] ** 2))
        stats.append(DofStats(DOF_NAMES[i], ROW_UNITS[i], n,
                              1.0 - ss_res / ss_tot if ss_tot > 0 else math.nan,
                              math.sqrt(ss_res / n), math.sqrt(ss_tot / n)))
    warnings = []
    if motion == "estimate":
        # Estimated motion has no surge speed; a running main thruster makes one that the
        # heave row (d_dot) and the Munk moments then miss or get from the prior model only.
        running = np.concatenate([_main_running(vehicle, log.u_tilde) for log in logs])
        if running.size and running.mean() > 0.05:
            warnings.append(f"the main thruster ran in {100 * running.mean():.0f} % of the "
                            "board frames: its surge speed, which the estimate lacks, biases "
                            "heave and pitch; fly estimate logs with it stopped")
    source = f"rov sysid on {', '.join(Path(log.path).name for log in logs)} ({motion} motion)"
    return SysidResult(names, parameter_units(vehicle), prior, value, std, fitted, at_bound,
                       stats, condition, motion, [log.path for log in logs], n,
                       with_parameters(vehicle, value, source), not_excited, warnings,
                       undetermined)


def _main_running(vehicle: Vehicle, u_tilde: np.ndarray) -> np.ndarray:
    """Per board frame, whether the main thruster runs: its voltage is over half the lowest
    a code outside the dead band gives on the nominal bus (the lag decays, never to 0)."""
    v_min = float(code_to_volts(vehicle, vehicle.code_stop + vehicle.deadband_codes + 1))
    return np.abs(u_tilde[:, vehicle.reaction_thruster]) > (0.5 * v_min) ** 2


def _solve(y: np.ndarray, Phi: np.ndarray, prior: np.ndarray, cols: np.ndarray):
    """Weighted, bounded least squares of y = Phi theta for the columns ``cols``.

    Parameters
    ----------
    y : ndarray, shape (N, R)
        Known side of the R rows used.
    Phi : ndarray, shape (N, R, P)
        Regressors of every coefficient.
    prior : ndarray, shape (P,)
        Values of the coefficients not fitted (their terms move to the known side).
    cols : ndarray of int
        Indices of the fitted coefficients.

    Returns
    -------
    theta, std : ndarray, shape (len(cols),)
        Fitted values and 1-sigma standard errors.
    resid, Y : ndarray, shape (N, R)
        Residuals and the known side with the held terms moved over.
    condition : float
        Condition number of the column-scaled, weighted regressors.
    at_bound : ndarray of bool
    """
    held = np.setdiff1d(np.arange(prior.size), cols)
    # y_i - Phi_i,held theta_held = Phi_i,fit theta_fit, per row i.
    Y = y - Phi[:, :, held] @ prior[held]
    X = Phi[:, :, cols]
    # In theta the thrusters' C follow the 18 hydrodynamic coefficients, and C_Mt is last.
    is_c = (cols >= 18) & (cols < prior.size - 1)
    is_cmt = cols == prior.size - 1
    # Fossen's signs as bounds: added mass and damping <= 0, each C > 0 (Vehicle.load checks).
    lower = np.where(is_c, 1e-9, -np.inf)
    upper = np.where(is_c | is_cmt, np.inf, 0.0)

    # Rows weighted per DOF: first by the size of y, then by the residual RMS of the first fit.
    weights = 1.0 / np.maximum(Y.std(axis=0), 1e-12)
    for _ in range(2):
        A = (X * weights[None, :, None]).reshape(-1, cols.size)
        b = (Y * weights[None, :]).reshape(-1)
        scale = np.linalg.norm(A, axis=0)
        scale[scale == 0] = 1.0
        sol = lsq_linear(A / scale, b, bounds=(lower * scale, upper * scale), method="bvls")
        theta = sol.x / scale
        resid = Y - X @ theta
        weights = 1.0 / np.maximum(np.sqrt(np.mean(resid ** 2, axis=0)), 1e-12)

    # Standard errors from the weighted problem, inflated for the residuals' correlation
    # (the filter makes neighbouring samples alike): N_eff = N (1 - rho)/(1 + rho).
    A = (X * weights[None, :, None]).reshape(-1, cols.size)
    r = resid * weights[None, :]
    rho = np.clip([_lag1(r[:, j]) for j in range(r.shape[1])], 0.0, 0.999)
    inflation = float(np.mean((1 + rho) / (1 - rho)))
    s2 = float(np.sum(r ** 2)) / max(A.shape[0] - cols.size, 1)
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    As = A / scale
    cov = np.linalg.pinv(As.T @ As) * s2 * inflation / np.outer(scale, scale)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    at_bound = (np.isclose(theta, lower, rtol=0, atol=1e-9)
                | np.isclose(theta, upper, rtol=0, atol=1e-9))
    return theta, std, resid, Y, float(np.linalg.cond(As)), at_bound


def _lag1(x: np.ndarray) -> float:
    x = x - x.mean()
    denom = float(np.dot(x, x))
    return float(np.dot(x[:-1], x[1:]) / denom) if denom > 0 else 0.0


def summary_lines(result: SysidResult) -> list[str]:
    """The fit statistics as comment-ready text lines (no leading '#')."""
    lines = [f"{result.n_samples} samples of {result.motion} motion from "
             f"{', '.join(Path(p).name for p in result.logs)}; condition number of the scaled "
             f"regressors {result.condition:.3g}."]
    for s in result.dof:
        lines.append(f"  {s.dof:<6} R^2 {s.r2:.6f}, residual RMS {s.rms_residual:.3g} {s.unit} "
                     f"(signal RMS {s.rms_y:.3g} {s.unit})")
    held = [n for n, f in zip(result.names, result.fitted, strict=True)
            if not f and n not in result.not_excited and n not in result.undetermined]
    lines.append(f"Held at the prior's value (not identifiable from {result.motion} motion, or "
                 f"0 in the prior): {', '.join(held) if held else 'none'}.")
    if result.not_excited:
        lines.append(f"Held because these logs do not excite them: "
                     f"{', '.join(result.not_excited)}.")
    if result.undetermined:
        lines.append(f"Kept at the prior's value because these logs leave them undetermined "
                     f"(1-sigma > {MAX_REL_STD:.0%}): {', '.join(result.undetermined)}.")
    lines += [f"Warning: {w}." for w in result.warnings]
    return lines
