"""Attitude, rates, gyro bias, surge speed and depth from the raw board sensors: one EKF.

docs/vehicle.md, "9. Estimator", states the filter with its numbers, and its section 13 lists
where the filter departs from the original design; the reasons are given below.

Formulation (and why)
---------------------
**Multiplicative (error-state) EKF on the quaternion.** The nominal attitude is a unit quaternion
q (Hamilton, (w, x, y, z), body → NED) propagated with the bias-corrected gyro; the filter's
state is the 3-vector error δθ in the body frame, q_true = q ⊗ Exp(δθ), moved into q after each
frame's updates. Compared with a 4-state quaternion EKF (the ``ahrs`` package's, or the
original design's "normalize after the update") the attitude covariance is 3×3 for 3 degrees of
freedom — no singular direction along the quaternion's norm, no renormalization that the
covariance does not know about — and it is linearized about a small angle.

**Error state** (13): δθ (3, rad), gyro bias b_g (3, rad/s), accelerometer bias b_a (3, m/s²),
surge acceleration a_x (m/s², the original design's Singer model), surge speed through the water
u (m/s), CG depth d (m, NED down) and depth rate ḋ (m/s). One filter, because the pieces need
each other: the pressure ports measure pitch (their difference) and u (the dynamic pressure);
u and a_x are what the accelerometer must not read as tilt.

- *Gyro.* The original design reads the gyro as a measurement of a rate state. We tried that first:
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
  v ≈ −x_p r) and f_y = −g R₃₂ + b_ay + v̇ + r u (centripetal), v̇ from the sway model
  (m − Y_v̇) v̇ = Y + Y_v v + Y_|v|v |v| v, driven by the laterals' sway force Y when the
  autopilot gives it and by pushes; its misses widen the y noise (``SWAY_THRUST_UNKNOWN``).
  f_z drives the depth channel.
- *Surge model*: when the autopilot gives the thrusters' surge force X (it knows its motor
  codes), u̇ = (X + X_u u + X_|u|u |u| u)/(m − X_u̇) + a_x, the vehicle's own surge equation,
  and a_x is the original design's Singer residual ȧ_x = −a_x/τ + w for what the model misses
  (currents, a perturbed vehicle): the speed, and with it the dynamic pressure the ports read,
  follows from the thrust. Without X: u̇ = a_x − u/τ_leak, a_x the whole acceleration, and the
  weak leak (``EKF_SURGE_LEAK``) keeps u from wandering at low speed, where neither the
  accelerometer nor the dynamic pressure pins it. The forward acceleration is not read as
  pitch because the pitch is also measured, free of acceleration, by the two pressure ports.
  For the first 3 s after alignment (levelling at rest, as an INS does) and whenever no
  pressure port is fused the surge states are held at zero, which leaves the plain
  gravity-reference AHRS.
- *Depth*: ḋ, d̈ = (R (f − b_a))_z + g, the vertical channel of an INS. While the accelerometer
  is gated its last good sample drives it for ``ACC_QUIET_S``, then no vertical acceleration
  at all, with the variance grown as for 2 m/s² unknown.
- *Pressure* at each port i (the original design's equation, in 3-D): p_i = p_atm + ρg (d + R₃·r_i)
  + k_i ½ρu₊², r_i the port's lever arm from the CG, k_i its share of the dynamic pressure.
  With both ports their difference measures pitch; with one, the lever arm and the dynamic
  pressure are still compensated.

Limits, honestly: without a speed sensor, u is only observable through the dynamic pressure
(an ADC count is 305 Pa, ½ρu² at 1 m/s is 499 Pa), the turns (r u) and the integrated surge
acceleration; an accelerometer whose noise lets the depth rate drift by ~1 cm/s in 10 s cannot
tell a slow depth change from a change of ½ρu². In a long steady cruise the depth therefore
carries part of the dynamic pressure (the benchmark removes about half of it).

**Heading update.** The original design drives the east component of R(q) m to zero. Its gradient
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

**Gates** (counted in :class:`Health`; docs/vehicle.md, "Gates"). The accelerometer passes a
detector first (:meth:`AttitudeDepthEKF._acc_disturbance`). ``| ‖f‖ − g | > ε_a`` reached smoothly,
with a vertical acceleration the vehicle can have, is the vehicle accelerating: no gravity
reference, but it drives the depth channel (bobbing at the float line is this; starving the
depth channel of it made the surfacing loop bob for good). A clipped axis (the MPU-6000's ±4 g),
a jump off the norm, more vertical acceleration than the vehicle can have (``VERT_ACC_MAX``),
or vibration (the mean square of the sample-to-sample jumps) mark it disturbed, and every
sample within ``ACC_QUIET_S`` of a disturbed one is gated too: spikes of a few m/s² on every
axis keep ‖f‖ near g in one sample of several, and each such sample used to drive the depth
channel's INS away. While it lasts the gyro carries the attitude and the pressure the depth.
A disturbance that is a push (horizontal, beyond the models, keeping its direction: a bump
or a tether snatch, see :meth:`AttitudeDepthEKF._push_sample`) is real motion: its integral
goes into the surge speed and a sway speed, whose drag the accelerometer's y then reads.
Then a χ² innovation gate. Magnetometer: ``| ‖m‖ − b_earth | > ε_m``, a dip-angle
gate (disturbances that turn the field without changing its length) and a χ² heading gate;
pressure per port: range, port out of the water, χ².

**Lock-outs.** No gate can lock the filter out: clean measurements of one kind gated for
``LOCKOUT_S`` (0.5 s; ``EKF_ACC_REJ_S`` and ``EKF_YAW_RST_S``, at most 0.5 s) mean the state is
wrong, not the sensor, and the states they measure restart from them: roll and pitch from the
accelerometer, the yaw from the compass, the depth and its rate from the pressure ports. Each
reset is said (:attr:`Health.notices`) and the estimate is not trusted for
``TRUST_REGAIN_S`` after it (:attr:`Health.trusted`, with the reason; the autopilot's
estimator failsafe acts on it), nor while no pressure has come for ``LOCKOUT_S`` or the depth's
spread exceeds ``DEPTH_SD_MAX``. Non-finite or out-of-range samples are counted as invalid and
never reach the state. A covariance that is not finite or not positive definite is reset, a
non-finite state re-initialized (counted, reason kept).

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

The class is assembled from its concerns, each in its module (mixins: their methods are the
class's own, so the split adds no call): :mod:`estimator.prediction` (the process model),
:mod:`estimator.updates` (the measurement updates), :mod:`estimator.disturbances` (the
accelerometer's detector, pushes, a disturbed compass, a frozen port),
:mod:`estimator.alignment` (alignment, level and surface calibration), :mod:`estimator.health`
(the health counters, the numerical checks, the notices and the trust); here the state, its
configuration, the frame's sequence and the estimate read out of it.
"""

from __future__ import annotations

import math

import numpy as np

import rovcore.vehicle
from estimator.alignment import CalibrationMixin
from estimator.config import EkfConfig
from estimator.convert import CountsConverter
from estimator.disturbances import DisturbanceMixin
from estimator.health import Health, HealthMixin
from estimator.layout import (
    ACC_MAX_G,
    ACC_RAIL_COUNTS,
    DT_GAP,
    GYRO_MAX,
    MAG_MAX,
    NX,
    STATE_NAMES,
    VD,
    D,
)
from estimator.prediction import PredictionMixin
from estimator.updates import UpdatesMixin, _valid3
from rovcore.kinematics import down_in_body
from rovcore.params import ParamRegistry
from rovcore.state import Estimate
from rovcore.vehicle import Vehicle, VehicleFileError

__all__ = ["AttitudeDepthEKF", "NX", "STATE_NAMES"]

_NAN = math.nan


class AttitudeDepthEKF(PredictionMixin, UpdatesMixin, DisturbanceMixin, CalibrationMixin,
                       HealthMixin):
    """The estimator: feed it one board frame at a time, read :meth:`estimate` and :attr:`health`.

    Parameters
    ----------
    params : ParamRegistry, optional
        Sensor scales and estimator calibration (default: the registry's defaults). The
        filter re-reads it when ``params.version`` changes and never writes into it: a
        calibration's result goes to the owner (:meth:`take_calibration`).
    q0 : sequence of 4 float, optional
        Initial attitude (w, x, y, z), body → NED. Default: aligned from the first valid
        accelerometer and magnetometer samples (tilt from gravity, heading from the
        tilt-compensated field).
    g : float, optional
        Gravity, m/s²; default from the vehicle.
    vehicle : rovcore.vehicle.Vehicle, optional
        For g and the surge equation used when the thrust is given (mass, X_u̇, X_u,
        X_|u|u); default: :meth:`rovcore.vehicle.Vehicle.load` of ``rovcore/vehicle.toml``.

    Raises
    ------
    rovcore.vehicle.VehicleFileError
        Without ``vehicle``, if the packaged vehicle file cannot be loaded (a filter on
        made-up placeholders of mass and drag would be worse than none).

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
        vehicle = vehicle if vehicle is not None else _load_vehicle()
        self.g = float(vehicle.g if g is None else g)
        # The surge model u̇ = (X + X_u u + X_|u|u |u| u)/(m − X_u̇) for when the thrust is known.
        self._surge_m = float(vehicle.m - vehicle.added_mass[0])
        self._surge_xu = float(vehicle.linear_damping[0])
        self._surge_xuu = float(vehicle.quadratic_damping[0])
        # The sway equation v̇ = (Y + Y_v v + Y_|v|v |v| v)/(m − Y_v̇): the sway speed of a
        # strafe or a push.
        self._sway_m = float(vehicle.m - vehicle.added_mass[1])
        self._sway_yv = float(vehicle.linear_damping[1])
        self._sway_yvv = float(vehicle.quadratic_damping[1])
        self._thrust_x = None  # this frame's surge force, N, or None if unknown
        self._thrust_y = 0.0  # this frame's sway force, N (0 if unknown)
        self._lateral_thrust = 0.0  # the magnitudes it is the sum of, summed, N
        self.pressure_pa = None  #: the last step_counts' port pressures, Pa (None: no reading)
        self.acc_m_s2 = None  #: the last frame's accelerometer sample, m/s² (None: not valid)
        self._thrust_known = False
        self._a_m = 0.0  # the model's surge acceleration this frame, m/s²
        self._da_m = 0.0  # its derivative by u, 1/s
        self.health = Health()
        self._q0 = None if q0 is None else _unit_quat(q0)
        self._overrides: dict[str, float] = {}  # calibrated values in use, on top of params
        self._results: list = []  # CalibrationResults not yet taken by the owner
        self._load_config()
        # P and the frame's accumulated correction dx side by side, [P | dx], so that one
        # matrix product updates both (numpy's per-call overhead dominates at this size).
        self._A = np.zeros((NX, NX + 1))
        self._P = self._A[:, :NX]
        self._dx = self._A[:, NX]
        self._P_diag = self._A.reshape(-1)[::NX + 2]  # writable view of P's diagonal
        self._F = np.eye(NX)
        self._FP = np.empty((NX, NX))  # F P of the prediction, kept (no allocation per frame)
        # The entries of F that change every frame, as flat indices into F: one numpy
        # assignment per frame instead of eight (numpy's per-call cost dominates at this size).
        self._F_flat = self._F.reshape(-1)
        self._F_idx = np.array([r * NX + c for r, c in (
            (0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1),  # −[ω dt]×
            (VD, 0), (VD, 1), (VD, 2), (VD, 6), (VD, 7), (VD, 8))])  # d(depth rate)/d(δθ, b_a)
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
        """Snapshot the registry (with the calibration overrides on top) in SI units."""
        p = self._params_in_use()
        self.cfg = EkfConfig.from_params(p, self.g)
        self.convert = CountsConverter.from_params(p, self.g)
        self._version = self.params.version
        self._q_dt = -1.0  # rebuild Q and the constant parts of F at the next predict
        c = self.cfg
        self._mag_decl, self._mag_incl = c.mag_decl, c.mag_incl
        self.health.p_atm_pa = c.p_atm
        # The ports' ADC step as depth of water (3.1 cm at the defaults): its rounding, σ =
        # step/√12, is white to the filter but does not average out while the vehicle holds
        # still, or when a port freezes. The reported depth spread includes it (estimate()).
        self._depth_round_var = (self.convert.pa_per_count / (c.rho * c.g)) ** 2 / 12.0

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
        self._f_last_t = -math.inf  # its time, s
        self._acc_clipped = False  # this frame's accelerometer counts are at the rail
        self._acc_at_rail = (0.0, 0.0, 0.0)  # then the sample with its clipped axes at the rail
        self._acc_quiet_until = -math.inf  # board s until which every sample is gated
        self._acc_e_prev = 0.0  # the last sample's ‖f‖ − g, m/s² (the vibration detector)
        self._acc_var = 0.0  # running mean square of its jumps, halved, (m/s²)²
        self._acc_vibrating = False  # that variance said vibration before the last sample
        self._acc_disturbed_since = math.nan
        self._acc_disturbed_said = False
        # per port [since, count, the other port's lowest and highest count since, said]
        self._frozen = [[math.nan, -1, 0, 0, False], [math.nan, -1, 0, 0, False]]
        self._push = [0.0, 0.0, 0]  # a push so far: Δu, Δv (m/s, body x, y) and its samples
        self._v_sway = 0.0  # the sway speed thrust and pushes gave, m/s (the sway model)
        self._a_sway = 0.0  # its acceleration this frame, m/s² (read by the accelerometer's y)
        self._press_valid_t = -math.inf  # when a valid pressure sample last came, s
        self._lockout_t = -math.inf  # when the last lock-out reset a state, s
        self._lockout_why = ""
        self.health.acc_disturbed = False
        self._t = math.nan
        self._P[:] = self._initial_covariance()
        self._frames_since_pd = 0
        self._acc_gated_since = math.nan
        self._mag_gated_since = math.nan
        self._mag_disturbed_since = math.nan  # board s the field's length went off, NaN: fine
        self._mag_disturbed_said = False
        self._port_gated_t: tuple[list[float], list[float]] = ([], [])  # board s, per port
        self._port_said_t = [-math.inf, -math.inf]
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


    # ---- per frame ---------------------------------------------------------------------------

    def step_counts(self, t_s: float, acc_counts, gyro_counts, mag_counts,
                    pressure_counts=None, surge_force_N: float | None = None,
                    motor_effort=None, sway_force_N: float | None = None,
                    lateral_thrust_N: float = 0.0) -> bool:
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
            Each motor's effort (:attr:`rovcore.model.Motors.effort`), for the compass's
            motor-interference compensation (``EKF_MOTn_*``).
        sway_force_N, lateral_thrust_N : float, optional
            The thrusters' sway force and their sway forces' summed magnitude, N (see
            :meth:`step`).

        Returns
        -------
        bool
            False if the frame was refused (bad timestamp).
        """
        if self.params.version != self._version:
            self._registry_changed()
        cv = self.convert
        press = None
        if pressure_counts is not None:
            press = cv.pressure(pressure_counts)
            for p in press:
                if p != p:  # a channel at an ADC rail: an open wire or a saturated sensor
                    self.health.pressure.invalid += 1
            if len(pressure_counts) == 2:
                press = self._unfrozen(t_s, pressure_counts, press)
        self.pressure_pa = press  # the frame stepper reports them: converted once
        a0, a1, a2 = acc_counts
        rail = ACC_RAIL_COUNTS
        # a clipped axis reads the rail, not the force (the MPU-6000 at ±4 g): step() gates it,
        # and a push that clipped counts at least the rail (_push_sample)
        self._acc_clipped = not (-rail < a0 < rail and -rail < a1 < rail and -rail < a2 < rail)
        if self._acc_clipped:
            lo, hi = -rail + 1, rail - 1
            self._acc_at_rail = cv.acc((min(max(a0, lo), hi), min(max(a1, lo), hi),
                                        min(max(a2, lo), hi)))
        return self.step(t_s, cv.acc(acc_counts), cv.gyro(gyro_counts),
                         cv.mag(mag_counts, motor_effort), press, surge_force_N,
                         sway_force_N, lateral_thrust_N)

    def step(self, t_s: float, acc_m_s2=None, gyro_rad_s=None, mag_uT=None,
             pressure_pa=None, surge_force_N: float | None = None,
             sway_force_N: float | None = None, lateral_thrust_N: float = 0.0) -> bool:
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
            codes: :class:`rovcore.model.Motors`). With it the surge speed follows the
            vehicle's own surge equation instead of a random walk with a leak, which pins the
            dynamic pressure ½ρu² the ports read.
        sway_force_N : float, optional
            The sway force the thrusters give now, N (:attr:`rovcore.model.Motors.sway_force_N`).
            With it the sway acceleration of a strafe is modelled, which the accelerometer's y
            would otherwise read as roll: a full strafe was a 4° tilt reset.
        lateral_thrust_N : float, optional
            The sum of the thrusters' sway forces' magnitudes, N: a share
            (``SWAY_THRUST_UNKNOWN``) of it, over the sway mass, is added to the accelerometer
            y's noise, for what the sway model may miss (a perturbed vehicle; a reversed lateral
            in a turn, which pushes the vehicle sideways while the model sees a pure moment).

        Returns
        -------
        bool
            False if the frame was refused (non-finite or non-increasing time).
        """
        h = self.health
        clipped, self._acc_clipped = self._acc_clipped, False  # set by step_counts only
        if self.params.version != self._version:
            self._registry_changed()
        if not math.isfinite(t_s) or (self._t == self._t and t_s <= self._t):
            h.bad_time += 1
            return False
        gyro = _valid3(gyro_rad_s, GYRO_MAX)
        if gyro is None and gyro_rad_s is not None:
            h.gyro.invalid += 1
        acc = _valid3(acc_m_s2, ACC_MAX_G * self.g)
        self.acc_m_s2 = acc  # this frame's valid sample, gated or not (thruster health reads it)
        acc_gated = False
        pushing = None  # a disturbed sample that may be a push, m/s²
        if acc is None and acc_m_s2 is not None:
            h.acc.invalid += 1
            if clipped and self._aligned:  # a clipped axis reads NaN: a disturbance too
                self._acc_disturbed_by("saturated", t_s)
                acc_gated = True
                pushing = self._acc_at_rail
        mag = _valid3(mag_uT, MAG_MAX)
        if mag is None and mag_uT is not None:
            h.mag.invalid += 1
            if self._aligned:  # off the sensor's range (saturated): a disturbance too
                self._mag_disturbed(t_s)
        press = self._valid_pressure(pressure_pa)
        self._thrust_x = (surge_force_N if surge_force_N is not None
                          and math.isfinite(surge_force_N) else None)
        finite_y = (sway_force_N is not None and math.isfinite(sway_force_N)
                    and math.isfinite(lateral_thrust_N))
        self._thrust_y = sway_force_N if finite_y else 0.0
        self._lateral_thrust = abs(lateral_thrust_N) if finite_y else 0.0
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
                self._v = down_in_body(*self._q)
                self._fuse_pressure(press, [1, 1])
            return True

        dt = t_s - self._t
        self._t = t_s
        self._gyro_fresh = gyro is not None
        if gyro is not None:
            self._gyro_last = gyro
            h.gyro.fused += 1
        if dt > DT_GAP:
            h.time_gaps += 1
        acc_vertical = acc  # what drives the depth channel this frame (None: coast)
        if acc is not None:
            why = self._acc_disturbance(acc, t_s)
            if why == "norm" or why == "motion":
                pushing = acc
            if why == "motion":  # not a gravity reference, but the vehicle's own acceleration
                h.acc.reject("norm")
                acc = None
            elif why:
                h.acc.reject(why)
                acc = acc_vertical = None
                acc_gated = True
            elif self._level is not None:
                self._level_sample(acc)
        if pushing is not None:
            self._push_sample(pushing, dt)
        elif self._push[2]:
            self._push_end()
        if mag is not None:
            mx, my, mz = mag
            # ε_m (EKF_EPS_M) is sized to the sensor: the HMC5883L's noise, ~2 mG = 0.2 µT per
            # axis, with 0.09 µT steps, gives ‖m‖ a noise of σ ≈ 0.2 µT (only the part along
            # the field changes the length). 0.4 µT (2σ) turned away ~5 % of clean samples;
            # 0.8 µT (4σ) keeps all but ~1e-4 of them, with room for a calibration a few
            # tenths of a µT off, and still rejects what it is for: a magnet or a motor's
            # current moves ‖m‖ by µT.
            if abs(math.sqrt(mx * mx + my * my + mz * mz) - self.cfg.mag_b) > self.cfg.eps_m:
                h.mag.reject("norm")
                self._mag_disturbed(t_s)
            else:
                if self._mag_disturbed_since == self._mag_disturbed_since:
                    self._mag_disturbance_ended(t_s)
                self._mag_pend.append((t_s, mag))
        if press is not None:
            self._press_pend.append((t_s, press))
            self._press_valid_t = t_s
        if acc_vertical is not None and self._acc_gated_since == self._acc_gated_since:
            # Its innovations are being gated: the attitude may be what is wrong, and the
            # vertical acceleration R₃ f + g is made with it. The depth channel coasts.
            self._predict(dt, None, True)
        else:
            self._predict(dt, acc_vertical, acc_gated)
        self._v = down_in_body(*self._q)  # shared by the updates of this frame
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
        self._trust(t_s)
        return True

    def estimate(self, v_bus_v: float = _NAN) -> Estimate:
        """The current estimate.

        Parameters
        ----------
        v_bus_v : float, optional
            The battery bus voltage to put in it, V (:meth:`CountsConverter.bus_volts` of the
            frame's battery counts); NaN when not measured.

        Returns
        -------
        rovcore.state.Estimate
            Attitude, rates, depth, surge speed, biases and their uncertainties at the last
            frame's time, with ``v_bus_v`` as its last field. The depth's spread includes the
            rounding of the ports' ADC step, which the covariance treats as white.
        """
        qw, qx, qy, qz = self._q
        # rovcore.kinematics.euler_from_quat written out (a call costs more than the formula;
        # tests/estimator/test_ekf.py holds the two equal to the bit).
        roll = math.atan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (qw * qy - qx * qz))))
        yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        # The yaw variance vᵀ P_θθ v about NED down, on floats (cheaper than numpy at 3×3).
        (p00, p01, p02), (_, p11, p12), (_, _, p22) = self._P[0:3, 0:3].tolist()
        v0, v1, v2 = down_in_body(qw, qx, qy, qz)
        yaw_var = (v0 * v0 * p00 + v1 * v1 * p11 + v2 * v2 * p22
                   + 2.0 * (v0 * v1 * p01 + v0 * v2 * p02 + v1 * v2 * p12))
        w, sqrt = self._rate, math.sqrt
        return Estimate(
            self._t, (qw, qx, qy, qz), roll, pitch, yaw, w[0], w[1], w[2],
            self._d if self._depth_known else math.nan, self._vd, self._u, tuple(self._bg),
            tuple(self._ba), sqrt(p00 if p00 > 0.0 else 0.0), sqrt(p11 if p11 > 0.0 else 0.0),
            sqrt(yaw_var if yaw_var > 0.0 else 0.0),
            sqrt(max(self._P_diag[D], 0.0) + self._depth_round_var), v_bus_v)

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


# ---- helpers ---------------------------------------------------------------------------------


def _unit_quat(q) -> tuple[float, float, float, float]:
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(n) or n == 0.0:
        raise ValueError(f"q0 {q!r} is not a usable quaternion")
    return (w / n, x / n, y / n, z / n)


def _load_vehicle() -> Vehicle:
    """The packaged vehicle description; a file that cannot be loaded stops the estimator."""
    path = rovcore.vehicle.DEFAULT_VEHICLE_FILE
    try:
        return Vehicle.load(path)
    except VehicleFileError as e:
        reason = str(e).removeprefix(f"{path}: ")
        raise VehicleFileError(
            f"cannot load the vehicle file {path}: {reason}; fix it or pass vehicle= "
            "(a rovcore.vehicle.Vehicle) to AttitudeDepthEKF") from None
