"""Offline-tool speed on one simulated dive's tlog: parsing, and the replay loop.

Prints ``key=value`` lines:

- ``log_records``, ``log_bytes``, ``log_sim_s``: the log (61 s of lockstep SITL, armed in
  ALT_HOLD with LQ after 1 s: the board link, the GCS telemetry and the ground truth);
- ``tlog_parse_msgs_per_s``: :class:`rovlink.tlog.TlogReader` over it, messages per second
  (goal: at least 100 000);
- ``pymavlink_parse_msgs_per_s``: pymavlink's own tlog reader
  (``mavutil.mavlink_connection(path)`` and a ``recv_match()`` loop) on the same file;
- ``tlog_parse_speedup``: the ratio of the two;
- ``replay_frames_per_s``: :func:`logtools.replay.replay` at ``speed=0`` into an
  in-memory link, default filter (what a GCS receives), frames sent per second;
- ``reestimate_rtf``: :func:`autopilot.offline.reestimate.reestimate` over it, seconds of log per
  wall second (goal: at least 200), and ``reestimate_frame_us``, per board frame.

Each figure is the median of a few runs.  Run: ``.venv/bin/python bench/replay_speed.py``
"""

from __future__ import annotations

import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from autopilot.lockstep import Lockstep
from logtools.replay import replay
from rovlink.links import MemoryTransport
from rovlink.protocol import mavlink
from rovlink.tlog import TlogReader

SIM_S = 60.0
REPEATS = 5
PYMAVLINK_REPEATS = 3  # five times slower: fewer runs keep the bench short


def make_log(path: Path) -> Path:
    """A dive's tlog as Lockstep writes it: 1 s disarmed, then SIM_S s in ALT_HOLD with LQ."""
    loop = Lockstep(gcs_log=False, tlog=path)
    loop.run(1)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, ctl_type=1)
    loop.run(SIM_S)
    loop.close()
    return path


def median_rate(run: Callable[[], int], repeats: int = REPEATS) -> float:
    """Median over ``repeats`` of (the count ``run()`` returns) / (its time), per second."""
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        n = run()
        rates.append(n / (time.perf_counter() - t0))
    return statistics.median(rates)


def parse_figures(log: Path) -> dict[str, str]:
    """The log's size and both parsers' rates over it."""
    from pymavlink import mavutil

    # pymavlink reads with the dialect set in mavutil; ours is generated, not one of its own.
    mavutil.mavlink = mavlink

    def ours() -> int:
        n = 0
        for _ in TlogReader(log):
            n += 1
        return n

    def theirs() -> int:
        conn = mavutil.mavlink_connection(str(log))
        n = 0
        while (m := conn.recv_match()) is not None:
            if m.get_type() != "BAD_DATA":
                n += 1
        conn.close()
        return n

    n_ours, n_theirs = ours(), theirs()
    if n_ours != n_theirs:  # different work would make the ratio meaningless
        raise RuntimeError(f"TlogReader read {n_ours} messages, pymavlink {n_theirs}")
    reader = TlogReader(log)
    stamps = [t for t, _ in reader]
    rate_ours = median_rate(ours)
    rate_theirs = median_rate(theirs, PYMAVLINK_REPEATS)
    return {
        "log_records": str(n_ours),
        "log_bytes": str(log.stat().st_size),
        "log_sim_s": f"{stamps[-1] - stamps[0]:.1f}",
        "tlog_parse_msgs_per_s": f"{rate_ours:.0f}",
        "pymavlink_parse_msgs_per_s": f"{rate_theirs:.0f}",
        "tlog_parse_speedup": f"{rate_ours / rate_theirs:.2f}",
    }


def replay_figures(log: Path) -> dict[str, str]:
    """The replay loop flat out, into a memory link that is drained as it fills."""

    def run() -> int:
        out, sink = MemoryTransport.pair("replay")
        stats = replay(log, out, speed=0)
        sink.read()
        return stats.sent

    return {"replay_frames_per_s": f"{median_rate(run):.0f}"}


def reestimate_figures(log: Path) -> dict[str, str]:
    """``rov reestimate``'s work (reading the board frames, stepping the EKF), without the plot."""
    from autopilot.offline.reestimate import reestimate

    runs = [reestimate(log) for _ in range(3)]
    best = sorted(runs, key=lambda r: r.wall_s)[1]  # the median of three
    return {"reestimate_rtf": f"{best.rtf:.0f}",
            "reestimate_frame_us": f"{best.wall_s / best.frames * 1e6:.1f}"}


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="rov-bench-") as tmp:
        log = make_log(Path(tmp) / "dive.tlog")
        # Each group of figures reads the same log; append further groups here.
        for figures in (parse_figures, replay_figures, reestimate_figures):
            for key, value in figures(log).items():
                print(f"{key}={value}", flush=True)


if __name__ == "__main__":
    main()
