"""How a ``.param`` file of an older format is read today: the one table of the parameters that
were renamed or changed meaning, and the rule that applies it (no MAVLink here).

**Formats.**  Files this stack writes start with the line :data:`FORMAT_LINE`
(``# rov-params-format 2``); MAVProxy and QGroundControl skip it as a comment.

- **1** — before the failsafes took ArduSub's parameters: ``FS_GCS_ENABLE`` 0/1 (1 = surface),
  ``FS_PILOT_ENABLE``,
  ``FS_LEAK_ENABLE`` 0/1 with ``FS_LEAK_ACTION``, ``FS_BATT_ENABLE`` / ``FS_BATT_LOW_V`` /
  ``FS_BATT_CRIT_V`` / ``FS_BATT_ACTION``, ``FS_EKF_ENABLE``;
- **2** — ArduSub's names and action numbers: ``FS_GCS_ENABLE`` 0–4, ``FS_PILOT_INPUT``,
  ``FS_LEAK_ENABLE`` 0–2, ``BATT_LOW_VOLT`` / ``BATT_CRT_VOLT`` / ``BATT_FS_LOW_ACT`` /
  ``BATT_FS_CRT_ACT``, ``FS_EKF_ACTION``, ``SYSID_MYGCS``.

**The rule** (:func:`file_format`, :func:`migrate`):

1. A file whose first line is ``# rov-params-format N`` is of format N.  A file without that
   line is format 1 — unless it names a parameter only format 2 has (:data:`FORMAT2_ONLY`):
   then it is a dump by MAVProxy's ``param save`` or QGroundControl of a vehicle that already
   runs format 2 (those tools write no line of ours), and is read as format 2.
2. A name that no longer exists (``FS_PILOT_ENABLE``, ...) is read by its old meaning in any
   file, with a note giving its new name.  A name that stayed but changed meaning
   (``FS_GCS_ENABLE``, ``FS_LEAK_ENABLE``) is translated only in a file of the format in which
   it had the old meaning, so a vehicle never silently does something else.
3. A translation never overrides a value the file sets under today's name itself.
4. Every translated value gives one note (``old.param:3: FS_GCS_ENABLE 1 (format 1: surface)
   read as 4 (surface)``); a value the old format did not allow is a problem and is skipped.

Saving a migrated registry writes today's format (the version line, the new names), which is
then read as it is.  To extend the table (a parameter renamed later, for example MAN_GAIN),
add a :class:`Change` to :data:`CHANGES` (:func:`renamed` for a plain rename); if an existing
name changes meaning, also raise :data:`FORMAT` and list the names new in that format.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

FORMAT = 2  #: the format this version writes
FORMAT_LINE = f"# rov-params-format {FORMAT}"  #: the first line of every file it writes
_FORMAT_RE = re.compile(r"#\s*rov-params-format\s+(\d+)\s*$")

Row = tuple[int, str, float]  #: (line number, name, value) of one line of a file

#: Parameters format 2 introduced: a file naming one cannot be of format 1.
FORMAT2_ONLY = frozenset({"FS_PILOT_INPUT", "BATT_LOW_VOLT", "BATT_CRT_VOLT", "BATT_FS_LOW_ACT",
                          "BATT_FS_CRT_ACT", "FS_EKF_ACTION", "SYSID_MYGCS"})

#: What today's values mean, for the notes (the parameters a translation produces).
MEANINGS: dict[str, dict[int, str]] = {
    "FS_GCS_ENABLE": {0: "off", 1: "warn only", 2: "disarm", 3: "depth hold", 4: "surface"},
    "FS_PILOT_INPUT": {0: "off", 1: "warn, neutral sticks", 2: "disarm"},
    "FS_LEAK_ENABLE": {0: "off", 1: "warn only", 2: "surface"},
    "BATT_FS_CRT_ACT": {0: "warn only", 1: "warn only", 2: "disarm", 3: "surface"},
    "FS_EKF_ACTION": {0: "off", 1: "warn only", 2: "disarm", 3: "MANUAL, neutral sticks"},
}
_VOLTS = ("BATT_LOW_VOLT", "BATT_CRT_VOLT")  # 0 V turns that failsafe off, as in ArduPilot

#: (a format-1 value, the file's format-1 values by name) -> today's (name, value) pairs
Reader = Callable[[float, Mapping[str, float]], list[tuple[str, float]]]


@dataclass(frozen=True)
class Change:
    """How one parameter of an older format is read today.

    Parameters
    ----------
    old : str
        Its name in that format.
    was : dict of int to str, or None
        The values it allowed and what each meant; None for a number (in ``unit``).
    read : Reader
        Today's (name, value) pairs for one of its values, given every value of the file read
        by the old format (``FS_LEAK_ACTION`` needs ``FS_LEAK_ENABLE``); an empty list when
        today's defaults already say it.
    new : tuple of str
        Today's names it may set (for the refusal of a PARAM_SET of ``old``).
    instead : str
        What to use instead, in a few words, for that refusal ("" → the first of ``new``).
    format : int
        The last format in which ``old`` had this meaning.
    unit : str
        The unit of a number (``was`` None), for the notes.
    """

    old: str
    was: dict[int, str] | None
    read: Reader
    new: tuple[str, ...]
    instead: str = ""
    format: int = 1
    unit: str = ""

    @property
    def kept(self) -> bool:
        """Whether the name still exists, with another meaning."""
        return self.old in self.new

    def said(self, value: float) -> str:
        """``value`` and what it meant, for a note: "1 (format 1: surface)", "21.8 V"."""
        if self.was is None:
            return f"{value:g} {self.unit}".rstrip()
        return f"{value:g} (format {self.format}: {self.was[int(value)]})"


def renamed(old: str, new: str, format: int = 1) -> Change:
    """A parameter whose name changed and whose values mean what they meant."""
    return Change(old, None, lambda v, _: [(new, v)], (new,), format=format)


def _table(name: str, table: dict[int, float]) -> Reader:
    """Today's ``name``, its value looked up in ``table`` (old value → today's)."""
    return lambda v, _: [(name, table[int(v)])]


def _leak(_: float, old: Mapping[str, float]) -> list[tuple[str, float]]:
    """FS_LEAK_ENABLE (0/1) and FS_LEAK_ACTION (0 warn, 1 surface) became one FS_LEAK_ENABLE."""
    if not old.get("FS_LEAK_ENABLE", 1):
        return [("FS_LEAK_ENABLE", 0)]
    return [("FS_LEAK_ENABLE", 2 if old.get("FS_LEAK_ACTION", 1) else 1)]


def _batt_enable(v: float, _: Mapping[str, float]) -> list[tuple[str, float]]:
    """FS_BATT_ENABLE 0 is both voltages at 0 (off); 1 is what the voltages say."""
    return [] if v else [(name, 0.0) for name in _VOLTS]


def _batt_volts(name: str) -> Reader:
    """A voltage, unless the same file turned the battery failsafes off."""
    return lambda v, old: [(name, v if old.get("FS_BATT_ENABLE", 1) else 0.0)]


def _man_gain(v: float, _: Mapping[str, float]) -> list[tuple[str, float]]:
    """MAN_GAIN (manual mode's fraction of full thrust at full stick) became ArduSub's pilot
    gain, which scales the sticks in every mode: the same start, and a lower bound that lets
    a gain below ArduSub's 0.25 stay where it was."""
    gain = min(max(v, 0.1), 1.0)
    return [("JS_GAIN_DEFAULT", gain)] + ([("JS_GAIN_MIN", min(gain, 0.8))] if gain < 0.25
                                          else [])


_ON_OFF = {0: "off", 1: "on"}

#: Every parameter of an older format that is read differently today, by its old name.
CHANGES: dict[str, Change] = {c.old: c for c in (
    Change("FS_GCS_ENABLE", {0: "off", 1: "surface"}, _table("FS_GCS_ENABLE", {0: 0, 1: 4}),
           ("FS_GCS_ENABLE",)),
    Change("FS_PILOT_ENABLE", {0: "off", 1: "neutral sticks"},
           _table("FS_PILOT_INPUT", {0: 0, 1: 1}), ("FS_PILOT_INPUT",)),
    Change("FS_LEAK_ENABLE", {0: "no alarm", 1: "alarm"}, _leak, ("FS_LEAK_ENABLE",)),
    Change("FS_LEAK_ACTION", {0: "warn only", 1: "surface"}, _leak, ("FS_LEAK_ENABLE",)),
    Change("FS_BATT_ENABLE", _ON_OFF, _batt_enable, _VOLTS, instead="BATT_*_VOLT 0 = off"),
    Change("FS_BATT_LOW_V", None, _batt_volts("BATT_LOW_VOLT"), ("BATT_LOW_VOLT",), unit="V"),
    Change("FS_BATT_CRIT_V", None, _batt_volts("BATT_CRT_VOLT"), ("BATT_CRT_VOLT",), unit="V"),
    Change("FS_BATT_ACTION", {0: "warn only", 1: "surface"},
           _table("BATT_FS_CRT_ACT", {0: 0, 1: 3}), ("BATT_FS_CRT_ACT",)),
    Change("FS_EKF_ENABLE", {0: "off", 1: "MANUAL, neutral sticks"},
           _table("FS_EKF_ACTION", {0: 0, 1: 3}), ("FS_EKF_ACTION",)),
    Change("MAN_GAIN", None, _man_gain, ("JS_GAIN_DEFAULT", "JS_GAIN_MIN")),
)}


def replaced(name: str) -> str:
    """Why ``name`` is no parameter any more and what to use ("" if it never was one).

    Short enough for a STATUSTEXT after "refused: " (MAVLink's 50 characters).
    """
    change = CHANGES.get(name)
    if change is None or change.kept:
        return ""
    return f"{name}: now {change.instead or change.new[0]}"


def file_format(first_line: str, names: Iterable[str]) -> tuple[int, str]:
    """The format of a file from its first line and the names it sets (module docstring, rule
    1), and a note when it was told by the names and that decides how one of them is read.
    """
    m = _FORMAT_RE.match(first_line.strip())
    if m:
        return int(m.group(1)), ""
    names = set(names)
    newer = sorted(FORMAT2_ONLY & names)
    if not newer:
        return 1, ""
    decided = sorted(n for n in names if n in CHANGES and CHANGES[n].kept)
    why = (f"no '{FORMAT_LINE}' line, but {newer[0]} is set: {decided[0]} read as format 2"
           if decided else "")
    return 2, why


def migrate(rows: list[Row], fmt: int, source: str
            ) -> tuple[list[Row], list[str], list[tuple[int, str]]]:
    """Read the rows of a file of format ``fmt`` as today's parameters.

    Parameters
    ----------
    rows : list of (line number, name, value)
        The file's lines, in order.
    fmt : int
        Its format (:func:`file_format`).
    source : str
        The file's name, for the notes.

    Returns
    -------
    rows : list of (line number, name, value)
        Today's names and values, each at the line it came from.
    notes : list of str
        One line per translated value.
    problems : list of (line number, str)
        One line per value the old format did not allow (skipped), with its line number.
    """
    def translated(name: str) -> bool:
        change = CHANGES.get(name)
        return change is not None and (not change.kept or fmt <= change.format)

    problems: list[tuple[int, str]] = []
    old: dict[str, float] = {}  # the file's values read by their old meaning
    for lineno, name, value in rows:
        if not translated(name):
            continue
        change = CHANGES[name]
        if change.was is not None and value not in change.was:
            allowed = ", ".join(f"{k} {w}" for k, w in change.was.items())
            hint = f"; a file of today's format starts with '{FORMAT_LINE}'" if change.kept else ""
            problems.append((lineno, f"{source}:{lineno}: {name} {value:g} is not a "
                                     f"format-{change.format} value ({allowed}): skipped{hint}"))
            continue
        old[name] = value
    own = {name: lineno for lineno, name, _ in rows if not translated(name)}
    out: list[Row] = []
    notes: list[str] = []
    for lineno, name, value in rows:
        if not translated(name):
            out.append((lineno, name, value))
            continue
        if name not in old:
            continue  # refused above
        change = CHANGES[name]
        pairs = change.read(value, old)
        taken = [(n, v) for n, v in pairs if n not in own]
        if taken == [(name, value)]:
            out.append((lineno, name, value))  # the same name and value: nothing to say
            continue
        out.extend((lineno, n, v) for n, v in taken)
        head = f"{source}:{lineno}: {name} {change.said(value)}"
        if taken:
            notes.append(f"{head} read as " + " and ".join(_said(n, v, name) for n, v in taken))
        elif pairs:
            lines = ", ".join(f"{n} (line {own[n]})" for n, _ in pairs)
            notes.append(f"{head} not read: the file sets {lines} itself")
        else:
            notes.append(f"{head} read as nothing: {', '.join(change.new)} say it today")
    return out, notes, problems


def _said(name: str, value: float, old: str) -> str:
    """Today's ``name`` and ``value`` for a note ("4 (surface)" when the name is ``old``)."""
    said = f"{value:g} V" if name in _VOLTS and value else f"{value:g}"
    meaning = "off" if name in _VOLTS and not value else MEANINGS.get(name, {}).get(int(value))
    return ("" if name == old else f"{name} ") + said + (f" ({meaning})" if meaning else "")
