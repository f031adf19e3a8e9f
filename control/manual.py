"""Manual mode: the operator drives the motors, one by one or through the allocation.

- **Per motor** (:func:`motor_codes`): each motor gets its own command in [-1, 1], as a
  fraction of full thrust (the GCS's per-motor sliders);
- **Combined** (:class:`ManualMixer`): the sticks ask for surge, sway, heave, pitch and yaw,
  each as a fraction of the largest force or moment the thrusters can give on that DOF alone,
  and the allocation turns that into motor codes, with its saturation priority (heave and
  pitch first).  The pilot's gain (``JS_GAIN_*``, ArduSub's) has scaled the sticks already,
  on the vehicle, in every mode (:mod:`autopilot.buttons`).
"""

from __future__ import annotations

import math

import numpy as np

from control.allocation import Allocator, volts_of_fraction, volts_to_codes
from control.types import Output, Pilot
from rovcore.vehicle import Vehicle


def motor_codes(vehicle: Vehicle, fractions, v_bus: float) -> Output:
    """Codes for per-motor thrust fractions in [-1, 1] (NaN → stop, outside → clamped)."""
    clean = [0.0 if not math.isfinite(f) else max(-1.0, min(1.0, f)) for f in fractions]
    volts = [volts_of_fraction(f, v_bus) for f in clean]
    return Output(volts_to_codes(vehicle, volts, v_bus))


class ManualMixer:
    """Sticks → τ → allocation → codes.

    Parameters
    ----------
    vehicle : Vehicle
        The allocation's thrusters; it has no parameters (the pilot's gain scaled the sticks
        before).
    """

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.allocator = Allocator(vehicle)
        v = vehicle.v_bus
        # The largest |τ_i| each DOF can get alone: every motor at full voltage, the sign
        # chosen to help that DOF.
        self.tau_max = np.abs(self.allocator.C_u).sum(axis=1) * v * v

    def step(self, pilot: Pilot, v_bus: float) -> Output:
        """Codes for the sticks ``pilot`` (each in [-1, 1]) at bus voltage ``v_bus`` V."""
        s = pilot.clamped()
        tau = np.array([s.surge, s.sway, s.heave, s.pitch, s.yaw]) * self.tau_max
        return Output(self.allocator.codes(tau, v_bus), tau.tolist(), self.allocator.saturated)
