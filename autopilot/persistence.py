"""Parameter persistence: the changed parameters kept in a ``.param`` file, as ArduPilot keeps
them in EEPROM, so that calibrations and PARAM_SETs survive a restart."""

from __future__ import annotations

import os
from pathlib import Path

from rovcore.params import ParamRegistry, write_param_file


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




class ParamFile:
    """The node's ``.param`` file: the changed parameters, written at most once a board second
    after a change, as ArduPilot keeps them in EEPROM. Load it at the next start
    (``rov autopilot --params FILE``).

    Parameters
    ----------
    path : path
        The file (created at the first change).
    params : ParamRegistry
        What to keep.
    """

    def __init__(self, path: str | Path, params: ParamRegistry) -> None:
        self.path = Path(path)
        self.params = params
        self.version = params.version  #: the registry version last written
        self._saved_s = -1.0  #: board time of the last write, s

    def keep(self, t_s: float) -> str:
        """Write the file if the registry changed and a board second has passed since the last
        write; return why writing failed ("" if it did not)."""
        if self.params.version == self.version or t_s - self._saved_s < 1.0:
            return ""
        self.version, self._saved_s = self.params.version, t_s
        try:
            save_changed_params(self.params, self.path)
        except OSError as e:
            return str(e.strerror or e)
        return ""
