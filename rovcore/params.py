"""The parameter registry and ``.param`` files (the PARAM protocol is :mod:`rovlink.param_server`).

Every tunable number of the stack (controller gains, sensor calibration,
failsafe timeouts, …) is declared once in ``rovcore/parameters.toml`` with its
default, range, unit and a one-line description.  A :class:`ParamRegistry`
holds the live values; :class:`rovlink.param_server.ParamServer` serves them over
MAVLink the way ArduPilot does, so QGroundControl, MAVProxy and ``rov gcs`` can list, read and
set them.  A value that is outside its range or not finite is refused with a
message and the old value stays.

File format (what MAVProxy's ``param save`` writes and QGroundControl loads)::

    # rov-params-format 2     (the first line of what this stack writes)
    # comment
    DEC_PITCH_KP   2.5
    DEC_PITCH_KI,0.1          (Mission Planner's comma form is read too)

A file of an older format (without that line) is read by :mod:`rovcore.param_migration`, so
that it keeps its meaning, with one note per value it translated.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from rovcore import param_migration

PARAMETERS_TOML = Path(__file__).with_name("parameters.toml")
NAME_MAX = 16  # MAVLink's param_id is char[16]


class ParamError(ValueError):
    """A refused parameter value or definition; the message says why and what is allowed."""


@dataclass(frozen=True)
class ParamDef:
    """One parameter's definition."""

    name: str  #: ≤ 16 characters, upper case, as in ArduPilot
    default: float
    min: float
    max: float
    unit: str  #: SI unit, or "" for dimensionless, "bool" for 0/1
    description: str  #: one line
    group: str = ""  #: the TOML table it was declared in
    integer: bool = False  #: only whole numbers (choices, counts; every "bool")
    #: The only values allowed, each with what it means (ArduPilot's ``@Values``); None: any
    #: value within [min, max].
    values: Mapping[float, str] | None = field(default=None, compare=False, repr=False)
    #: Why a value outside :attr:`values` is refused, for values that mean something elsewhere
    #: (an ArduSub button function this vehicle lacks); others get a general reason.
    refusals: Mapping[float, str] | None = field(default=None, compare=False, repr=False)

    def check(self, value: float) -> float:
        """Return ``value`` as a float if it is allowed, else raise ParamError."""
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ParamError(f"{self.name}: {value!r} is not a number") from None
        if not math.isfinite(value):
            raise ParamError(f"{self.name}: {value} is not finite; the value was kept")
        if not self.min <= value <= self.max:
            unit = f" {self.unit}" if self.unit else ""
            limits = f"[{self.min:g}, {self.max:g}]{unit}"
            raise ParamError(f"{self.name}={value:g} out of range {limits}")
        if self.integer and value != int(value):
            raise ParamError(f"{self.name}={value:g} must be a whole number")
        if self.values is not None and value not in self.values:
            reason = (self.refusals or {}).get(value)
            if reason:
                raise ParamError(f"{self.name}={value:g}: {reason}")
            allowed = ", ".join(f"{v:g} {label}" for v, label in sorted(self.values.items()))
            raise ParamError(f"{self.name}={value:g} is not one of {allowed}")
        return value


def load_definitions(path: str | Path = PARAMETERS_TOML) -> list[ParamDef]:
    """Read parameter definitions from a TOML file of ``[group.NAME]`` tables.

    Each table has ``default``, ``min``, ``max``, ``unit`` and ``description``, and may say
    ``integer = true`` (implied by ``unit = "bool"``) and list the only values allowed with
    their meanings, ``values = { 0 = "PID", 1 = "LQ" }``.

    Raises
    ------
    ParamError
        When a definition is incomplete, too long a name, or its default is out of range.
    """
    with open(path, "rb") as f:
        doc = tomllib.load(f)
    defs = []
    for group, table in doc.items():
        for name, d in table.items():
            missing = {"default", "min", "max", "unit", "description"} - d.keys()
            if missing:
                raise ParamError(f"{path}: {name} lacks {', '.join(sorted(missing))}")
            try:
                values = ({float(v): str(label) for v, label in d["values"].items()}
                          if "values" in d else None)
            except (AttributeError, ValueError):
                raise ParamError(f"{path}: {name}: write values as "
                                 '{ 0 = "off", 1 = "on" }') from None
            p = ParamDef(name, float(d["default"]), float(d["min"]), float(d["max"]),
                         d["unit"], d["description"], group,
                         bool(d.get("integer", d["unit"] == "bool")), values)
            if len(name) > NAME_MAX:
                raise ParamError(f"{path}: {name} is longer than {NAME_MAX} characters")
            p.check(p.default)
            defs.append(p)
    return defs


def default_definitions() -> list[ParamDef]:
    """Every parameter of the stack: ``rovcore/parameters.toml``, then the joystick buttons'
    ``BTNn_FUNCTION`` and ``BTNn_SFUNCTION``, which are generated
    (:func:`rovcore.jsbutton.button_definitions`: 64 tables alike but for their defaults would
    bury the file)."""
    from rovcore.jsbutton import button_definitions  # it builds on ParamDef, defined here

    return load_definitions() + button_definitions()


class ParamRegistry:
    """Live parameter values, checked against their definitions.

    Parameters
    ----------
    definitions : iterable of ParamDef, optional
        Default: every parameter of the stack (:func:`default_definitions`).
    """

    def __init__(self, definitions: Iterable[ParamDef] | None = None) -> None:
        defs = default_definitions() if definitions is None else list(definitions)
        self.defs: dict[str, ParamDef] = {}
        for d in defs:
            if d.name in self.defs:
                raise ParamError(f"parameter {d.name} is defined twice")
            self.defs[d.name] = d
        self.values: dict[str, float] = {d.name: d.default for d in defs}
        self.names = list(self.defs)  # index order of the PARAM protocol
        self.version = 0  #: bumped on every change, so users can cache derived values
        #: Checks beyond a value's range, each ``f(registry, name, value)`` raising ParamError
        #: to refuse it (the LQ controller refuses weights with no Riccati solution).
        self.validators: list[Callable[[ParamRegistry, str, float], None]] = []
        #: Told ``f(name, value)`` after every accepted change, whatever its path (PARAM_SET, a
        #: calibration, a tool, a test): the onboard node logs each one for re-estimation.
        self.listeners: list[Callable[[str, float], None]] = []

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def __contains__(self, name: str) -> bool:
        return name in self.values

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def get(self, name: str) -> float:
        """The value of ``name``; raises ParamError naming the parameter if unknown."""
        try:
            return self.values[name]
        except KeyError:
            raise ParamError(f"no parameter {name!r}; `rov params` lists them") from None

    def set(self, name: str, value: float) -> float:
        """Set ``name`` to ``value`` after checking it; return the new value.

        Raises
        ------
        ParamError
            If the name is unknown or the value is refused; the old value stays.
        """
        if name not in self.defs:
            raise ParamError(param_migration.replaced(name)
                             or f"no parameter {name!r}; `rov params` lists them")
        value = self.defs[name].check(value)
        for validate in self.validators:
            validate(self, name, value)
        self.values[name] = value
        self.version += 1
        for listener in self.listeners:
            listener(name, value)
        return value

    def group(self, group: str) -> dict[str, float]:
        """Values of one TOML group (for example ``"dec"``), by name."""
        return {n: self.values[n] for n, d in self.defs.items() if d.group == group}

    def load(self, path: str | Path, notes: list[str] | None = None) -> list[str]:
        """Apply a ``.param`` file; return one message per line that was refused.

        Valid lines are applied even when others are refused, as MAVProxy does.  A file of an
        older format is translated (:mod:`rovcore.param_migration`): its notes go to ``notes``,
        or, without that list, are returned with the refusals so that none goes unseen.
        """
        problems: list[str] = []
        for lineno, name, value in read_param_file(path, problems,
                                                   problems if notes is None else notes):
            try:
                self.set(name, value)
            except ParamError as e:
                problems.append(f"{path}:{lineno}: {e}")
        return problems

    def save(self, path: str | Path) -> None:
        """Write every value to ``path`` in the ``NAME VALUE`` format."""
        write_param_file(path, self.values)


def read_param_file(path: str | Path, problems: list[str], notes: list[str] | None = None
                    ) -> Iterator[tuple[int, str, float]]:
    """Yield ``(line number, name, value)`` from a .param file, by today's names and meanings;
    bad lines go to ``problems``.

    Reads ``NAME VALUE``, ``NAME,VALUE`` and QGroundControl's tab-separated
    ``SYSID COMPID NAME VALUE TYPE`` lines; ``#`` starts a comment.  A file of an older format
    is translated by :func:`rovcore.param_migration.migrate`, one line per translated value
    going to ``notes`` (default: ``problems``); a file of a newer format than this version
    knows is refused whole, since its values may mean something else.
    """
    text = Path(path).read_text(errors="replace").splitlines()
    rows, bad = [], []  # bad: (line number, why), said in line order with what load() finds
    for lineno, raw in enumerate(text, 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = line.replace(",", " ").split()
        if len(fields) == 5 and fields[0].isdigit() and fields[1].isdigit():
            fields = fields[2:4]  # QGroundControl's form
        if len(fields) != 2:
            bad.append((lineno, f"{path}:{lineno}: expected NAME VALUE, got {raw.strip()!r}"))
            continue
        try:
            rows.append((lineno, fields[0], float(fields[1])))
        except ValueError:
            bad.append((lineno, f"{path}:{lineno}: {fields[1]!r} is not a number"))
    fmt, why = param_migration.file_format(text[0] if text else "", (n for _, n, _ in rows))
    if fmt > param_migration.FORMAT:
        problems.append(f"{path}: format {fmt} is newer than this version reads "
                        f"({param_migration.FORMAT}): nothing read")
        return
    rows, translated, refused = param_migration.migrate(rows, fmt, str(path))
    notes = problems if notes is None else notes
    notes.extend([f"{path}: {why}"] if why else [])
    notes.extend(translated)
    bad = sorted(bad + refused)
    for row in rows:
        while bad and bad[0][0] < row[0]:
            problems.append(bad.pop(0)[1])
        yield row
    problems.extend(text for _, text in bad)


def write_param_file(path: str | Path, values: dict[str, float]) -> None:
    """Write ``values`` as ``NAME VALUE`` lines, sorted by name as MAVProxy does, after the
    line that says the format (:data:`rovcore.param_migration.FORMAT_LINE`)."""
    lines = [f"{name:<16} {value:.9g}" for name, value in sorted(values.items())]
    Path(path).write_text("\n".join([param_migration.FORMAT_LINE, *lines]) + "\n")
