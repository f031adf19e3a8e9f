"""Fit the model's added mass, damping and thrust coefficients to tlogs by least squares.

``rov sysid LOG.tlog [LOG2.tlog ...] -o OUT.toml`` reads the motor codes the autopilot sent and
the motion that followed, fits the hydrodynamic coefficients of Fossen's model to them and
writes a vehicle file in the layout of ``rovlink/vehicle.toml`` with the fitted numbers in
place and, beside each of them, where it came from and how well it is determined.

The equation
------------
Fossen's model (SPEC 3.5, :mod:`rovlink.model`) is, row by row for the six DOF,

    M_RB nu_dot + C_RB(nu) nu + g(eta) = tau(u) - M_A nu_dot - C_A(nu) nu - D(nu) nu.

The left-hand side holds what is known without a water test: the rigid-body mass and inertia
(weighed and taken from CAD), weight and buoyancy and the centre of buoyancy, so ``M_RB``,
``C_RB`` and ``g`` are computed from the vehicle file and the measured motion. The right-hand
side is **linear in the unknown coefficients** theta:

- added mass X_udot ... N_rdot (in ``M_A nu_dot`` and, cross-coupled, in ``C_A(nu) nu``,
  whose rows hold the Munk moments);
- linear and quadratic damping X_u ... N_r and X_uu ... N_rr (``D`` is diagonal, SPEC §3.4);
- each thruster's C in F = C u|u| and the main thruster's roll reaction torque C_Mt
  (``tau = B_u u~``, :func:`rovlink.model.thruster_matrix`).

So every sample gives six rows of ``y = Phi theta`` and the fit is one bounded linear least
squares problem (:func:`scipy.optimize.lsq_linear`, with Fossen's signs as bounds: added
mass and damping <= 0, C > 0), solved with each DOF's rows weighted by the inverse of its
residual RMS (two passes), so a DOF measured in N m does not drown one in N.

Inputs: thrust from the motor codes
-----------------------------------
The log holds the codes (0-255) of ROV_MOTOR_COMMAND, not the thrust. As in the plant
(:mod:`sitl.plant`): code -> voltage with the driver's dead band (:func:`rovlink.model.
code_to_volts`) at the bus voltage that the board measured (ROV_BOARD_ANALOG; 5 % of bus
voltage is 10 % of thrust), zero where the motor's relay is off, then the first-order motor
lag ``vehicle.time_constant`` (exact for codes held between commands), then u~ = u|u|.

Accelerations: the same filter on both sides
--------------------------------------------
nu_dot is not logged, and differentiating measured velocities amplifies their noise. So the
whole equation is low-pass filtered with one kernel h, a Hann window of ``--window`` seconds:
every column (products like q w and |u|u, the thrust, g) is replaced by h * column, and the
acceleration terms by h * nu_dot = h' * nu, which is exact (integrate by parts; h is zero at
both ends), so no data are differentiated and no column leads or lags another. (This is the
"modulating function" form of equation-error identification.) The Savitzky-Golay filter
(``--filter savgol``) is kept for comparison: its derivative is not the derivative of its
smoothing, and at a 0.2 s window that mismatch alone biases the fitted coefficients by tens
of percent (``bench/sysid_accuracy.py``).

What can be identified from which motion (``--motion``)
-------------------------------------------------------
One DOF alone, (M_RB - a) nu_dot = d_l nu + d_q |nu| nu + C u~, only fixes ratios: scale a,
d_l, d_q and C suitably and it still holds. What pins the absolute values are terms whose
coefficient is known: the restoring moment B z_b sin(theta) in pitch and roll, and the
rigid-body coupling C_RB(nu) nu (m omega x v) that ties the rows together.

- ``truth`` (SITL logs: ROV_STATE source TRUTH, every frame; on a real vehicle, a DVL and a
  gyro would play this part): nu = (u, v, w, p, q, r) is known and all six rows are used. With
  every DOF excited at once the couplings pin the scale, and the fit gives the added mass and
  damping of surge, sway, heave, pitch and yaw, the roll damping K_p, every thruster's C and
  C_Mt. Surge added mass is the hardest (X_udot is 3 % of the surge inertia).
- ``estimate`` (any log: the onboard estimator's ROV_STATE at SR_ATTITUDE_HZ): it has the
  attitude, the rates p, q, r, depth and depth rate, but **no surge or sway speed** (no speed
  sensor). Only the heave, pitch and yaw rows are used, and only their added mass and damping
  (Z_wdot, Z_w, Z_ww, M_qdot, M_q, M_qq, N_rdot, N_r, N_rr) are fitted: without the couplings
  yaw has nothing that fixes the scale, so the thrust coefficients C must be known, from a
  bollard-pull test or a truth/DVL fit, and are taken from the vehicle file. u and v, which
  the heave row (d_dot = R_nb row 3 . (u, v, w)) and the Munk moments need, are integrated from
  the prior model's surge and sway rows; keep them small: fly these logs with the main
  thruster stopped, no sway force, heave, pitch and yaw one at a time
  (:func:`make_excitation_log` with ``motion="estimate"``). The estimator's depth rate lags
  the motion by about 20 ms and is noisy, so heave's linear damping Z_w is the least certain
  number of this mode.
- In both modes a coefficient that the vehicle file sets to exactly 0 (K_pdot and K_pp of a
  body of revolution) is held at 0, a coefficient the logs do not excite (C_Mt with the main
  thruster stopped) keeps its value, and ``--hold`` holds more.

Honest limits: the rigid-body terms, g and the motor lag are taken as known and exact; the
standard errors assume the residuals are what the model cannot explain (they are inflated for
the residuals' correlation, but they do not cover a wrong model structure, so they are
smaller than the errors ``bench/sysid_accuracy.py`` measures); the dead band and the
code-to-voltage map are the vehicle file's. Samples near the surface (depth < one hull
diameter, where buoyancy changes) and the first ``--skip`` seconds of each log are not used.
"""

from __future__ import annotations

import argparse
import bisect
import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.ndimage import correlate1d
from scipy.optimize import lsq_linear
from scipy.signal import lfilter, lfilter_zi, savgol_filter

from rovlink import UserError
from rovlink.model import code_to_volts, thruster_matrix
from rovlink.protocol import COMP_BOARD, MOTOR_RELAY, mavlink
from rovlink.tlog import TlogReader
from rovlink.vehicle import DEFAULT_VEHICLE_FILE, DOF_NAMES, Vehicle, VehicleFileError

__all__ = [
    "MOTIONS",
    "LogData",
    "Samples",
    "DofStats",
    "SysidResult",
    "read_log",
    "motor_inputs",
    "prepare",
    "regressors",
    "fit",
    "write_vehicle_file",
    "perturb_hydrodynamics",
    "make_excitation_log",
    "add_arguments",
    "run",
]

MOTIONS = ("auto", "truth", "estimate")

#: Rows of the equation that each kind of motion can support (DOF indices, see DOF_NAMES).
ROWS = {"truth": (0, 1, 2, 3, 4, 5), "estimate": (2, 4, 5)}

# TOML keys (and units) of the per-DOF coefficients, in DOF order, as in rovlink/vehicle.toml.
_ADDED = ("X_udot", "Y_vdot", "Z_wdot", "K_pdot", "M_qdot", "N_rdot")
_LINEAR = ("X_u", "Y_v", "Z_w", "K_p", "M_q", "N_r")
_QUADRATIC = ("X_uu", "Y_vv", "Z_ww", "K_pp", "M_qq", "N_rr")
_UNITS_ADDED = ("kg",) * 3 + ("kg m^2",) * 3
_UNITS_LINEAR = ("kg/s",) * 3 + ("kg m^2/s",) * 3
_UNITS_QUADRATIC = ("kg/m",) * 3 + ("kg m^2",) * 3
_ROW_UNITS = ("N",) * 3 + ("N m",) * 3

# Coefficients that each kind of motion can identify (names; thrusters by C_<name>).
_ESTIMATE_FITS = {"Z_wdot", "M_qdot", "N_rdot", "Z_w", "M_q", "N_r", "Z_ww", "M_qq", "N_rr"}

#: Filter window per kind of motion, s: truth is smooth, the estimate needs more smoothing.
DEFAULT_WINDOW_S = {"truth": 0.11, "estimate": 0.81}
POLYORDER = 3  # of the Savitzky-Golay comparison filter
FILTERS = ("hann", "savgol")
MIN_SAMPLES = 200
#: A fitted coefficient whose 1-sigma exceeds this fraction of its value is left at the prior.
MAX_REL_STD = 0.5


# --- parameter vector ---------------------------------------------------------------------------


def parameter_names(vehicle: Vehicle) -> list[str]:
    """Names of theta in order: 6 added mass, 6 linear, 6 quadratic, C of each thruster, C_Mt."""
    return [*_ADDED, *_LINEAR, *_QUADRATIC, *(f"C_{n}" for n in vehicle.thruster_names), "C_Mt"]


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


# --- reading a log ------------------------------------------------------------------------------


@dataclass
class LogData:
    """What sysid uses from one tlog; times are the tlog's stamps, s since the epoch.

    Attributes
    ----------
    path : str
    t_cmd : ndarray, shape (n,)
        Stamps of the ROV_MOTOR_COMMANDs, s.
    codes : ndarray, shape (n, 5)
        Motor codes (T, yf, yr, zf, zr).
    relays : ndarray of int, shape (n,)
        Relay bits.
    t_bus, bus_v : ndarray
        Stamps (s) and bus voltage (V, see :func:`_bus_volts`) of the board's
        ROV_BOARD_ANALOG.
    truth, estimate : dict of ndarray
        ROV_STATE by source: ``t`` (s), ``q`` (n, 4), ``rates`` (n, 3) rad/s, ``pos_ned``
        (n, 3) m, ``vel_ned`` (n, 3) m/s, ``vel_body`` (n, 3) m/s (NaN where not estimated).
    damage : list of rovlink.tlog.Damage
    """

    path: str
    t_cmd: np.ndarray
    codes: np.ndarray
    relays: np.ndarray
    t_bus: np.ndarray
    bus_v: np.ndarray
    truth: dict[str, np.ndarray]
    estimate: dict[str, np.ndarray]
    damage: list = field(default_factory=list)


def read_log(path: str | Path, adc_volts_per_count: float = 5.0 / 1023.0 * 6.0) -> LogData:
    """Read the motor commands, the bus voltage and the ROV_STATEs of one vehicle from a tlog.

    The vehicle is the system that sent the first ROV_MOTOR_COMMAND; other systems' records
    are ignored. Damage is skipped (see :class:`rovlink.tlog.TlogReader`) and kept in
    ``damage``.

    Parameters
    ----------
    path : str or Path
    adc_volts_per_count : float
        Pack volts per battery ADC count, ADC_VREF / 1023 * BATT_DIVIDER, V.

    Returns
    -------
    LogData

    Raises
    ------
    rovlink.UserError
        If the file is missing or holds no motor commands.
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such log file")
    reader = TlogReader(path)
    system = None  # the vehicle: who sent the first motor command
    cmd_t, codes, relays = [], [], []
    bus_t, bus = [], []
    states: dict[int, dict[str, list]] = {
        s: {k: [] for k in ("t", "q", "rates", "pos_ned", "vel_ned", "vel_body")}
        for s in (mavlink.ROV_STATE_TRUTH, mavlink.ROV_STATE_ESTIMATE)}
    for t_s, msg in reader:
        kind = msg.get_type()
        if kind == "ROV_MOTOR_COMMAND":
            if system is None:
                system = msg.get_srcSystem()
            if msg.get_srcSystem() == system:
                cmd_t.append(t_s)
                codes.append(list(msg.code))
                relays.append(msg.relays)
        elif system is not None and msg.get_srcSystem() != system:
            continue
        elif kind == "ROV_BOARD_ANALOG" and msg.get_srcComponent() == COMP_BOARD:
            bus_t.append(t_s)
            bus.append(_bus_volts(msg.battery, adc_volts_per_count))
        elif kind == "ROV_STATE" and msg.source in states:
            s = states[msg.source]
            s["t"].append(t_s)
            s["q"].append(list(msg.q))
            s["rates"].append(list(msg.rates))
            s["pos_ned"].append(list(msg.pos_ned))
            s["vel_ned"].append(list(msg.vel_ned))
            s["vel_body"].append(list(msg.vel_body))
    if not cmd_t:
        raise UserError(f"{path}: no ROV_MOTOR_COMMAND records (empty, or not a log of the "
                        "autopilot's board link)")

    def arrays(s: dict[str, list]) -> dict[str, np.ndarray]:
        shapes = {"t": (-1,), "q": (-1, 4)}
        return {k: np.array(v, dtype=float).reshape(shapes.get(k, (-1, 3))) for k, v in s.items()}

    return LogData(str(path), np.array(cmd_t), np.array(codes, dtype=float),
                   np.array(relays, dtype=int), np.array(bus_t), np.array(bus, dtype=float),
                   arrays(states[mavlink.ROV_STATE_TRUTH]),
                   arrays(states[mavlink.ROV_STATE_ESTIMATE]), list(reader.damage))


def _bus_volts(counts, volts_per_count: float) -> float:
    """Bus voltage from the six pack readings, V.

    The packs feed the bus through diodes, so the bus is the highest pack. The highest of six
    noisy readings of equal packs is biased high (by about one count, 0.1 % of the voltage and
    0.2 % of the thrust), so the packs within 3 counts of the highest are averaged instead; a
    pack that has dropped further is left out.
    """
    top = max(counts)
    near = [c for c in counts if c >= top - 3]
    return sum(near) / len(near) * volts_per_count


# --- from the log to the columns of the equation ------------------------------------------------


def _segments(t: np.ndarray, ok: np.ndarray, max_gap: float) -> list[np.ndarray]:
    """Index runs of consecutive ``ok`` samples without a time gap longer than ``max_gap``."""
    breaks = np.flatnonzero((np.diff(t) > max_gap) | ~ok[1:] | ~ok[:-1]) + 1
    return [run for run in np.split(np.arange(t.size), breaks) if run.size and ok[run[0]]]


def motor_inputs(vehicle: Vehicle, log: LogData) -> np.ndarray:
    """u~ = u|u| of each motor at the command stamps, V^2, from codes, relays and bus voltage.

    Each command's voltage (code -> volts with the dead band, times the measured bus voltage,
    0 where the relay is off) is held until the next command; the motor follows it with the
    first-order lag of ``vehicle.time_constant``, solved exactly for that held input
    (u_k+1 = a u_k + (1 - a) u_cmd,k, a = exp(-dt/T)). After a gap in the commands the lag
    restarts at the first command's voltage.

    Parameters
    ----------
    vehicle : Vehicle
    log : LogData

    Returns
    -------
    ndarray, shape (n, n_thrusters)
        u~ at ``log.t_cmd``: the motor state at the instant the command was stamped.
    """
    t = log.t_cmd
    if log.t_bus.size:
        bus = np.interp(t, log.t_bus, _smooth_bus(log.bus_v))
    else:
        bus = np.full(t.size, vehicle.v_bus)
    powered = (log.relays[:, None] >> np.array(MOTOR_RELAY)[None, :]) & 1
    v_cmd = code_to_volts(vehicle, log.codes, v_bus=1.0) * bus[:, None] * powered
    volts = np.empty_like(v_cmd)
    dt_med = float(np.median(np.diff(t))) if t.size > 1 else 0.01
    for run in _segments(t, np.ones(t.size, bool), 2.5 * dt_med):
        dt = float(np.mean(np.diff(t[run]))) if run.size > 1 else dt_med
        a = math.exp(-dt / vehicle.time_constant)
        b, den = [0.0, 1.0 - a], [1.0, -a]
        x = v_cmd[run]
        # State at stamp k is the lag's output before command k acts: y_k = a y_k-1 + (1-a) x_k-1
        zi = lfilter_zi(b, den)[:, None] * x[0][None, :]
        volts[run] = lfilter(b, den, x, axis=0, zi=zi)[0]
        volts[run[0]] = x[0]
    return volts * np.abs(volts)


def _smooth_bus(bus_v: np.ndarray) -> np.ndarray:
    # One ADC count is 29 mV; a 5-frame running mean halves the noise and keeps the load sag.
    if bus_v.size < 5:
        return bus_v
    return np.convolve(np.pad(bus_v, 2, mode="edge"), np.ones(5) / 5, mode="valid")


@dataclass
class Samples:
    """The columns of the equation at the samples used, filtered (see the module docstring).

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


def _down_axis(q: np.ndarray) -> np.ndarray:
    """Third row of R_nb(q) for rows of quaternions: the NED down axis in body axes."""
    w, x, y, z = q.T
    return np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)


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
    """Turn logs into the filtered columns of the equation (see the module docstring).

    Parameters
    ----------
    vehicle : Vehicle
        Known rigid body, g and thrusters; its dead band, lag and code map give the thrust.
    logs : list of LogData
    motion : {"truth", "estimate"}
    window_s : float, optional
        Filter window, s (default :data:`DEFAULT_WINDOW_S`).
    skip_s : float
        Seconds at the start of each log not used (the estimator aligns, the motors start).
    method : {"hann", "savgol"}
        The filter (see the module docstring).

    Returns
    -------
    Samples
    """
    window_s = DEFAULT_WINDOW_S[motion] if window_s is None else window_s
    out: dict[str, list] = {k: [] for k in ("t", "nu", "nu_dot", "y", "Phi", "log_index")}
    masses = np.concatenate([[vehicle.m] * 3, vehicle.inertia])
    for index, log in enumerate(logs):
        st = log.truth if motion == "truth" else log.estimate
        if st["t"].size < 2 or log.t_cmd.size < 2:
            continue
        t = st["t"]
        with np.errstate(invalid="ignore", divide="ignore"):  # a NaN attitude is masked below
            k_all = _down_axis(st["q"] / np.linalg.norm(st["q"], axis=1, keepdims=True))
        u_tilde_cmd = motor_inputs(vehicle, log)
        if motion == "truth":
            nu = np.concatenate([st["vel_body"], st["rates"]], axis=1)
        else:
            nu = _estimated_nu(vehicle, t, st, k_all, _interp(t, log.t_cmd, u_tilde_cmd))
        depth = st["pos_ned"][:, 2]
        dt_med = float(np.median(np.diff(t)))
        half = max(POLYORDER, int(round(window_s / dt_med / 2)))  # window 2 half + 1 samples
        margin = half + int(math.ceil(3 * vehicle.time_constant / dt_med))
        ok = np.isfinite(nu).all(axis=1) & np.isfinite(k_all).all(axis=1) & np.isfinite(depth)
        ok &= (t >= log.t_cmd[0]) & (t <= log.t_cmd[-1])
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
            u_g = _interp(tg, log.t_cmd, u_tilde_cmd)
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
    prior model (:class:`rovlink.model.Dynamics`), driven by the logged thrust and the measured
    rates, attitude and heave speed, from rest at the start of each stretch of data.
    """
    from rovlink.model import Dynamics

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
    it; see the module docstring).
    """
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


# --- the fit ------------------------------------------------------------------------------------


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
        Every coefficient, in :func:`parameter_names` order.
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
    """Coefficients a fit on ``motion`` estimates (see the module docstring)."""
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
    """Fit the hydrodynamic and thrust coefficients to logs (see the module docstring).

    Parameters
    ----------
    vehicle : Vehicle
        The prior: known mass, inertia, buoyancy, geometry, motor settings; its coefficients
        are the starting values and stay where not fitted.
    logs : list of LogData
    motion : {"truth", "estimate"}
    window_s : float, optional
        Filter window, s (default :data:`DEFAULT_WINDOW_S`).
    skip_s : float
        Seconds at the start of each log not used.
    hold : tuple of str
        Coefficient names to keep at the prior's value.
    method : {"hann", "savgol"}
        The filter (see the module docstring).

    Returns
    -------
    SysidResult

    Raises
    ------
    rovlink.UserError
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
        stats.append(DofStats(DOF_NAMES[i], _ROW_UNITS[i], n,
                              1.0 - ss_res / ss_tot if ss_tot > 0 else math.nan,
                              math.sqrt(ss_res / n), math.sqrt(ss_tot / n)))
    warnings = []
    if motion == "estimate":
        # Estimated motion has no surge speed; a running main thruster makes one that the
        # heave row (d_dot) and the Munk moments then miss or get from the prior model only.
        main = vehicle.reaction_thruster
        stop = vehicle.code_stop
        running = np.concatenate([np.abs(log.codes[:, main] - stop) > vehicle.deadband_codes
                                  for log in logs])
        if running.mean() > 0.05:
            warnings.append(f"the main thruster ran in {100 * running.mean():.0f} % of the "
                            "commands: its surge speed, which the estimate lacks, biases heave "
                            "and pitch; fly estimate logs with it stopped")
    source = f"rov sysid on {', '.join(Path(log.path).name for log in logs)} ({motion} motion)"
    return SysidResult(names, parameter_units(vehicle), prior, value, std, fitted, at_bound,
                       stats, condition, motion, [log.path for log in logs], n,
                       with_parameters(vehicle, value, source), not_excited, warnings,
                       undetermined)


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


# --- the output file ----------------------------------------------------------------------------

_KEY_LINE = re.compile(r"^(\s*)([A-Za-z_][A-Za-z0-9_]*)(\s*=\s*)([^#\n]*?)(\s*)(#.*)?$")
_TABLE_LINE = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.]+)\s*\]\]?")


def _toml_float(x: float) -> str:
    text = f"{x:.6g}"
    return text if any(c in text for c in ".eEn") else text + ".0"


def _toml_keys(vehicle: Vehicle) -> dict[str, tuple[str, str, int | None]]:
    """Coefficient name -> (table, key, thruster index or None) in the vehicle file layout."""
    keys: dict[str, tuple[str, str, int | None]] = {}
    for a in _ADDED:
        keys[a] = ("added_mass", a, None)
    for a in _LINEAR:
        keys[a] = ("damping.linear", a, None)
    for a in _QUADRATIC:
        keys[a] = ("damping.quadratic", a, None)
    for i, n in enumerate(vehicle.thruster_names):
        keys[f"C_{n}"] = ("propulsion.thrusters", "C", i)
    keys["C_Mt"] = ("propulsion", "C_Mt", None)
    return keys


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


def _primary_row(result: SysidResult, name: str) -> DofStats:
    """Statistics of the row of the equation a coefficient belongs to (its own DOF)."""
    veh = result.vehicle
    if name == "C_Mt":
        dof = 3
    elif name.startswith("C_"):
        dof = int(np.argmax(np.abs(veh.thruster_dir[veh.thruster_index(name[2:])])))
    else:
        dof = result.names.index(name) % 6
    for s in result.dof:
        if s.dof == DOF_NAMES[dof]:
            return s
    return result.dof[0]


def write_vehicle_file(result: SysidResult, out_path: str | Path,
                       prior_path: str | Path | None = None) -> Path:
    """Write the prior vehicle file with the fitted values in place, each with its statistics.

    Every fitted number's line keeps its key and unit and gets the comment
    ``sysid ±std (1 sigma), was PRIOR: <the prior's derivation>``; a header block names the
    logs and gives each DOF's R^2 and residual RMS. The result loads with :meth:`Vehicle.load`.

    Parameters
    ----------
    result : SysidResult
    out_path : str or Path
    prior_path : str or Path, optional
        The vehicle file the fit started from (default: the packaged one).

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    rovlink.UserError
        If the output cannot be written, or a fitted key is missing from the prior file.
    """
    prior_path = Path(prior_path) if prior_path is not None else DEFAULT_VEHICLE_FILE
    text = prior_path.read_text()
    keys = _toml_keys(result.vehicle)
    wanted: dict[tuple[str, str, int | None], int] = {
        keys[n]: i for i, n in enumerate(result.names) if result.fitted[i]}
    done = set()
    logs = ", ".join(Path(p).name for p in result.logs)
    table, thruster = "", -1
    lines = text.splitlines()
    for j, line in enumerate(lines):
        header = _TABLE_LINE.match(line)
        if header:
            table = header.group(2)
            if header.group(1) == "[[" and table == "propulsion.thrusters":
                thruster += 1
            continue
        m = _KEY_LINE.match(line)
        if not m:
            continue
        where = (table, m.group(2), thruster if table == "propulsion.thrusters" else None)
        i = wanted.get(where)
        if i is None:
            continue
        old_comment = (m.group(6) or "").lstrip("# ").strip()
        unit, _, derivation = old_comment.partition(",")
        unit = unit.strip() or result.units[i]
        flag = ", AT ITS SIGN BOUND" if result.at_bound[i] else ""
        row = _primary_row(result, result.names[i])
        note = (f"# {unit}, rov sysid ({logs}, {result.motion} motion): +-{result.std[i]:.2g} "
                f"1-sigma, {row.dof} R^2 {row.r2:.6f}{flag}; was {m.group(4).strip()}"
                + (f": {derivation.strip()}" if derivation.strip() else ""))
        lines[j] = f"{m.group(1)}{m.group(2)} = {_toml_float(result.value[i])}  {note}"
        done.add(where)
    missing = [result.names[i] for k, i in wanted.items() if k not in done]
    if missing:
        raise UserError(f"{prior_path}: no line for {', '.join(missing)} to put the fit in")
    header_lines = ["# Fitted by `rov sysid` (rovlink/offline/sysid.py) from the vehicle file "
                    f"{prior_path.name}:"]
    header_lines += [f"# {s}" for s in summary_lines(result)]
    header_lines += ["# Each fitted number below says its 1-sigma standard error and the value "
                     "it replaced.", "#", ""]
    out_path = Path(out_path)
    try:
        out_path.parent.mkdir(parents=True, exist_ok=True)
        out_path.write_text("\n".join(header_lines + lines) + "\n")
    except OSError as e:
        raise UserError(f"{out_path}: cannot write ({e.strerror})") from None
    return out_path


# --- making a log to fit: the SITL flown with rich excitation -----------------------------------


def _schedule(rng: np.random.Generator, seconds: float, hold_s: tuple[float, float],
              draw) -> tuple[list[float], list[float]]:
    """Piecewise-constant levels: switch times (s) and values from ``draw(n)``."""
    times = [0.0]
    while times[-1] < seconds:
        times.append(times[-1] + rng.uniform(*hold_s))
    return times, [float(v) for v in draw(len(times))]


def _level(schedule: tuple[list[float], list[float]], t: float) -> float:
    times, values = schedule
    return values[max(0, bisect.bisect_right(times, t) - 1)]


def make_excitation_log(path: str | Path, vehicle: Vehicle | None = None, seconds: float = 90.0,
                        seed: int = 0, motion: str = "truth", start_depth_m: float = 2.5) -> Path:
    """Fly the SITL (with the real autopilot in MANUAL) so that the DOF to fit move, into a tlog.

    The truth vehicle is ``vehicle`` (for a validation, :func:`perturb_hydrodynamics` of the
    prior). The data generator sends per-motor ROV_MOTOR_MANUAL commands, so the log's motor
    codes are the autopilot's as in a pool run. They come from PD loops on the simulator's
    **truth** (the finless hull is unstable in pitch and yaw at speed and must be steered;
    this is data generation, the fit never sees the loops) that follow random steps of yaw,
    pitch and depth, plus random steps of surge and sway force and a random dither on every
    DOF, held 0.3-5 s: speeds and accelerations of both signs and many sizes. Open water.

    Parameters
    ----------
    path : str or Path
        The tlog to write (replaced if it exists).
    vehicle : Vehicle, optional
        The truth model (default: the packaged vehicle file).
    seconds : float
        Simulated seconds after arming.
    seed : int
        Seed of the excitation and of the simulator's sensor noise.
    motion : {"truth", "estimate"}
        The fit the log is for. "truth": every DOF is excited at once. "estimate": the main
        thruster stays stopped, the laterals only turn the vehicle (no sway force), and heave,
        pitch (steps within +-10 deg) and yaw take turns of 10 s while the loops hold the
        others, so that the products like q w that drive surge and sway, whose speeds the
        estimator lacks, stay small (see the module docstring).
    start_depth_m : float
        CG depth at the start, m.

    Returns
    -------
    Path
    """
    from autopilot.lockstep import Lockstep
    from autopilot.reference import MANUAL
    from rovlink.kinematics import euler_from_quat
    from rovlink.model import C_u

    path = Path(path)
    path.unlink(missing_ok=True)  # TlogWriter appends
    truth_vehicle = vehicle or Vehicle.load()
    pilot_model = Vehicle.load()  # the pilot's allocation uses the nominal model, not the truth
    ls = Lockstep(gcs_log=False, tlog=path, truth_vehicle=truth_vehicle, seed=seed,
                  start_pos_ned=(0.0, 0.0, start_depth_m))
    sim = ls.sim
    sim.plant.world = None  # open water: the excitation would run into the pool's walls

    if motion not in ROWS:
        raise ValueError(f"motion must be 'truth' or 'estimate', got {motion!r}")
    surge = motion == "truth"
    rng = np.random.default_rng(seed + 7919)
    total = seconds + 40.0
    pitch_max = math.radians(15.0 if surge else 10.0)

    def signed(scale, zero_share=0.15, reverse_share=0.5):
        def draw(n):
            mag = rng.uniform(0.0, 1.0, n) ** 1.5  # many small levels: low speeds matter
            sign = np.where(rng.uniform(size=n) < reverse_share, -1.0, 1.0)
            return scale * mag * sign * (rng.uniform(size=n) > zero_share)
        return draw

    surge_force = _schedule(rng, total, (2.0, 6.0),
                            signed(45.0 if surge else 0.0, reverse_share=0.3))
    sway_force = _schedule(rng, total, (1.0, 4.0), signed(30.0 if surge else 0.0))
    yaw_steps = _schedule(rng, total, (2.0, 5.0), signed(math.radians(60.0), zero_share=0.0))
    pitch_ref = _schedule(rng, total, (1.5, 4.0), lambda n: rng.uniform(-1, 1, n) * pitch_max)
    depth_ref = _schedule(rng, total, (4.0, 8.0), lambda n: rng.uniform(1.5, 4.0, n))
    dither = [_schedule(rng, total, (0.3, 1.5), lambda n, a=a: rng.uniform(-a, a, n))
              for a in (15.0, 10.0, 10.0)]  # heave N, pitch N m, yaw N m
    yaw_ref = (yaw_steps[0], np.cumsum(yaw_steps[1]).tolist())  # steps add up: a heading

    B5_inv = np.linalg.inv(C_u(pilot_model))  # (X, Y, Z, M, N) = C_u u~
    mc = ls.gcs.mav

    phase_s = 10.0  # estimate logs: heave, pitch and yaw take turns, 10 s each

    def active(t: float, phase: int) -> tuple[float, bool]:
        """The time a reference of ``phase`` has reached at t (frozen between its turns)."""
        if surge:
            return t, True
        cycle = 3 * phase_s
        k, within = divmod(t, cycle)
        start, end = phase * phase_s, (phase + 1) * phase_s
        if start <= within < end:
            return t, True
        if within >= end:
            return k * cycle + end - 1e-6, False
        return max(0.0, (k - 1) * cycle + end - 1e-6), False

    def fractions(t: float) -> list[float]:
        tr = sim.truth()
        _, theta, psi = euler_from_quat(np.array(tr.q))
        _, _, _, _, q, r = tr.nu
        (t_heave, on_heave), (t_pitch, on_pitch), (t_yaw, on_yaw) = (active(t, i) for i in range(3))
        e_yaw = (_level(yaw_ref, t_yaw) - psi + math.pi) % (2 * math.pi) - math.pi
        tau = np.array([
            _level(surge_force, t),
            _level(sway_force, t),
            60.0 * (_level(depth_ref, t_heave) - tr.pos_ned[2]) - 60.0 * tr.vel_ned[2]
            + on_heave * _level(dither[0], t),
            300.0 * (on_pitch * _level(pitch_ref, t) - theta) - 80.0 * q
            + on_pitch * _level(dither[1], t),
            300.0 * e_yaw - 80.0 * r + on_yaw * _level(dither[2], t),
        ])
        u_tilde = B5_inv @ tau
        v_bus = max(sim.battery.bus_volts, 1.0)
        return np.clip(u_tilde / v_bus ** 2, -1.0, 1.0).tolist()

    try:
        # Let the estimator align (arming needs it healthy), then arm in MANUAL.
        for _ in range(round(30.0 * sim.config.loop_hz)):
            ls.step()
            if ls.ap.frame is not None and ls.ap.frame.healthy and ls.t > 1.0:
                break
        ls.arm_now(MANUAL)
        t0 = ls.t
        next_pilot = 0.0
        for _ in range(round(seconds * sim.config.loop_hz)):
            t = ls.t - t0
            if t >= next_pilot:  # neutral sticks keep the pilot-input failsafe quiet
                next_pilot = t + 0.5
                ls.gcs.send(mc.manual_control_encode(1, 0, 0, 500, 0, 0))
            ls.gcs.send(mc.rov_motor_manual_encode(1, 1, fractions(t)))
            ls.step()
    finally:
        ls.close()
    return path


# --- the command --------------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``rov sysid``."""
    parser.add_argument("logs", nargs="+", metavar="LOG.tlog", help="tlogs to fit (one or more)")
    parser.add_argument("-o", "--output", metavar="OUT.toml",
                        help="vehicle file to write (default: <first log>-sysid.toml beside it)")
    parser.add_argument("--motion", choices=MOTIONS, default="auto",
                        help="motion to fit to: truth (SITL ground truth: every coefficient), "
                             "estimate (the onboard estimate: added mass and damping of heave, "
                             "pitch and yaw, against the vehicle file's thrust coefficients), or "
                             "auto: truth where the logs have it (default)")
    parser.add_argument("--vehicle", metavar="FILE",
                        help="prior vehicle file: known mass, inertia, buoyancy, geometry, "
                             "motors (default: the packaged rovlink/vehicle.toml)")
    parser.add_argument("--params", metavar="FILE",
                        help=".param file with the board's ADC_VREF and BATT_DIVIDER "
                             "(default: the registry's defaults)")
    parser.add_argument("--window", type=float, default=None, metavar="S",
                        help="filter window, s (default 0.11 truth, 0.81 estimate)")
    parser.add_argument("--filter", choices=FILTERS, default="hann",
                        help="hann (default): the same kernel on both sides, exact; savgol: "
                             "Savitzky-Golay, for comparison")
    parser.add_argument("--skip", type=float, default=2.0, metavar="S",
                        help="seconds at the start of each log to leave out (default 2)")
    parser.add_argument("--hold", default="", metavar="NAMES",
                        help="comma-separated coefficients to keep at the prior, e.g. X_u,K_p")


def run(args: argparse.Namespace) -> int:
    """Run ``rov sysid``: read the logs, fit, print the summary, write the vehicle file."""
    from rovlink.params import ParamError, ParamRegistry

    try:
        vehicle = Vehicle.load(args.vehicle)
        params = ParamRegistry()
    except (VehicleFileError, ParamError) as e:
        raise UserError(str(e)) from None
    if args.params:
        if not Path(args.params).is_file():
            raise UserError(f"{args.params}: no such .param file")
        for problem in params.load(args.params):
            print(f"{args.params}: {problem}")
    if args.window is not None and not (math.isfinite(args.window) and args.window > 0):
        raise UserError("--window must be a positive number of seconds")
    per_count = params["ADC_VREF"] / 1023.0 * params["BATT_DIVIDER"]
    logs = []
    for path in args.logs:
        log = read_log(path, per_count)
        for d in log.damage:
            print(f"{path}: damaged at {d} - carried on after it")
        print(f"{path}: {log.t_cmd.size} motor commands, {log.truth['t'].size} truth and "
              f"{log.estimate['t'].size} estimate states")
        logs.append(log)
    motion = args.motion
    if motion == "auto":
        motion = "truth" if all(log.truth["t"].size for log in logs) else "estimate"
    if all(not (log.truth if motion == "truth" else log.estimate)["t"].size for log in logs):
        raise UserError(f"the logs hold no ROV_STATE of source {motion.upper()}")
    hold = tuple(h.strip() for h in args.hold.split(",") if h.strip())
    result = fit(vehicle, logs, motion, args.window, args.skip, hold, args.filter)
    for line in summary_lines(result):
        print(line)
    print(f"{'coefficient':<12} {'prior':>11} {'fitted':>11} {'1-sigma':>9}  unit")
    for i, name in enumerate(result.names):
        if result.fitted[i]:
            flag = "  at sign bound" if result.at_bound[i] else ""
            print(f"{name:<12} {result.prior[i]:>11.5g} {result.value[i]:>11.5g} "
                  f"{result.std[i]:>9.2g}  {result.units[i]}{flag}")
    out = Path(args.output) if args.output else Path(args.logs[0]).with_name(
        Path(args.logs[0]).stem + "-sysid.toml")
    write_vehicle_file(result, out, args.vehicle)
    try:
        Vehicle.load(out)
    except VehicleFileError as e:  # a bug, not the user's doing; say so plainly
        raise UserError(f"the written file does not load: {e}") from None
    print(f"wrote {out}")
    return 0
