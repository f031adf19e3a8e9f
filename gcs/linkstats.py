"""A link's statistics: messages per second and sequence-number losses, over a sliding window."""

from __future__ import annotations

import collections
import math

from rovlink.protocol import mavlink

#: Records that only a tlog holds, with a sequence of their own (rovlink.tlog.TlogOnly).
_TLOG_ONLY_IDS = frozenset({mavlink.MAVLINK_MSG_ID_ROV_CHANGE,
                            mavlink.MAVLINK_MSG_ID_ROV_STATION_EVENT})


class LinkStats:
    """Messages per second and sequence-number losses, over a sliding window.

    Parameters
    ----------
    window_s : float
        Length of the window, s.
    bucket_s : float
        Resolution, s.
    """

    def __init__(self, window_s: float = 5.0, bucket_s: float = 0.25) -> None:
        self.bucket_s = bucket_s
        self._buckets: collections.deque[list[float]] = collections.deque(
            maxlen=int(round(window_s / bucket_s)))
        self._last_seq: dict[int, int] = {}  #: component id → last sequence number
        self.received = 0  #: messages since the start
        self.lost = 0  #: messages missing from the sequence numbers since the start

    def clear(self) -> None:
        """Forget every count."""
        self._buckets.clear()
        self._last_seq.clear()
        self.received = self.lost = 0

    def heard(self, msg, t_s: float) -> None:
        """Count one message received at ``t_s``.  A process's own tlog records (ROV_CHANGE,
        ROV_STATION_EVENT: :class:`rovlink.tlog.TlogOnly`) never went on a link and count
        their own sequence: they count neither as received nor as a gap."""
        if msg.get_msgId() in _TLOG_ONLY_IDS:
            return
        comp, seq = msg.get_srcComponent(), msg.get_seq()
        last = self._last_seq.get(comp)
        gap = 0 if last is None else (seq - last - 1) % 256
        if gap > 128:  # a restarted sender or a duplicate, not 129+ losses in a row
            gap = 0
        self._last_seq[comp] = seq
        self.received += 1
        self.lost += gap
        start = math.floor(t_s / self.bucket_s) * self.bucket_s
        if not self._buckets or self._buckets[-1][0] != start:
            self._buckets.append([start, 0, 0])
        b = self._buckets[-1]
        b[1] += 1
        b[2] += gap

    def rate_hz(self, now_s: float, span_s: float = 1.0) -> float:
        """Messages per second over the last ``span_s`` s before ``now_s``."""
        n = sum(b[1] for b in self._buckets if b[0] > now_s - span_s - self.bucket_s)
        return n / span_s

    def loss_pct(self, now_s: float) -> float:
        """Lost messages in the window before ``now_s``, % of those sent (NaN when nothing
        came in it).  Only buckets inside the window count, so the figure is of that moment
        (a playback paused or moved elsewhere) and not of whatever arrived last."""
        since = now_s - self.bucket_s * self._buckets.maxlen
        recent = [b for b in self._buckets if since < b[0] <= now_s]
        got = sum(b[1] for b in recent)
        lost = sum(b[2] for b in recent)
        return math.nan if got + lost == 0 else 100.0 * lost / (got + lost)
