"""The measurement updates: accelerometer, heading (magnetometer), pressure ports, gyro rates.

All updates of a frame are linearized about the nominal state predicted for it; their
corrections accumulate in ``_dx`` (each later innovation subtracts H·dx, the standard
sequential form) and are injected into the nominal state once, in ``_inject``. That is one
quaternion correction per frame instead of one per measurement.

Each sensor is fused from the mean of its samples since its last update, moved to the frame's
time (``_take_vector``, ``_take_pressure``): see :mod:`estimator.ekf` on the cost.
"""

from __future__ import annotations

import math

import numpy as np

from estimator.layout import (
    AX,
    CONSIDER,
    DEPTH_RATE_RESET_SD,
    LEVELLING_S,
    LOCKOUT_S,
    NX,
    PORT_GATED_SAY,
    PORT_GATED_WINDOW_S,
    PORT_SAID_AGAIN_S,
    PRESS_MAX,
    PUSH_SD_FRACTION,
    SUBMERGED_M,
    SWAY_THRUST_UNKNOWN,
    VD,
    D,
    U,
)
from rovcore.kinematics import (
    R_nb_rows,
    down_in_body,
    euler_floats,
    quat_from_euler,
    quat_mul_exp,
    wrap_pi,
)

__all__: list[str] = []  # nothing public: these are AttitudeDepthEKF's own methods


class UpdatesMixin:
    """The measurement updates of :class:`estimator.ekf.AttitudeDepthEKF` (its state lives
    there). Methods of the class itself, so each costs one call as before the split."""

    # ---- the samples since the last update ------------------------------------------------------

    def _take_vector(self, pend: list):
        """Mean of pending vector samples, each turned into the current body frame; and n.

        Right for the magnetic field, fixed in NED; for the specific force, fixed in NED too
        but for the vehicle's own accelerations, which change little in 10-30 ms.
        """
        t = self._t
        wx, wy, wz = self._w
        sx = sy = sz = 0.0
        for ti, (mx, my, mz) in pend:
            a = t - ti
            if a > 0.0:  # a vector fixed in NED seen from a turning body: dm/dt = -ω × m
                mx, my, mz = (mx - a * (wy * mz - wz * my), my - a * (wz * mx - wx * mz),
                              mz - a * (wx * my - wy * mx))
            sx += mx
            sy += my
            sz += mz
        n = len(pend)
        pend.clear()
        return (sx / n, sy / n, sz / n), n

    def _take_pressure(self):
        """Mean pressure per port of the pending samples, moved to the current depth rate's time."""
        t = self._t
        k = self.cfg.rho * self.cfg.g * self._vd
        sums = [0.0, 0.0]
        counts = [0, 0]
        for ti, press in self._press_pend:
            for i in (0, 1):
                p = press[i]
                if p == p:
                    sums[i] += p + k * (t - ti)
                    counts[i] += 1
        self._press_pend.clear()
        return [sums[i] / counts[i] if counts[i] else math.nan for i in (0, 1)], counts

    # ---- gyro: the rate states ------------------------------------------------------------------

    def _update_rate(self, wx: float, wy: float, wz: float, dt: float) -> None:
        """The rate states: predict (random walk), then the gyro's measurement update."""
        st = self.health.gyro
        q = (self.cfg.ang_acc_sd * dt) ** 2
        r = self.cfg.gyr_nse ** 2
        rate, var = self._rate, self._rate_var
        nis = 0.0
        for i, z in enumerate((wx, wy, wz)):
            p = var[i] + q
            s = p + r
            y = z - rate[i]
            k = p / s
            rate[i] += k * y
            var[i] = (1.0 - k) * p
            nis += y * y / s
            st.innov_sq_sum += y * y
        st.nis_sum += nis
        st.last_nis = nis

    # ---- the update algebra ---------------------------------------------------------------------

    def _pair_update(self, H: np.ndarray, y0: float, y1: float, r0: float, r1: float,
                     gate: float) -> float:
        """Two-row update (noise variances r0, r1); returns its NIS, or -NIS if gated.

        One product H·[P | dx] gives both H P (= (P Hᵀ)ᵀ, P being symmetric) and H dx, and
        the same array then serves as [H P | −y] in A −= K [H P | −y], which updates P and dx
        together: five numpy calls in all (each costs more than its arithmetic at this size).
        """
        HA = H @ self._A
        (s00, s01), (_, s11) = (HA[:, :NX] @ H.T).tolist()
        if self._dx_used:
            e0, e1 = HA[:, NX].tolist()
            y0 -= e0
            y1 -= e1
        s00 += r0
        s11 += r1
        det = s00 * s11 - s01 * s01
        nis = (s11 * y0 * y0 - 2.0 * s01 * y0 * y1 + s00 * y1 * y1) / det
        if nis > gate:
            return -nis
        HA[0, NX] = -y0
        HA[1, NX] = -y1
        Si = self._S2
        Si[0, 0], Si[0, 1], Si[1, 0], Si[1, 1] = s11 / det, -s01 / det, -s01 / det, s00 / det
        A = self._A
        kept = A[CONSIDER, CONSIDER], A[CONSIDER, NX]
        A -= HA[:, :NX].T @ (Si @ HA)
        A[CONSIDER, CONSIDER], A[CONSIDER, NX] = kept  # (a Schmidt update: see CONSIDER)
        self._dx_used = True
        return nis

    def _scalar_update(self, h: np.ndarray, y: float, r: float, gate: float) -> float:
        """One-row update (noise variance r); returns its NIS, or -NIS if gated."""
        hA = h @ self._A  # [h P | h dx], as in _pair_update
        S = float(hA[:NX] @ h) + r
        if self._dx_used:
            y -= float(hA[NX])
        nis = y * y / S
        if nis > gate:
            return -nis
        hA[NX] = -y
        A = self._A
        kept = A[CONSIDER, CONSIDER], A[CONSIDER, NX]
        A -= np.multiply.outer(hA[:NX] / S, hA)
        A[CONSIDER, CONSIDER], A[CONSIDER, NX] = kept  # (a Schmidt update: see CONSIDER)
        self._dx_used = True
        return nis

    def _inject(self) -> None:
        """Move the frame's error-state correction into the nominal state."""
        if not self._dx_used:
            return
        dx = self._dx.tolist()
        self._dx[:] = 0.0  # a view into self._A
        self._dx_used = False
        if not math.isfinite(math.fsum(dx)):
            # A non-finite P gave a non-finite gain: keep the state, restart P.
            self.reset_covariance("covariance not finite (non-finite correction refused)")
            return
        self._q = quat_mul_exp(self._q, dx[0], dx[1], dx[2])  # q_true = q ⊗ Exp(δθ)
        bg, ba = self._bg, self._ba
        bg[0] += dx[3]
        bg[1] += dx[4]
        bg[2] += dx[5]
        ba[0] += dx[6]
        ba[1] += dx[7]
        ba[2] += dx[8]
        self._ax += dx[9]
        self._u += dx[10]
        if self._depth_known:
            self._d += dx[11]
        self._vd += dx[12]

    # ---- accelerometer and magnetometer ---------------------------------------------------------

    def _fuse_acc(self, acc, n: int = 1) -> None:
        """Accelerometer x, y as the gravity reference, with surge and turn motion modelled.

        ``acc`` is the mean of ``n`` samples that passed the ε_a gate (see :meth:`step`).
        """
        c = self.cfg
        st = self.health.acc
        fx, fy, _ = acc
        g = self.g
        v0, v1, v2 = self._v
        r = self._w[2]
        u = self._u
        xp = c.sway_xp
        ba = self._ba
        yx = fx - (-g * v0 + ba[0] + self._ax + self._a_m + xp * r * r)
        a_sway = self._a_sway  # the sway model's: thrust and a push against the sway drag
        yy = fy - (-g * v1 + ba[1] + r * u + a_sway)
        H = self._H2
        H[:] = 0.0
        H[0, 1], H[0, 2] = g * v2, -g * v1
        H[0, 5] = -2.0 * xp * r
        H[0, 6] = 1.0
        H[0, AX] = 1.0
        H[0, U] = self._da_m  # the modelled drag acceleration depends on u
        H[1, 0], H[1, 2] = -g * v2, g * v0
        H[1, 5] = -u
        H[1, 7] = 1.0
        H[1, U] = r
        turn = c.acc_turn_k * r * r
        # Levelling at rest after alignment: nothing moves, so x is as good as y.
        rx = (c.accy_nse if self._t - self._t_aligned < LEVELLING_S else c.accx_nse) ** 2
        # Not divided by n: what these noises stand for is mostly unmodelled motion, which
        # averaging two samples does not reduce (dividing measured worse in the benchmark).
        # A share of the laterals' thrust may be unmodelled (a perturbed vehicle, a failed
        # lateral): read as roll, it had a full strafe reset the tilt.
        ry = (c.accy_nse ** 2 + (PUSH_SD_FRACTION * a_sway) ** 2
              + (SWAY_THRUST_UNKNOWN * self._lateral_thrust / self._sway_m) ** 2)
        rx += turn * turn
        nis = self._pair_update(H, yx, yy, rx, ry, c.chi_acc)
        if nis < 0.0:
            t0 = self._acc_gated_since
            if t0 != t0:
                t0 = self._acc_gated_since = self._t
            if self._t - t0 < c.acc_rej_s:
                st.rejected["innovation"] = st.rejected.get("innovation", 0) + n
                return
            # Clean samples (the detector passed them) gated for EKF_ACC_REJ_S on end: the
            # filter's tilt, not the sensor, is wrong. Restart roll and pitch from the
            # accelerometer, their covariance back to its initial spread.
            off = self._reset_tilt(acc)
            self.health.tilt_resets += 1
            self._lockout("tilt reset", f"tilt off accel {c.acc_rej_s:g} s: reset {off:.0f} deg")
            return
        self._acc_gated_since = math.nan
        st.fused += n
        st.nis_sum += nis * n
        st.innov_sq_sum += (yx * yx + yy * yy) * n
        st.last_nis = nis

    def _fuse_mag(self, mag, n: int = 1) -> None:
        """Tilt-compensated heading as a yaw-only measurement, behind the dip and χ² gates.

        ``mag`` is the mean of ``n`` samples that passed the ε_m gate (see :meth:`step`).
        """
        c = self.cfg
        st = self.health.mag
        mx, my, mz = mag
        nm = math.sqrt(mx * mx + my * my + mz * mz)
        R = R_nb_rows(self._q)
        mn = R[0][0] * mx + R[0][1] * my + R[0][2] * mz
        me = R[1][0] * mx + R[1][1] * my + R[1][2] * mz
        md = R[2][0] * mx + R[2][1] * my + R[2][2] * mz
        dip = math.asin(max(-1.0, min(1.0, md / nm)))
        if abs(dip - self._mag_incl) > c.eps_dip:
            st.rejected["dip"] = st.rejected.get("dip", 0) + n
            return
        y = wrap_pi(self._mag_decl - math.atan2(me, mn))
        h = self._h1
        h[:] = 0.0
        h[0], h[1], h[2] = R[2][0], R[2][1], R[2][2]  # NED yaw in body axes
        nis = self._scalar_update(h, y, c.mag_nse ** 2 / n, c.chi_mag)
        if nis < 0.0:
            st.rejected["innovation"] = st.rejected.get("innovation", 0) + n
            if self._mag_gated_since != self._mag_gated_since:
                self._mag_gated_since = self._t
                self._mag_gated_frame = self.health.frames
                self._mag_gated_n = 0
            self._mag_gated_n += n
            # Clean samples (norm and dip fine) that have disagreed in nearly every frame for
            # EKF_YAW_RST_S: the yaw is what is wrong (a bad start), not the field, so take
            # the magnetometer's heading. A burst that only now and then passes the norm and
            # dip gates does not qualify.
            frames = self.health.frames - self._mag_gated_frame + 1
            if (self._t - self._mag_gated_since >= c.yaw_rst_s
                    and self._mag_gated_n >= 0.8 * frames):
                self._inject()
                self._reset_yaw(y)
                self._lockout("heading reset", f"heading off compass {c.yaw_rst_s:g} s: "
                              f"reset {math.degrees(y):+.0f} deg")
            return
        self._mag_gated_since = math.nan
        st.fused += n
        st.nis_sum += nis * n
        st.innov_sq_sum += y * y * n
        st.last_nis = nis

    def _reset_tilt(self, acc) -> float:
        """Roll and pitch restart from the accelerometer sample ``acc`` (its bias and the
        modelled surge acceleration removed), as at alignment, the yaw kept; their covariance
        back to the initial spread, uncorrelated with the rest. Returns how far the tilt
        moved, deg."""
        self._inject()  # the frame's corrections so far belong to the old attitude
        ba = self._ba
        fx = acc[0] - ba[0] - self._ax - self._a_m
        fy, fz = acc[1] - ba[1], acc[2] - ba[2]
        roll, pitch = math.atan2(-fy, -fz), math.atan2(fx, math.hypot(fy, fz))
        v_old = np.array(down_in_body(*self._q))
        self._q = quat_from_euler(roll, pitch, euler_floats(self._q)[2]).tolist()
        v = np.array(down_in_body(*self._q))
        vv = np.outer(v, v)
        T = np.eye(NX)
        T[0:3, 0:3] = vv  # keeps only the yaw component of δθ
        P = self._P
        np.matmul(T @ P, T.T, out=P)
        P[0:3, 0:3] += (np.eye(3) - vv) * self.cfg.p0_tilt ** 2
        self._acc_gated_since = math.nan
        return math.degrees(math.acos(max(-1.0, min(1.0, float(v @ v_old)))))

    def _reset_yaw(self, dpsi: float) -> None:
        """Rotate the attitude by ``dpsi`` about NED down and restart the yaw covariance."""
        c, s = math.cos(0.5 * dpsi), math.sin(0.5 * dpsi)
        qw, qx, qy, qz = self._q
        self._q = [c * qw - s * qz, c * qx - s * qy, c * qy + s * qx, c * qz + s * qw]
        v = np.array(down_in_body(*self._q))
        T = np.eye(NX)
        T[0:3, 0:3] -= np.outer(v, v)  # removes the yaw component of δθ
        P = self._P
        np.matmul(T @ P, T.T, out=P)
        P[0:3, 0:3] += np.outer(v, v) * (self.cfg.mag_nse ** 2 * 4.0)
        self._mag_gated_since = math.nan
        self.health.yaw_resets += 1

    # ---- pressure ports -------------------------------------------------------------------------

    def _valid_pressure(self, pressure_pa):
        """Pressures per port as a 2-list with NaN where missing or invalid (None if none)."""
        if pressure_pa is None:
            return None
        used = self.cfg.port_used
        if type(pressure_pa) is tuple and len(pressure_pa) == 2:  # the usual frame
            p0, p1 = pressure_pa
            if (0.0 < p0 <= PRESS_MAX and 0.0 < p1 <= PRESS_MAX and used[0]
                    and used[1]):
                return pressure_pa
        if isinstance(pressure_pa, int | float | np.floating | np.integer):
            vals = [math.nan, math.nan]
            vals[0 if used[0] or not used[1] else 1] = float(pressure_pa)
        else:
            try:
                vals = [float(x) for x in pressure_pa]
            except (TypeError, ValueError):
                self.health.pressure.invalid += 1
                return None
            if len(vals) == 1:
                return self._valid_pressure(vals[0])
        out = [math.nan, math.nan]
        any_ok = False
        for i, p in enumerate(vals[:2]):
            if p != p:
                continue  # missing: not bad input
            if not 0.0 < p <= PRESS_MAX:  # also catches ±inf
                self.health.pressure.invalid += 1
            elif used[i]:
                out[i] = p
                any_ok = True
        return out if any_ok else None

    def _fuse_pressure(self, press, counts) -> None:
        """Each port: p_atm + ρg (d + R₃·r) + k ½ρu₊², with per-port gates, as one update.

        ``press[i]`` is the mean of ``counts[i]`` samples of port i (NaN if none).
        """
        c = self.cfg
        st = self.health.pressure
        if self._calib is not None:  # a surface calibration takes the samples instead
            self._surface_sample(press, counts)
            return
        rho_g = c.rho * c.g
        p_atm = self.health.p_atm_pa
        v0, v1, v2 = self._v
        if not self._depth_known:
            # The first depth from the first valid port, its lever arm removed.
            for i, p in enumerate(press):
                if p == p:
                    x, y, z = c.port_xyz[i]
                    self._start_depth((p - p_atm) / rho_g - (v0 * x + v1 * y + v2 * z),
                                      c.press_nse / rho_g / math.sqrt(counts[i]))
                    break
            return
        up = self._u if self._u > 0.0 else 0.0
        Rp = c.press_nse ** 2
        rows = []
        ns = []
        ports = []
        for i, p in enumerate(press):
            if p != p:
                continue
            x, y, z = c.port_xyz[i]
            lever = v0 * x + v1 * y + v2 * z
            if (p - p_atm) / rho_g < SUBMERGED_M or self._d + lever < SUBMERGED_M:
                # At or above the surface a port just reads p_atm.
                st.rejected["out_of_water"] = st.rejected.get("out_of_water", 0) + counts[i]
                continue
            k = c.port_kdyn[i]
            ns.append(counts[i])
            ports.append(i)
            rows.append((p - (p_atm + rho_g * (self._d + lever) + k * 0.5 * c.rho * up * up),
                         # ∂(R₃·r)/∂δθ = r × R₃
                         (rho_g * (y * v2 - z * v1), rho_g * (z * v0 - x * v2),
                          rho_g * (x * v1 - y * v0)),
                         k * c.rho * up))
        if not rows:
            return
        if len(rows) == 2:
            H = self._H2
            H[:] = 0.0
            for j, (_, dth, hu) in enumerate(rows):
                H[j, 0:3] = dth
                H[j, U] = hu
                H[j, D] = rho_g
            nis = self._pair_update(H, rows[0][0], rows[1][0], Rp / ns[0], Rp / ns[1],
                                    c.chi_press * 2.0)
            if nis >= 0.0:
                self._press_fused_t = self._t
                self._press_gated_since = math.nan
                st.fused += ns[0] + ns[1]
                st.nis_sum += nis * 0.5 * (ns[0] + ns[1])
                st.innov_sq_sum += rows[0][0] ** 2 * ns[0] + rows[1][0] ** 2 * ns[1]
                st.last_nis = nis
                return
            # One port may be bad (stuck, spiking): try each on its own below.
        h = self._h1
        fused = False
        for (yv, dth, hu), n, port in zip(rows, ns, ports, strict=True):
            h[:] = 0.0
            h[0:3] = dth
            h[U] = hu
            h[D] = rho_g
            nis = self._scalar_update(h, yv, Rp / n, c.chi_press)
            if nis < 0.0:
                st.rejected["innovation"] = st.rejected.get("innovation", 0) + n
                self._port_gated(port)
                continue
            fused = True
            self._press_fused_t = self._t
            st.fused += n
            st.nis_sum += nis * n
            st.innov_sq_sum += yv * yv * n
            st.last_nis = nis
        if fused:
            self._press_gated_since = math.nan
            return
        # Every port gated: a stuck sensor, or the filter's depth has run away. When it
        # lasts LOCKOUT_S the pressure is believed: the depth and its rate restart from it (a
        # depth that ran away ran on a wrong rate, which would take it away again).
        if self._press_gated_since != self._press_gated_since:
            self._press_gated_since = self._t
        elif self._t - self._press_gated_since >= LOCKOUT_S:
            self._inject()
            offset = sum(r[0] for r in rows) / len(rows) / rho_g
            self._start_depth(self._d + offset, c.press_nse / rho_g, rate_too=True)
            self.health.depth_resets += 1
            self._lockout("depth reset", f"depth off pressure {LOCKOUT_S:g} s: "
                          f"reset {offset:+.2f} m")

    def _port_gated(self, port: int) -> None:
        """A pressure port's reading was gated: a port gated PORT_GATED_SAY times within
        PORT_GATED_WINDOW_S is said (a spiking sensor, a bubble on the port), again only after
        PORT_SAID_AGAIN_S; fewer are only counted."""
        times = self._port_gated_t[port]
        times.append(self._t)
        while times and times[0] < self._t - PORT_GATED_WINDOW_S:
            times.pop(0)
        said_t = self._port_said_t
        if len(times) >= PORT_GATED_SAY and self._t - said_t[port] >= PORT_SAID_AGAIN_S:
            said_t[port] = self._t
            self._say(f"pressure port {port} spiking: readings dropped")

    def _start_depth(self, depth_m: float, sd_m: float, rate_too: bool = False) -> None:
        """(Re)start the depth from one pressure reading, uncorrelated with the rest; with
        ``rate_too`` the depth rate too, at rest with ``DEPTH_RATE_RESET_SD``."""
        self._d = depth_m
        self._depth_known = True
        P = self._P
        P[D, :] = 0.0
        P[:, D] = 0.0
        P[D, D] = sd_m * sd_m
        if rate_too:
            self._vd = 0.0
            P[VD, :] = 0.0
            P[:, VD] = 0.0
            P[VD, VD] = DEPTH_RATE_RESET_SD ** 2
        self._press_gated_since = math.nan


# ---- helpers ---------------------------------------------------------------------------------


def _valid3(x, limit: float):
    """A finite 3-vector of floats with norm ≤ limit, or None."""
    if x is None:
        return None
    if type(x) is tuple and len(x) == 3 and type(x[0]) is float:  # the converter's floats
        a, b, c = x
        return x if a * a + b * b + c * c <= limit * limit else None  # False for NaN, inf
    try:
        a, b, c = float(x[0]), float(x[1]), float(x[2])
    except (TypeError, ValueError, IndexError):
        return None
    n2 = a * a + b * b + c * c
    if not n2 <= limit * limit:  # also False for NaN and inf
        return None
    return (a, b, c)

