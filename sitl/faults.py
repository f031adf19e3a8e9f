"""Faults the simulator can inject, from tests, the SITL's truth channel or the command line.

Each fault is a field of :class:`Faults`; the sensor, power, board and plant models
read them every loop.  Timed faults hold an end time in simulated seconds
(``inf`` = until cleared).  :meth:`Faults.inject` is the one entry point, so a
test, the ``ROV_SIM_FAULT`` message (``rov sitl-fault``, the GCS's Simulation panel)
all say the same words, and all are checked against one table, :data:`FAULTS`:

=====================  ================================================  ==================
fault                  effect                                            index / value
=====================  ================================================  ==================
``leak``               leak sensor reads wet                             value 1 (0 clears it)
``mag_burst``          magnetometer disturbance along body x+z           value µT
``acc_spike``          accelerometer spikes on every axis                value m/s²
``acc_saturation``     accelerometer shaken past its ±4 g full scale     value g
``vibration``          band-limited accelerometer and gyro noise         value m/s² RMS
``shock``              an acceleration pulse (a bump against a wall)     value m/s², direction
``pressure_stuck``     pressure channel ``index`` frozen at its value    index 0..1
``pressure_open``      pressure channel ``index`` reads 0 V (open wire)  index 0..1
``pressure_glitch``    spikes on pressure channel ``index``              index 0..1, value kPa
``motor_dead``         motor ``index`` gives no thrust                   index 0..4 (T yf yr zf zr)
``thruster_weak``      motor ``index`` gives ``value`` of its thrust     index 0..4, value 0..1
``thruster_reversed``  motor ``index`` wired backwards                   index 0..4
``battery_drop``       pack ``index`` loses ``value`` volts              index 0..5, value V
``link_tx_drop``       the board sends nothing                           —
``link_rx_drop``       the board hears nothing                           —
``buoyancy``           buoyancy B in g(η) changes by ``value``           value N (+ lighter)
``current``            water current V_c towards β_c (``direction``)     value m/s, direction deg
``kidnap``             the vehicle carried ``value`` m by hand           value m, direction deg
=====================  ================================================  ==================

What the new kinds are, exactly (each is what a real vehicle meets in a pool):

- ``acc_saturation``: ±``value`` g is added to every axis, its sign drawn anew each sample, and
  the counts clip at the configured full scale (32767 counts = 4 g at ``IMU_ACC_LSB_G`` 8192):
  above 5 g every sample sits on a rail and gravity is lost in them.
- ``vibration``: white noise through a second-order band-pass resonator at
  :data:`VIBRATION_HZ` with a :data:`VIBRATION_BAND_HZ` band and nothing at 0 Hz (a loose
  thruster at 1200 rpm, a strumming tether: the shaking averages out), scaled to
  ``value`` m/s² RMS on each accelerometer axis and ``value`` × :data:`VIBRATION_GYRO_PER_ACC`
  rad/s RMS on each gyro axis.  It is a sensor fault: the hull's mean motion is unchanged.
- ``shock``: the vehicle is pushed: ``value`` m/s² along ``direction`` in the body's x-y
  plane (0 = forward, 90 = starboard), through the CG, for the fault's duration (default
  :data:`SHOCK_S_DEFAULT`, at most 1 s).  It is real motion, so the accelerometer, the velocity
  and the position all see it.
- ``pressure_glitch``: each sample of channel ``index`` has a chance of
  :data:`GLITCH_PROBABILITY` of being off by ±``value`` kPa (a connector that crackles).
- ``thruster_weak`` and ``thruster_reversed``: the motor's voltage is scaled by √``value``
  (thrust ∝ u|u|, so the thrust by ``value``) or reversed; its current follows its thrust.
- ``kidnap``: at the next loop the vehicle is lifted and set down ``value`` m away towards
  ``direction`` (clockwise from north), with its attitude and velocity kept: nothing the IMU
  could see.  It is done once; it is not "active" after that loop.

``buoyancy`` is a ballast change or trapped air escaping: ΔB is added to B in the
restoring forces g(η), at the centre of buoyancy (negative = the vehicle gets heavier).
``current`` *sets* the water velocity in NED to v_c = V_c (cos β_c, sin β_c, 0), as in
Fossen's book, replacing the ``--current`` of the command line until it is cleared; the
plant sees it through ν_r = ν − ν_c in C_A(ν_r) and D(ν_r).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from rovlink.sim_faults import (  # the table: the station's Simulation page reads it too
    CLEAR_ALL,
    FAULTS,
    NAMES,
    SHOCK_S_DEFAULT,
    WIRE_CHARS,
    FaultError,
    FaultSpec,
    by_wire_name,
    check,
)

__all__ = ["CLEAR_ALL", "FAULTS", "GLITCH_PROBABILITY", "NAMES", "SHOCK_S_DEFAULT",
           "VIBRATION_BAND_HZ", "VIBRATION_GYRO_PER_ACC", "VIBRATION_HZ", "WIRE_CHARS", "Fault",
           "FaultError", "FaultSpec", "Faults", "by_wire_name", "check"]

VIBRATION_HZ = 20.0  #: centre of the ``vibration`` band, Hz (a thruster at 1200 rpm)
VIBRATION_BAND_HZ = 10.0  #: its width, Hz
VIBRATION_GYRO_PER_ACC = 0.02  #: gyro RMS per accelerometer RMS of ``vibration``, rad/s per m/s²
GLITCH_PROBABILITY = 0.1  #: chance that a sample of a ``pressure_glitch`` channel is off


@dataclass
class Fault:
    """One active fault: until when (sim s), on which channel, how strong, which way."""

    until_s: float
    index: int = 0
    value: float = 0.0  #: in the unit of the fault's :class:`FaultSpec`
    direction: float = 0.0  #: deg, for ``current``


@dataclass
class Faults:
    """The set of active faults.  Ask :meth:`get` each loop; expired faults vanish."""

    active: dict[str, Fault] = field(default_factory=dict)
    now_s: float = 0.0

    def inject(self, name: str, duration_s: float | None = None, index: int = 0,
               value: float | None = None, direction: float = 0.0) -> None:
        """Start fault ``name`` for ``duration_s`` s of simulated time (default: the fault's
        own, until cleared for most).

        The arguments are those of :func:`check`; ``leak`` with value 0 clears the leak.

        Raises
        ------
        FaultError
            From :func:`check`; nothing is injected then.
        """
        _, value, duration_s = check(name, duration_s, index, value, direction)
        if name == "leak" and value == 0.0:
            self.clear(name)
            return
        self.active[name] = Fault(self.now_s + duration_s, int(index), value, float(direction))

    def clear(self, name: str | None = None) -> None:
        """End fault ``name``, or every fault."""
        if name is None:
            self.active.clear()
        else:
            self.active.pop(name, None)

    def tick(self, now_s: float) -> None:
        """Advance the fault clock and drop the faults that have expired."""
        self.now_s = now_s
        if self.active:
            for name in [n for n, f in self.active.items() if f.until_s <= now_s]:
                del self.active[name]

    def get(self, name: str) -> Fault | None:
        """The active fault ``name``, or None."""
        return self.active.get(name)
