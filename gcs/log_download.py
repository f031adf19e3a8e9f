"""One vehicle's onboard logs as the station knows them, and the download of one.  No Qt here.

The vehicle (``rov autopilot --log-dir``, or any ArduPilot) serves its logs with MAVLink's log
protocol: LOG_REQUEST_LIST is answered by one LOG_ENTRY per log, LOG_REQUEST_DATA by LOG_DATA
of 90 bytes each.  :class:`LogDownload` does what MAVProxy's ``log`` module does:

- **list**: every LOG_ENTRY is kept (id, size, time); a list with entries missing after
  :data:`LIST_RETRY_S` is asked for again, up to :data:`LIST_TRIES` times;
- **download**: one request for the whole log (offset 0, count 0xFFFFFFFF); each LOG_DATA is
  written at its offset into ``FILE.part``; when nothing came for :data:`GAP_S` the missing
  stretches are asked for again (up to :data:`STRETCHES_PER_ASK` at once), or, when nothing
  is missing, what lies after the last chunk.  A chunk shorter than 90 bytes, or a count of 0,
  marks the end; with nothing missing before it the file is renamed to FILE and a
  LOG_REQUEST_END tells the vehicle the transfer is over.  After :data:`GIVE_UP_ASKS` asks
  without an answer the download fails with a reason.

Every method takes the time ``now_s`` (s, any clock that only goes forward), so the same code
runs in real time in the station and in simulated time in tests.  Messages come in through
:meth:`LogDownload.apply`; requests go out through a :class:`LogCommands`
(:class:`EndpointLogCommands` sends them on any :class:`~rovlink.endpoint.Endpoint`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from rovlink.protocol import COMP_AUTOPILOT

CHUNK_BYTES = 90  #: LOG_DATA.data holds 90 bytes
TO_THE_END = 0xFFFFFFFF  #: LOG_REQUEST_DATA.count for "the rest of the log"
GAP_S = 0.7  #: ask again for what is missing when no LOG_DATA came for this long, s (MAVProxy's)
STRETCHES_PER_ASK = 20  #: missing stretches asked for at once (MAVProxy's)
GIVE_UP_ASKS = 10  #: asks in a row without a LOG_DATA before the download fails
LIST_RETRY_S = 2.0  #: ask for the list again when entries are still missing after this, s
LIST_TRIES = 3


class LogCommands(Protocol):
    """The requests of the log protocol, to one vehicle."""

    def log_request_list(self, start: int, end: int) -> None: ...
    def log_request_data(self, log_id: int, ofs: int, count: int) -> None: ...
    def log_request_end(self) -> None: ...
    def log_erase(self) -> None: ...


class EndpointLogCommands:
    """:class:`LogCommands` sent on ``endpoint`` to the autopilot of system ``sysid``."""

    def __init__(self, endpoint, sysid: int) -> None:
        self.endpoint, self.sysid = endpoint, sysid

    def log_request_list(self, start: int, end: int) -> None:
        mav = self.endpoint.mav
        self.endpoint.send(mav.log_request_list_encode(self.sysid, COMP_AUTOPILOT, start, end))

    def log_request_data(self, log_id: int, ofs: int, count: int) -> None:
        mav = self.endpoint.mav
        self.endpoint.send(mav.log_request_data_encode(self.sysid, COMP_AUTOPILOT, log_id, ofs,
                                                       count))

    def log_request_end(self) -> None:
        mav = self.endpoint.mav
        self.endpoint.send(mav.log_request_end_encode(self.sysid, COMP_AUTOPILOT))

    def log_erase(self) -> None:
        self.endpoint.send(self.endpoint.mav.log_erase_encode(self.sysid, COMP_AUTOPILOT))


@dataclass(frozen=True)
class LogEntry:
    """One log the vehicle listed."""

    log_id: int
    size: int  #: bytes, when listed (a log being written grows)
    time_utc: int  #: s since the epoch; 0 if the vehicle does not know


class LogDownload:
    """The logs of one vehicle and the download of one of them (module docstring).

    Parameters
    ----------
    commands : LogCommands
        Where the requests go.
    """

    def __init__(self, commands: LogCommands) -> None:
        self.commands = commands
        self.entries: dict[int, LogEntry] = {}  #: id → entry, as listed
        self.num_logs: int | None = None  #: how many logs the vehicle says it has
        self.listing = False  #: a list was asked for and is not complete
        self.log_id: int | None = None  #: the log being (or last) downloaded
        self.path: Path | None = None  #: where it goes
        self.state = "idle"  #: idle, downloading, done, failed or cancelled
        self.message = ""  #: what happened last, in words
        self.received = 0  #: bytes of the download received so far
        self.asks = 0  #: requests sent again for missing chunks
        self._list_asked_s = 0.0
        self._list_tries = 0
        self._file = None
        self._have: set[int] = set()  #: chunk indices (ofs / 90) received
        self._end: int | None = None  #: the log's size, once an end was seen
        self._heard_s = 0.0
        self._silent_asks = 0

    # ---- listing -------------------------------------------------------------------------

    def request_list(self, now_s: float) -> None:
        """Ask for every log (the entries known are forgotten)."""
        self.entries.clear()
        self.num_logs = None
        self.listing, self._list_tries = True, 1
        self._list_asked_s = now_s
        self.commands.log_request_list(0, 0xFFFF)
        self.message = "asked the vehicle for its logs"

    @property
    def expected_size(self) -> int | None:
        """The size of the log being downloaded: its end once seen, else as listed."""
        if self._end is not None:
            return self._end
        entry = self.entries.get(self.log_id) if self.log_id is not None else None
        return entry.size if entry else None

    # ---- downloading ---------------------------------------------------------------------

    def download(self, log_id: int, path: str | Path, now_s: float) -> str | None:
        """Start downloading log ``log_id`` to ``path``; return a problem, or None."""
        if self.state == "downloading":
            self.cancel()
        path = Path(path)
        part = path.with_name(path.name + ".part")
        try:
            self._file = open(part, "wb")  # noqa: SIM115 - closed when the download ends
        except OSError as e:
            self.message = f"cannot write {part}: {e.strerror}"
            return self.message
        self.log_id, self.path, self.state = log_id, path, "downloading"
        self.received, self.asks, self._silent_asks = 0, 0, 0
        self._have, self._end, self._heard_s = set(), None, now_s
        self.commands.log_request_data(log_id, 0, TO_THE_END)
        self.message = f"downloading log {log_id} to {path}"
        return None

    def cancel(self) -> None:
        """Stop the download under way (the partial file is removed)."""
        if self.state != "downloading":
            return
        self.commands.log_request_end()
        self._close(remove=True)
        self.state, self.message = "cancelled", f"download of log {self.log_id} cancelled"

    def erase(self) -> None:
        """Ask the vehicle to erase its logs (it keeps the one it is writing, and refuses
        while armed); the list is then asked for again by whoever shows it."""
        self.commands.log_erase()
        self.entries.clear()
        self.num_logs = None
        self.message = "asked the vehicle to erase its logs"

    # ---- what the vehicle sends ----------------------------------------------------------

    def apply(self, msg, now_s: float) -> bool:
        """Take a LOG_ENTRY or LOG_DATA of this vehicle; return whether it was one."""
        kind = msg.get_type()
        if kind == "LOG_ENTRY":
            self._entry(msg)
        elif kind == "LOG_DATA":
            self._data(msg, now_s)
        else:
            return False
        return True

    def _entry(self, m) -> None:
        self.num_logs = m.num_logs
        if m.num_logs == 0:  # the vehicle's "no logs"
            self.entries.clear()
            self.listing = False
            self.message = "the vehicle has no logs"
            return
        self.entries[m.id] = LogEntry(m.id, m.size, m.time_utc)
        if len(self.entries) >= m.num_logs:
            self.listing = False
            self.message = f"{len(self.entries)} log(s) on the vehicle"

    def _data(self, m, now_s: float) -> None:
        if self.state != "downloading" or m.id != self.log_id or m.ofs % CHUNK_BYTES:
            return  # another log's, or a stale answer
        self._heard_s, self._silent_asks = now_s, 0
        index = m.ofs // CHUNK_BYTES
        if m.count and index not in self._have:
            try:
                self._file.seek(m.ofs)
                self._file.write(bytes(m.data[:m.count]))
            except OSError as e:
                self._fail(f"cannot write {self.path}: {e.strerror}")
                return
            self._have.add(index)
            self.received += m.count
        if m.count < CHUNK_BYTES:
            end = m.ofs + m.count
            self._end = end if self._end is None else min(self._end, end)
        if self._end is not None and len(self._have) >= -(-self._end // CHUNK_BYTES) and \
                self._missing() == []:
            self._finish()

    def _missing(self) -> list[int]:
        """Chunk indices not received below the end (or below the highest chunk)."""
        top = -(-self._end // CHUNK_BYTES) if self._end is not None else (
            max(self._have) if self._have else 0)
        return [i for i in range(top) if i not in self._have]

    def _finish(self) -> None:
        self.commands.log_request_end()
        part = self._file.name
        self._close(remove=False)
        try:
            os.replace(part, self.path)
        except OSError as e:
            self.state, self.message = "failed", f"cannot write {self.path}: {e.strerror}"
            return
        self.state = "done"
        self.message = f"log {self.log_id}: {self.received} bytes in {self.path}" + (
            f" ({self.asks} asked again)" if self.asks else "")

    def _fail(self, reason: str) -> None:
        self.commands.log_request_end()
        self._close(remove=True)
        self.state, self.message = "failed", reason

    def _close(self, remove: bool) -> None:
        if self._file is None:
            return
        name = self._file.name
        self._file.close()
        self._file = None
        if remove:
            try:
                os.remove(name)
            except OSError:
                pass

    # ---- time ----------------------------------------------------------------------------

    def tick(self, now_s: float) -> None:
        """Ask again for what went missing (called on every network poll)."""
        if self.listing and now_s - self._list_asked_s > LIST_RETRY_S:
            if self._list_tries >= LIST_TRIES:
                self.listing = False
                self.message = (f"the vehicle listed {len(self.entries)} of {self.num_logs} "
                                "logs" if self.num_logs else "no answer to the log list")
            else:
                self._list_tries += 1
                self._list_asked_s = now_s
                self.commands.log_request_list(0, 0xFFFF)
        if self.state != "downloading" or now_s - self._heard_s <= GAP_S:
            return
        if self._silent_asks >= GIVE_UP_ASKS:
            self._fail(f"log {self.log_id}: no answer from the vehicle after {self.asks} asks")
            return
        self._heard_s = now_s
        self._silent_asks += 1
        missing = self._missing()
        if not missing:  # all so far: the end has not been seen
            top = max(self._have) + 1 if self._have else 0
            self.commands.log_request_data(self.log_id, top * CHUNK_BYTES, TO_THE_END)
            self.asks += 1
            return
        stretches, first = [], missing[0]
        for a, b in zip(missing, missing[1:] + [None], strict=True):
            if b != a + 1:
                stretches.append((first, a + 1))
                first = b
        for a, b in stretches[:STRETCHES_PER_ASK]:
            self.commands.log_request_data(self.log_id, a * CHUNK_BYTES, (b - a) * CHUNK_BYTES)
            self.asks += 1
