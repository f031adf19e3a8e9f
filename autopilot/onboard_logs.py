"""Onboard logs kept as numbered tlogs and served to the ground stations, as ArduPilot does.

**Keeping.** ``rov autopilot --log-dir DIR`` writes each run to a new tlog in DIR named by its
number, ``00000001.tlog``, ``00000002.tlog``, …: the next number after the highest present
(:class:`LogFolder`).  ArduPilot numbers its logs 1..N the same way.  MAVLink's log ids are
16-bit, so numbers run from 1 to 65535.

**Serving** (:class:`OnboardLogs`; MAVLink's log protocol of ``common.xml``, the one
MAVProxy's ``log`` command and QGroundControl's log download speak):

- LOG_REQUEST_LIST(start, end) is answered by one LOG_ENTRY per log whose number is within
  [start, end]: id (the number), num_logs (logs in the folder), last_log_num (the highest
  number), time_utc (the file's modification time, s since the epoch) and size (bytes).  The
  log being written is listed too, with its size as flushed so far.  With no log at all, one
  LOG_ENTRY of zeros says so (as ArduPilot does; MAVProxy prints "No logs").
- LOG_REQUEST_DATA(id, ofs, count) is answered by LOG_DATA of up to 90 bytes each from ofs on,
  up to ofs + count or the end of the log, whichever comes first (a count of 0xFFFFFFFF, what
  downloaders send, means "to the end").  A request at or beyond the end is answered by one
  LOG_DATA with count 0: that is how a downloader learns where the log ends.  Requests may come
  in any order and repeat (MAVProxy asks again for the chunks a dropped link lost, up to 20
  ranges at once): each is queued, up to :data:`MAX_QUEUED_RANGES`, and served in turn; one
  already queued is not queued twice.  The size of a log is taken when its transfer starts and
  kept until LOG_REQUEST_END or a request for another log, so the log being written (which
  grows) is downloaded up to a fixed end, whatever arrives meanwhile.
- LOG_REQUEST_END ends the transfer and the listing.
- LOG_ERASE removes every log but the one being written, and only while disarmed.

Listing and downloading also work while armed (ArduPilot refuses every log request then):
the budget below keeps the loop's cost small, and a tether has the bandwidth.  The answers
go to every station on the link, as all telemetry does.

**Never in the way of the control loop.** :meth:`OnboardLogs.handle` only queues (or says
why it refuses).  LOG_ENTRY and LOG_DATA go out from :meth:`OnboardLogs.service`, which
``Autopilot.process_gcs`` calls once: at most :data:`LOG_ENTRY_PER_CALL` LOG_ENTRY and
:data:`LOG_DATA_PER_CALL` LOG_DATA a call (ArduPilot likewise sends a bounded number per
loop), read with one short file read; the file is opened for that read and closed again, so
nothing is held open between calls (an erase, a fork of a lockstep vehicle).  LOG_DATA do
not go into the tlog being written: a download must not copy one log into the next.

**Bad input** (a missing log id, a list range whose start is after its end, more ranges than
the queue holds, an erase while armed) is refused with a reason in words through the node's
``refuse`` (counted in ``commands_refused``, said at most once a board second); it never
raises, and nothing here touches the motors.  A request for a missing log gets no LOG_DATA:
ArduPilot drops it silently, and a LOG_DATA with count 0 would tell a downloader the log is
empty (MAVProxy would then write an empty file and say "Finished").
"""

from __future__ import annotations

import os
import re
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from rovlink.endpoint import Endpoint
from rovlink.tlog import TlogWriter

#: The messages :meth:`OnboardLogs.handle` takes.
LOG_REQUESTS = frozenset({"LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_REQUEST_END",
                          "LOG_ERASE"})
LOG_NAME = re.compile(r"(\d{8})\.tlog")  #: a log's file name: its number, 8 digits
MAX_LOG_NUMBER = 0xFFFF  #: LOG_ENTRY.id is 16 bits
CHUNK_BYTES = 90  #: LOG_DATA.data holds 90 bytes
UINT32_MAX = 0xFFFFFFFF
#: LOG_DATA sent per :meth:`OnboardLogs.service` call, ≈ 0.1 ms of encoding on the
#: development machine.  The node calls it after each read of the board link: ≈ 130 times a
#: second with the SITL at 100 Hz (≈ 45 kB/s), 50 with the board silent (≈ 18 kB/s); in
#: lockstep once a frame (36 kB per simulated second).  MAVProxy keeps up with that without
#: losing a datagram on loopback; at 10 a call it loses some and asks again, at 20 it spends
#: longer asking again than it saves.
LOG_DATA_PER_CALL = 4
LOG_ENTRY_PER_CALL = 10  #: LOG_ENTRY sent per :meth:`OnboardLogs.service` call
MAX_QUEUED_RANGES = 64  #: LOG_REQUEST_DATA ranges waiting at once (MAVProxy sends ≤ 20)


class LogFolderFull(Exception):
    """The folder holds log 65535: no number is left for a new log."""


class LogFolder:
    """The numbered tlogs of one folder, and the one being written (module docstring).

    Parameters
    ----------
    path : path
        The folder (created by :meth:`start` if missing).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.current: int | None = None  #: number of the log being written, if any

    def path_of(self, number: int) -> Path:
        """The file of log ``number``."""
        return self.path / f"{number:08d}.tlog"

    def numbers(self) -> list[int]:
        """The numbers of the logs in the folder, ascending (none if it cannot be read)."""
        try:
            names = os.listdir(self.path)
        except OSError:
            return []
        found = []
        for name in names:
            m = LOG_NAME.fullmatch(name)
            if m and 1 <= int(m.group(1)) <= MAX_LOG_NUMBER:
                found.append(int(m.group(1)))
        return sorted(found)

    def start(self, clock: Callable[[], float] = time.time) -> TlogWriter:
        """Create the next log (the highest number present + 1) and return its writer.

        The file is created exclusively, so two autopilots started on one folder at once
        never share a number.

        Raises
        ------
        LogFolderFull
            When log 65535 exists.
        OSError
            When the folder cannot be created or written.
        """
        self.path.mkdir(parents=True, exist_ok=True)
        numbers = self.numbers()
        number = (numbers[-1] if numbers else 0) + 1
        while True:
            if number > MAX_LOG_NUMBER:
                raise LogFolderFull(f"{self.path} holds log {MAX_LOG_NUMBER}, the highest "
                                    "number MAVLink can name: erase or move its logs")
            try:
                with open(self.path_of(number), "xb"):
                    break
            except FileExistsError:  # another process took it meanwhile
                number += 1
        self.current = number
        return TlogWriter(self.path_of(number), clock=clock)

    def erase(self) -> tuple[int, int]:
        """Remove every log but the one being written; return (removed, could not remove)."""
        removed = failed = 0
        for number in self.numbers():
            if number == self.current:
                continue
            try:
                self.path_of(number).unlink()
                removed += 1
            except FileNotFoundError:
                pass
            except OSError:
                failed += 1
        return removed, failed


@dataclass
class _Transfer:
    """The log being downloaded: its size when the transfer started, and the byte ranges
    [ofs, end) still to send, in the order asked."""

    log_id: int
    size: int
    ranges: deque[tuple[int, int]] = field(default_factory=deque)


@dataclass
class _Listing:
    """LOG_ENTRY still to send: (id, time_utc s, size bytes) each, and the totals."""

    entries: deque[tuple[int, int, int]]
    num_logs: int
    last_log_num: int


class OnboardLogs:
    """MAVLink's log protocol over the ground-station link (module docstring).

    Parameters
    ----------
    folder : LogFolder or None
        The logs served; None when the autopilot keeps none (every list is then empty).
    link : Endpoint
        The ground-station link (answers go to every station on it).
    refuse : callable
        ``refuse(reason)``: count a refused request and say why (the node's
        ``refuse_input``: at most once a board second).
    say : callable
        ``say(text)``: a STATUSTEXT of what was done (an erase).
    """

    def __init__(self, folder: LogFolder | None, link: Endpoint,
                 refuse: Callable[[str], None], say: Callable[[str], None]) -> None:
        self.folder, self.link = folder, link
        self.refuse, self.say = refuse, say
        self._transfer: _Transfer | None = None
        self._listing: _Listing | None = None
        self.data_sent = 0  #: LOG_DATA sent so far
        self.bytes_sent = 0  #: log bytes in them

    @property
    def busy(self) -> bool:
        """Whether LOG_ENTRY or LOG_DATA are still to be sent."""
        return bool(self._listing or (self._transfer and self._transfer.ranges))

    # ---- requests ------------------------------------------------------------------------

    def handle(self, msg, armed: bool) -> None:
        """Take one LOG_REQUEST_LIST, LOG_REQUEST_DATA, LOG_REQUEST_END or LOG_ERASE (already
        known to be for this vehicle); ``armed`` says whether the vehicle is armed."""
        kind = msg.get_type()
        if kind == "LOG_REQUEST_LIST":
            self._request_list(msg.start, msg.end)
        elif kind == "LOG_REQUEST_DATA":
            self._request_data(msg.id, msg.ofs, msg.count)
        elif kind == "LOG_REQUEST_END":
            self._transfer = self._listing = None
        elif kind == "LOG_ERASE":
            self._erase(armed)

    def _request_list(self, start: int, end: int) -> None:
        if start > end:
            self.refuse(f"log list refused: start {start} > end {end}")
            return
        numbers = self.folder.numbers() if self.folder else []
        if not numbers:
            if self.folder is None:
                self.say("no onboard logs: rov autopilot --log-dir DIR")
            self._listing = _Listing(deque([(0, 0, 0)]), 0, 0)  # ArduPilot's "no logs"
            return
        entries = deque()
        for number in numbers:
            if start <= number <= end:
                size, mtime = self._stat(number)
                if size is not None:  # not erased since the folder was read
                    entries.append((number, mtime, size))
        if not entries:
            self.refuse(f"no logs in {start}..{end}; logs {numbers[0]}..{numbers[-1]}")
            return
        self._listing = _Listing(entries, len(numbers), numbers[-1])

    def _request_data(self, log_id: int, ofs: int, count: int) -> None:
        t = self._transfer
        if t is None or t.log_id != log_id:
            size, _ = self._stat(log_id) if self.folder else (None, 0)
            if size is None:
                self.refuse(f"no log {log_id}")
                return
            t = self._transfer = _Transfer(log_id, size)
        end = min(ofs + count, t.size)  # a count beyond the end means "to the end"
        if ofs >= end:  # at or past the end, or nothing asked: answered by a count of 0
            end = ofs
        if (ofs, end) in t.ranges or ofs < end and any(a <= ofs and end <= b
                                                       for a, b in t.ranges):
            return  # asked again before it went out: once is enough
        if len(t.ranges) >= MAX_QUEUED_RANGES:
            self.refuse(f"log request refused: {MAX_QUEUED_RANGES} already queued")
            return
        t.ranges.append((ofs, end))

    def _erase(self, armed: bool) -> None:
        if armed:
            self.refuse("log erase refused: disarm first")
            return
        if self.folder is None:
            self.refuse("log erase refused: no onboard logs kept")
            return
        self._transfer = self._listing = None
        removed, failed = self.folder.erase()
        kept = f"; log {self.folder.current} kept" if self.folder.current else ""
        if failed:
            self.refuse(f"erased {removed} logs; {failed} could not be removed")
        else:
            self.say(f"erased {removed} logs{kept}")

    def _stat(self, number: int) -> tuple[int | None, int]:
        """(size in bytes, modification time in s) of log ``number``; size None if missing."""
        if not 1 <= number <= MAX_LOG_NUMBER:
            return None, 0
        try:
            st = self.folder.path_of(number).stat()
        except OSError:
            return None, 0
        return min(st.st_size, UINT32_MAX), min(max(int(st.st_mtime), 0), UINT32_MAX)

    # ---- answers -------------------------------------------------------------------------

    def service(self) -> int:
        """Send what is due, within this call's budget; return the messages sent."""
        sent = 0
        listing = self._listing
        while listing is not None and listing.entries and sent < LOG_ENTRY_PER_CALL:
            number, mtime, size = listing.entries.popleft()
            self.link.send(self.link.mav.log_entry_encode(number, listing.num_logs,
                                                          listing.last_log_num, mtime, size))
            sent += 1
        if listing is not None and not listing.entries:
            self._listing = None
        t = self._transfer
        if t is not None and t.ranges:
            try:
                sent += self._send_data(t)
            except OSError as e:  # the file went away or cannot be read: say so, stop
                self._transfer = None
                self.refuse(f"log {t.log_id} transfer stopped: {e.strerror or e}")
        return sent

    def _send_data(self, t: _Transfer) -> int:
        """Up to LOG_DATA_PER_CALL LOG_DATA from the head of the queue on; return how many."""
        budget = LOG_DATA_PER_CALL
        with open(self.folder.path_of(t.log_id), "rb") as f:
            while budget > 0 and t.ranges:
                ofs, end = t.ranges[0]
                if ofs >= end:  # at or beyond the end: count 0 tells the downloader
                    self._data(t.log_id, ofs, b"")
                    t.ranges.popleft()
                    budget -= 1
                    continue
                f.seek(ofs)
                wanted = min(end - ofs, budget * CHUNK_BYTES)
                data = f.read(wanted)
                for i in range(0, len(data), CHUNK_BYTES):
                    self._data(t.log_id, ofs + i, data[i:i + CHUNK_BYTES])
                    budget -= 1
                ofs += len(data)
                if len(data) < wanted:  # shorter than when the transfer started: its end now
                    if len(data) % CHUNK_BYTES == 0:
                        self._data(t.log_id, ofs, b"")
                        budget -= 1
                    t.ranges.popleft()
                elif ofs >= end:
                    t.ranges.popleft()
                else:
                    t.ranges[0] = (ofs, end)
        return LOG_DATA_PER_CALL - budget

    def _data(self, log_id: int, ofs: int, data: bytes) -> None:
        msg = self.link.mav.log_data_encode(log_id, ofs, len(data),
                                            data.ljust(CHUNK_BYTES, b"\0"))
        self.link.send(msg, logged=False)  # not into the log being written (module docstring)
        self.data_sent += 1
        self.bytes_sent += len(data)


