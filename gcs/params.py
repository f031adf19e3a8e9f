"""One vehicle's parameters as the ground station knows them, and the checks before a PARAM_SET.

The vehicle is the authority: a value is shown only once a PARAM_VALUE has reported it.  The
ranges and units come from ``rovcore/parameters.toml`` and the generated button parameters
(:func:`rovcore.params.default_definitions`), the same registry the vehicle checks against, so
the editor refuses an out-of-range value before it is sent; the vehicle would refuse it too,
with a STATUSTEXT and the old value.

A PARAM_SET is answered by a PARAM_VALUE.  Like QGroundControl, the table resends a set that got
no answer after :data:`SET_RETRY_S` and gives up after :data:`SET_TRIES` sends; an answer with a
value other than the one asked for means the vehicle refused it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from rovcore.params import (
    ParamDef,
    ParamError,
    default_definitions,
    read_param_file,
    write_param_file,
)

SET_RETRY_S = 1.0  #: resend a PARAM_SET not answered within this, s
SET_TRIES = 3  #: sends before a set is reported as lost
REAL32_REL_TOL = 1e-6  #: a REAL32 round trip changes a value by at most this, relatively


@lru_cache(maxsize=1)
def definitions() -> dict[str, ParamDef]:
    """Every parameter definition of the stack, by name (read once)."""
    return {d.name: d for d in default_definitions()}


@dataclass
class PendingSet:
    """A PARAM_SET waiting for its PARAM_VALUE."""

    value: float
    sent_s: float  #: time of the last send, s (the clock of :meth:`ParamTable.due`)
    tries: int = 1


@dataclass(frozen=True)
class SetResult:
    """What a PARAM_VALUE meant for a set we had sent (``None`` when we had sent none)."""

    name: str
    asked: float
    got: float

    @property
    def accepted(self) -> bool:
        """Whether the vehicle took the value asked for (within REAL32 precision)."""
        return _same(self.asked, self.got)


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=REAL32_REL_TOL, abs_tol=1e-12)


class ParamTable:
    """Parameter values reported by one vehicle, with pending sets and the definitions.

    Parameters
    ----------
    defs : dict of ParamDef, optional
        Definitions by name; default :func:`definitions`.
    """

    def __init__(self, defs: dict[str, ParamDef] | None = None) -> None:
        self.defs = definitions() if defs is None else defs
        self.values: dict[str, float] = {}  #: name → value the vehicle reported
        self.index: dict[str, int] = {}  #: name → the vehicle's parameter index
        self.count: int | None = None  #: how many parameters the vehicle says it has
        self.pending: dict[str, PendingSet] = {}
        self.version = 0  #: bumped on every change, so views redraw only when needed
        self.last_s = 0.0  #: when the last PARAM_VALUE arrived, s (set by the caller)

    def clear(self) -> None:
        """Forget everything the vehicle reported (for a replay from the start)."""
        self.values.clear()
        self.index.clear()
        self.pending.clear()
        self.count = None
        self.last_s = 0.0
        self.version += 1

    # ---- from the vehicle --------------------------------------------------------------

    def on_param_value(self, msg) -> SetResult | None:
        """Take a PARAM_VALUE; return what it says about a set we sent, if there was one."""
        name = msg.param_id
        if isinstance(name, bytes):
            name = name.decode("ascii", errors="replace")
        name = name.split("\x00", 1)[0]
        value = float(msg.param_value)
        self.values[name] = value
        self.index[name] = int(msg.param_index)
        self.count = int(msg.param_count)
        self.version += 1
        pending = self.pending.pop(name, None)
        return None if pending is None else SetResult(name, pending.value, value)

    @property
    def complete(self) -> bool:
        """Whether every parameter the vehicle announced has been received."""
        return self.count is not None and len(self.values) >= self.count

    def missing_indices(self) -> list[int]:
        """Indices not received yet (to ask for one by one after a list request)."""
        if self.count is None:
            return []
        have = set(self.index.values())
        return [i for i in range(self.count) if i not in have]

    # ---- towards the vehicle ------------------------------------------------------------

    def check(self, name: str, value: float) -> float:
        """The value as it would be sent, or ParamError saying why it may not be.

        Checks the range and unit from the definitions; a parameter the definitions do not
        know (a newer vehicle) is only checked for being a finite number.

        Raises
        ------
        ParamError
            With a one-line reason, naming the range and unit.
        """
        d = self.defs.get(name)
        if d is not None:
            return d.check(value)
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ParamError(f"{name}: {value!r} is not a number") from None
        if not math.isfinite(value):
            raise ParamError(f"{name}: {value} is not finite")
        return value

    def sent(self, name: str, value: float, now_s: float) -> None:
        """Note that a PARAM_SET of ``name`` to ``value`` went out at ``now_s`` (s)."""
        old = self.pending.get(name)
        tries = old.tries + 1 if old is not None and _same(old.value, value) else 1
        self.pending[name] = PendingSet(value, now_s, tries)
        self.version += 1

    def due(self, now_s: float) -> tuple[list[tuple[str, float]], list[str]]:
        """Sets to resend now, and sets given up on (after SET_TRIES unanswered sends)."""
        resend, lost = [], []
        for name, p in list(self.pending.items()):
            if now_s - p.sent_s < SET_RETRY_S:
                continue
            if p.tries >= SET_TRIES:
                del self.pending[name]
                lost.append(name)
                self.version += 1
            else:
                resend.append((name, p.value))
        return resend, lost

    # ---- files ---------------------------------------------------------------------------

    def read_file(self, path: str | Path, notes: list[str] | None = None
                  ) -> tuple[dict[str, float], list[str]]:
        """Values of a ``.param`` file that pass :meth:`check`, and one line per refusal.

        Nothing is sent here; the caller sends what came back.  A name the vehicle has not
        reported is refused too once the full list is in, so a file for another vehicle
        type cannot set parameters this one does not have.  A file of an older format is read
        by today's names and meanings, one line per translated value going to ``notes``
        (default: with the refusals).
        """
        problems: list[str] = []
        ok: dict[str, float] = {}
        try:
            rows = list(read_param_file(path, problems, notes))
        except OSError as e:
            return {}, [f"cannot read {path}: {e.strerror}"]
        for lineno, name, value in rows:
            if self.complete and name not in self.values:
                problems.append(f"{path}:{lineno}: the vehicle has no parameter {name}")
                continue
            try:
                ok[name] = self.check(name, value)
            except ParamError as e:
                problems.append(f"{path}:{lineno}: {e}")
        return ok, problems

    def write_file(self, path: str | Path) -> int:
        """Save every reported value as ``NAME VALUE`` lines; return how many were written.

        Raises
        ------
        OSError
            When the file cannot be written (the caller reports it).
        """
        write_param_file(path, self.values)
        return len(self.values)

    def describe(self, name: str) -> tuple[str, str, str]:
        """``(unit, range, description)`` of a parameter for display ("" where unknown)."""
        d = self.defs.get(name)
        if d is None:
            return "", "", "(not in this GCS's parameters.toml)"
        allowed = ", ".join(f"{v:g} {label}" for v, label in sorted((d.values or {}).items()))
        return d.unit, allowed or f"{d.min:g} … {d.max:g}", d.description
