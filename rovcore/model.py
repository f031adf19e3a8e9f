"""Fossen's 6-DOF model of the vehicle, written in the book's notation.

    M nu_dot + C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau

with nu = (u, v, w, p, q, r) the body velocities (m/s, rad/s), nu_r = nu - nu_c the velocity
relative to the water, eta the NED position and attitude, and tau = (X, Y, Z, K, M, N) the
thruster forces (N) and moments (N m), all in the body frame (x forward, y starboard, z down,
origin at the centre of gravity, so r_g = 0 and the principal axes are the body axes).

Sign convention (Fossen 2011, Handbook of Marine Craft Hydrodynamics and Motion Control): the
added-mass derivatives X_udot, ..., N_rdot are NEGATIVE numbers and

    M_A = -diag(X_udot, Y_vdot, Z_wdot, K_pdot, M_qdot, N_rdot),

the damping derivatives are NEGATIVE numbers and

    D(nu) = -diag(X_u, Y_v, Z_w, K_p, M_q, N_r) - diag(X_uu|u|, Y_vv|v|, Z_ww|w|, K_pp|p|,
            M_qq|q|, N_rr|r|).

The readable functions below build the matrices one by one, so the code can be held against the
equations; :class:`rovcore.dynamics.Dynamics` computes the same nu_dot fast, on floats.
References: Fossen (2011) §3.3 (C_RB), §6.3 (C_A), §4.1 (g), §12.2 (thrusters);
docs/vehicle.md, "5. Equations of motion", for this vehicle.
"""

from __future__ import annotations

import math

import numpy as np

from rovcore.kinematics import skew as S  # Fossen's S(a), S(a) b = a x b
from rovcore.vehicle import Vehicle

__all__ = [
    "M_RB",
    "M_A",
    "M",
    "C_RB",
    "C_A",
    "D",
    "g_vector",
    "g_euler",
    "submerged_fraction",
    "floating_depth",
    "thrust_N",
    "thruster_matrix",
    "tau_thrusters",
    "C_u",
    "CONTROLLED_DOF",
    "code_to_volts",
    "volts_to_code",
    "nu_dot",
]

#: Rows of tau that the thrusters control: X, Y, Z, M, N (roll K is uncontrollable).
CONTROLLED_DOF = (0, 1, 2, 4, 5)


# --- mass ---------------------------------------------------------------------------------------


def M_RB(veh: Vehicle) -> np.ndarray:
    """Rigid-body mass matrix about the CG, diag(m, m, m, Ix, Iy, Iz).

    Parameters
    ----------
    veh : Vehicle

    Returns
    -------
    ndarray, shape (6, 6)
        kg (translation) and kg m^2 (rotation).
    """
    return np.diag(np.concatenate([[veh.m] * 3, veh.inertia]))


def M_A(veh: Vehicle) -> np.ndarray:
    """Added-mass matrix M_A = -diag(X_udot, Y_vdot, Z_wdot, K_pdot, M_qdot, N_rdot).

    Returns
    -------
    ndarray, shape (6, 6)
        kg and kg m^2; positive semi-definite.
    """
    return -np.diag(veh.added_mass)


def M(veh: Vehicle) -> np.ndarray:
    """System inertia matrix M = M_RB + M_A, shape (6, 6), kg and kg m^2."""
    return M_RB(veh) + M_A(veh)


# --- Coriolis and centripetal -------------------------------------------------------------------


def C_RB(veh: Vehicle, nu: np.ndarray) -> np.ndarray:
    """Rigid-body Coriolis-centripetal matrix, skew-symmetric form (origin at the CG).

    C_RB(nu) = [[0, -m S(nu1)], [-m S(nu1), -S(I_g nu2)]], so that
    C_RB(nu) nu = [m omega x v; omega x (I_g omega)].

    Parameters
    ----------
    veh : Vehicle
    nu : array_like, shape (6,)
        (u, v, w) m/s, (p, q, r) rad/s.

    Returns
    -------
    ndarray, shape (6, 6)
    """
    nu = np.asarray(nu, dtype=float)
    C = np.zeros((6, 6))
    C[:3, 3:] = -veh.m * S(nu[:3])
    C[3:, :3] = -veh.m * S(nu[:3])
    C[3:, 3:] = -S(veh.I_g @ nu[3:])
    return C


def C_A(veh: Vehicle, nu_r: np.ndarray) -> np.ndarray:
    """Added-mass Coriolis-centripetal matrix for a diagonal M_A (Fossen 2011 §6.3).

    C_A(nu_r) = [[0, -S(A11 nu_r1)], [-S(A11 nu_r1), -S(A22 nu_r2)]] with M_A = diag(A11, A22),
    i.e. [[0, 0, 0, 0, -Z_wdot w, Y_vdot v], ..., [-Y_vdot v, X_udot u, 0, -M_qdot q, K_pdot p, 0]].
    Its last rows hold the Munk moment that turns a hull in oblique flow broadside.

    Parameters
    ----------
    veh : Vehicle
    nu_r : array_like, shape (6,)
        Velocity relative to the water, m/s and rad/s.

    Returns
    -------
    ndarray, shape (6, 6)
    """
    nu_r = np.asarray(nu_r, dtype=float)
    A = -veh.added_mass  # diagonal of M_A, >= 0
    a_lin = S(A[:3] * nu_r[:3])
    a_ang = S(A[3:] * nu_r[3:])
    C = np.zeros((6, 6))
    C[:3, 3:] = -a_lin
    C[3:, :3] = -a_lin
    C[3:, 3:] = -a_ang
    return C


# --- damping ------------------------------------------------------------------------------------


def D(veh: Vehicle, nu_r: np.ndarray) -> np.ndarray:
    """Damping matrix D(nu_r) = -diag(X_u, ..., N_r) - diag(X_uu|u|, ..., N_rr|r|).

    Motions are taken as decoupled at low speeds (docs/vehicle.md, "5. Equations of motion"),
    so D is diagonal.

    Parameters
    ----------
    veh : Vehicle
    nu_r : array_like, shape (6,)
        Velocity relative to the water, m/s and rad/s.

    Returns
    -------
    ndarray, shape (6, 6)
        kg/s and kg m^2/s; positive definite when every linear coefficient is negative.
    """
    nu_r = np.asarray(nu_r, dtype=float)
    return -np.diag(veh.linear_damping) - np.diag(veh.quadratic_damping * np.abs(nu_r))


# --- restoring forces ---------------------------------------------------------------------------


def g_vector(veh: Vehicle, R_nb: np.ndarray, buoyancy_N: float | None = None) -> np.ndarray:
    """Restoring forces and moments from weight and buoyancy, for any attitude.

    g = -[R_nb^T (f_g + f_b); r_b x R_nb^T f_b] with f_g = (0, 0, W) and f_b = (0, 0, -B) in NED.
    The weight acts at the origin (the CG), so it gives no moment.

    Parameters
    ----------
    veh : Vehicle
    R_nb : array_like, shape (3, 3)
        Body-to-NED rotation.
    buoyancy_N : float, optional
        Buoyancy B in N; default rho g V (fully submerged). The simulator passes less when the
        hull is partly out of the water.

    Returns
    -------
    ndarray, shape (6,)
        N and N m, on the left-hand side of the equation of motion.
    """
    B = veh.B if buoyancy_N is None else buoyancy_N
    R_bn = np.asarray(R_nb, dtype=float).T
    f_g = np.array([0.0, 0.0, veh.W])
    f_b = np.array([0.0, 0.0, -B])
    return -np.concatenate([R_bn @ (f_g + f_b), np.cross(veh.r_b, R_bn @ f_b)])


def g_euler(veh: Vehicle, phi: float, theta: float, buoyancy_N: float | None = None) -> np.ndarray:
    """Restoring forces and moments in closed form from roll and pitch (Fossen 4.6).

    With r_g = 0 and r_b = (x_b, y_b, z_b):
    g = [(W-B) s_theta, -(W-B) c_theta s_phi, -(W-B) c_theta c_phi,
    B (y_b c_theta c_phi - z_b c_theta s_phi), -B (z_b s_theta + x_b c_theta c_phi),
    B (x_b c_theta s_phi + y_b s_theta)].

    Parameters
    ----------
    veh : Vehicle
    phi, theta : float
        Roll and pitch, rad.
    buoyancy_N : float, optional
        Buoyancy B in N; default rho g V.

    Returns
    -------
    ndarray, shape (6,)
        N and N m; equals :func:`g_vector` for R_nb = R_nb_euler(phi, theta, psi), any psi.
    """
    W = veh.W
    B = veh.B if buoyancy_N is None else buoyancy_N
    x_b, y_b, z_b = veh.r_b
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    return np.array(
        [
            (W - B) * sth,
            -(W - B) * cth * sphi,
            -(W - B) * cth * cphi,
            B * (y_b * cth * cphi - z_b * cth * sphi),
            -B * (z_b * sth + x_b * cth * cphi),
            B * (x_b * cth * sphi + y_b * sth),
        ]
    )


# --- at the surface -----------------------------------------------------------------------------


def submerged_fraction(veh: Vehicle, depth_m: float) -> float:
    """The share of its buoyancy B the hull keeps with its CG at ``depth_m``, 0 … 1.

    The hull is under water while the CG is deeper than one hull radius r and out of it above
    −r; in between, the share follows the submerged height h = d + r of the cross section as a
    smooth cubic, f = s²(3 − 2s) with s = h / 2r (a smooth version of the linear ramp in
    ArduSub's SITL).  It depends on the depth only, not on the attitude.  The simulator's
    buoyancy is B·f; :func:`floating_depth` solves B·f = W.

    Parameters
    ----------
    veh : Vehicle
        Its ``diameter`` (m) sets r.
    depth_m : float
        Depth of the CG, m (NED down; negative above the surface).

    Returns
    -------
    float
        f, dimensionless: 1 fully submerged, 0 out of the water.
    """
    r = veh.diameter / 2
    s = (depth_m + r) / (2 * r)
    if s >= 1.0:
        return 1.0
    if s <= 0.0:
        return 0.0
    return s * s * (3.0 - 2.0 * s)


def floating_depth(veh: Vehicle) -> float:
    """The CG depth at which the vehicle floats at rest with its motors stopped, m.

    Where the buoyancy B·f(d) of :func:`submerged_fraction` equals the weight W: the inverse of
    f = s²(3 − 2s) on [0, 1] is s = ½ − sin(asin(1 − 2f)/3), so with f = W/B
    d = r·(2s − 1) = −2r·sin(asin(1 − 2W/B)/3).  About 0.10 m for this vehicle, whose B − W is
    0.4 % of B; it depends on W/B and the diameter only, so a plant perturbed by
    :meth:`Vehicle.perturbed` (m and V scaled together) floats at the same depth.

    Parameters
    ----------
    veh : Vehicle

    Returns
    -------
    float
        m, between −r and r.

    Raises
    ------
    ValueError
        If W ≥ B: the vehicle does not float.
    """
    if veh.W >= veh.B:
        raise ValueError(f"the vehicle does not float: W = {veh.W:.2f} N >= B = {veh.B:.2f} N")
    return -veh.diameter * math.sin(math.asin(1.0 - 2.0 * veh.W / veh.B) / 3.0)


# --- thrusters ----------------------------------------------------------------------------------


def thrust_N(veh: Vehicle, u_volts: np.ndarray) -> np.ndarray:
    """Thrust of each thruster, F_i = C_i u_i |u_i| along its direction.

    Parameters
    ----------
    veh : Vehicle
    u_volts : array_like, shape (n,)
        Motor voltages in command order (T, yf, yr, zf, zr), V.

    Returns
    -------
    ndarray, shape (n,)
        N, positive along each thruster's direction.
    """
    u = np.asarray(u_volts, dtype=float)
    return veh.thruster_C * u * np.abs(u)


def thruster_matrix(veh: Vehicle) -> np.ndarray:
    """Matrix mapping u~ = u|u| (V^2, per thruster) to tau (6-vector), tau = B_u u~.

    Column i is C_i [d_i; r_i x d_i], plus C_Mt d_i in the moment rows for the thruster whose
    propeller reaction torque is modelled (the main thruster: a roll torque).

    Returns
    -------
    ndarray, shape (6, n)
        N/V^2 (force rows) and N m/V^2 (moment rows).
    """
    B_u = np.zeros((6, veh.n_thrusters))
    for i in range(veh.n_thrusters):
        d = veh.thruster_dir[i]
        B_u[:3, i] = veh.thruster_C[i] * d
        B_u[3:, i] = veh.thruster_C[i] * np.cross(veh.thruster_r[i], d)
    B_u[3:, veh.reaction_thruster] += veh.C_Mt * veh.thruster_dir[veh.reaction_thruster]
    return B_u


def tau_thrusters(veh: Vehicle, u_volts: np.ndarray) -> np.ndarray:
    """Generalized thruster force tau = sum_i [F_i; r_i x F_i] + main-thruster reaction torque.

    Parameters
    ----------
    veh : Vehicle
    u_volts : array_like, shape (n,)
        Motor voltages in command order, V.

    Returns
    -------
    ndarray, shape (6,)
        (X, Y, Z) in N, (K, M, N) in N m, body frame.
    """
    u = np.asarray(u_volts, dtype=float)
    forces = thrust_N(veh, u)
    tau = np.zeros(6)
    for i in range(veh.n_thrusters):
        F_i = forces[i] * veh.thruster_dir[i]
        tau[:3] += F_i
        tau[3:] += np.cross(veh.thruster_r[i], F_i)
    i = veh.reaction_thruster
    tau[3:] += veh.C_Mt * u[i] * abs(u[i]) * veh.thruster_dir[i]
    return tau


def C_u(veh: Vehicle) -> np.ndarray:
    """Allocation matrix: (X, Y, Z, M, N) = C_u u~ with u~ = u|u| per thruster (docs/vehicle.md,
    "4. Thrusters").

    The roll row K is dropped: all thrust lines cross the x axis, so roll is uncontrollable. With
    five thrusters C_u is square and the allocation is u~ = C_u^-1 tau.

    Returns
    -------
    ndarray, shape (5, n)
        N/V^2 and N m/V^2.
    """
    return thruster_matrix(veh)[list(CONTROLLED_DOF), :]


def code_to_volts(
    veh: Vehicle, code: np.ndarray | int, v_bus: float | None = None, deadband: bool = True
) -> np.ndarray | float:
    """Motor voltage produced by a motor driver code.

    v = v_bus (code - 127)/128 for code >= 127 and v_bus (code - 127)/127 below (for the default
    code range 0..255, stop 127). Codes outside the range are clamped; NaN gives 0 V.

    Parameters
    ----------
    veh : Vehicle
    code : int or array_like
        Driver code(s).
    v_bus : float, optional
        Actual bus voltage, V; default the vehicle's nominal ``v_bus``.
    deadband : bool
        If True, codes within ``code_stop +- deadband_codes`` give 0 V (the motor does not start).

    Returns
    -------
    float or ndarray
        V, same shape as `code`.
    """
    v_bus = veh.v_bus if v_bus is None else v_bus
    code = np.clip(
        np.nan_to_num(np.asarray(code, dtype=float), nan=veh.code_stop), veh.code_min, veh.code_max
    )
    offset = code - veh.code_stop
    span = np.where(offset >= 0, veh.code_max - veh.code_stop, veh.code_stop - veh.code_min)
    volts = v_bus * offset / span
    if deadband:
        volts = np.where(np.abs(offset) <= veh.deadband_codes, 0.0, volts)
    return float(volts) if volts.ndim == 0 else volts


def volts_to_code(
    veh: Vehicle, volts: np.ndarray | float, v_bus: float | None = None
) -> np.ndarray | int:
    """Motor driver code for a wanted motor voltage (inverse of :func:`code_to_volts`).

    Rounded to the nearest code and clamped to the code range; NaN or infinity of unknown sign
    gives the stop code, so a NaN never moves a motor. The dead band is not compensated: a
    voltage that maps into it gives no thrust.

    Parameters
    ----------
    veh : Vehicle
    volts : float or array_like
        V.
    v_bus : float, optional
        Actual bus voltage, V; default the vehicle's nominal ``v_bus``.

    Returns
    -------
    int or ndarray of int
        Same shape as `volts`.
    """
    v_bus = veh.v_bus if v_bus is None else v_bus
    volts = np.nan_to_num(np.asarray(volts, dtype=float), nan=0.0, posinf=v_bus, neginf=-v_bus)
    span = np.where(volts >= 0, veh.code_max - veh.code_stop, veh.code_stop - veh.code_min)
    code = np.clip(np.rint(veh.code_stop + volts / v_bus * span), veh.code_min, veh.code_max)
    code = code.astype(int)
    return int(code) if code.ndim == 0 else code


# --- equations of motion ------------------------------------------------------------------------


def _current_acceleration(nu: np.ndarray, nu_c: np.ndarray) -> np.ndarray:
    # A current constant in NED seen from the rotating body: d/dt (R^T v_c^n) = -omega x v_c^b.
    return np.concatenate([-np.cross(nu[3:], nu_c[:3]), np.zeros(3)])


def nu_dot(
    veh: Vehicle,
    R_nb: np.ndarray,
    nu: np.ndarray,
    tau: np.ndarray,
    nu_c: np.ndarray | None = None,
    buoyancy_N: float | None = None,
) -> np.ndarray:
    """Body acceleration from Fossen's equation of motion.

    nu_dot = M^-1 (tau + M_A nu_c_dot - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(R_nb)),
    nu_r = nu - nu_c, nu_c_dot = [-omega x v_c; 0].

    This is Fossen's (2011, §10.3) M_RB nu_dot + M_A nu_r_dot + ... = tau for a current that is
    constant and irrotational in NED. The M_A nu_c_dot term is zero without current or rotation;
    it keeps a vehicle that drifts with the water at rest relative to it while it turns.

    Parameters
    ----------
    veh : Vehicle
    R_nb : array_like, shape (3, 3)
        Body-to-NED rotation.
    nu : array_like, shape (6,)
        (u, v, w) m/s, (p, q, r) rad/s.
    tau : array_like, shape (6,)
        (X, Y, Z) N, (K, M, N) N m.
    nu_c : array_like, shape (6,), optional
        Water current velocity in the body frame (angular part 0), m/s; default none.
    buoyancy_N : float, optional
        Buoyancy B in N; default rho g V.

    Returns
    -------
    ndarray, shape (6,)
        (u_dot, v_dot, w_dot) m/s^2, (p_dot, q_dot, r_dot) rad/s^2.
    """
    nu = np.asarray(nu, dtype=float)
    nu_c = np.zeros(6) if nu_c is None else np.asarray(nu_c, dtype=float)
    nu_r = nu - nu_c
    rhs = (
        np.asarray(tau, dtype=float)
        + M_A(veh) @ _current_acceleration(nu, nu_c)
        - C_RB(veh, nu) @ nu
        - C_A(veh, nu_r) @ nu_r
        - D(veh, nu_r) @ nu_r
        - g_vector(veh, R_nb, buoyancy_N)
    )
    return np.linalg.solve(M(veh), rhs)


class Motors:
    """What the motors do for driver codes, on floats (it runs every frame): the voltages with
    the first-order motor lag, the surge force they give and each motor's effort.

    The voltages follow :func:`code_to_volts` (dead band included) with the vehicle's time
    constant, as the plant's do. From them:

    - :attr:`surge_force_N`, X = Σ_i d_ix C_i u_i|u_i|: what the estimator's surge model needs
      (the speed through the water, and with it the dynamic pressure ½ρu² the ports read);
    - :attr:`sway_force_N`, Y = Σ_i d_iy C_i u_i|u_i|, and :attr:`lateral_thrust_N`,
      Σ_i |d_iy C_i u_i|u_i||: the sway acceleration the estimator's accelerometer y reads,
      and how much of it a failed lateral could change (a reversed one in a turn: all of it);
    - :attr:`effort`, e_i = |u_i|³ / (V_bus V_nom²): proportional to the motor's current
      (actuator-disk power |F|^1.5 over V_bus, F = C u²), 1 at full command on a nominal bus:
      what the compass's motor-interference compensation scales (``EKF_MOTn_*``).

    A motor wired backwards (``MOTn_DIRECTION`` = -1) pushes against its ``direction`` for a
    positive driver voltage: its entry of :attr:`signs` is then -1 and its voltage here is the
    driver's negated, so that :attr:`volts` and the forces keep the vehicle file's sense.

    Parameters
    ----------
    veh : Vehicle
    """

    def __init__(self, veh: Vehicle) -> None:
        self.signs = (1.0,) * veh.n_thrusters  #: per motor, 1 as wired, -1 reversed
        self._volts_per_bus = code_to_volts(
            veh, np.arange(veh.code_min, veh.code_max + 1), v_bus=1.0).tolist()
        self._lo, self._hi = veh.code_min, veh.code_max
        self._kx = (veh.thruster_C * veh.thruster_dir[:, 0]).tolist()  # N/V², along x
        self._tau = veh.time_constant
        self._lag_dt, self._lag = -1.0, 1.0
        self._x_motors = [i for i, k in enumerate(self._kx) if k]  # those that push along x
        self._ky = (veh.thruster_C * veh.thruster_dir[:, 1]).tolist()  # N/V², along y
        self._y_motors = [i for i, k in enumerate(self._ky) if k]
        self._v_nom2 = veh.v_bus * veh.v_bus
        self.volts = [0.0] * veh.n_thrusters  #: the lagged motor voltages, V
        self.surge_force_N = 0.0  #: X of the lagged voltages, N
        self.sway_force_N = 0.0  #: Y of the lagged voltages, N
        self.lateral_thrust_N = 0.0  #: the sum of the sway forces' magnitudes, N
        self.effort = [0.0] * veh.n_thrusters  #: per motor, ∝ its current (1 = full, nominal)

    def update(self, codes, v_bus: float, dt: float) -> float:
        """Follow the codes for ``dt`` s (the motor lag); return the surge force now, N."""
        if dt != self._lag_dt:  # the frame interval rarely changes: its lag factor once
            self._lag_dt = dt
            self._lag = 1.0 - math.exp(-dt / self._tau) if self._tau > 0 else 1.0
        table, lo, hi, a = self._volts_per_bus, self._lo, self._hi, self._lag
        k = 1.0 / (v_bus * self._v_nom2) if v_bus > 0 else 0.0
        volts = self.volts
        new = [u + ((table[(c if c < hi else hi) - lo] if c >= lo else table[0]) * v_bus * s - u)
               * a for u, c, s in zip(volts, codes, self.signs, strict=True)]
        self.volts = new
        self.effort = [(u * u * (u if u >= 0.0 else -u)) * k for u in new]
        x = 0.0
        for i in self._x_motors:
            u = new[i]
            x += self._kx[i] * u * (u if u >= 0.0 else -u)
        self.surge_force_N = x
        y = y_abs = 0.0
        for i in self._y_motors:
            u = new[i]
            f = self._ky[i] * u * (u if u >= 0.0 else -u)
            y += f
            y_abs += f if f >= 0.0 else -f
        self.sway_force_N, self.lateral_thrust_N = y, y_abs
        return x
