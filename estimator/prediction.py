"""The prediction: the process model that carries the state from one frame to the next.

The nominal state moves by the bias-corrected gyro (the attitude), the surge and sway models
(u, a_x, the sway speed) and the accelerometer's vertical channel (depth and depth rate); P by
F P Fᵀ + Q. :mod:`estimator.ekf` states the models and why they are these.
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.common import Q_discrete_white_noise

from estimator.layout import (
    ACC_QUIET_S,
    ACC_UNKNOWN,
    AX,
    DT_GAP,
    LEVELLING_S,
    NX,
    SURGE_HELD_SD,
    SURGE_UNAIDED_S,
    VD,
    D,
    U,
)
from rovcore.kinematics import down_in_body, quat_mul_exp

__all__: list[str] = []  # nothing public: these are AttitudeDepthEKF's own methods


class PredictionMixin:
    """The prediction of :class:`estimator.ekf.AttitudeDepthEKF` (its state lives there)."""

    def _build_q(self, dt: float) -> None:
        """Process noise and the constant part of F for a step of ``dt`` seconds."""
        c = self.cfg
        Q = self._Q
        Q[:] = 0.0
        gn = (c.gyr_nse * dt) ** 2
        Q[0, 0] = Q[1, 1] = Q[2, 2] = gn
        bq = c.gbias_rw ** 2 * dt
        Q[3, 3] = Q[4, 4] = Q[5, 5] = bq
        aq = c.abias_rw ** 2 * dt
        Q[6, 6] = Q[7, 7] = Q[8, 8] = aq
        phi = math.exp(-dt / c.surge_tau)
        if self._surge_aided:
            sd = c.surge_res_sd if self._thrust_known else c.surge_sd
            Q[AX, AX] = sd ** 2 * (1.0 - phi * phi)
            Q[U, U] = c.surge_rw ** 2 * dt
        # else: without pressure the surge states are held at zero (see _set_surge_aided).
        # Depth and depth rate driven by a piecewise-constant white vertical acceleration.
        Q[D:VD + 1, D:VD + 1] = Q_discrete_white_noise(2, dt=dt, var=c.vert_nse ** 2)
        # Q is diagonal but for that block: add it as a diagonal and one pair (cheaper).
        self._Q_diag = Q.diagonal().copy()
        self._Q_dv = float(Q[D, VD])
        F = self._F
        F[:] = np.eye(NX)
        F[0, 3] = F[1, 4] = F[2, 5] = -dt
        F[AX, AX] = phi
        F[U, AX] = dt
        # A weak pull of u towards rest (Ornstein-Uhlenbeck, time constant EKF_SURGE_LEAK):
        # at low speed neither the accelerometer nor the dynamic pressure pins u, and a
        # free integrator would wander; at speed the dynamic pressure outweighs the pull.
        self._phi_u = math.exp(-dt / c.surge_leak) if c.surge_leak > 0 else 1.0
        F[U, U] = self._phi_u
        F[D, VD] = dt
        self._phi_ax = phi
        self._q_dt = dt

    def _set_surge_aided(self, aided: bool) -> None:
        """Switch the surge model (Singer a_x and u) on or off.

        It is off for the first ``LEVELLING_S`` after alignment, while the gyro biases settle
        with the accelerometer as a plain gravity reference (the vehicle starts at rest, as an
        INS levels at rest), and whenever the pressure ports are missing:

        only they separate a surge acceleration from a pitch angle (their difference measures
        pitch); without them a_x would soak up pitch error and u would drift into the
        centripetal term. So with no pressure fused for ``SURGE_UNAIDED_S`` the filter holds
        a_x = u = 0 with tight variances, which is the plain gravity-reference AHRS (forward
        accelerations then count as noise).
        """
        self._surge_aided = aided
        self._q_dt = -1.0  # rebuild Q
        if not aided:
            self._ax = 0.0
            self._u = 0.0
            P = self._P
            for i in (AX, U):
                P[i, :] = 0.0
                P[:, i] = 0.0
            P[AX, AX] = SURGE_HELD_SD ** 2
            P[U, U] = SURGE_HELD_SD ** 2

    def _predict(self, dt: float, acc, acc_gated: bool = False) -> None:
        """Propagate the nominal state and P over ``dt``.

        Without an accelerometer sample (missing, or gated as a spike) the depth channel
        coasts on the last good one, with its variance grown by ``ACC_UNKNOWN``.
        """
        aided = (self._t - self._press_fused_t < SURGE_UNAIDED_S
                 and self._t - self._t_aligned >= LEVELLING_S)
        if aided != self._surge_aided:
            self._set_surge_aided(aided)
        if abs(dt - self._q_dt) > 1e-9:
            self._build_q(dt)
        bg = self._bg
        gyro = self._gyro_last
        if gyro is None:
            wx = wy = wz = 0.0
        else:
            wx, wy, wz = gyro[0] - bg[0], gyro[1] - bg[1], gyro[2] - bg[2]
        self._w = [wx, wy, wz]
        if gyro is not None and self._gyro_fresh:  # a new sample this frame
            self._update_rate(wx, wy, wz, dt)
        # The third row of R_nb: NED down in body axes (before the step; fine at 100 Hz).
        r20, r21, r22 = down_in_body(*self._q)
        if acc is not None:
            self._f_last = acc
            self._f_last_t = self._t
        if acc is None and acc_gated and self._t - self._f_last_t > ACC_QUIET_S:
            # Disturbed for a while: the last good sample grows stale as the attitude turns
            # (10° of pitch makes it 1.7 m/s² of vertical acceleration). Gravity alone, i.e. no
            # vertical acceleration, with the variance of ACC_UNKNOWN below.
            fx, fy, fz = -self.g * r20, -self.g * r21, -self.g * r22
        else:
            f = self._f_last
            ba = self._ba
            fx, fy, fz = f[0] - ba[0], f[1] - ba[1], f[2] - ba[2]
        a_down = r20 * fx + r21 * fy + r22 * fz + self.g
        if dt <= DT_GAP and gyro is not None:  # exact for a rate constant over the step
            self._q = quat_mul_exp(self._q, wx * dt, wy * dt, wz * dt)
        if self._depth_known:
            self._d += self._vd * dt + 0.5 * a_down * dt * dt
        self._vd += a_down * dt
        F = self._F
        X = self._thrust_x
        if X is not None and self._surge_aided:
            # The vehicle's surge equation drives u; a_x is what the model misses (Singer).
            u = self._u
            au = u if u > 0.0 else -u
            m = self._surge_m
            self._a_m = (X + self._surge_xu * u + self._surge_xuu * au * u) / m
            self._da_m = (self._surge_xu + 2.0 * self._surge_xuu * au) / m
            self._u = u + (self._a_m + self._ax) * dt
            F[U, U] = 1.0 + self._da_m * dt
        else:
            self._a_m = self._da_m = 0.0
            self._u = self._u * self._phi_u + self._ax * dt
            F[U, U] = self._phi_u
        self._ax *= self._phi_ax
        vs, Y = self._v_sway, self._thrust_y
        if vs != 0.0 or Y != 0.0:  # the sway model: thrust against the vehicle's sway drag
            a = (Y + self._sway_yv * vs + self._sway_yvv * abs(vs) * vs) / self._sway_m
            vs += a * dt
            self._a_sway = a
            if Y == 0.0 and (vs * self._v_sway <= 0.0 or abs(vs) <= 1e-3):
                vs = self._a_sway = 0.0  # coasted to rest (drag alone cannot reverse it)
            self._v_sway = vs
        else:
            self._a_sway = 0.0
        wxdt, wydt, wzdt = wx * dt, wy * dt, wz * dt
        # In the order of _F_idx: dδθ/dt = −ω×δθ − δb_g (rows 0-2), then
        # d(depth rate)/dt = R₃ (f − b_a) + g: its sensitivity to δθ and to b_a (row VD).
        self._F_flat[self._F_idx] = [
            wzdt, -wydt,
            -wzdt, wxdt,
            wydt, -wxdt,
            -(r21 * fz - r22 * fy) * dt, -(r22 * fx - r20 * fz) * dt, -(r20 * fy - r21 * fx) * dt,
            -r20 * dt, -r21 * dt, -r22 * dt]
        P = self._P
        FP = self._FP
        np.matmul(F, P, out=FP)
        np.matmul(FP, F.T, out=P)
        self._P_diag += self._Q_diag
        P[D, VD] += self._Q_dv
        P[VD, D] += self._Q_dv
        if acc is None and (acc_gated or self._f_last is not None):
            # The vertical acceleration of this step is unknown (a spike, a hard manoeuvre).
            qv = (ACC_UNKNOWN * dt) ** 2
            P[VD, VD] += qv
            P[D, VD] += 0.5 * dt * qv
            P[VD, D] += 0.5 * dt * qv
            P[D, D] += 0.25 * dt * dt * qv
        if gyro is None or dt > DT_GAP:
            # No rate over this step (missing gyro or a gap): the attitude is unknown by
            # up to a large rate times dt.
            P[0, 0] += (1.0 * dt) ** 2
            P[1, 1] += (1.0 * dt) ** 2
            P[2, 2] += (1.0 * dt) ** 2
