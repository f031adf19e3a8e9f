"""Faults the simulator can inject, from tests, the SITL's truth channel or the command line.

Each fault is a field of :class:`Faults`; the sensor, power, board and plant models
read them every loop.  Timed faults hold an end time in simulated seconds
(``inf`` = until cleared).  :meth:`Faults.inject` is the one entry point, so a
test, the ``ROV_SIM_FAULT`` message (``rov sitl-fault``, the GCS's Simulation panel)
all say the same words, and all are checked against one table, :data:`FAULTS`:

==================  ==================================================  ======================
fault               effect                                              index / value
==================  ==================================================  ======================
``leak``            leak sensor reads wet                               value 1 (0 clears it)
``mag_burst``       magnetometer disturbance along body x+z             value µT
``acc_spike``       accelerometer spikes on every axis                  value m/s²
``pressure_stuck``  pressure channel ``index`` frozen at its value      index 0..1
``pressure_open``   pressure channel ``index`` reads 0 V (open wire)    index 0..1
``motor_dead``      motor ``index`` gives no thrust                     index 0..4 (T yf yr zf zr)
``battery_drop``    pack ``index`` loses ``value`` volts                index 0..5, value V
``link_tx_drop``    the board sends nothing                             —
``link_rx_drop``    the board hears nothing                             —
``buoyancy``        buoyancy B in g(η) changes by ``value``             value N (+ lighter)
``current``         water current V_c towards β_c (``direction``)       value m/s, direction deg
==================  ==================================================  ======================

``buoyancy`` is a ballast change or trapped air escaping: ΔB is added to B in the
restoring forces g(η), at the centre of buoyancy (negative = the vehicle gets heavier).
``current`` *sets* the water velocity in NED to v_c = V_c (cos β_c, sin β_c, 0), as in
Fossen's book, replacing the ``--current`` of the command line until it is cleared; the
plant sees it through ν_r = ν − ν_c in C_A(ν_r) and D(ν_r).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rovlink.protocol import MOTOR_NAMES, N_BATTERY, N_PRESSURE


@dataclass(frozen=True)
class FaultSpec:
    """What one fault means and what its arguments are (one row of the table above).

    Attributes
    ----------
    name : str
        The fault's name, as ROV_SIM_FAULT.fault carries it (≤ 16 characters).
    effect : str
        What happens, in a few words.
    args : tuple of str
        The arguments it takes, in the command line's order: ``"index"``, ``"value"``,
        ``"direction"``.
    unit : str
        Unit or meaning of ``value`` ("" where it has none), in ASCII ("uT", "m/s^2"): the
        SITL's answers carry it in a STATUSTEXT, which pymavlink decodes as ASCII.
    indices : tuple of str
        Names of the channels ``index`` chooses between (empty: no index).
    value_range : (float, float)
        Accepted values, in ``unit``.
    default_value : float or None
        ``value`` when none is given; None = it must be given.
    """

    name: str
    effect: str
    args: tuple[str, ...] = ()
    unit: str = ""
    indices: tuple[str, ...] = ()
    value_range: tuple[float, float] = (-math.inf, math.inf)
    default_value: float | None = 0.0

    def describe(self) -> str:
        """One line for ``rov sitl-fault --list``: name, arguments, effect."""
        usage = " ".join(a.upper() for a in self.args)
        notes = []
        if self.indices:
            numbers = [str(i) for i in range(len(self.indices))]
            names = f" ({' '.join(self.indices)})" if list(self.indices) != numbers else ""
            notes.append(f"INDEX 0..{len(self.indices) - 1}{names}")
        if "value" in self.args:
            lo, hi = self.value_range
            notes.append(f"VALUE {self.unit}" + (f", {lo:g}..{hi:g}" if math.isfinite(lo) else ""))
        if "direction" in self.args:
            notes.append("DIRECTION deg, flowing towards, from north")
        return f"{self.name + ' ' + usage:<28} {self.effect}" + (
            f" [{'; '.join(notes)}]" if notes else "")


#: Every fault, in the order of the module docstring's table.
FAULTS: dict[str, FaultSpec] = {s.name: s for s in (
    FaultSpec("leak", "the leak sensor reads wet", ("value",), "1 wet, 0 clears",
              value_range=(0.0, 1.0), default_value=1.0),
    FaultSpec("mag_burst", "magnetometer disturbance along body x+z", ("value",), "uT",
              value_range=(-1000.0, 1000.0), default_value=None),
    FaultSpec("acc_spike", "accelerometer spikes on every axis", ("value",), "m/s^2",
              value_range=(0.0, 100.0), default_value=None),
    FaultSpec("pressure_stuck", "a pressure channel frozen at its value", ("index",),
              indices=tuple(str(i) for i in range(N_PRESSURE))),
    FaultSpec("pressure_open", "a pressure channel reads 0 V (open wire)", ("index",),
              indices=tuple(str(i) for i in range(N_PRESSURE))),
    FaultSpec("motor_dead", "a motor gives no thrust", ("index",), indices=MOTOR_NAMES),
    FaultSpec("battery_drop", "a battery pack loses volts", ("index", "value"), "V",
              indices=tuple(str(i) for i in range(N_BATTERY)), value_range=(0.0, 30.0),
              default_value=None),
    FaultSpec("link_tx_drop", "the board sends nothing"),
    FaultSpec("link_rx_drop", "the board hears nothing"),
    FaultSpec("buoyancy", "buoyancy changes by VALUE (ballast, trapped air)", ("value",),
              "N, + lighter", value_range=(-200.0, 200.0), default_value=None),
    FaultSpec("current", "a water current of VALUE towards DIRECTION", ("value", "direction"),
              "m/s", value_range=(0.0, 3.0), default_value=None),
)}

NAMES = tuple(FAULTS)

#: The name ROV_SIM_FAULT uses, with a negative duration, to clear every fault.
CLEAR_ALL = "all"


class FaultError(ValueError):
    """An unknown fault, a bad index or a bad value; the message says what is allowed."""


@dataclass
class Fault:
    """One active fault: until when (sim s), on which channel, how strong, which way."""

    until_s: float
    index: int = 0
    value: float = 0.0  #: in the unit of the fault's :class:`FaultSpec`
    direction: float = 0.0  #: deg, for ``current``


def check(name: str, duration_s: float = math.inf, index: int = 0, value: float | None = None,
          direction: float = 0.0) -> tuple[FaultSpec, float]:
    """Check a fault request against :data:`FAULTS`; return its spec and the value to use.

    Parameters
    ----------
    name : str
    duration_s : float
        Simulated seconds, > 0 (``inf`` = until cleared).
    index : int
        Channel, motor or pack, from 0, where the fault has one; else 0.
    value : float or None
        In the fault's unit; None = its default.
    direction : float
        deg, where the fault has one.

    Raises
    ------
    FaultError
        Saying what is wrong and what is allowed (one line, ≤ 50 characters where it can be,
        so a STATUSTEXT carries it whole).
    """
    spec = FAULTS.get(name)
    if spec is None:
        raise FaultError(f"unknown fault {name!r}; faults are {', '.join(NAMES)}")
    if not duration_s > 0:
        raise FaultError(f"{name}: duration must be > 0 s, got {duration_s}")
    n = len(spec.indices)
    if n and not 0 <= index < n:
        raise FaultError(f"{name}: bad index {index}, use 0..{n - 1}")
    if not n and index != 0:
        raise FaultError(f"{name}: takes no index, got {index}")
    if value is None:
        if spec.default_value is None:
            raise FaultError(f"{name}: needs a value, {spec.unit}")
        value = spec.default_value
    lo, hi = spec.value_range
    if not math.isfinite(value) or not lo <= value <= hi:
        unit = spec.unit.split(",")[0]  # "N", not "N, + lighter": the line must fit 50
        raise FaultError(f"{name}: bad value {value:g}, use {lo:g}..{hi:g} {unit}"
                         if math.isfinite(lo) else f"{name}: value must be finite")
    if not math.isfinite(direction):
        raise FaultError(f"{name}: direction must be finite, deg")
    return spec, float(value)


@dataclass
class Faults:
    """The set of active faults.  Ask :meth:`get` each loop; expired faults vanish."""

    active: dict[str, Fault] = field(default_factory=dict)
    now_s: float = 0.0

    def inject(self, name: str, duration_s: float = math.inf, index: int = 0,
               value: float | None = None, direction: float = 0.0) -> None:
        """Start fault ``name`` for ``duration_s`` s of simulated time (default: until cleared).

        The arguments are those of :func:`check`; ``leak`` with value 0 clears the leak.

        Raises
        ------
        FaultError
            From :func:`check`; nothing is injected then.
        """
        _, value = check(name, duration_s, index, value, direction)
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
