"""When a sensor is not to be believed: the accelerometer's detector, pushes, a disturbed
compass, a frozen pressure port.

A disturbed accelerometer (a shock, spikes, vibration, a clipped axis) is not a gravity
reference; a push is real motion the models do not know; a compass off the field's length is
near a magnet or a motor's current; a port whose count stands still while the other moves has
frozen. Each is counted in :class:`estimator.health.Health` and said once it has lasted
(:mod:`estimator.ekf`, "Gates").
"""

from __future__ import annotations

import math

from estimator.layout import (
    ACC_DISTURBED_SAY_S,
    ACC_QUIET_S,
    ACC_VIB_ALPHA,
    ACC_VIB_FRACTION,
    MAG_DISTURBED_SAY_S,
    PRESS_FROZEN_S,
    PRESS_LIVE_COUNTS,
    PUSH_COS,
    PUSH_MIN_SAMPLES,
    PUSH_SD_FRACTION,
    PUSH_VERT_MAX,
    VERT_ACC_MAX,
    U,
)
from rovcore.kinematics import down_in_body

__all__: list[str] = []  # nothing public: these are AttitudeDepthEKF's own methods


class DisturbanceMixin:
    """The sensors' disturbance detectors of :class:`estimator.ekf.AttitudeDepthEKF` (its state
    lives there)."""

    def _unfrozen(self, t_s: float, counts, press):
        """``press`` with a frozen port (layout.PRESS_FROZEN_S) made NaN, and said."""
        fz = self._frozen
        out = list(press)
        for i in (0, 1):
            c, other = counts[i], counts[1 - i]
            since, value, lo, hi, said = fz[i]
            if c != value or since != since:
                fz[i] = [t_s, c, other, other, False]
                continue
            lo, hi = min(lo, other), max(hi, other)
            fz[i][2], fz[i][3] = lo, hi
            if t_s - since >= PRESS_FROZEN_S and hi - lo >= PRESS_LIVE_COUNTS:
                out[i] = math.nan
                self.health.pressure.reject("frozen")
                if not said:
                    fz[i][4] = True
                    self._say(f"pressure port {i} frozen at {c}: not used")
        return tuple(out)

    def _acc_disturbance(self, acc, t_s: float) -> str:
        """Why the accelerometer sample ``acc`` is not to be fused, "" if it is.

        A disturbed accelerometer (a shock, spikes, vibration, a clipped axis) is not a
        gravity reference and not the vehicle's vertical acceleration. Each test on its own
        misses some of it (spikes on every axis keep ‖f‖ near g in one sample of several), so a
        disturbed sample gates the next ``ACC_QUIET_S`` too, and vibration is told by the
        running spread of ‖f‖ − g. Meanwhile the gyro carries the attitude (the pressure ports
        still measure pitch) and the pressure the depth.
        """
        g, eps = self.g, self.cfg.eps_a
        e = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2]) - g
        # The jump of ‖f‖ − g from the last sample tells the sensor's garbage (spikes, a buzz:
        # large jumps) from the vehicle's own motion (bobbing at the float line, a heave
        # manoeuvre: smooth at 100 Hz). Vibration is the running mean square of the jumps, each
        # sample's share capped at (2 ε_a)² (one spike is not vibration, a buzz is); half of it
        # is the variance of a white ‖f‖ − g.
        jump = e - self._acc_e_prev
        self._acc_e_prev = e
        # vibrating before this sample: a push cannot be told from the buzz (_push_sample)
        self._acc_vibrating = self._acc_var > (ACC_VIB_FRACTION * eps) ** 2
        self._acc_var += ACC_VIB_ALPHA * (0.5 * min(jump * jump, 4.0 * eps * eps) - self._acc_var)
        if self._acc_var > (ACC_VIB_FRACTION * eps) ** 2:
            why = "vibration"
        elif e > eps or e < -eps:
            if ((jump <= eps and jump >= -eps) and self._depth_known
                    and abs(self._a_down_of(acc)) <= VERT_ACC_MAX):
                # The vehicle accelerating (its norm is off gravity's smoothly, and by what it
                # can do): no gravity reference, but its vertical acceleration is real.
                if self.health.acc_disturbed and t_s >= self._acc_quiet_until:
                    self._acc_disturbance_ended(t_s)
                return "motion"
            why = "norm"
        elif self._depth_known and abs(self._a_down_of(acc)) > VERT_ACC_MAX:
            why = "vertical"
        elif t_s < self._acc_quiet_until:
            why = "quiet"  # after a disturbed sample: gated, and the quiet time not extended
        else:
            if self.health.acc_disturbed:
                self._acc_disturbance_ended(t_s)
            return ""
        self._acc_disturbed_by(why, t_s)
        return why

    def _acc_disturbed_by(self, why: str, t_s: float) -> None:
        """Start or extend a disturbance of the accelerometer (``why``: the detector's test)."""
        h = self.health
        if why != "quiet":
            self._acc_quiet_until = t_s + ACC_QUIET_S
        if not h.acc_disturbed:
            h.acc_disturbed = True
            h.acc_disturbances += 1
            self._acc_disturbed_since = t_s
            self._acc_disturbed_said = False
        elif (not self._acc_disturbed_said
              and t_s - self._acc_disturbed_since >= ACC_DISTURBED_SAY_S):
            self._acc_disturbed_said = True
            self._say(f"accel disturbed ({why}): gyro+pressure")

    def _acc_disturbance_ended(self, t_s: float) -> None:
        h = self.health
        h.acc_disturbed = False
        if self._acc_disturbed_said:  # said when it began: say its end too
            self._say(f"accel back after {t_s - self._acc_disturbed_since:.1f} s")

    def _mag_disturbed(self, t_s: float) -> None:
        """A magnetometer sample off the field's length: start or extend a disturbance, said
        once it has lasted MAG_DISTURBED_SAY_S."""
        if self._mag_disturbed_since != self._mag_disturbed_since:
            self._mag_disturbed_since = t_s
            self._mag_disturbed_said = False
        elif (not self._mag_disturbed_said
              and t_s - self._mag_disturbed_since >= MAG_DISTURBED_SAY_S):
            self._mag_disturbed_said = True
            self._say("compass disturbed: heading on the gyro")

    def _mag_disturbance_ended(self, t_s: float) -> None:
        if self._mag_disturbed_said:  # said when it began: say its end too
            self._say(f"compass back after {t_s - self._mag_disturbed_since:.1f} s")
        self._mag_disturbed_since = math.nan

    def _push_sample(self, acc, dt: float) -> None:
        """A disturbed sample ``acc`` (m/s²): if it is part of a push (layout.PUSH_*), add it
        to the push so far, or start one; else end the push so far."""
        push = self._push
        if abs(self._a_down_of(acc)) > PUSH_VERT_MAX:
            if push[2]:
                self._push_end()
            return
        v0, v1, _ = self._v
        ba, g = self._ba, self.g
        # beyond gravity, the bias and what the surge and sway models explain
        au = acc[0] + g * v0 - ba[0] - self._a_m - self._ax
        av = acc[1] + g * v1 - ba[1] - self._a_sway - self._w[2] * self._u
        if au * au + av * av < self.cfg.eps_a * self.cfg.eps_a:
            if push[2]:
                self._push_end()
            return
        du, dv = au * dt, av * dt
        su, sv, n = push
        dot = su * du + sv * dv
        if n and dot * dot >= PUSH_COS * PUSH_COS * (su * su + sv * sv) * (du * du + dv * dv) \
                and dot > 0.0:
            push[0], push[1], push[2] = su + du, sv + dv, n + 1
        else:
            if n:
                self._push_end()
            if not self._acc_vibrating:  # a buzz's samples come in runs of a few alike
                push[0], push[1], push[2] = du, dv, 1

    def _push_end(self) -> None:
        """A push is over: if it was one (``PUSH_MIN_SAMPLES`` in a row), the vehicle now moves
        by what it gave: the surge speed (a state, its spread grown by ``PUSH_SD_FRACTION`` of
        it) and the sway speed (a model: its drag reads on the accelerometer's y as tilt)."""
        su, sv, n = self._push
        self._push[0] = self._push[1] = 0.0
        self._push[2] = 0
        if n < PUSH_MIN_SAMPLES:
            return
        if self._surge_aided:
            self._u += su
            self._P[U, U] += (PUSH_SD_FRACTION * su) ** 2
        self._v_sway += sv
        self.health.pushes += 1
        self._say(f"pushed {su:+.1f} m/s fwd, {sv:+.1f} m/s stbd")

    def _a_down_of(self, acc) -> float:
        """The vertical acceleration (NED down, m/s²) that sample ``acc`` says, at the attitude
        and accelerometer bias now."""
        k0, k1, k2 = down_in_body(*self._q)
        ba = self._ba
        return k0 * (acc[0] - ba[0]) + k1 * (acc[1] - ba[1]) + k2 * (acc[2] - ba[2]) + self.g
