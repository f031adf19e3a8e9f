"""Parameter persistence: the changed parameters kept in a ``.param`` file, as ArduPilot keeps
them in EEPROM, so that calibrations and PARAM_SETs survive a restart."""

from __future__ import annotations

import os
from pathlib import Path

from rovlink.params import ParamRegistry, write_param_file


def save_changed_params(params: ParamRegistry, path: str | Path) -> int:
    """Write the parameters that differ from their defaults to ``path`` (a .param file),
    atomically (a crash mid-write leaves the old file); return how many were written."""
    path = Path(path)
    changed = {n: v for n, v in params.values.items() if v != params.defs[n].default}
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.parent.mkdir(parents=True, exist_ok=True)
    write_param_file(tmp, changed)
    os.replace(tmp, path)
    return len(changed)


