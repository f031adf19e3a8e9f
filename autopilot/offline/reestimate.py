"""Re-run the estimator over a tlog's raw board frames and compare with what was logged.

This is how the EKF gets tuned from a pool test: record with ``rov autopilot --tlog``, then try
parameters offline (``--param NAME=VALUE``) until the estimate looks right.
The tool steps a fresh :class:`autopilot.frame.FrameStepper`, the object the autopilot steps, on
each RAW_IMU from the board with the last ROV_BOARD_ANALOG before it and the motor command sent
after the frame before, and makes the changes the node logged (ROV_CHANGE: the parameters it
started with, every parameter change, each level and pressure calibration, the compass
calibrations accepted) where the node made them (:mod:`autopilot.offline.changes`), so it
reproduces the logged estimate bit for bit, calibrations and all.  ``--param NAME=VALUE`` wins
over the log's values of the same name throughout, its start and every change of it;
``--params FILE`` (a full parameter dump, or the vehicle's own kept file) gives the values the
replay starts with in place of the log's start records, and the changes logged during the dive
are made on them as on the vehicle; the output says in one line each which names differed from
the log.  A log without change records (older, or not the autopilot's own) is re-estimated from
the defaults and the command line, and the output says what that means.  It writes

- ``LOG.reestimate.npz``: ``t`` (board time, s) and the new ``roll``, ``pitch``, ``yaw`` (rad),
  ``depth`` (m), ``q`` (w, x, y, z), ``depth_sd`` (m); the logged estimate as ``logged_t``,
  ``logged_roll`` … ``logged_depth``; and, when the log comes from the SITL, the truth as
  ``truth_t``, ``truth_roll`` … ``truth_depth``;
- ``LOG.reestimate.png``: the four signals, new against logged (and truth);

and prints the RMS differences (against truth when there is one) and the filter's health.

``rov reestimate --sweep NAME=v1,v2,... LOG [LOG ...]`` tries estimator parameters instead
(:func:`sweep`): every setting of the sweep (the cross product of its lists, see
:mod:`autopilot.evaluate.sweep`) over every log, serially, on a process pool (``--workers
N``) or on Dask (``--dask local|tcp://HOST:PORT``), the same numbers whichever.  Each log must
carry the ground truth (ROV_STATE, source TRUTH: lockstep and SITL tlogs).  The settings are
ranked by a score, lower is better::

    score = attitude RMS (deg) + 10 deg/m × depth RMS (m)

where a setting's attitude RMS is the mean over the logs of the RMS of the roll, pitch and yaw
errors together (√((roll² + pitch² + yaw²) / 3) of each angle's RMS, new estimate − truth) and
its depth RMS the mean over the logs of the depth error's: 1 cm of depth counts as 0.1°.
After the table each log's notes (what was replayed of its changes, what it lacks, its
damage) are printed once, however many settings ran on it (:func:`log_notes`).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rovcore import UserError
from rovcore.kinematics import euler_from_quat
from rovcore.params import ParamError, ParamRegistry
from rovcore.vehicle import Vehicle
from rovlink.protocol import COMP_BOARD, BoardFrames, mavlink
from rovlink.tlog import Damage, TlogReader

#: What the re-estimation reads; everything else in the log is CRC-checked and skipped.
WANTED_IDS = frozenset({mavlink.MAVLINK_MSG_ID_RAW_IMU, mavlink.MAVLINK_MSG_ID_ROV_BOARD_ANALOG,
                        mavlink.MAVLINK_MSG_ID_ROV_STATE, mavlink.MAVLINK_MSG_ID_ROV_MOTOR_COMMAND,
                        mavlink.MAVLINK_MSG_ID_ROV_CHANGE})
SIGNALS = ("roll", "pitch", "yaw", "depth")
#: Weight of the depth RMS in a sweep's score, deg per m (1 cm counts as 0.1°).
DEPTH_WEIGHT_DEG_PER_M = 10.0


@dataclass
class Reestimate:
    """What :func:`reestimate` found; arrays as described in the module docstring."""

    series: dict[str, np.ndarray]
    health: object  #: estimator.Health
    frames: int
    log_duration_s: float
    wall_s: float
    damage: list[Damage] = field(default_factory=list)
    #: one line each: what was replayed of the log's changes, and what makes the new estimate
    #: differ from the flight's (:meth:`autopilot.offline.changes.ChangeReplay.notes`)
    notes: list[str] = field(default_factory=list)

    @property
    def rtf(self) -> float:
        """Log seconds processed per wall second."""
        return self.log_duration_s / self.wall_s if self.wall_s > 0 else math.inf

    def rms(self, signal: str, of: str = "new", against: str = "truth") -> float:
        """RMS of ``of`` − ``against`` for one signal ("roll", … in rad, "depth" in m).

        ``of`` and ``against`` are "new", "logged" or "truth"; samples are matched by board
        time, NaN if either series is missing.
        """
        a_t, a = self.signal(of, signal)
        b_t, b = self.signal(against, signal)
        if len(a) == 0 or len(b) == 0:
            return math.nan
        idx = np.searchsorted(a_t, b_t)
        ok = idx < len(a_t)
        idx, b = idx[ok], b[ok]
        match = np.abs(a_t[idx] - b_t[ok]) < 5e-4  # the same board frame
        d = a[idx][match] - b[match]
        if signal != "depth":
            d = (d + math.pi) % (2 * math.pi) - math.pi
        d = d[np.isfinite(d)]
        return float(np.sqrt(np.mean(d * d))) if len(d) else math.nan

    def signal(self, which: str, signal: str) -> tuple[np.ndarray, np.ndarray]:
        """Times (s) and values of ``signal`` (roll, pitch, yaw rad, depth m) of the ``"new"``
        estimate, the ``"logged"`` one or the ``"truth"``; empty arrays when the log has none."""
        s = self.series
        prefix = "" if which == "new" else f"{which}_"
        return s.get(f"{prefix}t", np.empty(0)), s.get(f"{prefix}{signal}", np.empty(0))


def reestimate(path: str | Path, params: Mapping[str, float] | None = None,
               swept: Iterable[str] = (), start: Mapping[str, float] | None = None
               ) -> Reestimate:
    """Step a fresh estimator over the board frames of the tlog at ``path``, making the
    logged changes where the node made them.

    Parameters
    ----------
    path : path
        A tlog with the board link (``rov autopilot --tlog``, or a lockstep run).
    params : mapping of str to float, optional
        Parameter values (each in its unit) that win over the log's throughout, by name
        (``--param``): the start is the log's parameters (the defaults if it has none) with
        these on top, and a logged change of one of them sets this value again.
    swept : iterable of str, optional
        The names of ``params`` a sweep varies: their note leaves the value out, so it reads
        the same for every setting (:class:`autopilot.offline.changes.ChangeReplay`).
    start : mapping of str to float, optional
        Parameter values (each in its unit) the replay starts with, in place of the log's start
        values of the same names (``--params FILE``); the log's changes of them are made.

    Returns
    -------
    Reestimate

    Raises
    ------
    UserError
        If the log cannot be read or holds no board frames, or a value of ``params`` is
        refused.
    """
    from autopilot.frame import FrameStepper  # here: `rov --help` need not load filterpy
    from autopilot.offline.changes import ChangeReplay

    reader = TlogReader(path, only=WANTED_IDS)
    stepper = FrameStepper(ParamRegistry(), Vehicle.load())
    try:
        changes = ChangeReplay(stepper, params, swept=swept, start=start)
    except (ParamError, KeyError) as e:
        raise UserError(f"reestimate: {e}") from None
    step = stepper.step
    new: list[tuple] = []
    logged: list[tuple] = []
    truth: list[tuple] = []
    frames = BoardFrames(required=None)  # refuses what the node refused
    t0 = time.perf_counter()
    try:
        for _, m in reader:
            kind = m.get_type()
            if kind == "RAW_IMU":
                if m.get_srcComponent() != COMP_BOARD or not frames.close(m):
                    continue  # the autopilot's 10 Hz pass-through to the GCS, or refused
                fb = step(m.time_usec * 1e-6, (m.xacc, m.yacc, m.zacc),
                          (m.xgyro, m.ygyro, m.zgyro), (m.xmag, m.ymag, m.zmag), frames.analog)
                changes.stepped(m.time_usec, fb)
                e = fb.estimate
                new.append((e.t_s, e.roll_rad, e.pitch_rad, e.yaw_rad, e.depth_m, *e.quat_nb,
                            e.depth_sd_m))
            elif kind == "ROV_CHANGE":
                changes.record(m)
            elif kind == "ROV_BOARD_ANALOG":
                if m.get_srcComponent() == COMP_BOARD:
                    frames.take_analog(m)
            elif kind == "ROV_MOTOR_COMMAND":
                stepper.sent(m.code, m.relays)
            elif m.source == mavlink.ROV_STATE_TRUTH:
                truth.append((m.time_usec * 1e-6, *euler_from_quat(m.q), m.pos_ned[2]))
            else:
                logged.append((m.time_usec * 1e-6, *euler_from_quat(m.q), m.pos_ned[2]))
    except OSError as e:
        raise UserError(f"cannot read {path}: {e.strerror or e}") from None
    changes.finish()
    wall = time.perf_counter() - t0
    if not new:
        raise UserError(f"{path} holds no board frames (RAW_IMU from the board, component "
                        f"{COMP_BOARD}); log the board link with `rov autopilot --tlog`")
    a = np.array(new)
    series = {"t": a[:, 0], "roll": a[:, 1], "pitch": a[:, 2], "yaw": a[:, 3],
              "depth": a[:, 4], "q": a[:, 5:9], "depth_sd": a[:, 9]}
    for name, rows in (("logged", logged), ("truth", truth)):
        if rows:
            b = np.array(rows)
            series[f"{name}_t"] = b[:, 0]
            for i, s in enumerate(SIGNALS):
                series[f"{name}_{s}"] = b[:, 1 + i]
    return Reestimate(series, stepper.ekf.health_snapshot(), len(new),
                      float(a[-1, 0] - a[0, 0]), wall, list(reader.damage), changes.notes())


def has_truth(path: str | Path) -> bool:
    """Whether the tlog at ``path`` carries the simulator's ground truth (a ROV_STATE of
    source TRUTH); reads only until the first one."""
    reader = TlogReader(path, only={mavlink.MAVLINK_MSG_ID_ROV_STATE})
    return any(m.source == mavlink.ROV_STATE_TRUTH for _, m in reader)


def truth_errors(log: str, base: dict[str, float], setting: dict[str, float],
                 start: dict[str, float] | None = None) -> dict:
    """Re-estimate one log with one setting and measure it against the logged truth (the task
    of :func:`sweep`, run in any process).

    Parameters
    ----------
    log : str
        A tlog with board frames and truth.
    base : dict
        Parameter values (``--param``), by name; they win over the log's throughout.
    setting : dict
        The setting's values, over ``base``; they win over the log's too.
    start : dict, optional
        The values the replay starts with in place of the log's (``--params FILE``), by name.

    Returns
    -------
    dict
        ``roll_rms_deg``, ``pitch_rms_deg``, ``yaw_rms_deg`` and ``attitude_rms_deg`` (the
        three together), deg; ``depth_rms_m``, m; ``frames``; nan where the estimate is not
        finite; and ``notes``, the lines :func:`summary` would print about the log's damage and
        its change records, so that they come back from any process with the figures.
    """
    r = reestimate(log, base | setting, swept=setting, start=start)
    deg = 180.0 / math.pi
    out = {f"{s}_rms_deg": r.rms(s) * deg for s in ("roll", "pitch", "yaw")}
    out["attitude_rms_deg"] = math.sqrt(sum(v * v for v in out.values()) / 3.0)
    out["depth_rms_m"] = r.rms("depth")
    out["frames"] = r.frames
    out["notes"] = [f"damaged log: {d}" for d in r.damage] + list(r.notes)
    return out


def sweep(logs: list[str | Path], swept, base: dict[str, float] | None = None,
          workers: int = 1, dask: str | None = None, stream=None,
          start: dict[str, float] | None = None) -> tuple[list[dict], list[dict]]:
    """Re-estimate every log with every setting of ``swept`` and rank the settings.

    Parameters
    ----------
    logs : list of path
        Tlogs with the board link and the ground truth.
    swept : Sweep
        Checked estimator parameters and values (:func:`autopilot.evaluate.sweep.parse`).
    base : dict, optional
        Parameter values of every setting, by name (winning over the logs' throughout, as the
        setting's own do: ``--param``).
    workers : int
        Processes; 1 runs in this process (unless ``dask``).
    dask : str, optional
        ``"local"`` or a scheduler's address.
    stream : file, optional
        Where the progress line goes (default stderr).
    start : dict, optional
        The values every replay starts with in place of the logs' (``--params FILE``), by name.

    Returns
    -------
    table : list of dict, best first
        ``rank``, ``setting``, ``param_<NAME>``, ``logs``, the means over the logs of
        :func:`truth_errors`' ``attitude_rms_deg``, ``roll_rms_deg``, ``pitch_rms_deg``,
        ``yaw_rms_deg`` (deg) and ``depth_rms_m`` (m), and ``score`` (module docstring; nan
        ranks last).
    rows : list of dict
        One per setting and log, in that order: ``setting``, ``log`` and
        :func:`truth_errors`' figures and notes (:func:`log_notes` gathers the notes).

    Raises
    ------
    UserError
        A log that is missing, or carries no truth, before anything runs.
    """
    from autopilot.evaluate import executors as ex
    from autopilot.evaluate import sweep as sw

    logs = [str(log) for log in logs]
    for log in logs:
        if not Path(log).is_file():
            raise UserError(f"no log file {log}")
        if not has_truth(log):
            raise UserError(f"{log} holds no ground truth (ROV_STATE of source TRUTH, as "
                            "lockstep and SITL tlogs have): a sweep ranks against it")
    settings = sw.settings(swept)
    tasks = [(log, dict(base or {}), s, dict(start or {})) for s in settings for log in logs]
    results: list[dict | None] = [None] * len(tasks)
    progress = ex.Progress(len(tasks), 0, stream, what="re-estimates")

    def on_result(i: int, figures: dict) -> None:
        results[i] = figures
        progress.update({"status": "ok" if math.isfinite(figures["attitude_rms_deg"])
                         else "error"})

    try:
        ex.map_tasks(truth_errors, tasks, on_result, workers=workers, dask=dask)
    finally:
        progress.close()
    rows = [dict(setting=i // len(logs), log=tasks[i][0], **results[i])
            for i in range(len(tasks))]
    keys = ("attitude_rms_deg", "roll_rms_deg", "pitch_rms_deg", "yaw_rms_deg", "depth_rms_m")
    table = []
    for index, values in enumerate(settings):
        mine = rows[index * len(logs):(index + 1) * len(logs)]
        entry = {"setting": index, **{f"param_{k}": v for k, v in values.items()},
                 "logs": len(mine)}
        entry.update({k: sum(r[k] for r in mine) / len(mine) for k in keys})
        entry["score"] = (entry["attitude_rms_deg"]
                          + DEPTH_WEIGHT_DEG_PER_M * entry["depth_rms_m"])
        table.append(entry)
    table.sort(key=lambda e: (math.inf if math.isnan(e["score"]) else e["score"], e["setting"]))
    return [dict(rank=i, **e) for i, e in enumerate(table, 1)], rows


def log_notes(rows: list[dict]) -> dict[str, list[str]]:
    """Each log's distinct notes over the settings of a sweep, in the order they first came.

    Parameters
    ----------
    rows : list of dict
        :func:`sweep`'s rows (each with ``log`` and ``notes``).

    Returns
    -------
    dict of str to list of str
        Log → its notes, each once.
    """
    notes: dict[str, dict[str, None]] = {}
    for row in rows:
        notes.setdefault(row["log"], {}).update(dict.fromkeys(row["notes"]))
    return {log: list(said) for log, said in notes.items()}


def plot(result: Reestimate, path: str | Path) -> Path:
    """Draw new, logged and true roll, pitch, yaw (deg) and depth (m) into a PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    s = result.series
    t0 = s["t"][0]
    for ax, sig in zip(axes, SIGNALS, strict=True):
        scale = 1.0 if sig == "depth" else 180.0 / math.pi
        for which, style in (("truth", "k-"), ("logged", "C1--"), ("new", "C0-")):
            t, y = result.signal(which, sig)
            if len(y):
                ax.plot(t - t0, y * scale, style, lw=0.8, label=which)
        ax.set_ylabel("depth m" if sig == "depth" else f"{sig} deg")
        ax.grid(True, alpha=0.3)
        if sig == "depth":
            ax.invert_yaxis()
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("board time s")
    fig.suptitle("rov reestimate: new estimate against the logged one")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def summary(result: Reestimate) -> list[str]:
    """The lines ``rov reestimate`` prints."""
    lines = [f"{result.frames} board frames, {result.log_duration_s:.1f} s of log in "
             f"{result.wall_s:.2f} s ({result.rtf:.0f}x real time)"]
    has_truth = "truth_t" in result.series
    has_logged = "logged_t" in result.series
    for sig in SIGNALS:
        unit, k = ("m", 1.0) if sig == "depth" else ("deg", 180.0 / math.pi)
        parts = []
        if has_truth:
            parts.append(f"new-truth {result.rms(sig, 'new', 'truth') * k:.3f}")
            if has_logged:
                parts.append(f"logged-truth {result.rms(sig, 'logged', 'truth') * k:.3f}")
        if has_logged:
            parts.append(f"new-logged {result.rms(sig, 'new', 'logged') * k:.3f}")
        lines.append(f"  {sig:5s} RMS {unit}: " + (", ".join(parts) or "nothing to compare with"))
    h = result.health
    lines.append(f"  health: acc rejected {h.acc_rejected}, mag rejected {h.mag_rejected}, "
                 f"pressure rejected {h.pressure.rejected_total}, covariance resets "
                 f"{h.covariance_resets}, yaw resets {h.yaw_resets}")
    lines += [f"  damaged log: {d}" for d in result.damage]
    lines += [f"  {note}" for note in result.notes]
    return lines


# ---- command line ----------------------------------------------------------------------------


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``rov reestimate``."""
    p.add_argument("log", nargs="+", metavar="LOG",
                   help="the tlog (from rov autopilot --tlog, or a SITL run); several with "
                        "--sweep")
    p.add_argument("--params", metavar="FILE",
                   help="a .param file (a full dump, or the vehicle's own): the parameters the "
                        "replay starts with, in place of the log's start values; the changes "
                        "logged during the dive (PARAM_SETs, calibration results) are still "
                        "made where they were")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="set one parameter (repeatable), e.g. EKF_MAG_NSE=0.5; it wins over "
                        "the log throughout, over its start value and every logged change of "
                        "it (how the EKF is tuned offline)")
    p.add_argument("-o", "--out", metavar="NPZ",
                   help="arrays out (default LOG.reestimate.npz); with --sweep, the ranked "
                        "table as CSV (default: printed only)")
    p.add_argument("--plot", metavar="PNG", help="picture out (default LOG.reestimate.png)")
    p.add_argument("--no-plot", action="store_true", help="skip the picture")
    p.add_argument("--sweep", action="append", default=[], metavar="NAME=v1,v2,...",
                   help="try these values of an estimator parameter (repeatable: crossed) "
                        "over every LOG and rank the settings by attitude RMS deg + 10 x "
                        "depth RMS m against the logged truth (lower first)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="with --sweep: processes (default 1: serially in this process)")
    p.add_argument("--dask", metavar="local|tcp://HOST:PORT",
                   help="with --sweep: run on Dask, a LocalCluster of --workers or a scheduler")


def _params(args: argparse.Namespace) -> tuple[dict[str, float], dict[str, float]]:
    """The command line's parameter values, checked, by name: ``--params``' (the replay's start,
    in place of the log's) and ``--param``'s (winning over the log throughout)."""
    params = ParamRegistry()
    start: dict[str, float] = {}
    params.listeners.append(start.__setitem__)  # the names the file sets
    if args.params:
        if not Path(args.params).is_file():
            raise UserError(f"no parameter file {args.params}")
        for problem in params.load(args.params):
            print(f"rov reestimate: {problem}", file=sys.stderr)
    given: dict[str, float] = {}  # checked against the file's values, as the node would
    params.listeners[:] = [given.__setitem__]
    for item in args.param:
        name, sep, value = item.partition("=")
        try:
            number = float(value) if sep else None
        except ValueError:
            number = None
        if number is None:
            raise UserError(f"--param {item!r}: write NAME=VALUE with a number")
        try:
            params.set(name.strip(), number)
        except (ParamError, KeyError) as e:
            raise UserError(f"--param {item!r}: {e}") from None
    return start, given


def run(args: argparse.Namespace) -> int:
    """``rov reestimate``: re-estimate, write the arrays and the picture, print the figures
    (with ``--sweep``: rank the settings over the logs, :func:`run_sweep`)."""
    if args.sweep:
        return run_sweep(args)
    if len(args.log) > 1:
        raise UserError("several logs go with --sweep NAME=v1,v2,...")
    if args.workers != 1 or args.dask:
        raise UserError("--workers and --dask go with --sweep NAME=v1,v2,...")
    log = Path(args.log[0])
    if not log.is_file():
        raise UserError(f"no log file {log}")
    start, pinned = _params(args)
    result = reestimate(log, pinned, start=start)
    for line in summary(result):
        print(line)
    out = Path(args.out) if args.out else log.with_suffix(".reestimate.npz")
    np.savez(out, **result.series)
    print(f"arrays: {out}")
    if not args.no_plot:
        print(f"picture: {plot(result, args.plot or log.with_suffix('.reestimate.png'))}")
    return 0


def run_sweep(args: argparse.Namespace) -> int:
    """``rov reestimate --sweep``: print the settings ranked (best first) and, with ``-o``,
    write the table as CSV."""
    from autopilot.evaluate import sweep as sw

    if args.plot or args.no_plot:
        raise UserError("--plot and --no-plot do not go with --sweep (no picture is drawn)")
    if args.workers < 1:
        raise UserError("--workers must be at least 1")
    swept = sw.parse(args.sweep, groups=sw.ESTIMATOR_GROUPS)
    start, base = _params(args)
    table, rows = sweep(args.log, swept, base, workers=args.workers, dask=args.dask,
                        start=start)
    print(f"{len(table)} settings x {len(args.log)} logs, ranked by score = attitude RMS deg "
          f"+ {DEPTH_WEIGHT_DEG_PER_M:g} x depth RMS m against the truth (lower first)")
    for line in sw.format_table(table):
        print(line)
    # what a log lacks (change records, undamaged bytes) qualifies every figure of it: said
    # once per log, not once per setting
    for log, notes in log_notes(rows).items():
        for note in notes:
            print(f"{log}: {note}")
    if args.out:
        print(f"table: {sw.write_csv(table, args.out)}")
    return 0
