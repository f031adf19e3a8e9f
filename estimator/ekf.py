"""Attitude, rates, gyro bias, surge speed and depth from the raw board sensors: one EKF.

Formulation (and why)
---------------------
**Multiplicative (error-state) EKF on the quaternion.** The nominal attitude is a unit quaternion
q (Hamilton, (w, x, y, z), body → NED) propagated with the bias-corrected gyro; the filter's
state is the 3-vector error δθ in the body frame, q_true = q ⊗ Exp(δθ), moved into q after each
frame's updates. Compared with a 4-state quaternion EKF (the ``ahrs`` package's, or SPEC §6.2's
"normalize after the update") the attitude covariance is 3×3 for 3 degrees of freedom — no
singular direction along the quaternion's norm, no renormalization that the covariance does not
know about — and it is linearized about a small angle.

**Error state** (13): δθ (3, rad), gyro bias b_g (3, rad/s), accelerometer bias b_a (3, m/s²),
surge acceleration a_x (m/s², the Singer model of SPEC (6.3)), surge speed through the water
u (m/s), CG depth d (m, NED down) and depth rate ḋ (m/s). One filter, because the pieces need
each other: the pressure ports measure pitch (their difference) and u (the dynamic pressure);
u and a_x are what the accelerometer must not read as tilt.

- *Gyro.* SPEC (6.11) reads the gyro as a measurement of a rate state. We tried that first:
  a rate state needs an angular-acceleration noise large enough to follow the passive roll
  oscillation (ṗ up to ~3 rad/s²), and with it the model lets the attitude wander between
  samples by √(q dt³/12) per step — an angle random walk of ~0.5°/√s, a hundred times the
  MPU-6000's 0.005°/√s; in the 10-minute benchmark the tilt then followed a full-thrust
  acceleration within half a second (pitch errors to 4.7°). So the gyro drives the attitude
  kinematics q̇ = ½ q ⊗ (ω_m − b_g) and its white noise is the attitude process noise (the
  strapdown "model replacement", as in ArduPilot's EKF3 and PX4's EKF2). The rate outputs
  p, q, r are their own small filter, decoupled from the attitude: per axis a rate state with
  a random-walk model (white angular acceleration ``EKF_ANG_ACC_SD``) and the bias-corrected
  gyro ω_m − b̂_g as its measurement update (innovations counted in ``health.gyro``). With the
  MPU-6000's noise its gain is close to 1, so p, q, r follow the gyro; a noisier gyro or a
  smaller ``EKF_ANG_ACC_SD`` smooths them for the controllers' rate terms. The gyro bias is a
  random walk.
- *Accelerometer x, y* are the gravity reference with the modelled motion taken out:
  f_x = −g R₃₁ + b_ax + a_x + x_p r² (surge acceleration, and the sideslip coupling −r v with
  v ≈ −x_p r) and f_y = −g R₃₂ + b_ay + r u (centripetal). f_z drives the depth channel.
- *Surge model*: when the autopilot gives the thrusters' surge force X (it knows its motor
  codes), u̇ = (X + X_u u + X_|u|u |u| u)/(m − X_u̇) + a_x, the vehicle's own surge equation,
  and a_x is the Singer residual ȧ_x = −a_x/τ + w of SPEC (6.3) for what the model misses
  (currents, a perturbed vehicle): the speed, and with it the dynamic pressure the ports read,
  follows from the thrust. Without X: u̇ = a_x − u/τ_leak, a_x the whole acceleration, and the
  weak leak (``EKF_SURGE_LEAK``) keeps u from wandering at low speed, where neither the
  accelerometer nor the dynamic pressure pins it. The forward acceleration is not read as
  pitch because the pitch is also measured, free of acceleration, by the two pressure ports.
  For the first 3 s after alignment (levelling at rest, as an INS does) and whenever no
  pressure port is fused the surge states are held at zero, which leaves the plain
  gravity-reference AHRS.
- *Depth*: ḋ, d̈ = (R (f − b_a))_z + g, the vertical channel of an INS. While the accelerometer
  is gated its last good sample drives it, with the variance grown as for 2 m/s² unknown.
- *Pressure* at each port i (SPEC (6.4)–(6.6), in 3-D): p_i = p_atm + ρg (d + R₃·r_i)
  + k_i ½ρu₊², r_i the port's lever arm from the CG, k_i its share of the dynamic pressure.
  With both ports their difference measures pitch; with one, the lever arm and the dynamic
  pressure are still compensated.

Limits, honestly: without a speed sensor, u is only observable through the dynamic pressure
(an ADC count is 305 Pa, ½ρu² at 1 m/s is 499 Pa), the turns (r u) and the integrated surge
acceleration; an accelerometer whose noise lets the depth rate drift by ~1 cm/s in 10 s cannot
tell a slow depth change from a change of ½ρu². In a long steady cruise the depth therefore
carries part of the dynamic pressure (the benchmark removes about half of it).

**Heading update.** SPEC (6.9) drives the east component of R(q) m to zero. Its gradient
vanishes at a 90° heading error and reverses beyond it, so north and south are both equilibria
(hence the original's flip when m_north < −0.1); it ignores declination; and its Jacobian has
roll and pitch components, so a disturbed magnetometer tilts the vehicle. Instead the measured
heading is computed tilt-compensated, ψ_m = decl − atan2(m_nE, m_nN) with m_n = R(q̂) m, and
fused as a yaw-only measurement (H = the NED down axis in body axes, like ArduPilot EKF3's
compass yaw fusion with ``EK3_MAG_CAL`` = 2): the magnetometer cannot move roll or pitch, atan2
is unique over 360° (no 180° ambiguity), and the innovation is wrapped to (−π, π], so a vehicle
heading south or crossing ±180° is not a special case. A filter whose yaw is off by more than its
gate (a wrong start, even 180°) resets the yaw to the magnetometer once the clean samples have
disagreed for ``EKF_YAW_RST_S``.

**Gates** (counted in :class:`Health`): accelerometer ``| ‖f‖ − g | > ε_a`` (SPEC 6.8) and a
χ² innovation gate; magnetometer ``| ‖m‖ − b_earth | > ε_m`` (SPEC 6.10), a dip-angle gate
(disturbances that turn the field without changing its length) and a χ² heading gate; pressure
per port: range, port out of the water, χ². No gate can lock the filter out: after
``EKF_ACC_REJ_S`` of rejections the accelerometer is fused again, after ``EKF_YAW_RST_S`` the
yaw resets, after 1 s of rejected pressure the depth restarts from it. Non-finite or
out-of-range samples are counted as invalid and never reach the state. A covariance that is not
finite or not positive definite is reset, a non-finite state re-initialized (counted, reason
kept).

**Cost.** numpy's overhead per call (2–5 µs here for 13×13) dominates, so: the nominal state is
Python floats and only P is numpy; an update and its correction are one product on [P | δx];
the corrections of a frame are injected once; and each frame makes one update: the
accelerometer every other frame (50 Hz), the magnetometer and the pressure ports every fourth
(25 Hz), each from the mean of its samples since (moved to the frame's time), which keeps their
information and makes every frame cost about the same. (Fusing the accelerometer at 50 Hz with
the same noise measured better, not worse: its noise is mostly unmodelled motion.)
``filterpy.kalman.ExtendedKalmanFilter`` costs about 80 µs for a predict and one 2-row update
at this size, so filterpy serves where it fits: ``Q_discrete_white_noise`` builds the depth
channel's process noise. See ``bench/estimator_cost.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from filterpy.common import Q_discrete_white_noise

from estimator.config import EkfConfig
from estimator.convert import G_DEFAULT, CountsConverter
from rovlink.params import ParamRegistry

__all__ = ["AttitudeDepthEKF", "Estimate", "Health", "SensorStats", "NX", "STATE_NAMES"]

NX = 13
TH, BG, BA, AX, U, D, VD = 0, 3, 6, 9, 10, 11, 12
#: Names of the error-state components, in covariance order.
STATE_NAMES = ("dtheta_x", "dtheta_y", "dtheta_z", "gyro_bias_x", "gyro_bias_y", "gyro_bias_z",
               "acc_bias_x", "acc_bias_y", "acc_bias_z", "surge_acc", "surge_speed", "depth",
               "depth_rate")

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_GYRO_MAX = 35.0  # rad/s, 2000 deg/s: the MPU-6000's widest range
_ACC_MAX_G = 16.0  # g, the MPU-6000's widest range
_MAG_MAX = 1000.0  # µT
_PRESS_MAX = 2.0e6  # Pa
_DT_GAP = 0.25  # s: longer between frames is a gap; the attitude is not integrated over it
_ACC_UNKNOWN = 2.0  # m/s²: vertical acceleration allowed for while the accelerometer is gated
_PRESS_REJ_S = 1.0  # s of every pressure sample gated before the depth restarts from them
_SUBMERGED_M = 0.05  # a port reading less than this much water is treated as out of the water
_PD_CHECK_EVERY = 100  # frames between full positive-definiteness checks (Cholesky)
_SURGE_UNAIDED_S = 2.0  # s without a pressure update before the surge model is held
_LEVELLING_S = 3.0  # s after alignment with the surge model held: the vehicle starts at rest
_SURGE_HELD_SD = 1e-3  # m/s² and m/s: the surge states' spread while held
_SYM_EVERY = 10  # frames between symmetrizations and full finiteness checks of P


def _wrap(a: float) -> float:
    """Angle wrapped to (-π, π]."""
    a = math.fmod(a + _PI, _TWO_PI)
    if a <= 0.0:
        a += _TWO_PI
    return a - _PI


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
        Times the depth restarted from the pressure after every port was gated for 1 s.
    acc_forced : int
        Accelerometer samples fused after ``EKF_ACC_REJ_S`` of continuous gating.
    last_reset_reason : str
    p_atm_pa : float
        The p_atm in use, Pa.
    p_atm_calibrated : bool
        Whether a surface calibration set it.
    level_calibrated : bool
        Whether a level calibration set ``EKF_ACC_BY``.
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
    acc_forced: int = 0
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
        for name in ("gyro", "acc", "mag", "pressure"):
            setattr(h, name, getattr(self, name).copy())
        return h


class Estimate(NamedTuple):
    """The filter's output at one instant, in the same terms as the simulator's truth (ROV_STATE).

    An immutable named tuple (a frozen dataclass costs several µs more per frame to build).

    Attributes
    ----------
    t_s : float
        Board time of the frame, s.
    quat_nb : tuple of 4 float
        Attitude (w, x, y, z), rotates body vectors into NED.
    roll_rad, pitch_rad, yaw_rad : float
        Zyx Euler angles, rad; yaw to true north in (−π, π].
    p_rad_s, q_rad_s, r_rad_s : float
        Body rates (gyro minus estimated bias), rad/s.
    depth_m : float
        Depth of the centre of gravity below the surface, m (NaN before any pressure).
    depth_rate_m_s : float
        Its rate, m/s (positive descending).
    surge_m_s : float
        Forward speed through the water, m/s (as estimated for the dynamic pressure).
    gyro_bias_rad_s, acc_bias_m_s2 : tuple of 3 float
        Estimated sensor biases.
    roll_sd_rad, pitch_sd_rad, yaw_sd_rad, depth_sd_m : float
        1-sigma uncertainties from the covariance.
    """

    t_s: float
    quat_nb: tuple[float, float, float, float]
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    p_rad_s: float
    q_rad_s: float
    r_rad_s: float
    depth_m: float
    depth_rate_m_s: float
    surge_m_s: float
    gyro_bias_rad_s: tuple[float, float, float]
    acc_bias_m_s2: tuple[float, float, float]
    roll_sd_rad: float
    pitch_sd_rad: float
    yaw_sd_rad: float
    depth_sd_m: float


class AttitudeDepthEKF:
    """The estimator: feed it one board frame at a time, read :meth:`estimate` and :attr:`health`.

    Parameters
    ----------
    params : ParamRegistry, optional
        Sensor scales and estimator calibration (default: the registry's defaults). The
        filter re-reads it when ``params.version`` changes; a surface calibration writes
        ``EKF_P_ATM`` into it.
    q0 : sequence of 4 float, optional
        Initial attitude (w, x, y, z), body → NED. Default: aligned from the first valid
        accelerometer and magnetometer samples (tilt from gravity, heading from the
        tilt-compensated field).
    g : float, optional
        Gravity, m/s²; default from the vehicle.
    vehicle : rovlink.vehicle.Vehicle, optional
        For g and the surge equation used when the thrust is given (mass, X_u̇, X_u,
        X_|u|u); default ``rovlink/vehicle.toml``.

    Notes
    -----
    Two entry points per frame, both returning whether the frame was accepted:

    - :meth:`step_counts` — what the autopilot has: ``RAW_IMU`` counts and
      ``ROV_BOARD_ANALOG.pressure`` ADC counts, with the board's ``time_usec`` / 1e6;
    - :meth:`step` — SI samples in the same order (what the offline runner has); any sensor
      may be missing (None or NaN).

    Examples
    --------
    >>> ekf = AttitudeDepthEKF()
    >>> ekf.step(0.00, acc_m_s2=(0, 0, -9.81), gyro_rad_s=(0, 0, 0), mag_uT=(15.45, 1.71, 49.0))
    True
    >>> round(math.degrees(ekf.estimate().yaw_rad))  # that field is true north
    0
    """

    def __init__(self, params: ParamRegistry | None = None, q0=None,
                 g: float | None = None, vehicle=None) -> None:
        self.params = params if params is not None else ParamRegistry()
        vehicle = vehicle if vehicle is not None else _vehicle()
        if g is None:
            g = vehicle.g if vehicle is not None else G_DEFAULT
        self.g = float(g)
        # The surge model u̇ = (X + X_u u + X_|u|u |u| u)/(m − X_u̇) for when the thrust is known.
        if vehicle is not None:
            self._surge_m = float(vehicle.m - vehicle.added_mass[0])
            self._surge_xu = float(vehicle.linear_damping[0])
            self._surge_xuu = float(vehicle.quadratic_damping[0])
        else:
            self._surge_m, self._surge_xu, self._surge_xuu = 1.0, 0.0, 0.0
        self._thrust_x = None  # this frame's surge force, N, or None if unknown
        self._thrust_known = False
        self._a_m = 0.0  # the model's surge acceleration this frame, m/s²
        self._da_m = 0.0  # its derivative by u, 1/s
        self.health = Health()
        self._q0 = None if q0 is None else _unit_quat(q0)
        self._load_config()
        # P and the frame's accumulated correction dx side by side, [P | dx], so that one
        # matrix product updates both (numpy's per-call overhead dominates at this size).
        self._A = np.zeros((NX, NX + 1))
        self._P = self._A[:, :NX]
        self._dx = self._A[:, NX]
        self._P_diag = self._A.reshape(-1)[::NX + 2]  # writable view of P's diagonal
        self._F = np.eye(NX)
        self._Q = np.zeros((NX, NX))
        self._q_dt = -1.0
        self._H2 = np.zeros((2, NX))
        self._h1 = np.zeros(NX)
        self._dx_used = False
        self._S2 = np.zeros((2, 2))  # S⁻¹ of a two-row update
        self._v = (0.0, 0.0, 1.0)
        self._level = None  # [remaining samples, sum x, sum y, count] of a level calibration
        self._reset_state()

    # ---- configuration ---------------------------------------------------------------------

    def _load_config(self) -> None:
        self.cfg = EkfConfig.from_params(self.params, self.g)
        self.convert = CountsConverter.from_params(self.params, self.g)
        self._version = self.params.version
        self._q_dt = -1.0  # rebuild Q and the constant parts of F at the next predict
        c = self.cfg
        self._mag_decl, self._mag_incl = c.mag_decl, c.mag_incl
        self.health.p_atm_pa = c.p_atm

    def _initial_covariance(self) -> np.ndarray:
        c = self.cfg
        sd = ([c.p0_tilt] * 2 + [c.p0_yaw] + [c.p0_gbias] * 3 + [c.p0_abias] * 3
              + [c.surge_sd, c.p0_surge, 10.0, 0.5])
        return np.diag(np.square(sd))

    def _reset_state(self) -> None:
        """Forget everything: the next valid accelerometer sample aligns the filter again."""
        self._aligned = False
        self._q = [1.0, 0.0, 0.0, 0.0]
        self._bg = [0.0, 0.0, 0.0]
        self._ba = [0.0, 0.0, 0.0]
        self._ax = 0.0
        self._u = 0.0
        self._d = math.nan
        self._vd = 0.0
        self._w = [0.0, 0.0, 0.0]  # last bias-corrected rate, rad/s (drives the attitude)
        self._rate = [0.0, 0.0, 0.0]  # the rate states p, q, r, rad/s (the output)
        self._rate_var = [self.cfg.gyr_nse ** 2] * 3  # their variances, (rad/s)²
        self._gyro_fresh = False
        self._gyro_last = None  # last valid raw gyro sample
        self._f_last = None  # last valid accelerometer sample (for the depth channel)
        self._t = math.nan
        self._P[:] = self._initial_covariance()
        self._frames_since_pd = 0
        self._acc_gated_since = math.nan
        self._acc_forcing = False
        self._mag_gated_since = math.nan
        self._mag_gated_frame = 0
        self._mag_gated_n = 0
        self._calib = None  # [remaining frames, sum, count] of a surface calibration
        self._press_fused_t = -math.inf  # when a pressure port was last fused
        self._press_gated_since = math.nan
        self._t_aligned = -math.inf
        self._surge_aided = True
        self._acc_pend: list = []  # (t, sample) waiting for the next accelerometer update
        self._mag_pend: list = []  # ... magnetometer update
        self._press_pend: list = []
        self._depth_known = False
        self.health.aligned = False
        if self.cfg.patm_n > 0 and not self.health.p_atm_calibrated:
            self.calibrate_surface(self.cfg.patm_n)

    # ---- public API --------------------------------------------------------------------------

    def calibrate_surface(self, n_frames: int = 100, cg_depth_m: float = 0.0) -> None:
        """Calibrate p_atm from the next ``n_frames`` pressure samples (vehicle at the surface).

        SPEC §6: "p_atm calibrated at the surface before use". Each port's reading, less the
        water over it (``cg_depth_m`` plus its lever arm below the CG at the current
        attitude), is averaged; the mean becomes p_atm and is written to ``EKF_P_ATM``.
        Depth updates wait until it is done.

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
        there — its bias, or the board mounted a little crooked — is added to ``EKF_ACC_BY``,
        and roll restarts from level. Pitch is left alone: the two pressure ports measure it
        without the accelerometer, so the filter learns the x bias in the water, and a vehicle
        trimmed a little nose-down would be taught a wrong x bias by "level".

        Samples that are not at rest (| ‖f‖ − g | > ε_a) are skipped.

        Parameters
        ----------
        n_samples : int
            Samples to average (at 100 Hz, 200 samples = 2 s).
        """
        if n_samples <= 0:
            raise ValueError("calibrate_level: n_samples must be positive")
        self._level = [int(n_samples), 0.0, 0.0, 0]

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
        p = self.params
        try:
            p.set("EKF_ACC_BY", p["EKF_ACC_BY"] + lv[2] / lv[3] / p["EKF_ACC_SY"])
        except ValueError as e:  # ParamError: beyond the range; the old values stay
            self.health.last_reset_reason = f"level calibration refused: {e}"
            return
        self.health.level_calibrated = True
        self._load_config()
        # Upright now, by definition: restart roll and the y bias from there (the old estimates
        # held the bias as a roll angle); pitch, heading and the other biases stay.
        qw, qx, qy, qz = self._q
        self._q = list(_quat_from_euler(
            0.0, math.asin(max(-1.0, min(1.0, 2 * (qw * qy - qx * qz)))),
            math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))))
        self._ba[1] = 0.0
        P, P0 = self._P, self._initial_covariance()
        for i in (0, 7):
            P[i, :] = 0.0
            P[:, i] = 0.0
            P[i, i] = P0[i, i]
        return

    def step_counts(self, t_s: float, acc_counts, gyro_counts, mag_counts,
                    pressure_counts=None, surge_force_N: float | None = None,
                    motor_effort=None) -> bool:
        """One board frame in raw counts.

        Parameters
        ----------
        t_s : float
            Board time, s (``RAW_IMU.time_usec`` / 1e6).
        acc_counts, gyro_counts, mag_counts : sequence of 3 int
            ``RAW_IMU`` xacc..zacc, xgyro..zgyro, xmag..zmag.
        pressure_counts : sequence of 2 int, optional
            ``ROV_BOARD_ANALOG.pressure`` (ADC counts of the aft and bow ports).
        surge_force_N : float, optional
            The thrusters' surge force, N (see :meth:`step`).
        motor_effort : sequence of float, optional
            Each motor's effort (:attr:`rovlink.model.Motors.effort`), for the compass's
            motor-interference compensation (``EKF_MOTn_*``).

        Returns
        -------
        bool
            False if the frame was refused (bad timestamp).
        """
        if self.params.version != self._version:
            self._load_config()
        cv = self.convert
        press = None
        if pressure_counts is not None:
            press = cv.pressure(pressure_counts)
            for p in press:
                if p != p:  # a channel at an ADC rail: an open wire or a saturated sensor
                    self.health.pressure.invalid += 1
        return self.step(t_s, cv.acc(acc_counts), cv.gyro(gyro_counts),
                         cv.mag(mag_counts, motor_effort), press, surge_force_N)

    def step(self, t_s: float, acc_m_s2=None, gyro_rad_s=None, mag_uT=None,
             pressure_pa=None, surge_force_N: float | None = None) -> bool:
        """One frame of SI samples: predict to ``t_s``, then fuse what is valid.

        Parameters
        ----------
        t_s : float
            Time of the samples, s; must increase from frame to frame.
        acc_m_s2 : sequence of 3 float, optional
            Specific force, body frame, m/s² (level at rest: (0, 0, −g)).
        gyro_rad_s : sequence of 3 float, optional
            Body rates, rad/s.
        mag_uT : sequence of 3 float, optional
            Magnetic field, body frame, µT, hard and soft iron removed.
        pressure_pa : float or sequence of float, optional
            Absolute pressure, Pa: per port (aft, bow), or one value for the first port
            enabled in ``EKF_PRESS_USE``. NaN marks a missing port.
        surge_force_N : float, optional
            The surge force the thrusters give now, N (the autopilot knows it from its motor
            codes: :class:`rovlink.model.Motors`). With it the surge speed follows the
            vehicle's own surge equation instead of a random walk with a leak, which pins the
            dynamic pressure ½ρu² the ports read.

        Returns
        -------
        bool
            False if the frame was refused (non-finite or non-increasing time).
        """
        h = self.health
        if self.params.version != self._version:
            self._load_config()
        if not math.isfinite(t_s) or (self._t == self._t and t_s <= self._t):
            h.bad_time += 1
            return False
        gyro = _valid3(gyro_rad_s, _GYRO_MAX)
        if gyro is None and gyro_rad_s is not None:
            h.gyro.invalid += 1
        acc = _valid3(acc_m_s2, _ACC_MAX_G * self.g)
        if acc is None and acc_m_s2 is not None:
            h.acc.invalid += 1
        mag = _valid3(mag_uT, _MAG_MAX)
        if mag is None and mag_uT is not None:
            h.mag.invalid += 1
        press = self._valid_pressure(pressure_pa)
        self._thrust_x = (surge_force_N if surge_force_N is not None
                          and math.isfinite(surge_force_N) else None)
        if (self._thrust_x is not None) != self._thrust_known:
            self._thrust_known = not self._thrust_known
            self._q_dt = -1.0  # the Singer noise differs: rebuild Q
        h.frames += 1
        if self._aligned and not math.isfinite(self._q[0] + self._u + self._vd + self._ax
                                                + self._bg[0] + self._ba[0]):
            self._state_sanity("state not finite")  # keep it out of this frame's algebra

        if not self._aligned:
            if acc is None:
                self._t = t_s
                return True
            self._t = t_s
            self._align(acc, mag, gyro)
            if press is not None:
                qw, qx, qy, qz = self._q
                self._v = (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx),
                           1 - 2 * (qx * qx + qy * qy))
                self._fuse_pressure(press, [1, 1])
            return True

        dt = t_s - self._t
        self._t = t_s
        self._gyro_fresh = gyro is not None
        if gyro is not None:
            self._gyro_last = gyro
            h.gyro.fused += 1
        if dt > _DT_GAP:
            h.time_gaps += 1
        acc_gated = False
        if acc is not None:
            if abs(math.sqrt(acc[0] ** 2 + acc[1] ** 2 + acc[2] ** 2) - self.g) > self.cfg.eps_a:
                h.acc.reject("norm")
                acc = None
                acc_gated = True
            elif self._level is not None:
                self._level_sample(acc)
        if mag is not None:
            mx, my, mz = mag
            if abs(math.sqrt(mx * mx + my * my + mz * mz) - self.cfg.mag_b) > self.cfg.eps_m:
                h.mag.reject("norm")
            else:
                self._mag_pend.append((t_s, mag))
        if press is not None:
            self._press_pend.append((t_s, press))
        self._predict(dt, acc, acc_gated)
        qw, qx, qy, qz = self._q
        # NED down in body axes (R₃ of R_nb), shared by the updates of this frame.
        self._v = (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy))
        if acc is not None:
            self._acc_pend.append((t_s, acc))
        # One update per frame, each sensor from the mean of its samples since its last update
        # (moved to this frame's time), so no information is dropped and every frame costs
        # about the same: the accelerometer every other frame (50 Hz), the magnetometer and
        # the pressure ports every fourth (25 Hz), in between.
        phase = h.frames & 3
        if phase == 0 or phase == 2:
            if self._acc_pend:
                self._fuse_acc(*self._take_vector(self._acc_pend))
        elif phase == 1:
            if self._mag_pend:
                self._fuse_mag(*self._take_vector(self._mag_pend))
        elif self._press_pend:
            self._fuse_pressure(*self._take_pressure())
        self._inject()
        self._check_covariance()
        return True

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

    def estimate(self) -> Estimate:
        """The current estimate (see :class:`Estimate`)."""
        qw, qx, qy, qz = self._q
        roll = math.atan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (qw * qy - qx * qz))))
        yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        # The yaw variance vᵀ P_θθ v about NED down, on floats (cheaper than numpy at 3×3).
        (p00, p01, p02), (_, p11, p12), (_, _, p22) = self._P[0:3, 0:3].tolist()
        v0, v1, v2 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
        yaw_var = (v0 * v0 * p00 + v1 * v1 * p11 + v2 * v2 * p22
                   + 2.0 * (v0 * v1 * p01 + v0 * v2 * p02 + v1 * v2 * p12))
        w, sqrt = self._rate, math.sqrt
        return Estimate(
            self._t, (qw, qx, qy, qz), roll, pitch, yaw, w[0], w[1], w[2],
            self._d if self._depth_known else math.nan, self._vd, self._u, tuple(self._bg),
            tuple(self._ba), sqrt(p00 if p00 > 0.0 else 0.0), sqrt(p11 if p11 > 0.0 else 0.0),
            sqrt(yaw_var if yaw_var > 0.0 else 0.0),
            sqrt(max(self._P_diag[D], 0.0)))

    @property
    def quat_nb(self) -> tuple[float, float, float, float]:
        """Attitude (w, x, y, z), body → NED (cheaper than :meth:`estimate`)."""
        return tuple(self._q)  # type: ignore[return-value]

    @property
    def depth_m(self) -> float:
        """CG depth, m (NaN before the first pressure sample)."""
        return self._d if self._depth_known else math.nan

    @property
    def covariance(self) -> np.ndarray:
        """A copy of the 13×13 error-state covariance, in :data:`STATE_NAMES` order."""
        return self._P.copy()

    def health_snapshot(self) -> Health:
        """An independent copy of :attr:`health`."""
        return self.health.copy()

    def reset_covariance(self, reason: str) -> None:
        """Reset P to its initial value (the state is kept), and count it."""
        self._P[:] = self._initial_covariance()
        self.health.covariance_resets += 1
        self.health.last_reset_reason = reason

    # ---- initialization ----------------------------------------------------------------------

    def _align(self, acc, mag, gyro) -> None:
        fx, fy, fz = acc
        if self._q0 is not None:
            self._q = list(self._q0)
        else:
            roll = math.atan2(-fy, -fz)
            pitch = math.atan2(fx, math.hypot(fy, fz))
            q = _quat_from_euler(roll, pitch, 0.0)
            yaw = 0.0
            if mag is not None:
                R = _rotation(q)
                mn = R[0][0] * mag[0] + R[0][1] * mag[1] + R[0][2] * mag[2]
                me = R[1][0] * mag[0] + R[1][1] * mag[1] + R[1][2] * mag[2]
                yaw = _wrap(self._mag_decl - math.atan2(me, mn))
            else:
                # No heading yet: the first clean magnetometer sample will set it.
                self._P[2, 2] = _PI * _PI
            self._q = list(_quat_from_euler(roll, pitch, yaw))
        if gyro is not None:
            self._gyro_last = gyro
            self._w = list(gyro)
            self._rate = list(gyro)
        self._f_last = acc
        self._aligned = True
        self._t_aligned = self._t if self._t == self._t else -math.inf
        self.health.aligned = True

    # ---- prediction --------------------------------------------------------------------------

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

    def _set_surge_aided(self, aided: bool) -> None:
        """Switch the surge model (Singer a_x and u) on or off.

        It is off for the first ``_LEVELLING_S`` after alignment, while the gyro biases settle
        with the accelerometer as a plain gravity reference (the vehicle starts at rest, as an
        INS levels at rest), and whenever the pressure ports are missing:

        only they separate a surge acceleration from a pitch angle (their difference measures
        pitch); without them a_x would soak up pitch error and u would drift into the
        centripetal term. So with no pressure fused for ``_SURGE_UNAIDED_S`` the filter holds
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
            P[AX, AX] = _SURGE_HELD_SD ** 2
            P[U, U] = _SURGE_HELD_SD ** 2

    def _predict(self, dt: float, acc, acc_gated: bool = False) -> None:
        """Propagate the nominal state and P over ``dt``.

        Without an accelerometer sample (missing, or gated as a spike) the depth channel
        coasts on the last good one, with its variance grown by ``_ACC_UNKNOWN``.
        """
        aided = (self._t - self._press_fused_t < _SURGE_UNAIDED_S
                 and self._t - self._t_aligned >= _LEVELLING_S)
        if aided != self._surge_aided:
            self._set_surge_aided(aided)
        if abs(dt - self._q_dt) > 1e-9:
            self._build_q(dt)
        qw, qx, qy, qz = self._q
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
        r20 = 2 * (qx * qz - qw * qy)
        r21 = 2 * (qy * qz + qw * qx)
        r22 = 1 - 2 * (qx * qx + qy * qy)
        if acc is not None:
            self._f_last = acc
        f = self._f_last
        ba = self._ba
        fx, fy, fz = f[0] - ba[0], f[1] - ba[1], f[2] - ba[2]
        a_down = r20 * fx + r21 * fy + r22 * fz + self.g
        # Attitude: q ⊗ Exp(ω dt), exact for a constant rate over the step.
        if dt <= _DT_GAP and gyro is not None:
            wn = math.sqrt(wx * wx + wy * wy + wz * wz)
            half = 0.5 * wn * dt
            if half > 1e-9:
                c, s = math.cos(half), math.sin(half) / wn
            else:
                c, s = 1.0, 0.5 * dt
            ex, ey, ez = wx * s, wy * s, wz * s
            qw, qx, qy, qz = (qw * c - qx * ex - qy * ey - qz * ez,
                              qw * ex + qx * c + qy * ez - qz * ey,
                              qw * ey - qx * ez + qy * c + qz * ex,
                              qw * ez + qx * ey - qy * ex + qz * c)
            n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            self._q = [qw * n, qx * n, qy * n, qz * n]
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
        wdt = (wx * dt, wy * dt, wz * dt)
        # dδθ/dt = −ω×δθ − δb_g
        F[0, 1], F[0, 2] = wdt[2], -wdt[1]
        F[1, 0], F[1, 2] = -wdt[2], wdt[0]
        F[2, 0], F[2, 1] = wdt[1], -wdt[0]
        # d(depth rate)/dt = R₃ (f − b_a) + g: its sensitivity to δθ and to b_a.
        F[VD, 0:3] = (-(r21 * fz - r22 * fy) * dt, -(r22 * fx - r20 * fz) * dt,
                      -(r20 * fy - r21 * fx) * dt)
        F[VD, 6:9] = (-r20 * dt, -r21 * dt, -r22 * dt)
        P = self._P
        np.matmul(F @ P, F.T, out=P)
        self._P_diag += self._Q_diag
        P[D, VD] += self._Q_dv
        P[VD, D] += self._Q_dv
        if acc is None and (acc_gated or self._f_last is not None):
            # The vertical acceleration of this step is unknown (a spike, a hard manoeuvre).
            qv = (_ACC_UNKNOWN * dt) ** 2
            P[VD, VD] += qv
            P[D, VD] += 0.5 * dt * qv
            P[VD, D] += 0.5 * dt * qv
            P[D, D] += 0.25 * dt * dt * qv
        if gyro is None or dt > _DT_GAP:
            # No rate over this step (missing gyro or a gap): the attitude is unknown by
            # up to a large rate times dt.
            P[0, 0] += (1.0 * dt) ** 2
            P[1, 1] += (1.0 * dt) ** 2
            P[2, 2] += (1.0 * dt) ** 2

    # ---- measurement updates -----------------------------------------------------------------
    #
    # All updates of a frame are linearized about the nominal state predicted for it; their
    # corrections accumulate in self._dx (each later innovation subtracts H·dx, the standard
    # sequential form) and are injected into the nominal state once, in _inject(). That is
    # one quaternion correction per frame instead of one per measurement.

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
        self._A -= HA[:, :NX].T @ (Si @ HA)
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
        self._A -= np.multiply.outer(hA[:NX] / S, hA)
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
        ex, ey, ez = dx[0], dx[1], dx[2]
        qw, qx, qy, qz = self._q
        a2 = ex * ex + ey * ey + ez * ez
        if a2 < 1e-6:
            c, s = 1.0, 0.5
        else:  # exact Exp for the large correction of a first heading
            a = math.sqrt(a2)
            c, s = math.cos(0.5 * a), math.sin(0.5 * a) / a
        ex, ey, ez = ex * s, ey * s, ez * s
        qw, qx, qy, qz = (qw * c - qx * ex - qy * ey - qz * ez,
                          qw * ex + qx * c + qy * ez - qz * ey,
                          qw * ey - qx * ez + qy * c + qz * ex,
                          qw * ez + qx * ey - qy * ex + qz * c)
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        self._q = [qw * n, qx * n, qy * n, qz * n]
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

    def _down_in_body(self) -> np.ndarray:
        qw, qx, qy, qz = self._q
        return np.array([2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx),
                         1 - 2 * (qx * qx + qy * qy)])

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
        yy = fy - (-g * v1 + ba[1] + r * u)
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
        rx = (c.accy_nse if self._t - self._t_aligned < _LEVELLING_S else c.accx_nse) ** 2
        # Not divided by n: what these noises stand for is mostly unmodelled motion, which
        # averaging two samples does not reduce (dividing measured worse in the benchmark).
        ry = c.accy_nse ** 2
        rx += turn * turn
        gate = math.inf if self._acc_forcing else c.chi_acc
        nis = self._pair_update(H, yx, yy, rx, ry, gate)
        if nis < 0.0:
            t0 = self._acc_gated_since
            if t0 != t0:
                t0 = self._acc_gated_since = self._t
            if self._t - t0 < c.acc_rej_s:
                st.rejected["innovation"] = st.rejected.get("innovation", 0) + n
                return
            # Gated for EKF_ACC_REJ_S on end: the filter, not the sensor, has drifted. Fuse
            # again, ungated, until the innovations are back inside the gate.
            self._acc_forcing = True
            nis = self._pair_update(H, yx, yy, rx, ry, math.inf)
        if self._acc_forcing:
            self.health.acc_forced += n
            if nis <= c.chi_acc:
                self._acc_forcing = False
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
        R = _rotation(self._q)
        mn = R[0][0] * mx + R[0][1] * my + R[0][2] * mz
        me = R[1][0] * mx + R[1][1] * my + R[1][2] * mz
        md = R[2][0] * mx + R[2][1] * my + R[2][2] * mz
        dip = math.asin(max(-1.0, min(1.0, md / nm)))
        if abs(dip - self._mag_incl) > c.eps_dip:
            st.rejected["dip"] = st.rejected.get("dip", 0) + n
            return
        y = _wrap(self._mag_decl - math.atan2(me, mn))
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
            return
        self._mag_gated_since = math.nan
        st.fused += n
        st.nis_sum += nis * n
        st.innov_sq_sum += y * y * n
        st.last_nis = nis

    def _reset_yaw(self, dpsi: float) -> None:
        """Rotate the attitude by ``dpsi`` about NED down and restart the yaw covariance."""
        c, s = math.cos(0.5 * dpsi), math.sin(0.5 * dpsi)
        qw, qx, qy, qz = self._q
        self._q = [c * qw - s * qz, c * qx - s * qy, c * qy + s * qx, c * qz + s * qw]
        v = self._down_in_body()
        T = np.eye(NX)
        T[0:3, 0:3] -= np.outer(v, v)  # removes the yaw component of δθ
        P = self._P
        np.matmul(T @ P, T.T, out=P)
        P[0:3, 0:3] += np.outer(v, v) * (self.cfg.mag_nse ** 2 * 4.0)
        self._mag_gated_since = math.nan
        self.health.yaw_resets += 1

    def _valid_pressure(self, pressure_pa):
        """Pressures per port as a 2-list with NaN where missing or invalid (None if none)."""
        if pressure_pa is None:
            return None
        used = self.cfg.port_used
        if type(pressure_pa) is tuple and len(pressure_pa) == 2:  # the usual frame
            p0, p1 = pressure_pa
            if (0.0 < p0 <= _PRESS_MAX and 0.0 < p1 <= _PRESS_MAX and used[0]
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
            if not 0.0 < p <= _PRESS_MAX:  # also catches ±inf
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
        cal = self._calib
        if cal is not None:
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
        for i, p in enumerate(press):
            if p != p:
                continue
            x, y, z = c.port_xyz[i]
            lever = v0 * x + v1 * y + v2 * z
            if (p - p_atm) / rho_g < _SUBMERGED_M or self._d + lever < _SUBMERGED_M:
                # At or above the surface a port just reads p_atm.
                st.rejected["out_of_water"] = st.rejected.get("out_of_water", 0) + counts[i]
                continue
            k = c.port_kdyn[i]
            ns.append(counts[i])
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
        for (yv, dth, hu), n in zip(rows, ns, strict=True):
            h[:] = 0.0
            h[0:3] = dth
            h[U] = hu
            h[D] = rho_g
            nis = self._scalar_update(h, yv, Rp / n, c.chi_press)
            if nis < 0.0:
                st.rejected["innovation"] = st.rejected.get("innovation", 0) + n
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
        # lasts _PRESS_REJ_S the pressure is believed: the depth restarts from it.
        if self._press_gated_since != self._press_gated_since:
            self._press_gated_since = self._t
        elif self._t - self._press_gated_since >= _PRESS_REJ_S:
            self._inject()
            offset = sum(r[0] for r in rows) / len(rows) / rho_g
            self._start_depth(self._d + offset, c.press_nse / rho_g)
            self.health.depth_resets += 1

    def _start_depth(self, depth_m: float, sd_m: float) -> None:
        """(Re)start the depth from one pressure reading, uncorrelated with the rest."""
        self._d = depth_m
        self._depth_known = True
        P = self._P
        P[D, :] = 0.0
        P[:, D] = 0.0
        P[D, D] = sd_m * sd_m
        self._press_gated_since = math.nan

    def _finish_calibration(self) -> None:
        _, total, n, _ = self._calib
        self._calib = None
        if n == 0:
            return
        p_atm = total / n
        try:
            self.params.set("EKF_P_ATM", p_atm)
        except ValueError as e:  # ParamError: out of range; the old value stays
            self.health.last_reset_reason = f"surface calibration refused: {e}"
            return
        self._load_config()
        self.health.p_atm_calibrated = True
        self._depth_known = False  # the next sample starts the depth afresh

    # ---- numerical health --------------------------------------------------------------------

    def _check_covariance(self) -> None:
        """Cheap checks every frame, thorough ones every few; reset on failure."""
        P = self._P
        n = self._frames_since_pd = self._frames_since_pd + 1
        if not math.isfinite(self._q[0] + self._u + self._vd + self._ax):
            self._state_sanity("state not finite")
            return
        if n % _SYM_EVERY == 0:
            # The subtractive update lets rounding make P slowly asymmetric.
            P += P.T
            P *= 0.5
            if not (math.isfinite(float(P.sum())) and float(P.diagonal().min()) > 0.0):
                self._state_sanity("covariance not finite or a variance not positive")
                return
        if n >= _PD_CHECK_EVERY:
            self._frames_since_pd = 0
            try:
                np.linalg.cholesky(P)
            except np.linalg.LinAlgError:
                self._state_sanity("covariance lost positive definiteness")

    def _state_sanity(self, reason: str) -> None:
        state = (*self._q, *self._bg, *self._ba, self._ax, self._u, self._vd)
        if all(math.isfinite(x) for x in state) and (not self._depth_known
                                                     or math.isfinite(self._d)):
            self.reset_covariance(reason)
            return
        self.health.state_resets += 1
        self.health.covariance_resets += 1
        self.health.last_reset_reason = reason + "; state re-initialized"
        self._reset_state()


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


def _unit_quat(q) -> tuple[float, float, float, float]:
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(n) or n == 0.0:
        raise ValueError(f"q0 {q!r} is not a usable quaternion")
    return (w / n, x / n, y / n, z / n)


def _quat_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, ...]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def _rotation(q) -> tuple[tuple[float, float, float], ...]:
    """R_nb of a unit quaternion, as rows."""
    qw, qx, qy, qz = q
    return ((1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
            (2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)),
            (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)))


def _vehicle():
    """The packaged vehicle description, or None if it cannot be read."""
    try:
        from rovlink.vehicle import Vehicle

        return Vehicle.load()
    except Exception:  # a missing or broken vehicle file must not stop the estimator
        return None
