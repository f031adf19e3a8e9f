"""The vehicle's equation of motion on plain floats, for the loops that evaluate it every step.

:class:`Dynamics` is :func:`rovcore.model.nu_dot`, Fossen's equation as the readable functions
of :mod:`rovcore.model` write it, with the constants precomputed from a Vehicle and C(ν)ν
written out as cross products on Python floats: the simulator integrates it four times a step,
the LQ controller inverts it and the thruster monitor and system identification run it every
frame, and small numpy operations cost more in call overhead than in arithmetic.
``tests/rovcore/test_model.py`` holds the two equal.
"""

from __future__ import annotations

import numpy as np

from rovcore.model import thruster_matrix
from rovcore.vehicle import Vehicle

__all__ = ["Dynamics"]


class Dynamics:
    """Fast evaluation of the model, constants precomputed from a Vehicle.

    :meth:`nu_dot` gives the same result as :func:`rovcore.model.nu_dot` (to rounding), using
    that M, M_A and D are diagonal (module docstring).

    Parameters
    ----------
    veh : Vehicle
    """

    def __init__(self, veh: Vehicle) -> None:
        self.vehicle = veh
        self.m = veh.m
        self.inertia = tuple(veh.inertia.tolist())
        self.added = tuple((-veh.added_mass).tolist())  # diagonal of M_A, >= 0
        self.M_diag = tuple((veh.m + a) for a in self.added[:3]) + tuple(
            i + a for i, a in zip(self.inertia, self.added[3:], strict=True)
        )
        self.linear = tuple(veh.linear_damping.tolist())
        self.quadratic = tuple(veh.quadratic_damping.tolist())
        self.W = veh.W
        self.B = veh.B
        self.r_b = tuple(veh.r_b.tolist())
        self.B_u = thruster_matrix(veh)

    def tau(self, u_volts: np.ndarray) -> np.ndarray:
        """Thruster generalized force (:func:`rovcore.model.tau_thrusters`), N and N m."""
        u = np.asarray(u_volts, dtype=float)
        return self.B_u @ (u * np.abs(u))

    def nu_dot(
        self,
        R_nb: np.ndarray,
        nu: np.ndarray,
        tau: np.ndarray,
        nu_c: np.ndarray | None = None,
        buoyancy_N: float | None = None,
    ) -> np.ndarray:
        """Body acceleration, the same equation and arguments as :func:`rovcore.model.nu_dot`.

        Parameters
        ----------
        R_nb : ndarray, shape (3, 3)
            Body-to-NED rotation.
        nu : array_like, shape (6,)
            m/s and rad/s.
        tau : array_like, shape (6,)
            N and N m.
        nu_c : array_like, shape (6,), optional
            Body-frame current velocity, m/s (angular part 0).
        buoyancy_N : float, optional
            Buoyancy in N; default rho g V.

        Returns
        -------
        ndarray, shape (6,)
            m/s^2 and rad/s^2.
        """
        nu_c_f = None if nu_c is None else _floats(nu_c)
        return np.array(
            self.nu_dot_floats(_floats(np.asarray(R_nb)[2]), _floats(nu), _floats(tau), nu_c_f,
                               buoyancy_N)
        )

    def nu_dot_floats(self, k, nu, tau, nu_c=None, buoyancy_N: float | None = None) -> tuple:
        """:meth:`nu_dot` on plain floats, for the simulator's integrator.

        Parameters
        ----------
        k : sequence of 3 float
            Third row of R_nb: the NED down axis in body coordinates.
        nu, tau : sequence of 6 float
            m/s, rad/s; N, N m.
        nu_c : sequence of 6 float or None
            Body-frame current velocity, m/s.
        buoyancy_N : float, optional
            Buoyancy in N; default rho g V.

        Returns
        -------
        tuple of 6 float
            m/s^2 and rad/s^2.
        """
        u, v, w, p, q, r = nu
        X, Y, Z, K, Mt, N = tau
        k1, k2, k3 = k
        m = self.m
        Ix, Iy, Iz = self.inertia
        Xa, Ya, Za, Ka, Ma, Na = self.added
        B = self.B if buoyancy_N is None else buoyancy_N
        W = self.W

        if nu_c is None:
            ur, vr, wr, pr, qr, rr = u, v, w, p, q, r
            ac1 = ac2 = ac3 = 0.0
        else:
            uc, vc, wc, pc, qc, rc = nu_c
            ur, vr, wr, pr, qr, rr = u - uc, v - vc, w - wc, p - pc, q - qc, r - rc
            # M_A nu_c_dot with nu_c_dot = -omega x v_c (current constant in NED).
            ac1 = -Xa * (q * wc - r * vc)
            ac2 = -Ya * (r * uc - p * wc)
            ac3 = -Za * (p * vc - q * uc)

        # C_RB(nu) nu = [m omega x v; omega x (I omega)]
        crb1 = m * (q * w - r * v)
        crb2 = m * (r * u - p * w)
        crb3 = m * (p * v - q * u)
        crb4 = (Iz - Iy) * q * r
        crb5 = (Ix - Iz) * r * p
        crb6 = (Iy - Ix) * p * q

        # C_A(nu_r) nu_r = [omega_r x (A1 v_r); v_r x (A1 v_r) + omega_r x (A2 omega_r)]
        au, av, aw = Xa * ur, Ya * vr, Za * wr
        ap, aq, ar = Ka * pr, Ma * qr, Na * rr
        ca1 = qr * aw - rr * av
        ca2 = rr * au - pr * aw
        ca3 = pr * av - qr * au
        ca4 = vr * aw - wr * av + qr * ar - rr * aq
        ca5 = wr * au - ur * aw + rr * ap - pr * ar
        ca6 = ur * av - vr * au + pr * aq - qr * ap

        # D(nu_r) nu_r, diagonal: (-lin - quad |x|) x
        dl, dq = self.linear, self.quadratic
        d1 = -(dl[0] + dq[0] * abs(ur)) * ur
        d2 = -(dl[1] + dq[1] * abs(vr)) * vr
        d3 = -(dl[2] + dq[2] * abs(wr)) * wr
        d4 = -(dl[3] + dq[3] * abs(pr)) * pr
        d5 = -(dl[4] + dq[4] * abs(qr)) * qr
        d6 = -(dl[5] + dq[5] * abs(rr)) * rr

        # g = [-(W - B) k; B r_b x k]
        net = W - B
        x_b, y_b, z_b = self.r_b
        g1, g2, g3 = -net * k1, -net * k2, -net * k3
        g4 = B * (y_b * k3 - z_b * k2)
        g5 = B * (z_b * k1 - x_b * k3)
        g6 = B * (x_b * k2 - y_b * k1)

        M1, M2, M3, M4, M5, M6 = self.M_diag
        return (
            (X + ac1 - crb1 - ca1 - d1 - g1) / M1,
            (Y + ac2 - crb2 - ca2 - d2 - g2) / M2,
            (Z + ac3 - crb3 - ca3 - d3 - g3) / M3,
            (K - crb4 - ca4 - d4 - g4) / M4,
            (Mt - crb5 - ca5 - d5 - g5) / M5,
            (N - crb6 - ca6 - d6 - g6) / M6,
        )


def _floats(x: np.ndarray) -> list[float]:
    # Python floats: arithmetic on numpy scalars is several times slower than on floats.
    return x.tolist() if isinstance(x, np.ndarray) else [float(v) for v in x]
