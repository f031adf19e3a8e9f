"""Alignment, and the level and surface calibrations, with what they give their owner.

**Alignment**: the first valid accelerometer sample gives the tilt (gravity), the first
magnetometer sample with it the heading (the tilt-compensated field), unless the caller gave
an initial attitude.

**Calibrations** (:meth:`~CalibrationMixin.calibrate_level`,
:meth:`~CalibrationMixin.calibrate_surface`, and the start-up surface calibration of
``EKF_PATM_N``): the estimator does not write into the parameter registry. When one completes,
its value is checked against the parameter's definition; an accepted one is used by the filter
at once, as an override on top of the registry, so from the next frame on the numbers are
exactly those of a registry that held it. The outcome, accepted or refused, is a
:class:`CalibrationResult` that :meth:`~CalibrationMixin.take_calibration` hands to the
filter's owner once. The owner (the onboard node) sets the values through the same path as a
PARAM_SET and persists them; at the registry's next change the filter reloads its
configuration from the registry, which then holds the same values, and drops the overrides of
the results taken. An owner that takes a result and does not apply it therefore loses it at the
next registry change; a result not yet taken stays in use until it is.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from estimator.layout import PI
from rovcore.kinematics import R_nb_rows, euler_from_quat, quat_from_euler, wrap_pi
from rovcore.params import ParamError, ParamRegistry

__all__ = ["CalibrationResult"]


@dataclass(frozen=True)
class CalibrationResult:
    """The outcome of a completed level or surface calibration, for the filter's owner.

    Attributes
    ----------
    kind : str
        ``"level"`` (``EKF_ACC_BY``, m/s²) or ``"surface"`` (``EKF_P_ATM``, Pa).
    values : dict of str to float
        Parameter name → new value, in the parameter's unit; the filter already uses them.
        Empty when refused.
    refused : str
        Why nothing is to be applied, or ``""`` when accepted. For a value the parameter's
        definition refuses (out of range, not finite) it is the text also put in
        :attr:`estimator.health.Health.last_reset_reason`, e.g. ``"level calibration refused:
        EKF_ACC_BY=2.3 out of range [-2, 2] m/s^2"``; the old value stays in use.
    """

    kind: str
    values: dict[str, float]
    refused: str = ""

    @property
    def accepted(self) -> bool:
        """Whether there are values to apply."""
        return not self.refused


class _WithOverrides:
    """A registry as the filter sees it: its values with the calibration overrides on top.

    Offers what ``EkfConfig.from_params`` and ``CountsConverter.from_params`` read: values
    by name and the registry's ``version``.
    """

    __slots__ = ("_params", "_overrides")

    def __init__(self, params: ParamRegistry, overrides: dict[str, float]) -> None:
        self._params = params
        self._overrides = overrides

    def __getitem__(self, name: str) -> float:
        if name in self._overrides:
            return self._overrides[name]
        return self._params[name]

    @property
    def version(self) -> int:
        return self._params.version


def _same(a, b) -> bool:
    """Whether two configurations (frozen dataclasses with a ``version``) agree but for it."""
    return dataclasses.replace(a, version=b.version) == b


class CalibrationMixin:
    """Alignment and calibrations of :class:`estimator.ekf.AttitudeDepthEKF` (its state lives
    there: ``_overrides``, ``_results``, ``_calib``, ``_level``)."""

    # ---- alignment ---------------------------------------------------------------------------

    def _align(self, acc, mag, gyro) -> None:
        fx, fy, fz = acc
        if self._q0 is not None:
            self._q = list(self._q0)
        else:
            roll = math.atan2(-fy, -fz)
            pitch = math.atan2(fx, math.hypot(fy, fz))
            q = quat_from_euler(roll, pitch, 0.0).tolist()
            yaw = 0.0
            if mag is not None:
                R = R_nb_rows(q)
                mn = R[0][0] * mag[0] + R[0][1] * mag[1] + R[0][2] * mag[2]
                me = R[1][0] * mag[0] + R[1][1] * mag[1] + R[1][2] * mag[2]
                yaw = wrap_pi(self._mag_decl - math.atan2(me, mn))
            else:
                # No heading yet: the first clean magnetometer sample will set it.
                self._P[2, 2] = PI * PI
            self._q = quat_from_euler(roll, pitch, yaw).tolist()
        if gyro is not None:
            self._gyro_last = gyro
            self._w = list(gyro)
            self._rate = list(gyro)
        self._f_last = acc
        self._aligned = True
        self._t_aligned = self._t if self._t == self._t else -math.inf
        self.health.aligned = True

    # ---- calibrations ------------------------------------------------------------------------

    def calibrate_surface(self, n_frames: int = 100, cg_depth_m: float = 0.0) -> None:
        """Calibrate p_atm from the next ``n_frames`` pressure samples (vehicle at the surface).

        p_atm is calibrated at the surface before use (docs/vehicle.md, "8. Operating modes").
        Each port's reading, less the water over it (``cg_depth_m`` plus its lever arm below
        the CG at the current attitude), is averaged; the mean becomes the p_atm in use and a
        :class:`CalibrationResult` for ``EKF_P_ATM`` (see :meth:`take_calibration`). Depth
        updates wait until it is done.

        Parameters
        ----------
        n_frames : int
            Frames to average (at 100 Hz, 100 frames = 1 s).
        cg_depth_m : float
            Depth of the centre of gravity during the calibration, m: 0 defines depth as
            "CG below the surface"; a floating vehicle's CG is a little under it.
        """
        if n_frames <= 0:
            raise ValueError("calibrate_surface: n_frames must be positive")
        if not math.isfinite(cg_depth_m):
            raise ValueError("calibrate_surface: cg_depth_m must be finite")
        self._calib = [int(n_frames), 0.0, 0, float(cg_depth_m)]

    @property
    def calibrating(self) -> bool:
        """Whether a surface or level calibration is collecting samples."""
        return self._calib is not None or self._level is not None

    def calibrate_level(self, n_samples: int = 200) -> None:
        """Define "level" from the next ``n_samples`` accelerometer samples (vehicle at rest).

        The "level horizon" calibration of ArduSub and QGroundControl, for the one axis this
        vehicle needs it on. A torpedo cannot roll on purpose, so nothing in flight tells an
        accelerometer y bias from a roll angle, and at Linköping's 72° inclination a roll error
        becomes a heading error tan(72°) ≈ 3 times larger. With the vehicle still and upright,
        the mean specific force along body y must be zero, so what the accelerometer reads
        there — its bias, or the board mounted a little crooked — is added to ``EKF_ACC_BY``
        (used at once, and a :class:`CalibrationResult` for the owner: see
        :meth:`take_calibration`), and roll restarts from level. Pitch is left alone: the two
        pressure ports measure it without the accelerometer, so the filter learns the x bias
        in the water, and a vehicle trimmed a little nose-down would be taught a wrong x bias
        by "level".

        Samples that are not at rest (| ‖f‖ − g | > ε_a) are skipped.

        Parameters
        ----------
        n_samples : int
            Samples to average (at 100 Hz, 200 samples = 2 s).
        """
        if n_samples <= 0:
            raise ValueError("calibrate_level: n_samples must be positive")
        self._level = [int(n_samples), 0.0, 0.0, 0]

    def take_calibration(self) -> CalibrationResult | None:
        """The oldest completed calibration's result not yet taken; each is returned once.

        An accepted result's values are already in use by the filter; its owner is to set
        them in the parameter registry (the path PARAM_SET takes) and persist them. At the
        registry's next change the filter reloads from it and drops the overrides of the
        results taken, so a result taken and not applied is lost then. A result not yet taken
        stays in use across registry changes. Call it after every frame, until None (a level
        and a surface calibration may complete in the same frame).

        Returns
        -------
        CalibrationResult or None
            None when no calibration has completed since the last call.
        """
        return self._results.pop(0) if self._results else None

    def _level_sample(self, acc) -> None:
        """Add one at-rest sample; at the last, set the biases and level the attitude."""
        lv = self._level
        lv[1] += acc[0]
        lv[2] += acc[1]
        lv[3] += 1
        lv[0] -= 1
        if lv[0] > 0:
            return
        self._level = None
        p = self._params_in_use()
        if not self._calibrated("level", "EKF_ACC_BY",
                                p["EKF_ACC_BY"] + lv[2] / lv[3] / p["EKF_ACC_SY"]):
            return
        self.health.level_calibrated = True
        # Upright now, by definition: restart roll and the y bias from there (the old estimates
        # held the bias as a roll angle); pitch, heading and the other biases stay.
        _, pitch, yaw = euler_from_quat(self._q)
        self._q = quat_from_euler(0.0, pitch, yaw).tolist()
        self._ba[1] = 0.0
        P, P0 = self._P, self._initial_covariance()
        for i in (0, 7):
            P[i, :] = 0.0
            P[:, i] = 0.0
            P[i, i] = P0[i, i]

    def _surface_sample(self, press, counts) -> None:
        """Add one frame's mean pressures (``counts[i]`` samples of port i) to p_atm's mean."""
        c = self.cfg
        cal = self._calib
        v0, v1, v2 = self._v
        rho_g = c.rho * c.g
        for i, (p, n) in enumerate(zip(press, counts, strict=True)):
            if p == p:  # p_atm is what the port reads less the water above it
                x, y, z = c.port_xyz[i]
                cal[1] += (p - rho_g * (cal[3] + v0 * x + v1 * y + v2 * z)) * n
                cal[2] += n
        cal[0] -= max(counts)
        if cal[0] <= 0:
            self._finish_calibration()

    def _finish_calibration(self) -> None:
        _, total, n, _ = self._calib
        self._calib = None
        if n == 0:  # no valid sample: nothing to use, as if it had not run
            self._results.append(CalibrationResult(
                "surface", {}, "surface calibration refused: no valid pressure sample"))
            return
        if not self._calibrated("surface", "EKF_P_ATM", total / n):
            return
        self.health.p_atm_calibrated = True
        self._depth_known = False  # the next sample starts the depth afresh

    def _calibrated(self, kind: str, name: str, value: float) -> bool:
        """Check a calibration's new value of ``name``; use it and keep the result if allowed.

        Refused (out of range, not finite): the old value stays and the reason goes to the
        health and to the result. Accepted: from now on the filter reads ``value`` for ``name``
        instead of the registry's.
        """
        try:
            value = self.params.defs[name].check(value)
        except ParamError as e:
            reason = self.health.last_reset_reason = f"{kind} calibration refused: {e}"
            self._results.append(CalibrationResult(kind, {}, reason))
            return False
        self._overrides[name] = value
        self._results.append(CalibrationResult(kind, {name: value}))
        self._load_config()
        return True

    def _params_in_use(self):
        """The registry, or the registry with the calibration overrides on top if any."""
        return _WithOverrides(self.params, self._overrides) if self._overrides else self.params

    def _registry_changed(self) -> None:
        """Reload after a registry change; the overrides of results taken make way for it.

        When that change only put the taken values into the registry (the owner applied
        them), or changed a parameter the filter does not read (a controller gain), nothing
        changes for the filter: its configuration is the same, and the process noise is not
        rebuilt either, so the numbers go on exactly as before.
        """
        if not self._overrides:
            cfg, convert, q_dt = self.cfg, self.convert, self._q_dt
            self._load_config()
            if _same(cfg, self.cfg) and _same(convert, self.convert):
                self._q_dt = q_dt
            return
        waiting = {name for r in self._results for name in r.values}
        dropped = {n: v for n, v in self._overrides.items() if n not in waiting}
        for name in dropped:
            del self._overrides[name]
        cfg, convert, q_dt = self.cfg, self.convert, self._q_dt
        self._load_config()
        if (dropped and all(self.params[n] == v for n, v in dropped.items())
                and _same(cfg, self.cfg) and _same(convert, self.convert)):
            self._q_dt = q_dt
