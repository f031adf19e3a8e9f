"""Stream a recorded tlog to a ground station as the vehicle sent it, keeping the log's timing.

The frames go out byte for byte as they were recorded (nothing is re-encoded), one frame per
datagram, each at its recorded time after the first, divided by ``--speed``.  By default only
what a ground station would have received live is sent: the autopilot's telemetry and anything
else not on the board link or from a ground station.  ``--all`` sends every record, including
the board's raw frames, the motor commands and the simulator's ground truth.

Examples::

    rov replay dive.tlog                          # to udpout:127.0.0.1:14550, real time
    rov replay dive.tlog --speed 4 --start 60     # 4x faster, from 60 s into the log
    rov replay dive.tlog --to udp:10.0.0.5:14550 --speed 0   # as fast as possible
    rov replay dive.tlog --loop                   # over and over until Ctrl-C

Damage in the log (a corrupt record, a cut tail) is skipped and listed by byte offset at the
end.  Timing is measured on a monotonic clock: the replay sleeps until each record is due, so it
does not drift however long the log is; if it cannot keep up (``--speed 1000`` over a slow
link) it sends as fast as it can and says by how much it fell behind.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from rovcore import UserError
from rovlink.links import LinkError, Transport, UdpTransport, open_transport
from rovlink.protocol import COMP_BOARD, COMP_GCS, mavlink
from rovlink.tlog import Damage, TlogReader

#: Where a ground station listens by default (QGroundControl, MAVProxy, ``rov gcs``).
DEFAULT_TO = "udpout:127.0.0.1:14550"
#: The system id ground stations use by convention; their frames are not the vehicle's.
GCS_SYSID = 255
#: Messages the autopilot sends only on its board link: a ground station never saw them.
BOARD_LINK_IDS = frozenset({mavlink.MAVLINK_MSG_ID_ROV_MOTOR_COMMAND})
#: Records the autopilot writes only into its own tlog, on no link (its parameter changes and
#: calibrations, ROV_CHANGE): a ground station never saw them either.
TLOG_ONLY_IDS = frozenset({mavlink.MAVLINK_MSG_ID_ROV_CHANGE})
#: Log gaps longer than this (s of log time) are shortened to it by ``rov replay``: a tlog that
#: was appended to across sessions would otherwise have the replay sleep for hours.
DEFAULT_MAX_GAP_S = 10.0
PROGRESS_PERIOD_S = 0.25  #: how often the progress bar and the drain of replies run, wall s
SLEEP_MIN_S = 0.001  #: shorter waits are not slept: a frame up to 1 ms early, a cheaper loop
_FAST_CHECK_EVERY = 256  #: at --speed 0, look at the clock only every this many records


def is_gcs_traffic(msg) -> bool:
    """True for what a ground station received live from the vehicle.

    Parameters
    ----------
    msg : MAVLink message
        A decoded record of the log (its header gives the source).

    Returns
    -------
    bool
        False for frames from the board (component ``COMP_BOARD``: raw sensors, board status,
        the simulator's ground truth), from a ground station (component ``COMP_GCS``, system
        255, or a HEARTBEAT of type GCS), for what the autopilot sends only to the board
        (:data:`BOARD_LINK_IDS`) and for what it writes only into its tlog
        (:data:`TLOG_ONLY_IDS`); True for everything else.
    """
    if msg.get_srcComponent() in (COMP_BOARD, COMP_GCS) or msg.get_srcSystem() == GCS_SYSID:
        return False
    msg_id = msg.get_msgId()
    if msg_id in BOARD_LINK_IDS or msg_id in TLOG_ONLY_IDS:
        return False
    return not (msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT and msg.type == mavlink.MAV_TYPE_GCS)


@dataclass
class ReplayStats:
    """What one :func:`replay` call did.  Times in s."""

    records: int = 0  #: valid records read (every pass)
    sent: int = 0  #: frames written to the transport
    bytes_sent: int = 0
    passes: int = 0  #: complete passes over the log
    replayed_s: float = 0.0  #: log time covered by the frames sent, every pass, gaps shortened
    wall_s: float = 0.0  #: from the first frame sent to the last, on the replay's clock
    slept_s: float = 0.0  #: the sum of the waits asked of ``sleep``
    behind_max_s: float = 0.0  #: the furthest a frame went out after its due time
    gaps_cut: int = 0  #: log gaps longer than ``max_gap_s`` that were shortened
    unknown: int = 0  #: records of message ids this dialect does not know (not sent)
    damage: list[Damage] = field(default_factory=list)  #: from the first pass
    log_start_unix_s: float | None = None  #: stamp of the log's first record, s since the epoch


#: ``progress(fraction, log_s, stats)``: fraction 0..1 of the pass done, log time replayed so
#: far (s after the log's first record), the running :class:`ReplayStats`.
ProgressFn = Callable[[float, float, ReplayStats], None]


def replay(path: str | Path, transport: Transport, speed: float = 1.0, *,
           start_s: float = 0.0, end_s: float | None = None, send_all: bool = False,
           passes: int = 1, max_gap_s: float | None = None,
           clock: Callable[[], float] = time.monotonic,
           sleep: Callable[[float], None] = time.sleep,
           progress: ProgressFn | None = None,
           stats: ReplayStats | None = None) -> ReplayStats:
    """Send the frames of a tlog to ``transport`` at their recorded pace.

    Parameters
    ----------
    path : path
        The tlog.
    transport : Transport
        Where the frames go, one ``write`` per frame.  Replies (a GCS's heartbeats) are read
        and dropped a few times a second, which also lets a ``udpin`` transport learn its peer.
    speed : float
        Log seconds per wall second: 1 real time, 4 four times faster, 0 as fast as possible.
    start_s, end_s : float, optional
        Send only the records from ``start_s`` to ``end_s``, s after the log's first record.
    send_all : bool
        Send every record; default only :func:`is_gcs_traffic`.
    passes : int
        How many times to play the log; 0 = until interrupted.
    max_gap_s : float, optional
        Wait at most this long (s of log time) between two frames; default: keep every gap.
    clock, sleep : callable
        Monotonic time in s and a wait of s; tests pass fakes so that nothing really sleeps.
    progress : callable, optional
        Called every :data:`PROGRESS_PERIOD_S` of ``clock`` time and at the end of each pass
        (see :data:`ProgressFn`).
    stats : ReplayStats, optional
        Filled in place (and returned), so that a caller interrupted by Ctrl-C during
        ``passes=0`` still has the counts.

    Returns
    -------
    ReplayStats

    Raises
    ------
    UserError
        The file cannot be read, holds no valid record, or nothing in it passes the filters.
    KeyboardInterrupt
        Passed on (``stats`` then holds what was done).

    Notes
    -----
    The due time of each frame is the sum of the log's gaps since the pass's first frame,
    divided by ``speed``, measured from ``clock()`` at that first frame: absolute, so sleeping
    late never accumulates into drift.  A stamp earlier than the one before (a clock step in
    the recording) counts as no gap.
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"cannot open {path}: no such file")
    try:  # fail here with a clear line, not halfway through with a transport open
        with open(path, "rb"):
            size = path.stat().st_size
    except OSError as e:
        raise UserError(f"cannot read {path}: {e.strerror}") from None
    stats = stats if stats is not None else ReplayStats()
    first_wall: float | None = None
    while passes <= 0 or stats.passes < passes:
        reader = TlogReader(path)
        wall0: float | None = None  # clock() when the pass's first frame went out
        due = 0.0  # wall s after wall0 when the next frame is due
        prev_rel: float | None = None  # log time of the previous frame sent, s
        rel = 0.0
        consumed = 0  # bytes of the file behind us: the progress bar's measure
        next_tick = -math.inf
        k = 0
        try:
            for t, msg in reader:
                buf = msg.get_msgbuf()
                consumed += 8 + len(buf)
                if stats.log_start_unix_s is None:
                    stats.log_start_unix_s = t
                rel = t - stats.log_start_unix_s
                if rel < start_s:
                    continue
                if end_s is not None and rel > end_s:
                    break
                if not send_all and not is_gcs_traffic(msg):
                    continue
                if prev_rel is not None and rel > prev_rel:  # a backward step is no gap
                    gap = rel - prev_rel
                    if max_gap_s is not None and gap > max_gap_s:
                        gap = max_gap_s
                        stats.gaps_cut += 1
                    stats.replayed_s += gap
                    due += gap / speed if speed > 0 else 0.0
                prev_rel = rel
                k += 1
                if speed > 0 or wall0 is None or k % _FAST_CHECK_EVERY == 0:
                    now = clock()
                    if wall0 is None:
                        wall0 = now
                        first_wall = now if first_wall is None else first_wall
                    if speed > 0:
                        wait = wall0 + due - now
                        if wait >= SLEEP_MIN_S:
                            sleep(wait)
                            stats.slept_s += wait
                        elif -wait > stats.behind_max_s:
                            stats.behind_max_s = -wait
                    if now >= next_tick:
                        next_tick = now + PROGRESS_PERIOD_S
                        transport.read()  # drop replies; a udpin transport learns its peer
                        if progress is not None:
                            progress(_fraction(consumed, size, rel, start_s, end_s), rel, stats)
                transport.write(buf)
                stats.sent += 1
                stats.bytes_sent += len(buf)
        finally:
            stats.records += reader.count
            if stats.passes == 0:
                stats.damage = list(reader.damage)
                stats.unknown = reader.unknown
            if first_wall is not None:
                stats.wall_s = clock() - first_wall
        if reader.count == 0:
            raise UserError(f"no valid MAVLink record in {path} ({size} bytes); is it a tlog?")
        if prev_rel is None:
            raise UserError(_nothing_sent(path, start_s, end_s, rel, send_all))
        stats.passes += 1
        if progress is not None:
            progress(1.0, rel, stats)
    return stats


def _fraction(consumed: int, size: int, rel: float, start_s: float, end_s: float | None
              ) -> float:
    if end_s is not None:
        return min(1.0, max(0.0, (rel - start_s) / max(end_s - start_s, 1e-9)))
    return min(1.0, consumed / max(size, 1))


def _nothing_sent(path: Path, start_s: float, end_s: float | None, last_rel: float,
                  send_all: bool) -> str:
    if start_s > last_rel:
        return f"--start {start_s:g} s is past the end of {path} ({last_rel:.1f} s long)"
    if end_s is not None and end_s < start_s:
        return f"--end {end_s:g} s is before --start {start_s:g} s"
    which = "" if send_all else " from the vehicle (--all sends the board's and the GCS's too)"
    return f"no records{which} between {start_s:g} s and {last_rel:.1f} s of {path}"


class ProgressBar:
    """A one-line text progress bar, redrawn in place with a carriage return.

    Parameters
    ----------
    stream : text stream
        Where to draw it (``sys.stderr``).
    width : int
        Characters between the brackets.
    """

    def __init__(self, stream: TextIO, width: int = 30) -> None:
        self.stream = stream
        self.width = width
        self._drawn = False

    def update(self, fraction: float, log_s: float, stats: ReplayStats) -> None:
        """Redraw: share done, log time replayed (s), frames sent (a :data:`ProgressFn`)."""
        n = round(max(0.0, min(1.0, fraction)) * self.width)
        bar = "#" * n + "." * (self.width - n)
        self.stream.write(f"\r[{bar}] {fraction * 100:3.0f}%  log {log_s:7.1f} s  "
                          f"{stats.sent} frames")
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        """End the bar's line, so that what follows starts on a fresh one."""
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False


def format_damage(damage: list[Damage]) -> list[str]:
    """Lines for a damage report: one per skipped stretch, with its byte offset."""
    if not damage:
        return []
    skipped = sum(d.length for d in damage)
    return [f"tlog damage: {len(damage)} stretch(es), {skipped} bytes skipped:"] + [
        f"  {d}" for d in damage]


def _gcs_address(address: str) -> str:
    """``udp:HOST:PORT`` means send there, as pymavlink's output connections read it."""
    kind, sep, rest = address.partition(":")
    return f"udpout:{rest}" if kind == "udp" and sep else address


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``rov replay`` options."""
    p.add_argument("log", metavar="LOG.tlog", help="the tlog to play")
    p.add_argument("--to", default=DEFAULT_TO, metavar="ADDRESS",
                   help=f"where to send (default {DEFAULT_TO}; udp:HOST:PORT = udpout, "
                        "udpin:HOST:PORT waits for a GCS to send first, or a serial port)")
    p.add_argument("--speed", type=float, default=1.0, metavar="X",
                   help="times real time (default 1; 0 = as fast as possible)")
    p.add_argument("--start", type=float, default=0.0, metavar="S",
                   help="begin S seconds after the log's first record")
    p.add_argument("--end", type=float, default=None, metavar="S",
                   help="stop S seconds after the log's first record")
    p.add_argument("--all", action="store_true",
                   help="send every record (board frames, motor commands, ground truth, the "
                        "GCS's own frames), not only what a GCS received")
    p.add_argument("--loop", action="store_true", help="play over and over until Ctrl-C")
    p.add_argument("--max-gap", type=float, default=DEFAULT_MAX_GAP_S, metavar="S",
                   help=f"shorten longer pauses in the log to S seconds "
                        f"(default {DEFAULT_MAX_GAP_S:g}; 0 keeps every pause)")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="no progress bar and no summary (damage is still reported)")


def _check(args: argparse.Namespace) -> None:
    for name in ("speed", "start", "end", "max_gap"):
        v = getattr(args, name)
        if v is not None and (not math.isfinite(v) or v < 0):
            raise UserError(f"--{name.replace('_', '-')} must be a number >= 0, not {v:g}")
    if args.end is not None and args.end <= args.start:
        raise UserError(f"--end {args.end:g} must be after --start {args.start:g}")


def run(args: argparse.Namespace) -> int:
    """``rov replay``: see the module docstring."""
    _check(args)
    path = Path(args.log)
    if not path.is_file():
        raise UserError(f"cannot open {path}: no such file")
    try:
        transport = open_transport(_gcs_address(args.to))
    except LinkError as e:
        raise UserError(str(e)) from None
    bar = ProgressBar(sys.stderr) if not args.quiet and sys.stderr.isatty() else None
    stats = ReplayStats()
    interrupted = False
    try:
        if isinstance(transport, UdpTransport) and transport.listen:
            wait_for_peer(transport)
        replay(path, transport, args.speed, start_s=args.start, end_s=args.end,
               send_all=args.all, passes=0 if args.loop else 1, max_gap_s=args.max_gap or None,
               progress=bar.update if bar is not None else None, stats=stats)
    except KeyboardInterrupt:  # the usual end of --loop: still say what was sent
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        transport.close()
    if not args.quiet:
        print(summary(path, transport.name, args.speed, stats))
    for line in format_damage(stats.damage):
        print(line)
    return 130 if interrupted else 0


def wait_for_peer(transport: UdpTransport, stream: TextIO = sys.stderr) -> None:
    """Block until a ground station has sent something to a listening UDP transport.

    A ``udpin`` transport only knows where to send once a peer has spoken (QGroundControl
    and MAVProxy send heartbeats as soon as they connect); Ctrl-C gives up.
    """
    print(f"waiting for a ground station to send to {transport.name} ...", file=stream)
    while not transport.peers:
        transport.read(0.5)


def summary(path: Path, to: str, speed: float, stats: ReplayStats) -> str:
    """What ``rov replay`` says when it is done, a few lines."""
    pace = "as fast as possible" if speed == 0 else f"speed {speed:g}"
    lines = [f"replayed {path} to {to}: {stats.sent} of {stats.records} records "
             f"({stats.bytes_sent} bytes), {stats.replayed_s:.1f} s of log in "
             f"{stats.wall_s:.1f} s ({pace})"]
    if stats.passes > 1:
        lines.append(f"  {stats.passes} passes")
    if speed > 0 and stats.behind_max_s > 0.1:
        lines.append(f"  fell behind the log's timing by up to {stats.behind_max_s:.2f} s")
    if stats.gaps_cut:
        lines.append(f"  {stats.gaps_cut} pause(s) in the log shortened (--max-gap)")
    if stats.unknown:
        lines.append(f"  {stats.unknown} records of unknown message ids not sent")
    return "\n".join(lines)
