"""``rov gcs --log FILE``: what the pilot is shown, as text lines, one flushed per line.

Every line the status logs get (the vehicles' STATUSTEXT, the station's own notes: alarms,
mode changes with their reason, command results), every notice of the notice bar and a few
facts said at start (the receive buffers) go to the file as they happen, so a person or a
test can read what the station showed, even from a station that was killed.  A line::

    2025-01-31T12:00:03.412   12.408 s  vehicle 1  vehicle  CRITICAL  FAILSAFE GCS lost
    2025-01-31T12:00:03.415   12.408 s  vehicle 1  gcs      CRITICAL  vehicle 1 in SURFACE: ...
    2025-01-31T12:00:00.101    0.000 s  station    notice   WARNING   UDP receive buffer ...

fields: the wall time (local, ms) it was written, the time it is placed at (s to the ms, as in
the status log: a vehicle's line at the vehicle's own time of it, so a line that waited in a
buffer while the station stood still has a wall time later than its place), whose line it is
(``vehicle 1``; ``playback vehicle 1`` for the lines a tlog playback makes, each the first time
it is made, so the live account of a dive and its playback's sit in one file), who said it
(``vehicle`` for its STATUSTEXT, ``gcs`` for the station's notes, ``notice`` and ``info`` for
the station's own lines), the severity, and the text.
"""

from __future__ import annotations

import datetime
from collections.abc import Callable
from pathlib import Path

from gcs.vehicle import LogLine, VehicleState

_LEVELS = {"error": "ERROR", "warning": "WARNING", "info": "INFO"}


class StatusLogFile:
    """Append the station's status lines to a text file (module docstring).

    Parameters
    ----------
    path : path
        The file; created (with its folder) or appended to.
    clock : callable
        Wall time, s since the epoch, for the first field.

    Raises
    ------
    OSError
        When the file cannot be opened (the caller says so to the pilot).
    """

    def __init__(self, path: str | Path, clock: Callable[[], float] | None = None) -> None:
        import time

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "a", encoding="utf-8", buffering=1)  # noqa: SIM115 - lives
        self._clock = clock or time.time
        self.failed = ""  #: why writing stopped ("" while it works)

    def vehicle_line(self, state: VehicleState, line: LogLine) -> None:
        """Write one status-log line of ``state``'s vehicle."""
        self._write(line.t_s, f"vehicle {state.sysid}", line.source, line.severity_name,
                    line.text)

    def named_line(self, whose: str, line: LogLine) -> None:
        """Write one status-log line of the vehicle named ``whose`` ("playback vehicle 1")."""
        self._write(line.t_s, whose, line.source, line.severity_name, line.text)

    def station_line(self, t_s: float, text: str, level: str = "warning",
                     kind: str = "notice") -> None:
        """Write one line of the station's own (a notice: ``level`` "error", "warning" or
        "info"; ``kind`` "notice" or "info")."""
        self._write(t_s, "station", kind, _LEVELS.get(level, level.upper()), text)

    def _write(self, t_s: float, whose: str, source: str, severity: str, text: str) -> None:
        if self._file is None:
            return
        wall = datetime.datetime.fromtimestamp(self._clock()).isoformat(timespec="milliseconds")
        one_line = " ".join(text.split())  # a text with a newline stays one line
        try:
            self._file.write(f"{wall} {t_s:9.3f} s  {whose:<10} {source:<8} {severity:<9} "
                             f"{one_line}\n")  # line-buffered: flushed here
        except (OSError, ValueError) as e:  # a full disk must not stop the station
            self.failed = f"status log {self.path}: {e}"
            self.close()

    def close(self) -> None:
        """Close the file (later lines are dropped)."""
        if self._file is not None:
            try:
                self._file.close()
            except OSError:
                pass
            self._file = None
