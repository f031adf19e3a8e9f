"""From logged motion and motor state to the filtered columns of the equation y = Phi theta.

The parameter vector theta and its names (:func:`parameter_names`), the per-log data
(:class:`LogData`), the regressors of one sample (:func:`regressors`) and the filtering of whole
logs into :class:`Samples` (:func:`prepare`). Why the equation is linear in theta and why both
sides go through the same filter: :mod:`logtools.sysid`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from rovcore.dynamics import Dynamics
from rovcore.kinematics import down_in_body
from rovcore.model import thruster_matrix
from rovcore.vehicle import Vehicle

__all__ = [
    "ADDED",
    "DEFAULT_WINDOW_S",
    "FILTERS",
    "LINEAR",
    "QUADRATIC",
    "ROWS",
    "LogData",
    "Samples",
    "parameter_names",
    "parameter_units",
    "parameter_vector",
    "perturb_hydrodynamics",
    "prepare",
    "regressors",
    "with_parameters",
]

#: Rows of the equation that each kind of motion can support (DOF indices, see DOF_NAMES).
ROWS = {"truth": (0, 1, 2, 3, 4, 5), "estimate": (2, 4, 5)}

# TOML keys (and units) of the per-DOF coefficients, in DOF order, as in rovcore/vehicle.toml.
ADDED = ("X_udot", "Y_vdot", "Z_wdot", "K_pdot", "M_qdot", "N_rdot")
LINEAR = ("X_u", "Y_v", "Z_w", "K_p", "M_q", "N_r")
QUADRATIC = ("X_uu", "Y_vv", "Z_ww", "K_pp", "M_qq", "N_rr")
_UNITS_ADDED = ("kg",) * 3 + ("kg m^2",) * 3
_UNITS_LINEAR = ("kg/s",) * 3 + ("kg m^2/s",) * 3
_UNITS_QUADRATIC = ("kg/m",) * 3 + ("kg m^2",) * 3

#: Filter window per kind of motion, s: truth is smooth, the estimate needs more smoothing.
DEFAULT_WINDOW_S = {"truth": 0.11, "estimate": 0.81}
POLYORDER = 3  # of the Savitzky-Golay comparison filter
FILTERS = ("hann", "savgol")


# --- parameter vector ---------------------------------------------------------------------------


def parameter_names(vehicle: Vehicle) -> list[str]:
    """Names of theta in order: 6 added mass, 6 linear, 6 quadratic, C of each thruster, C_Mt."""
    return [*ADDED, *LINEAR, *QUADRATIC, *(f"C_{n}" for n in vehicle.thruster_names), "C_Mt"]


def parameter_units(vehicle: Vehicle) -> list[str]:
    """Units of theta, in :func:`parameter_names` order."""
    return [*_UNITS_ADDED, *_UNITS_LINEAR, *_UNITS_QUADRATIC,
            *("N/V^2",) * vehicle.n_thrusters, "N m/V^2"]


def parameter_vector(vehicle: Vehicle) -> np.ndarray:
    """theta of a vehicle, in :func:`parameter_names` order (Fossen's signs)."""
    return np.concatenate([vehicle.added_mass, vehicle.linear_damping, vehicle.quadratic_damping,
                           vehicle.thruster_C, [vehicle.C_Mt]])


def with_parameters(vehicle: Vehicle, theta: np.ndarray, source: str) -> Vehicle:
    """A copy of ``vehicle`` with theta (in :func:`parameter_names` order) put in."""
    n = vehicle.n_thrusters
    return dataclasses.replace(vehicle, added_mass=theta[0:6], linear_damping=theta[6:12],
                               quadratic_damping=theta[12:18], thruster_C=theta[18:18 + n],
                               C_Mt=float(theta[18 + n]), source=source)


def perturb_hydrodynamics(vehicle: Vehicle, fraction: float, seed: int | None) -> Vehicle:
    """A copy with what sysid fits scaled by random factors: the truth for a validation.

    Unlike :meth:`Vehicle.perturbed`, mass, volume and inertia stay (sysid takes them as
    known); each added-mass, linear and quadratic damping derivative, each thruster's C and
    C_Mt is multiplied by its own factor from U[1 - fraction, 1 + fraction] (zeros stay 0).

    Parameters
    ----------
    vehicle : Vehicle
    fraction : float
        Relative half-width, 0 <= fraction < 1.
    seed : int or None
        Seed of :func:`numpy.random.default_rng`.

    Returns
    -------
    Vehicle
    """
    if not 0.0 <= fraction < 1.0:
        raise ValueError(f"perturbation fraction must be in [0, 1), got {fraction!r}")
    theta = parameter_vector(vehicle)
    factors = np.random.default_rng(seed).uniform(1 - fraction, 1 + fraction, theta.size)
    note = f"hydrodynamics perturbed +-{fraction:g}, seed {seed}"
    return with_parameters(vehicle, theta * factors, f"{vehicle.source} ({note})")


# --- the data of one log ------------------------------------------------------------------------


@dataclass
class LogData:
    """What sysid uses from one tlog; times are the tlog's stamps, s since the epoch.

    A plain container: :func:`autopilot.offline.sysid_log.read_log` fills it from a tlog,
    with the motor state from the node's frame stepper (see :mod:`logtools.sysid`);
    anything else may fill it too. :func:`prepare` and :func:`logtools.sysid.fit.fit`
    read ``path``, ``t_motor``, ``u_tilde``, ``truth`` and ``estimate``.

    Attributes
    ----------
    path : str
    t_motor : ndarray, shape (n,)
        Stamps of the vehicle's board frames (of the RAW_IMU that closes each), s, from its
        first motor command on.
    u_tilde : ndarray, shape (n, n_thrusters)
        u|u| of each motor's lagged voltage at ``t_motor``, V^2 (T, yf, yr, zf, zr); the motor
        settings (code map, dead band, lag) are those of the vehicle the log was read with.
    truth, estimate : dict of ndarray
        ROV_STATE by source: ``t`` (s), ``q`` (n, 4), ``rates`` (n, 3) rad/s, ``pos_ned``
        (n, 3) m, ``vel_ned`` (n, 3) m/s, ``vel_body`` (n, 3) m/s (NaN where not estimated).
    damage : list of rovlink.tlog.Damage
    notes : list of str
        One line each about the log's parameter changes: what the reader made of them, and
        what it could not (see :mod:`autopilot.offline.changes`).
    """

    path: str
    t_motor: np.ndarray
    u_tilde: np.ndarray
    truth: dict[str, np.ndarray]
    estimate: dict[str, np.ndarray]
    damage: list = field(default_factory=list)
    notes: list = field(default_factory=list)


# --- from the log to the columns of the equation ------------------------------------------------


def _segments(t: np.ndarray, ok: np.ndarray, max_gap: float) -> list[np.ndarray]:
    """Index runs of consecutive ``ok`` samples without a time gap longer than ``max_gap``."""
    breaks = np.flatnonzero((np.diff(t) > max_gap) | ~ok[1:] | ~ok[:-1]) + 1
    return [run for run in np.split(np.arange(t.size), breaks) if run.size and ok[run[0]]]


@dataclass
class Samples:
    """The columns of the equation at the samples used, filtered (see :mod:`logtools.sysid`).

    Attributes
    ----------
    t : ndarray, shape (N,)
        s (tlog stamps).
    nu : ndarray, shape (N, 6)
        (u, v, w, p, q, r) filtered, m/s and rad/s (for estimated motion u and v are the
        prior model's, see :func:`prepare`).
    nu_dot : ndarray, shape (N, 6)
        Filtered acceleration h * nu_dot, m/s^2 and rad/s^2.
    y : ndarray, shape (N, 6)
        Known side M_RB nu_dot + C_RB(nu) nu + g(eta), N and N m.
    Phi : ndarray, shape (N, 6, P)
        Regressors of theta (in :func:`parameter_names` order).
    log_index : ndarray of int, shape (N,)
        Which log each sample came from.
    """

    t: np.ndarray
    nu: np.ndarray
    nu_dot: np.ndarray
    y: np.ndarray
    Phi: np.ndarray
    log_index: np.ndarray


def regressors(vehicle: Vehicle, nu: np.ndarray, k: np.ndarray, u_tilde: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Known side (without M_RB nu_dot) and regressors (without the nu_dot columns).

    The equation per sample is y = Phi theta with, for theta = (a, d_l, d_q, C, C_Mt) and
    a = (X_udot, ..., N_rdot) (Fossen's signs, <= 0):

    - y = M_RB nu_dot + C_RB(nu) nu + g(eta);
    - Phi theta = -M_A nu_dot - C_A(nu) nu - D(nu) nu + B_u u~, where -M_A nu_dot = a * nu_dot,
      -C_A(nu) nu = [q a3 w - r a2 v, r a1 u - p a3 w, p a2 v - q a1 u,
      (a3 - a2) v w + (a6 - a5) q r, (a1 - a3) u w + (a4 - a6) p r,
      (a2 - a1) u v + (a5 - a4) p q] (Fossen 2011, §6.3, for a diagonal M_A) and
      -D(nu) nu = d_l * nu + d_q * |nu| nu.

    This function leaves out the two nu_dot terms (M_RB nu_dot on the left, a * nu_dot on the
    right), which :func:`prepare` adds after filtering.

    Parameters
    ----------
    vehicle : Vehicle
        Mass, inertia, W, B, r_b and thruster geometry (its coefficients are not used).
    nu : ndarray, shape (N, 6)
        m/s and rad/s.
    k : ndarray, shape (N, 3)
        Third row of R_nb (the NED down axis in body axes).
    u_tilde : ndarray, shape (N, n_thrusters)
        u|u| per motor, V^2.

    Returns
    -------
    y : ndarray, shape (N, 6)
        C_RB(nu) nu + g(eta), N and N m.
    Phi : ndarray, shape (N, 6, P)
    """
    u, v, w, p, q, r = nu.T
    m = vehicle.m
    Ix, Iy, Iz = vehicle.inertia
    n_thr = vehicle.n_thrusters
    N = nu.shape[0]
    P = 18 + n_thr + 1

    # C_RB(nu) nu = [m omega x v; omega x (I omega)] (origin at the CG)
    crb = np.stack([m * (q * w - r * v), m * (r * u - p * w), m * (p * v - q * u),
                    (Iz - Iy) * q * r, (Ix - Iz) * r * p, (Iy - Ix) * p * q], axis=1)
    # g(eta) = [-(W - B) k; B r_b x k]
    B = vehicle.B
    g = np.concatenate([-(vehicle.W - B) * k, B * np.cross(vehicle.r_b[None, :], k)], axis=1)
    y = crb + g

    Phi = np.zeros((N, 6, P))
    # -C_A(nu) nu: column of a_j in row i
    Phi[:, 0, 2], Phi[:, 0, 1] = q * w, -r * v
    Phi[:, 1, 0], Phi[:, 1, 2] = r * u, -p * w
    Phi[:, 2, 1], Phi[:, 2, 0] = p * v, -q * u
    Phi[:, 3, 2], Phi[:, 3, 1] = v * w, -v * w
    Phi[:, 3, 5], Phi[:, 3, 4] = q * r, -q * r
    Phi[:, 4, 0], Phi[:, 4, 2] = u * w, -u * w
    Phi[:, 4, 3], Phi[:, 4, 5] = p * r, -p * r
    Phi[:, 5, 1], Phi[:, 5, 0] = u * v, -u * v
    Phi[:, 5, 4], Phi[:, 5, 3] = p * q, -p * q
    # -D(nu) nu
    for i in range(6):
        Phi[:, i, 6 + i] = nu[:, i]
        Phi[:, i, 12 + i] = np.abs(nu[:, i]) * nu[:, i]
    # tau = B_u u~: column C_j is [d_j; r_j x d_j] u~_j, and C_Mt d_T u~_T in the moment rows
    unit = thruster_matrix(dataclasses.replace(vehicle, thruster_C=np.ones(n_thr), C_Mt=0.0))
    Phi[:, :, 18:18 + n_thr] = unit[None, :, :] * u_tilde[:, None, :]
    i = vehicle.reaction_thruster
    Phi[:, 3:, 18 + n_thr] = vehicle.thruster_dir[i][None, :] * u_tilde[:, i:i + 1]
    return y, Phi


def prepare(vehicle: Vehicle, logs: list[LogData], motion: str, window_s: float | None = None,
            skip_s: float = 2.0, method: str = "hann") -> Samples:
    """Turn logs into the filtered columns of the equation (see :mod:`logtools.sysid`).

    The motor state u~ is interpolated from each log's board frames (``t_motor``,
    ``u_tilde``) onto the motion's samples; only samples between the first and the last board
    frame with a known motor state are used.

    Parameters
    ----------
    vehicle : Vehicle
        Known rigid body, g and thrusters (geometry; the thrust coefficients are theta's).
    logs : list of LogData
        Or anything with its attributes ``t_motor``, ``u_tilde``, ``truth``, ``estimate``.
    motion : {"truth", "estimate"}
    window_s : float, optional
        Filter window, s (default :data:`DEFAULT_WINDOW_S`).
    skip_s : float
        Seconds at the start of each log not used (the estimator aligns, the motors start).
    method : {"hann", "savgol"}
        The filter (see :mod:`logtools.sysid`).

    Returns
    -------
    Samples
    """
    window_s = DEFAULT_WINDOW_S[motion] if window_s is None else window_s
    out: dict[str, list] = {k: [] for k in ("t", "nu", "nu_dot", "y", "Phi", "log_index")}
    masses = np.concatenate([[vehicle.m] * 3, vehicle.inertia])
    for index, log in enumerate(logs):
        st = log.truth if motion == "truth" else log.estimate
        if st["t"].size < 2 or log.t_motor.size < 2:
            continue
        t = st["t"]
        with np.errstate(invalid="ignore", divide="ignore"):  # a NaN attitude is masked below
            q = st["q"] / np.linalg.norm(st["q"], axis=1, keepdims=True)
            k_all = np.stack(down_in_body(*q.T), axis=1)  # NED down in body axes, per row
        if motion == "truth":
            nu = np.concatenate([st["vel_body"], st["rates"]], axis=1)
        else:
            nu = _estimated_nu(vehicle, t, st, k_all, _interp(t, log.t_motor, log.u_tilde))
        depth = st["pos_ned"][:, 2]
        dt_med = float(np.median(np.diff(t)))
        half = max(POLYORDER, int(round(window_s / dt_med / 2)))  # window 2 half + 1 samples
        margin = half + int(math.ceil(3 * vehicle.time_constant / dt_med))
        ok = np.isfinite(nu).all(axis=1) & np.isfinite(k_all).all(axis=1) & np.isfinite(depth)
        ok &= (t >= log.t_motor[0]) & (t <= log.t_motor[-1])
        for run in _segments(t, ok, 2.5 * dt_med):
            if run.size < 2 * margin + 2 * half + 1:
                continue
            # A uniform grid for the filter (the stamps are already uniform in lockstep logs).
            tg = np.linspace(t[run[0]], t[run[-1]], int(round((t[run[-1]] - t[run[0]])
                                                               / dt_med)) + 1)
            dt = float(tg[1] - tg[0])
            nu_g = _interp(tg, t[run], nu[run])
            k_g = _interp(tg, t[run], k_all[run])
            k_g /= np.linalg.norm(k_g, axis=1, keepdims=True)
            u_g = _interp(tg, log.t_motor, log.u_tilde)
            depth_g = np.interp(tg, t[run], depth[run])
            y_raw, Phi_raw = regressors(vehicle, nu_g, k_g, u_g)

            smooth, derivative = _filter_pair(method, half, dt)
            nu_s, nu_dot = smooth(nu_g), derivative(nu_g)
            y = smooth(y_raw) + masses[None, :] * nu_dot
            Phi = smooth(Phi_raw)
            for i in range(6):
                Phi[:, i, i] += nu_dot[:, i]  # -M_A nu_dot = a_i nu_dot_i
            keep = np.zeros(tg.size, bool)
            keep[margin:tg.size - margin] = True
            keep &= tg >= t[0] + skip_s
            keep &= depth_g > vehicle.diameter  # full buoyancy: clear of the surface
            if not keep.any():
                continue
            for key, value in (("t", tg), ("nu", nu_s), ("nu_dot", nu_dot), ("y", y),
                               ("Phi", Phi)):
                out[key].append(value[keep])
            out["log_index"].append(np.full(int(keep.sum()), index))
    if not out["t"]:
        P = len(parameter_names(vehicle))
        return Samples(np.empty(0), np.empty((0, 6)), np.empty((0, 6)), np.empty((0, 6)),
                       np.empty((0, 6, P)), np.empty(0, int))
    return Samples(*(np.concatenate(out[k]) for k in ("t", "nu", "nu_dot", "y", "Phi",
                                                      "log_index")))


def _estimated_nu(vehicle: Vehicle, t: np.ndarray, st: dict[str, np.ndarray], k: np.ndarray,
                 u_tilde: np.ndarray) -> np.ndarray:
    """nu for estimated motion: rates measured, w from the depth rate, u and v from the model.

    The estimator has no surge or sway speed, but the heave row (d_dot = k . (u, v, w)), the
    Munk moments and C_RB need them. They are integrated from the surge and sway rows of the
    prior model (:class:`rovcore.dynamics.Dynamics`), driven by the logged thrust and the measured
    rates, attitude and heave speed, from rest at the start of each stretch of data.
    """
    dyn = Dynamics(vehicle)
    d_dot = st["vel_ned"][:, 2]
    rates = st["rates"]
    tau = u_tilde @ dyn.B_u.T
    nu = np.zeros((t.size, 6))
    nu[:, 3:] = rates
    u = v = 0.0
    for j in range(t.size):
        kj = k[j]
        if not (np.isfinite(d_dot[j]) and np.isfinite(rates[j]).all() and np.isfinite(kj).all()):
            u = v = 0.0  # a hole in the estimate: start again from rest
            nu[j, :3] = np.nan
            continue
        w = (d_dot[j] - kj[0] * u - kj[1] * v) / kj[2]
        nu[j, :3] = u, v, w
        if j + 1 < t.size:
            dt = t[j + 1] - t[j]
            if dt > 0.5:
                u = v = 0.0
                continue
            acc = dyn.nu_dot_floats(kj.tolist(), [u, v, w, *rates[j].tolist()], tau[j].tolist())
            u += acc[0] * dt
            v += acc[1] * dt
    return nu


def _filter_pair(method: str, half: int, dt: float):
    """(smooth, derivative) along axis 0 with a window of 2 half + 1 samples of ``dt`` s.

    ``"hann"``: h(s) = cos^2(pi s / T) on |s| < T/2, T = (2 half + 2) dt, normalized to unit
    area; derivative(x) = h' * x, which is exactly h * x_dot because h vanishes at both ends
    (integration by parts), so the filtered equation holds term by term.
    ``"savgol"``: the Savitzky-Golay smoothing and derivative of degree 3. Its derivative is
    not the derivative of its smoothing, a mismatch that grows with the window (kept to show
    it; see :mod:`logtools.sysid`).
    """
    # Imported here: scipy.signal costs 1.4 s to import, and `rov --help` needs none of it.
    from scipy.ndimage import correlate1d
    from scipy.signal import savgol_filter

    if method == "savgol":
        win = 2 * half + 1

        def sg_smooth(x):
            return savgol_filter(x, win, POLYORDER, delta=dt, axis=0)

        def sg_derivative(x):
            return savgol_filter(x, win, POLYORDER, deriv=1, delta=dt, axis=0)

        return sg_smooth, sg_derivative
    if method != "hann":
        raise ValueError(f"filter method must be 'hann' or 'savgol', got {method!r}")
    s = np.arange(-half, half + 1) * dt
    T = (2 * half + 2) * dt
    h = np.cos(np.pi * s / T) ** 2
    h /= h.sum()
    dh = -np.pi / T * np.sin(2 * np.pi * s / T)
    dh /= -np.dot(dh, s)  # exact on a ramp: the slope of x = t is 1
    # correlate1d sums w[j] x[k + s_j]; the convolution h * x wants h(-s): h is even, h' odd.
    return (lambda x: correlate1d(x, h, axis=0, mode="nearest"),
            lambda x: correlate1d(x, -dh, axis=0, mode="nearest"))


def _interp(t_new: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t_new, t, x[:, j]) for j in range(x.shape[1])])
