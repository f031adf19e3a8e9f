"""How the filter is doing (:class:`Health`, :class:`SensorStats`), its numerical checks, the
lines it says to the pilot and whether the estimate can be flown on.

No gate can lock the filter out and no number it cannot use reaches its state: a covariance
that is not finite or not positive definite is reset, a non-finite state re-initialized, each
counted with its reason in :attr:`Health.last_reset_reason`. After a lock-out reset the
estimate is not trusted for ``TRUST_REGAIN_S`` (:attr:`Health.trusted`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from estimator.layout import (
    DEPTH_SD_MAX,
    LOCKOUT_S,
    PD_CHECK_EVERY,
    SYM_EVERY,
    TRUST_REGAIN_S,
    D,
)

__all__ = ["Health", "SensorStats"]

NOTICES_KEPT = 100  #: lines kept for an owner that does not take them (an offline run)


@dataclass
class SensorStats:
    """Counts and innovation statistics of one sensor's updates.

    Attributes
    ----------
    fused : int
        Samples fused into the state.
    invalid : int
        Samples that were NaN, infinite or outside the sensor's range (never fused).
    rejected : dict of str to int
        Valid samples turned away, by gate name.
    nis_sum : float
        Sum of the normalized innovation squared yᵀS⁻¹y of the fused samples (its mean
        should be near the measurement dimension when the noises are right).
    innov_sq_sum : float
        Sum of the squared innovations of the fused samples, in the sensor's units².
    """

    fused: int = 0
    invalid: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    nis_sum: float = 0.0
    innov_sq_sum: float = 0.0
    last_nis: float = 0.0

    @property
    def rejected_total(self) -> int:
        """All valid samples rejected by any gate."""
        return sum(self.rejected.values())

    @property
    def mean_nis(self) -> float:
        """Mean normalized innovation squared of the fused samples (NaN before the first)."""
        return self.nis_sum / self.fused if self.fused else math.nan

    @property
    def innovation_rms(self) -> float:
        """RMS innovation of the fused samples, sensor units (NaN before the first)."""
        return math.sqrt(self.innov_sq_sum / self.fused) if self.fused else math.nan

    def reject(self, gate: str) -> None:
        """Count one valid sample turned away by ``gate``."""
        self.rejected[gate] = self.rejected.get(gate, 0) + 1

    def copy(self) -> SensorStats:
        """An independent snapshot."""
        return SensorStats(self.fused, self.invalid, dict(self.rejected), self.nis_sum,
                           self.innov_sq_sum, self.last_nis)


@dataclass
class Health:
    """How the filter is doing: what it fused, what it refused and why, resets.

    Attributes
    ----------
    frames : int
        Frames accepted (a frame with a bad timestamp is not).
    bad_time : int
        Frames refused for a non-finite or non-increasing timestamp.
    time_gaps : int
        Gaps longer than 0.25 s between frames (attitude not integrated over them).
    gyro, acc, mag, pressure : SensorStats
        Per-sensor counts; ``acc.rejected["norm"]`` is the ε_a gate, ``mag.rejected["norm"]``
        the ε_m gate.
    covariance_resets : int
        Times the covariance was reset because it was not finite or not positive definite.
    state_resets : int
        Times the whole state was re-initialized (after a non-finite state).
    yaw_resets : int
        Times the yaw was reset to the magnetometer heading.
    depth_resets : int
        Times the depth (and its rate) restarted from the pressure after every port was gated
        for ``LOCKOUT_S`` (0.5 s).
    tilt_resets : int
        Times roll and pitch restarted from the accelerometer after its clean samples were
        gated for ``EKF_ACC_REJ_S``.
    acc_disturbed : bool
        The accelerometer is disturbed now (saturated, off its norm, a vertical acceleration
        the vehicle cannot have, vibration, or within ``ACC_QUIET_S`` of one): the attitude
        runs on the gyro and the pressure ports, the depth on the pressure.
    acc_disturbances : int
        Disturbances begun since the start.
    pushes : int
        Disturbances that were a push (the vehicle bumped or shoved: the horizontal specific
        force kept its direction for ``PUSH_MIN_SAMPLES``), whose speed was added to the
        surge speed and a sway speed.
    trusted : bool
        The estimate can be flown on: no lock-out in the last ``TRUST_REGAIN_S``, a pressure
        reading within ``LOCKOUT_S``, and the depth known to ``DEPTH_SD_MAX``.
    distrust : str
        Why it is not trusted now, in a few words ("depth reset", "tilt reset", "heading
        reset", "no pressure", "depth uncertain"; "" when it is).
    distrust_latched : str
        The last reason it was not trusted, kept after trust is back (for the station and
        the log).
    notices : list of str
        Lines for the pilot (a reset, a long disturbance), oldest first; the owner takes
        them (the autopilot sends each as a STATUSTEXT) and clears the list.
    last_reset_reason : str
        Why the last reset happened, or the last calibration was refused.
    p_atm_pa : float
        The p_atm in use, Pa.
    p_atm_calibrated : bool
        Whether a surface calibration has given a new p_atm (``EKF_P_ATM``; its owner is to
        apply it, see ``take_calibration``).
    level_calibrated : bool
        Whether a level calibration has given a new ``EKF_ACC_BY`` (likewise).
    aligned : bool
        Whether the filter has an attitude yet.
    """

    frames: int = 0
    bad_time: int = 0
    time_gaps: int = 0
    gyro: SensorStats = field(default_factory=SensorStats)
    acc: SensorStats = field(default_factory=SensorStats)
    mag: SensorStats = field(default_factory=SensorStats)
    pressure: SensorStats = field(default_factory=SensorStats)
    covariance_resets: int = 0
    state_resets: int = 0
    yaw_resets: int = 0
    depth_resets: int = 0
    tilt_resets: int = 0
    acc_disturbed: bool = False
    acc_disturbances: int = 0
    pushes: int = 0
    trusted: bool = True
    distrust: str = ""
    distrust_latched: str = ""
    notices: list[str] = field(default_factory=list)
    last_reset_reason: str = ""
    p_atm_pa: float = math.nan
    p_atm_calibrated: bool = False
    level_calibrated: bool = False
    aligned: bool = False

    @property
    def acc_rejected(self) -> int:
        """Accelerometer samples rejected by a gate (ε_a or innovation)."""
        return self.acc.rejected_total

    @property
    def mag_rejected(self) -> int:
        """Magnetometer samples rejected by a gate (ε_m, dip or innovation)."""
        return self.mag.rejected_total

    def copy(self) -> Health:
        """An independent snapshot."""
        h = Health(**{k: v for k, v in self.__dict__.items()})
        h.notices = list(self.notices)
        for name in ("gyro", "acc", "mag", "pressure"):
            setattr(h, name, getattr(self, name).copy())
        return h


class HealthMixin:
    """The numerical checks, the pilot's notices and the trust of
    :class:`estimator.ekf.AttitudeDepthEKF` (its state lives there)."""

    def health_snapshot(self) -> Health:
        """An independent copy of :attr:`health`."""
        return self.health.copy()

    def reset_covariance(self, reason: str) -> None:
        """Reset P to its initial value (the state is kept), and count it.

        Parameters
        ----------
        reason : str
            Kept in :attr:`Health.last_reset_reason`.
        """
        self._P[:] = self._initial_covariance()
        self.health.covariance_resets += 1
        self.health.last_reset_reason = reason

    def _check_covariance(self) -> None:
        """Cheap checks every frame, thorough ones every few; reset on failure."""
        P = self._P
        n = self._frames_since_pd = self._frames_since_pd + 1
        if not math.isfinite(self._q[0] + self._u + self._vd + self._ax):
            self._state_sanity("state not finite")
            return
        if n % SYM_EVERY == 0:
            # The subtractive update lets rounding make P slowly asymmetric.
            P += P.T
            P *= 0.5
            if not (math.isfinite(float(P.sum())) and float(P.diagonal().min()) > 0.0):
                self._state_sanity("covariance not finite or a variance not positive")
                return
        if n >= PD_CHECK_EVERY:
            self._frames_since_pd = 0
            try:
                np.linalg.cholesky(P)
            except np.linalg.LinAlgError:
                self._state_sanity("covariance lost positive definiteness")

    def _state_sanity(self, reason: str) -> None:
        """A finite state keeps going on a fresh covariance; a non-finite one starts over."""
        state = (*self._q, *self._bg, *self._ba, self._ax, self._u, self._vd)
        if all(math.isfinite(x) for x in state) and (not self._depth_known
                                                     or math.isfinite(self._d)):
            self.reset_covariance(reason)
            return
        self.health.state_resets += 1
        self.health.covariance_resets += 1
        self.health.last_reset_reason = reason + "; state re-initialized"
        self._reset_state()

    def _lockout(self, why: str, line: str) -> None:
        """A kind of measurement was gated for ``LOCKOUT_S``: its states were just restarted
        from it. Said (``line``: which and by how much), and not trusted (``why``) for
        ``TRUST_REGAIN_S``: the controllers flew on the wrong state until now."""
        self._lockout_t = self._t
        self._lockout_why = why
        self._say(line)

    def _say(self, line: str) -> None:
        """A line for the pilot (:attr:`Health.notices`, at most 45 characters: a STATUSTEXT
        holds 50, "EKF: " first); an owner that never takes them keeps the last
        ``NOTICES_KEPT``."""
        notices = self.health.notices
        notices.append(line)
        if len(notices) > NOTICES_KEPT:
            del notices[0]

    def _trust(self, t_s: float) -> None:
        """Whether the estimate can be flown on (:attr:`Health.trusted`), and why not."""
        why = ""
        if t_s - self._lockout_t < TRUST_REGAIN_S:
            why = self._lockout_why
        elif self._depth_known:
            if t_s - self._press_valid_t >= LOCKOUT_S:
                why = "no pressure"
            elif self._P_diag[D] > DEPTH_SD_MAX * DEPTH_SD_MAX:
                why = "depth uncertain"
        h = self.health
        if why != h.distrust:  # rare: no work in the frames that change nothing
            h.distrust = why
            h.trusted = not why
            if why:
                h.distrust_latched = why
