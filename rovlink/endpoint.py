"""MAVLink over a transport: encode, decode, count what was bad, log both directions.

pymavlink's generated parser does the decoding and the CRC checks.  One thing is
added around it: when a frame fails (bad CRC, wrong length, unknown id) the
parser would drop every byte the false frame claimed, and with them any valid
frame that starts inside; :class:`FrameParser` hands those bytes back, less the
false start byte, so every valid frame in a noisy stream still comes out.

:class:`Endpoint` encodes and decodes with :mod:`rovlink.fastcodec`, which does the
same as pymavlink (and :class:`FrameParser`) several times faster and falls back to
pymavlink for MAVLink 1 and signed frames.  :class:`FrameParser` stays here as the
reference the fast parser is tested against.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path

from rovlink import fastcodec
from rovlink.fastcodec import FastParser, too_long
from rovlink.fastcodec import bad_kind as _bad_kind
from rovlink.links import Transport
from rovlink.protocol import mavlink
from rovlink.tlog import TlogWriter

_PREFIX_JUNK = "Bad prefix"


class FrameParser:
    """Bytes in, valid messages out; everything else counted in :attr:`bad`.

    Parameters
    ----------
    mav : mavlink.MAVLink
        The generated protocol object to parse with (it also holds signing state).
    """

    def __init__(self, mav: mavlink.MAVLink) -> None:
        self.mav = mav
        mav.robust_parsing = True  # bad frames come back as BAD_DATA, never as exceptions
        self.bad: Counter[str] = Counter()  #: counts by kind: junk, crc, unknown_id, length, …
        self.junk_bytes = 0  #: bytes between frames that started no frame at all

    def feed(self, data: bytes) -> list:
        """Parse ``data`` (any chunking) and return the valid messages completed by it."""
        out = []
        mav = self.mav
        try:
            m = mav.parse_char(data)
            while m is not None:
                refused = isinstance(m, mavlink.MAVLink_bad_data | mavlink.MAVLink_unknown)
                if refused and getattr(m, "reason", "") == _PREFIX_JUNK:
                    self.junk_bytes += len(m.data)
                elif refused or too_long(m.get_msgbuf()):
                    # An unknown id has no CRC seed to check, so it is as likely noise.  A
                    # payload longer than its message is refused for its length first, as the
                    # C parser does, which looks at the length before the CRC.
                    kind = (_bad_kind(str(getattr(m, "reason", "unknown MAVLink message ID")))
                            if refused else "length")
                    if kind in ("crc", "signature") and too_long(m.get_msgbuf()):
                        kind = "length"
                    self.bad[kind] += 1
                    # Rescan from the byte after the false start (see the module docstring).
                    mav.buf = bytearray(m.get_msgbuf()[1:]) + mav.buf[mav.buf_index :]
                    mav.buf_index = 0
                    mav.expected_length = mavlink.HEADER_LEN_V1 + 2
                else:
                    out.append(m)
                m = mav.parse_char(b"")
        except Exception as e:  # pymavlink has raised on garbage before; never let it out
            self.bad["exception:" + type(e).__name__] += 1
            mav.buf = bytearray()
            mav.buf_index = 0
            mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        return out

    @property
    def bad_frames(self) -> int:
        """Frames refused so far (all kinds but junk bytes)."""
        return sum(self.bad.values())


class Endpoint:
    """One end of a MAVLink link: a transport, our identity, counters and an optional tlog.

    Parameters
    ----------
    transport : Transport
        Where the bytes go.
    system_id, component_id : int
        Our MAVLink identity, put in every frame we send.
    tlog : TlogWriter or path, optional
        Log of both directions.  A path opens a writer on it.
    clock : callable, optional
        Time source for the tlog (s since the epoch), for simulated time.

    Examples
    --------
    >>> ep = Endpoint(transport, 1, 1)
    >>> ep.send(ep.mav.heartbeat_encode(12, 0, 0, 0, 4))
    >>> for msg in ep.recv(timeout_s=0.1): ...
    """

    def __init__(
        self,
        transport: Transport,
        system_id: int,
        component_id: int,
        tlog: TlogWriter | str | Path | None = None,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.transport = transport
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.parser = FastParser(self.mav)
        if isinstance(tlog, str | Path):
            tlog = TlogWriter(tlog, clock) if clock else TlogWriter(tlog)
        self.tlog = tlog
        self.sent = 0
        self.received = 0

    @property
    def system_id(self) -> int:
        """Our MAVLink system id."""
        return self.mav.srcSystem

    def send(self, msg, logged: bool = True) -> bytes:
        """Pack ``msg`` (from a ``self.mav.*_encode`` call), send and log it; return the frame.

        The header sequence number then advances, as pymavlink's ``mav.send`` does.
        ``logged=False`` keeps it out of the tlog (the onboard logs' LOG_DATA, which would
        otherwise copy every downloaded log into the one being written).
        """
        return self._sent(fastcodec.pack(self.mav, msg), logged)

    def send_values(self, packer, *values) -> bytes:
        """Send the message a :func:`rovlink.fastcodec.frame_packer` makes of ``values``.

        The same as ``send(mav.<name>_encode(*values))`` on the wire, without building the
        message object: for what goes out every frame.
        """
        return self._sent(packer(self.mav, *values))

    def _sent(self, frame: bytes, logged: bool = True) -> bytes:
        mav = self.mav
        mav.seq = (mav.seq + 1) % 256
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(frame)
        self.transport.write(frame)
        if self.tlog is not None and logged:
            self.tlog.write(frame)
        self.sent += 1
        return frame

    def recv(self, timeout_s: float = 0.0, only=None) -> list:
        """Messages that arrived, waiting up to ``timeout_s`` s for the first bytes.

        ``only`` (message ids) returns just those, the others checked and counted but not
        built (:meth:`rovlink.fastcodec.FastParser.feed`); with a tlog every message is
        built, to be logged.
        """
        data = self.transport.read(timeout_s)
        if not data:
            return []
        if only is not None and self.tlog is None:
            skipped = self.parser.skipped
            msgs = self.parser.feed(data, only)
            self.received += len(msgs) + self.parser.skipped - skipped
            return msgs
        msgs = self.parser.feed(data)
        self.received += len(msgs)
        if self.tlog is not None:
            for m in msgs:
                self.tlog.write(bytes(m.get_msgbuf()))
        return msgs if only is None else [m for m in msgs if m.get_msgId() in only]

    def recv_each(self, timeout_s: float = 0.0) -> Iterator:
        """The messages that arrived, as :meth:`recv`, one at a time, each logged as it is
        taken: the tlog then has what arrived in the order the caller handled it, between what
        the caller sent and logged meanwhile (a reply is logged before the next message)."""
        data = self.transport.read(timeout_s)
        if not data:
            return
        msgs = self.parser.feed(data)
        self.received += len(msgs)
        tlog = self.tlog
        for m in msgs:
            if tlog is not None:
                tlog.write(bytes(m.get_msgbuf()))
            yield m

    def close(self) -> None:
        """Close the transport and the tlog."""
        self.transport.close()
        if self.tlog is not None:
            self.tlog.close()
