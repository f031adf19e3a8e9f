"""The simulator's faults as the link speaks them: each one's name, arguments, unit and range.

:mod:`sitl.faults` injects them (its docstring says what each does); the station's Simulation
page (``gcs.widgets.simulation``) offers them; ``rov sitl-fault --list`` prints them.  One table,
:data:`FAULTS`, here in ``rovlink`` so that the station needs no simulator to read it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rovlink.protocol import MOTOR_NAMES, N_BATTERY, N_PRESSURE

SHOCK_S_DEFAULT = 0.05  #: how long a ``shock`` pushes when no duration is given, s


@dataclass(frozen=True)
class FaultSpec:
    """What one fault means and what its arguments are (one row of the table above).

    Attributes
    ----------
    name : str
        The fault's name; ROV_SIM_FAULT.fault carries its first :data:`WIRE_CHARS`, which
        no other name begins with (:func:`by_wire_name`).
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
    default_duration_s : float
        How long it lasts when no duration is given, s (``inf`` = until cleared).
    max_duration_s : float
        The longest it may be asked to last, s.
    direction_text : str
        What ``direction`` means, for ``--list``.
    """

    name: str
    effect: str
    args: tuple[str, ...] = ()
    unit: str = ""
    indices: tuple[str, ...] = ()
    value_range: tuple[float, float] = (-math.inf, math.inf)
    default_value: float | None = 0.0
    default_duration_s: float = math.inf
    max_duration_s: float = math.inf
    direction_text: str = "deg, flowing towards, from north"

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
            notes.append(f"DIRECTION {self.direction_text}")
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
    FaultSpec("acc_saturation", "the accelerometer shaken past its 4 g full scale", ("value",),
              "g", value_range=(0.0, 16.0), default_value=6.0),
    FaultSpec("vibration", "band-limited accelerometer and gyro noise", ("value",),
              "m/s^2 RMS", value_range=(0.0, 30.0), default_value=None),
    FaultSpec("shock", "a push of VALUE along DIRECTION (0 fwd, 90 stbd)",
              ("value", "direction"), "m/s^2", value_range=(0.0, 100.0), default_value=None,
              default_duration_s=SHOCK_S_DEFAULT, max_duration_s=1.0,
              direction_text="deg in the body's x-y plane, 0 forward, 90 starboard"),
    FaultSpec("pressure_stuck", "a pressure channel frozen at its value", ("index",),
              indices=tuple(str(i) for i in range(N_PRESSURE))),
    FaultSpec("pressure_open", "a pressure channel reads 0 V (open wire)", ("index",),
              indices=tuple(str(i) for i in range(N_PRESSURE))),
    FaultSpec("pressure_glitch", "spikes of VALUE on a pressure channel", ("index", "value"),
              "kPa", indices=tuple(str(i) for i in range(N_PRESSURE)),
              value_range=(0.0, 250.0), default_value=20.0),
    FaultSpec("motor_dead", "a motor gives no thrust", ("index",), indices=MOTOR_NAMES),
    FaultSpec("thruster_weak", "a motor gives VALUE of its thrust", ("index", "value"),
              "fraction", indices=MOTOR_NAMES, value_range=(0.0, 1.0), default_value=0.5),
    FaultSpec("thruster_reversed", "a motor wired backwards", ("index",), indices=MOTOR_NAMES),
    FaultSpec("battery_drop", "a battery pack loses volts", ("index", "value"), "V",
              indices=tuple(str(i) for i in range(N_BATTERY)), value_range=(0.0, 30.0),
              default_value=None),
    FaultSpec("link_tx_drop", "the board sends nothing"),
    FaultSpec("link_rx_drop", "the board hears nothing"),
    FaultSpec("buoyancy", "buoyancy changes by VALUE (ballast, trapped air)", ("value",),
              "N, + lighter", value_range=(-200.0, 200.0), default_value=None),
    FaultSpec("current", "a water current of VALUE towards DIRECTION", ("value", "direction"),
              "m/s", value_range=(0.0, 3.0), default_value=None),
    FaultSpec("kidnap", "the vehicle carried VALUE towards DIRECTION", ("value", "direction"),
              "m", value_range=(0.0, 50.0), default_value=None,
              direction_text="deg, towards, from north"),
)}

NAMES = tuple(FAULTS)

#: How many characters of a name ROV_SIM_FAULT.fault holds (char[16]; pymavlink cuts a longer
#: one there, and a name of exactly 16 characters travels without a terminator)
WIRE_CHARS = 16


def by_wire_name(name: str) -> str | None:
    """The fault whose name is ``name`` or, for a name cut at :data:`WIRE_CHARS` on the wire
    (``thruster_reverse``), begins with it; None when there is none."""
    if name in FAULTS:
        return name
    if len(name) == WIRE_CHARS:
        longer = [n for n in NAMES if n.startswith(name)]
        if len(longer) == 1:
            return longer[0]
    return None

#: The name ROV_SIM_FAULT uses, with a negative duration, to clear every fault.
CLEAR_ALL = "all"


class FaultError(ValueError):
    """An unknown fault, a bad index or a bad value; the message says what is allowed."""


def check(name: str, duration_s: float | None = None, index: int = 0,
          value: float | None = None, direction: float = 0.0) -> tuple[FaultSpec, float, float]:
    """Check a fault request against :data:`FAULTS`; return its spec, the value and the
    duration to use.

    Parameters
    ----------
    name : str
    duration_s : float or None
        Simulated seconds, > 0 (``inf`` = until cleared); None = the fault's default
        (:attr:`FaultSpec.default_duration_s`).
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
    if duration_s is None:
        duration_s = spec.default_duration_s
    if not duration_s > 0:
        raise FaultError(f"{name}: duration must be > 0 s, got {duration_s}")
    if duration_s > spec.max_duration_s:
        raise FaultError(f"{name}: lasts at most {spec.max_duration_s:g} s")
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
    return spec, float(value), float(duration_s)
