"""One board frame in, what the controllers need out: the frame stepper.

The board's frame is ROV_BOARD_ANALOG (pressure, leak, battery counts), then RAW_IMU (IMU and
compass counts, with the board's time), which closes it.  :class:`FrameStepper` turns one such
frame, and the motor codes that were last sent, into the controllers' feedback:

1. the frame interval ``dt`` from the board's clock (the rule below);
2. the motor model (:class:`rovcore.model.Motors`): the codes last sent, a stop where the relay
   was off, at the bus voltage of the frame before, through the motor lag over ``dt`` — the
   surge force and each motor's effort, the estimator's known inputs;
3. the estimator (:class:`estimator.AttitudeDepthEKF`) on the counts, which it converts to SI
   in :mod:`estimator.convert` (battery and leak included);
4. out: a :class:`Feedback` with the one state type (:class:`rovcore.state.Estimate`), the
   analog channels in SI and whether the estimate is healthy enough to stabilise on.

The onboard node, ``rov reestimate`` and ``rov sysid``'s log reading all step this one object,
so each rule of a frame is written once and an offline re-estimation that makes the node's
logged changes where the node made them (:mod:`autopilot.changes`,
:mod:`autopilot.offline.changes`) reproduces the node's estimate bit for bit.

The rules
---------
- **dt**: the difference of the board's timestamps; the first frame counts as 0.01 s, and an
  interval that is not within (0, 0.5) s (a clock jump, a restarted board) repeats the last
  good one.
- **Before the first analog frame** there is no pressure, leak or battery reading: the EKF
  gets no pressure (None), the packs read nothing (bus voltage NaN, so the estimate is not
  finite and nothing stabilises on it), and the motor model runs at the vehicle's nominal bus
  voltage.
- **Calibrations finished** in a frame are taken with it (:attr:`Feedback.calibrations`), right
  after the estimator's step, for the owner to set their values.
- **Changes** (a parameter's new value, a calibration started: :class:`Change`) are made between
  frames, after the estimator stepped one and before the next: whatever the node changes while
  handling a frame or between frames acts from the next frame on, and a replay that makes the
  logged changes at the same place (:meth:`FrameStepper.apply`) gets the same numbers.
- **The motors** follow what was sent at the bus voltage measured in the frame before (what
  drove them until now); a bus voltage that is not finite counts as the nominal one.  The codes
  are those on the wire (ROV_MOTOR_COMMAND, as a log has them); a motor with
  ``MOTn_DIRECTION`` = -1 is wired backwards, so its voltage is negated back into the vehicle
  file's sense (:class:`control.allocation.MotorDirections`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from control.allocation import MotorDirections
from estimator import AttitudeDepthEKF
from estimator.convert import CountsConverter, bus_of_packs
from rovcore.model import Motors, floating_depth
from rovcore.params import ParamRegistry
from rovcore.state import Estimate
from rovcore.vehicle import Vehicle
from rovlink.protocol import MOTOR_RELAY, MOTOR_STOP_CODE

__all__ = ["FIRST_DT_S", "Change", "Feedback", "FrameStepper", "sent_codes"]

FIRST_DT_S = 0.01  #: the first frame's interval, s (the board's 100 Hz)
MAX_DT_S = 0.5  #: an interval this long or longer is not believed, s
MAX_CALIBRATION_SAMPLES = 100_000  #: more than a log's calibration asks is damage (1000 s)


@dataclass(slots=True)
class Feedback:
    """One board frame in SI, with the estimate made from it."""

    t_s: float  #: board time, s
    dt_s: float  #: the frame interval the rules gave, s
    estimate: Estimate  #: what the controllers get
    pressure_pa: tuple[float, ...]  #: absolute, aft and bow ports, Pa (NaN: no reading)
    battery_v: tuple[float, ...]  #: the six packs, V (empty before the first analog frame)
    battery_min_v: float  #: the lowest pack, V (NaN before the first analog frame)
    leak: bool  #: the leak sensor reads wet
    healthy: bool  #: the estimator is aligned, finite and confident enough to stabilise on
    #: the calibrations the estimator finished in this frame (:class:`estimator.CalibrationResult`,
    #: rarely two: level and pressure), for the owner to set and keep
    calibrations: tuple = ()


PARAM, LEVEL, SURFACE = "param", "level", "surface"  #: the kinds of :class:`Change`


@dataclass(frozen=True, slots=True)
class Change:
    """A change of what the estimator runs on, made between two board frames (module docstring).

    Attributes
    ----------
    kind : str
        ``"param"``: parameter ``name`` takes ``value`` (in its unit); ``"level"``: a level
        calibration over the next ``value`` accelerometer samples; ``"surface"``: a pressure
        calibration over the next ``value`` frames.
    name : str
        The parameter (``"param"``), else ``""``.
    value : float
    """

    kind: str
    name: str = ""
    value: float = math.nan


def sent_codes(codes, relays: int) -> list[int]:
    """What reaches the motors of a motor command: each code, or a stop where its relay is off."""
    return [c if relays >> r & 1 else MOTOR_STOP_CODE
            for c, r in zip(codes, MOTOR_RELAY, strict=True)]


class FrameStepper:
    """Board frames → controller feedback (see the module docstring).

    Healthy means: aligned, every output finite, depth known, roll and pitch
    uncertainties below EST_MAX_TILT_SD (the controllers would steer blind otherwise), and
    trusted by the estimator itself (:attr:`estimator.Health.trusted`: no lock-out just now,
    pressure coming, depth certain). :meth:`unhealthy_reason` says why not.

    Parameters
    ----------
    params : ParamRegistry
        Sensor scales, estimator tuning, EST_MAX_TILT_SD and MOTn_DIRECTION; re-read when its
        version changes.
    vehicle : Vehicle
        The motors' code map, lag and thrust; the estimator's surge equation.
    """

    def __init__(self, params: ParamRegistry, vehicle: Vehicle) -> None:
        self.params = params
        self.vehicle = vehicle
        self.ekf = AttitudeDepthEKF(params, vehicle=vehicle)
        self.motors = Motors(vehicle)  #: what the motors do: the estimator's known inputs
        self._directions = MotorDirections.from_params(params, vehicle)
        self._directions_version = params.version
        self.frames = 0
        self.t_s = 0.0  #: board time of the last frame, s
        self.dt_s = FIRST_DT_S  #: the last frame interval, s
        self._sent = [MOTOR_STOP_CODE] * len(MOTOR_RELAY)  #: what drives the motors now
        self._v_bus = vehicle.v_bus  #: the bus voltage that drives them, V
        self._version = -1
        self._tilt_sd = math.nan
        self._motor_version = -1  #: the registry version step_motors last read
        self._bus_volts = None

    @property
    def directions(self) -> MotorDirections:
        """Which motors are wired backwards: MOTn_DIRECTION as the registry says now."""
        p = self.params
        if self._directions_version != p.version:
            self._directions_version = p.version
            self._directions = MotorDirections.from_params(p, self.vehicle)
        return self._directions

    @property
    def health(self):
        """The EKF's health counters (:class:`estimator.Health`)."""
        return self.ekf.health

    def sent(self, codes, relays: int) -> None:
        """The motor command just sent to the board (its codes as on the wire, reversed motors
        mirrored): it drives the motors until the next frame."""
        self._sent = sent_codes(codes, relays)

    def stop(self) -> None:
        """Every motor stopped (nothing sent, or a disarmed vehicle)."""
        self._sent = [MOTOR_STOP_CODE] * len(MOTOR_RELAY)

    def step(self, t_s: float, acc, gyro, mag, analog=None) -> Feedback:
        """Step one board frame.

        Parameters
        ----------
        t_s : float
            Board time of the frame (RAW_IMU.time_usec / 1e6), s.
        acc, gyro, mag : sequence of 3 int
            RAW_IMU counts (xacc..zacc, xgyro..zgyro, xmag..zmag).
        analog : ROV_BOARD_ANALOG, optional
            The frame's analog message (``pressure``, ``battery``, ``leak`` counts); None
            before the first.

        Returns
        -------
        Feedback
        """
        p, ekf, motors = self.params, self.ekf, self.motors
        if self._version != p.version:  # read once per registry change
            self._version = p.version
            self._tilt_sd = math.radians(p["EST_MAX_TILT_SD"])
            motors.signs = self.directions.signs
        surge_N = motors.update(self._sent, self._v_bus, self._interval(t_s))
        if analog is not None:
            pressure_counts, battery_counts, leak_count = analog.pressure, analog.battery, \
                analog.leak
        else:
            pressure_counts, battery_counts, leak_count = None, (), 0
        ekf.step_counts(t_s, acc, gyro, mag, pressure_counts, surge_N, motors.effort,
                        motors.sway_force_N, motors.lateral_thrust_N)
        cv = ekf.convert  # after the step: the scales of this registry version
        packs = cv.battery(battery_counts)
        v_bus = bus_of_packs(packs)  # from the packs just converted, not the counts again
        est = ekf.estimate(v_bus)
        self._v_bus = v_bus if v_bus == v_bus else self.vehicle.v_bus
        tilt_sd = self._tilt_sd
        health = ekf.health
        healthy = (health.aligned and health.trusted and est.finite()
                   and est.roll_sd_rad < tilt_sd and est.pitch_sd_rad < tilt_sd)
        pressure = ekf.pressure_pa or (math.nan, math.nan)  # converted once, by the EKF
        calibrations = ()
        result = ekf.take_calibration()
        if result is not None:  # rare: no tuple built in the other frames
            calibrations = (result, *iter(ekf.take_calibration, None))
        return Feedback(t_s, self.dt_s, est, pressure, packs, min(packs) if packs else math.nan,
                        cv.leak_wet(leak_count) if analog is not None else False, healthy,
                        calibrations)

    def unhealthy_reason(self, feedback: Feedback) -> str:
        """Why ``feedback`` is not healthy, in at most 20 characters (a STATUSTEXT holds 50,
        and "FAILSAFE estimator unhealthy: " takes 30), "" if it is."""
        health, est = self.ekf.health, feedback.estimate
        if feedback.healthy:
            return ""
        if not health.aligned:
            return "not aligned"
        if not health.trusted:
            return health.distrust
        if not math.isfinite(est.depth_m):
            return "no depth yet"
        if not est.finite():
            return "not finite"
        return "tilt uncertain"  # beyond EST_MAX_TILT_SD

    def step_motors(self, t_s: float, analog=None) -> list[float]:
        """Step only the motor model over one board frame (what sysid needs: the thrust, not
        the estimate), by the same rules as :meth:`step`.

        Returns the motor voltages at ``t_s`` (:attr:`rovcore.model.Motors.volts`), V.
        """
        p = self.params
        if self._motor_version != p.version:  # MOTn_DIRECTION and the bus scales, per change
            self._motor_version = p.version
            self.motors.signs = self.directions.signs
            # not the estimator's converter: it is re-read only by the estimator's own step
            self._bus_volts = CountsConverter.from_params(p, self.ekf.g).bus_volts
        self.motors.update(self._sent, self._v_bus, self._interval(t_s))
        v_bus = self._bus_volts(analog.battery if analog is not None else ())
        self._v_bus = v_bus if v_bus == v_bus else self.vehicle.v_bus
        return self.motors.volts

    def _interval(self, t_s: float) -> float:
        """The frame interval rule (module docstring); counts the frame."""
        dt = t_s - self.t_s if self.frames else FIRST_DT_S
        dt = dt if 0 < dt < MAX_DT_S else self.dt_s
        self.dt_s, self.t_s = dt, t_s
        self.frames += 1
        return dt

    def calibrate(self, level_samples: int = 0, surface_frames: int = 0) -> None:
        """Start the estimator's level calibration over the next ``level_samples``
        accelerometer samples at rest, and its pressure calibration over the next
        ``surface_frames`` frames (0: not that one); they collect from the next frame on.
        The pressure calibration takes the vehicle to float at the surface, its centre of
        gravity at the floating depth (:func:`rovcore.model.floating_depth`), so that depth 0
        is the surface and SURFACE's floating depth is the one it floats at.

        Raises
        ------
        ValueError
            A count that is negative.
        """
        if level_samples < 0 or surface_frames < 0:
            raise ValueError("calibrate: sample and frame counts are not negative")
        if level_samples:
            self.ekf.calibrate_level(level_samples)
        if surface_frames:  # at the surface the vehicle floats: its CG is d_f under it
            self.ekf.calibrate_surface(surface_frames, cg_depth_m=floating_depth(self.vehicle))

    def apply(self, change: Change) -> None:
        """Make a change a log recorded, where the node made it: after the frame it follows,
        before the next (the module docstring).

        Raises
        ------
        ValueError
            A change that cannot be made: :class:`rovcore.params.ParamError` (a ValueError) for
            an unknown parameter or a refused value, or a calibration count that is not a
            positive whole number, or an unknown kind.
        """
        if change.kind == PARAM:
            self.params.set(change.name, change.value)
            return
        if change.kind not in (LEVEL, SURFACE):
            raise ValueError(f"no change of kind {change.kind!r}")
        n = change.value
        if not (math.isfinite(n) and n == int(n) and 0 < n <= MAX_CALIBRATION_SAMPLES):
            raise ValueError(f"a {change.kind} calibration over {n:g} samples")
        if change.kind == LEVEL:
            self.calibrate(level_samples=int(n))
        else:
            self.calibrate(surface_frames=int(n))
