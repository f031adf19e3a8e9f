"""The fit's output: the prior vehicle file with the fitted numbers in place.

The file keeps the layout and every comment of the prior (``rovcore/vehicle.toml``), so the
fitted file reads like the hand-written one; each fitted number's line says where it came from
and how well it is determined, and a header block gives the fit's statistics
(:func:`logtools.sysid.fit.summary_lines`). The lines are edited as text, not
re-serialised, because a TOML writer would drop the comments that hold each number's
derivation.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from logtools.sysid.fit import DofStats, SysidResult, summary_lines
from logtools.sysid.regressors import ADDED, LINEAR, QUADRATIC
from rovcore import UserError
from rovcore.vehicle import DEFAULT_VEHICLE_FILE, DOF_NAMES, Vehicle

__all__ = ["write_vehicle_file"]

_KEY_LINE = re.compile(r"^(\s*)([A-Za-z_][A-Za-z0-9_]*)(\s*=\s*)([^#\n]*?)(\s*)(#.*)?$")
_TABLE_LINE = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.]+)\s*\]\]?")


def _toml_float(x: float) -> str:
    text = f"{x:.6g}"
    return text if any(c in text for c in ".eEn") else text + ".0"


def _toml_keys(vehicle: Vehicle) -> dict[str, tuple[str, str, int | None]]:
    """Coefficient name -> (table, key, thruster index or None) in the vehicle file layout."""
    keys: dict[str, tuple[str, str, int | None]] = {}
    for a in ADDED:
        keys[a] = ("added_mass", a, None)
    for a in LINEAR:
        keys[a] = ("damping.linear", a, None)
    for a in QUADRATIC:
        keys[a] = ("damping.quadratic", a, None)
    for i, n in enumerate(vehicle.thruster_names):
        keys[f"C_{n}"] = ("propulsion.thrusters", "C", i)
    keys["C_Mt"] = ("propulsion", "C_Mt", None)
    return keys


def _primary_row(result: SysidResult, name: str) -> DofStats:
    """Statistics of the row of the equation a coefficient belongs to (its own DOF)."""
    veh = result.vehicle
    if name == "C_Mt":
        dof = 3
    elif name.startswith("C_"):
        dof = int(np.argmax(np.abs(veh.thruster_dir[veh.thruster_index(name[2:])])))
    else:
        dof = result.names.index(name) % 6
    for s in result.dof:
        if s.dof == DOF_NAMES[dof]:
            return s
    return result.dof[0]


def write_vehicle_file(result: SysidResult, out_path: str | Path,
                       prior_path: str | Path | None = None) -> Path:
    """Write the prior vehicle file with the fitted values in place, each with its statistics.

    Every fitted number's line keeps its key and unit and gets the comment
    ``sysid ±std (1 sigma), was PRIOR: <the prior's derivation>``; a header block names the
    logs and gives each DOF's R^2 and residual RMS. The result loads with :meth:`Vehicle.load`.

    Parameters
    ----------
    result : SysidResult
    out_path : str or Path
    prior_path : str or Path, optional
        The vehicle file the fit started from (default: the packaged one).

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    rovcore.UserError
        If the output cannot be written, or a fitted key is missing from the prior file.
    """
    prior_path = Path(prior_path) if prior_path is not None else DEFAULT_VEHICLE_FILE
    text = prior_path.read_text()
    keys = _toml_keys(result.vehicle)
    wanted: dict[tuple[str, str, int | None], int] = {
        keys[n]: i for i, n in enumerate(result.names) if result.fitted[i]}
    done = set()
    logs = ", ".join(Path(p).name for p in result.logs)
    table, thruster = "", -1
    lines = text.splitlines()
    for j, line in enumerate(lines):
        header = _TABLE_LINE.match(line)
        if header:
            table = header.group(2)
            if header.group(1) == "[[" and table == "propulsion.thrusters":
                thruster += 1
            continue
        m = _KEY_LINE.match(line)
        if not m:
            continue
        where = (table, m.group(2), thruster if table == "propulsion.thrusters" else None)
        i = wanted.get(where)
        if i is None:
            continue
        old_comment = (m.group(6) or "").lstrip("# ").strip()
        unit, _, derivation = old_comment.partition(",")
        unit = unit.strip() or result.units[i]
        flag = ", AT ITS SIGN BOUND" if result.at_bound[i] else ""
        row = _primary_row(result, result.names[i])
        note = (f"# {unit}, rov sysid ({logs}, {result.motion} motion): +-{result.std[i]:.2g} "
                f"1-sigma, {row.dof} R^2 {row.r2:.6f}{flag}; was {m.group(4).strip()}"
                + (f": {derivation.strip()}" if derivation.strip() else ""))
        lines[j] = f"{m.group(1)}{m.group(2)} = {_toml_float(result.value[i])}  {note}"
        done.add(where)
    missing = [result.names[i] for k, i in wanted.items() if k not in done]
    if missing:
        raise UserError(f"{prior_path}: no line for {', '.join(missing)} to put the fit in")
    header_lines = ["# Fitted by `rov sysid` (logtools/sysid) from the vehicle file "
                    f"{prior_path.name}:"]
    header_lines += [f"# {s}" for s in summary_lines(result)]
    header_lines += ["# Each fitted number below says its 1-sigma standard error and the value "
                     "it replaced.", "#", ""]
    out_path = Path(out_path)
    try:
        out_path.parent.mkdir(parents=True, exist_ok=True)
        out_path.write_text("\n".join(header_lines + lines) + "\n")
    except OSError as e:
        raise UserError(f"{out_path}: cannot write ({e.strerror})") from None
    return out_path
