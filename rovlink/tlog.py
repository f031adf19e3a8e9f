"""Telemetry logs in the tlog format that MAVProxy, QGroundControl and mavlogdump read.

A tlog is a plain sequence of records, each an 8-byte big-endian timestamp in
microseconds since the Unix epoch followed by one raw MAVLink frame.  Both
directions of a link go into the same file.

The writer flushes at least once a second from a background thread, so a
process that is killed loses at most the last second.  The reader yields
``(t_s, msg)`` pairs, skips damage (a truncated tail, a corrupt record) and
reports where it was, as byte offsets, in :attr:`TlogReader.damage`.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from rovlink import fastcodec
from rovlink.protocol import mavlink

_STAMP = struct.Struct(">Q")
MAGIC_V1, MAGIC_V2 = 0xFE, 0xFD
FLUSH_PERIOD_S = 0.5


class TlogWriter:
    """Append MAVLink frames with timestamps to a tlog file.

    Parameters
    ----------
    path : path
        File to create (its folder is created too).  An existing file is appended to.
    clock : callable, optional
        Returns the time in s since the epoch; a lockstep simulator passes its own
        so that the log keeps simulated timing.  Default: ``time.time``.
    """

    def __init__(self, path: str | Path, clock: Callable[[], float] = time.time) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "ab")  # noqa: SIM115 - closed in close()
        self._clock = clock
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self.records = 0
        self._flusher = threading.Thread(target=self._flush_loop, name="tlog-flush", daemon=True)
        self._flusher.start()

    def write(self, frame: bytes, t_s: float | None = None) -> None:
        """Log one raw frame, stamped ``t_s`` (s since the epoch) or the clock's now."""
        stamp = _STAMP.pack(int((self._clock() if t_s is None else t_s) * 1e6))
        with self._lock:
            if not self._file.closed:
                self._file.write(stamp + frame)
                self.records += 1

    def flush(self) -> None:
        """Push buffered records to the operating system."""
        with self._lock:
            if not self._file.closed:
                self._file.flush()

    def _flush_loop(self) -> None:
        while not self._closed.wait(FLUSH_PERIOD_S):
            self.flush()

    def close(self) -> None:
        """Flush and close; further writes are ignored."""
        self._closed.set()
        with self._lock:
            if not self._file.closed:
                self._file.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class TlogOnly:
    """A process's own records, written into its tlog only and never sent on a link, each
    packed with a MAVLink header sequence number of their own.

    A link's sequence numbers tell a receiver (and a reader of the tlog) how many of the
    sender's frames were lost; a record that never went out must not take one of them, or every
    record would read as a frame lost on the link.  The autopilot's ROV_CHANGE records
    (``autopilot.changes``) and a station's ROV_STATION_EVENT records (``gcs.link``) are such
    records.

    Parameters
    ----------
    system_id, component_id : int
        The header's ids: the writer's own, as on its link.

    Attributes
    ----------
    mav : mavlink.MAVLink
        Encodes the records (``mav.rov_change_encode(...)``) and counts their sequence.
    """

    def __init__(self, system_id: int, component_id: int) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)

    def write(self, tlog: TlogWriter, msg, t_s: float | None = None) -> bytes:
        """Pack ``msg`` with the next sequence number and write it into ``tlog``.

        Parameters
        ----------
        tlog : TlogWriter
        msg : MAVLink message
            From a ``self.mav.*_encode`` call.
        t_s : float, optional
            Its stamp, s since the Unix epoch (default: the tlog's clock).

        Returns
        -------
        bytes
            The frame written.
        """
        mav = self.mav
        frame = fastcodec.pack(mav, msg)
        tlog.write(frame, t_s)
        mav.seq = (mav.seq + 1) % 256  # as pymavlink's send advances it after packing
        return frame


@dataclass
class Damage:
    """A stretch of a tlog that held no valid record."""

    offset: int  #: byte offset where the damage starts
    length: int  #: bytes skipped
    reason: str

    def __str__(self) -> str:
        return f"byte {self.offset}: {self.length} bytes skipped ({self.reason})"


def _frame_length(buf: bytes | memoryview, i: int) -> int:
    """Length of the MAVLink frame starting at ``buf[i]``, or 0 if it is not a start byte."""
    magic = buf[i]
    if magic == MAGIC_V2:
        signed = buf[i + 2] & 0x01 if i + 2 < len(buf) else 0
        return 12 + buf[i + 1] + (13 if signed else 0) if i + 1 < len(buf) else 0
    if magic == MAGIC_V1:
        return 8 + buf[i + 1] if i + 1 < len(buf) else 0
    return 0


@dataclass
class TlogReader:
    """Iterate over the ``(t_s, msg)`` records of a tlog, surviving damage.

    Parameters
    ----------
    path : path
        The tlog.
    only : set of int, optional
        Message ids to decode.  Other valid records are CRC-checked and skipped (counted in
        :attr:`skipped`), which makes a tool that needs a few message types several times
        faster.  Default: decode everything.

    Notes
    -----
    A record is accepted when its frame's CRC is valid.  After a bad record the
    reader slides forward byte by byte until a valid record starts again, and
    logs the skipped stretch in :attr:`damage`.  Frames of message ids this
    dialect does not know are counted in :attr:`unknown` and skipped; inside a
    damaged stretch they cannot be told from garbage and count as damage.
    """

    path: str | Path
    only: set[int] | frozenset[int] | None = None
    damage: list[Damage] = field(default_factory=list)
    unknown: int = 0
    count: int = 0
    skipped: int = 0

    def __iter__(self) -> Iterator[tuple[float, object]]:
        data = Path(self.path).read_bytes()
        mav = mavlink.MAVLink(None)  # no signing key: signed frames are read unchecked
        i, n = 0, len(data)
        bad_start: int | None = None
        only = self.only
        frame_id = fastcodec.frame_id_if_valid
        while i + 8 < n:
            length = _frame_length(data, i + 8)
            msg = None
            if length and i + 8 + length <= n:
                frame = data[i + 8 : i + 8 + length]
                if only is not None:
                    msgid = frame_id(frame)
                    if msgid >= 0 and msgid not in only:
                        if bad_start is not None:
                            self._damaged(bad_start, i, "corrupt record")
                            bad_start = None
                        i += 8 + length
                        self.skipped += 1
                        continue
                msg = self._decode(mav, frame)
                if bad_start is not None and msg.__class__ is str:
                    # Inside damage a frame of an unknown id proves nothing (no CRC extra
                    # to check it by: a stray start byte in garbage reads as one): slide on.
                    msg = None
            if msg is None:
                if bad_start is None:
                    bad_start = i
                i += 1
                continue
            if bad_start is not None:
                self._damaged(bad_start, i, "corrupt record")
                bad_start = None
            i += 8 + length
            if msg.__class__ is str:  # "unknown" (a message class may override ==)
                self.unknown += 1
                continue
            self.count += 1
            yield _STAMP.unpack_from(data, i - 8 - length)[0] * 1e-6, msg
        if bad_start is not None or i < n:
            start = bad_start if bad_start is not None else i
            self._damaged(start, n, "truncated record at the end")

    def _damaged(self, start: int, end: int, reason: str) -> None:
        self.damage.append(Damage(start, end - start, reason))

    @staticmethod
    def _decode(mav, frame: bytes):
        """The frame's message, "unknown" for an id this dialect lacks, None if it is bad."""
        r = fastcodec.decode_frame_kind(frame, mav)
        if r.__class__ is str:
            return "unknown" if r == "unknown_id" else None
        return r


def read_tlog(path: str | Path) -> Iterator[tuple[float, object]]:
    """Shorthand for iterating a :class:`TlogReader` when the damage report is not needed."""
    return iter(TlogReader(path))
