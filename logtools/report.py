"""Write a picture summary of a dive: depth, attitude, motor codes and events over time.

One figure with a panel each for depth, roll, pitch and yaw (the onboard estimate, the
references the autopilot reported, and the simulator's ground truth when the log has it), the
five motor codes, and the events: the mode and armed state over time and every STATUSTEXT,
alarms (WARNING or worse) in red and marked across all panels.  A panel whose messages are not
in the log says "no data"; the rest of the report is still made.

Examples::

    rov report dive.tlog                  # writes dive.png beside the log
    rov report dive.tlog -o dive.html     # one self-contained page: the picture and a table
                                          # (duration, max depth, time per mode, alarms, damage)
    rov report dive.tlog -o dive.html --stills 12.5,30
                                          # and the video's frames at 12.5 s and 30 s

Stills come from the video ``rov gcs --tlog`` recorded beside the log (``dive.vehicleN.mp4``,
:mod:`video.recording`): at each time given (s after the log's first record) the frame
shown then, the latest recorded at or before it, as a PNG inside the page.

The log is read by :mod:`logtools.dive_data`, whose docstring says which message each
panel and row comes from and how the thrusters' activity is taken.

Only one vehicle is reported: the first that sent a heartbeat or an estimate, or ``--sysid``.
"""

from __future__ import annotations

import argparse
import base64
import datetime
import html
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from logtools.dive_data import DiveData, Series, extract, vehicle_file
from rovcore import UserError
from rovlink.protocol import MOTOR_NAMES, mavlink, mode_name

MAX_PLOT_POINTS = 20_000  #: longer series are thinned (every k-th sample) before plotting
MAX_LABELS = 25  #: STATUSTEXTs written out in the events panel; the rest only as ticks
FORMATS = (".png", ".svg", ".pdf", ".html")
_MODE_COLORS = {mavlink.ROV_MODE_MANUAL: "#bbbbbb", mavlink.ROV_MODE_STABILIZE: "#8fbce6",
                mavlink.ROV_MODE_ALT_HOLD: "#9ad19a", mavlink.ROV_MODE_SURFACE: "#f2a65a"}


# ---- the figure ----------------------------------------------------------------------------

def _thin(t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    step = max(1, len(t) // MAX_PLOT_POINTS)
    return t[::step], v[::step]


def _deg_unwrapped(a: np.ndarray) -> np.ndarray:
    """Radians → degrees, with a gap where an angle wraps at ±180° (not a vertical line)."""
    d = np.degrees(a)
    if len(d) > 1:
        jumps = np.abs(np.diff(d)) > 180
        d = d.copy()
        d[1:][jumps] = np.nan
    return d


def _ref_in_use(data: DiveData) -> np.ndarray:
    """Mask over ``data.ref``: True where a stabilised mode uses the references."""
    mt, mv = data.modes.t, data.modes.v
    if not len(mt):
        return np.ones(len(data.ref), bool)
    i = np.searchsorted(mt, data.ref.t, side="right") - 1
    mode = np.where(i >= 0, mv[np.maximum(i, 0), 0], -1)
    return np.isin(mode, (mavlink.ROV_MODE_STABILIZE, mavlink.ROV_MODE_ALT_HOLD, -1))


def _no_data(ax) -> None:
    ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center",
            color="#888888", fontsize=12)


def render(data: DiveData, fmt: str = "png", dpi: int = 100) -> bytes:
    """Draw the report figure into an image file.

    Parameters
    ----------
    data : DiveData
        From :func:`extract`.
    fmt : str
        Any format matplotlib's Agg canvas writes: ``"png"``, ``"svg"``, ``"pdf"``.
    dpi : int
        Pixels per inch (the figure is 11 × 14 in).

    Returns
    -------
    bytes
        The image file.
    """
    buf = io.BytesIO()
    figure(data).savefig(buf, format=fmt, dpi=dpi)
    return buf.getvalue()


def figure(data: DiveData):
    """The report's matplotlib ``Figure`` (on an Agg canvas): six panels sharing the time axis.

    Panels, top to bottom: depth (m, down), roll, pitch, yaw (deg), motor codes, events.  A
    panel without any of its messages in the log carries the text "no data".
    """
    # Imported here: `rov --help` loads this module, and matplotlib takes a while to import.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 14), layout="constrained")
    FigureCanvasAgg(fig)  # Agg without pyplot: no global state, no display needed
    axes = fig.subplots(6, 1, sharex=True, height_ratios=[3, 2, 2, 2, 3, 2])
    ax_depth, ax_roll, ax_pitch, ax_yaw, ax_motors, ax_events = axes
    in_use = _ref_in_use(data)
    ref_v = np.where(in_use[:, None], data.ref.v, np.nan)  # shape (n, 3), also for n = 0

    def line(ax, s: Series, values, label, **style) -> bool:
        if not len(s):
            return False
        ax.plot(*_thin(s.t, values), label=label, **style)
        return True

    est_style = {"color": "C0", "lw": 1.2}
    ref_style = {"color": "C3", "lw": 1.0, "ls": "--"}
    truth_style = {"color": "k", "lw": 0.8, "alpha": 0.6}

    drawn = [line(ax_depth, data.depth, data.depth.v, f"estimate ({data.depth.source})",
                  **est_style),
             line(ax_depth, data.ref, ref_v[:, 0], f"reference ({data.ref.source})",
                  **ref_style),
             line(ax_depth, data.depth_truth, data.depth_truth.v, "truth", **truth_style)]
    ax_depth.set_ylabel("depth, m")
    ax_depth.invert_yaxis()  # down is down
    _finish(ax_depth, any(drawn))

    for k, (ax, name) in enumerate(zip((ax_roll, ax_pitch, ax_yaw), ("roll", "pitch", "yaw"),
                                       strict=True)):
        a, tr = data.attitude, data.attitude_truth
        drawn = [line(ax, a, _deg_unwrapped(a.v[:, k]), f"estimate ({a.source})", **est_style),
                 line(ax, tr, _deg_unwrapped(tr.v[:, k]), "truth", **truth_style)]
        if k > 0:  # references exist for pitch and yaw only
            drawn.append(line(ax, data.ref, _deg_unwrapped(ref_v[:, k]), "reference",
                              **ref_style))
        ax.set_ylabel(f"{name}, deg")
        _finish(ax, any(drawn))

    m = data.motors
    act = data.activity()
    if len(m):
        for k, name in enumerate(MOTOR_NAMES):
            label = name if act is None else f"{name} σ {act.code_std[k]:.1f}"  # powered
            ax_motors.plot(*_thin(m.t, m.v[:, k]), lw=0.9, label=label)
        ax_motors.axhline(127, color="#888888", lw=0.6, ls=":")
        ax_motors.set_ylim(-5, 260)
    ax_motors.set_ylabel(f"motor code\n({m.source or 'none'})")
    _finish(ax_motors, bool(len(m)), ncol=5)

    _events(ax_events, data)
    for t in (s.t_s for s in data.alarms):
        for ax in axes[:-1]:
            ax.axvline(t, color="red", lw=0.7, alpha=0.5)
    ax_events.set_xlabel("time since the log's first record, s")
    ax_events.set_xlim(0, max(data.duration_s, 1e-3))
    start = datetime.datetime.fromtimestamp(data.start_unix_s, datetime.UTC)
    vehicle = f"system {data.sysid}" if data.sysid is not None else "no vehicle"
    fig.suptitle(f"{data.path.name} — {vehicle} — {start:%Y-%m-%d %H:%M:%S} UTC — "
                 f"{data.duration_s:.1f} s")
    return fig


def _finish(ax, has_data: bool, ncol: int = 3) -> None:
    ax.grid(True, lw=0.4, alpha=0.5)
    if has_data:
        ax.legend(loc="upper right", fontsize=8, ncol=ncol)
    else:
        _no_data(ax)


def _events(ax, data: DiveData) -> None:
    """Mode and armed as bands, STATUSTEXTs as ticks with their text."""
    ax.set_ylim(0, 3)
    ax.set_yticks([0.5, 1.5, 2.5], ["messages", "armed", "mode"])
    mt, mv = data.modes.t, data.modes.v
    if len(mt):
        ends = np.append(mt[1:], max(data.duration_s, mt[-1]))
        # Merge runs of equal samples so that each band is one rectangle with one label.
        change = np.flatnonzero(np.diff(mv[:, 0]) != 0) + 1
        for a, b in zip(np.r_[0, change], np.r_[change, len(mt)], strict=True):
            mode = int(mv[a, 0])
            x0, x1 = mt[a], ends[b - 1]
            ax.broken_barh([(x0, x1 - x0)], (2.1, 0.8), color=_MODE_COLORS.get(mode, "#dddddd"))
            if x1 - x0 > 0.04 * max(data.duration_s, 1e-9):
                ax.text((x0 + x1) / 2, 2.5, mode_name(mode, int(mv[a, 2])), ha="center",
                        va="center", fontsize=7, clip_on=True)
        armed = mv[:, 1] > 0
        spans = [(t, e - t) for t, e, on in zip(mt, ends, armed, strict=True) if on]
        ax.broken_barh(spans, (1.1, 0.8), color="#d9534f")
    for i, s in enumerate(data.texts):
        color = "red" if s.alarm else "#555555"
        ax.plot([s.t_s, s.t_s], [0.1, 0.9], color=color, lw=1.0)
        if i < MAX_LABELS:
            ax.text(s.t_s, 0.15 + 0.25 * (i % 3), " " + s.text[:40], fontsize=6, color=color,
                    va="bottom", clip_on=True)
    if not len(mt) and not data.texts:
        _no_data(ax)
    ax.grid(True, axis="x", lw=0.4, alpha=0.5)


# ---- the HTML page -------------------------------------------------------------------------

def summary_rows(data: DiveData) -> list[tuple[str, str]]:
    """The table of the HTML page, (what, value) pairs in words with units."""
    def fmt_m(x: float) -> str:
        return "no data" if math.isnan(x) else f"{x:.2f} m"

    start = datetime.datetime.fromtimestamp(data.start_unix_s, datetime.UTC)
    rows = [("log", str(data.path)), ("start", f"{start:%Y-%m-%d %H:%M:%S} UTC"),
            ("duration", f"{data.duration_s:.1f} s"), ("records", str(data.records)),
            ("vehicle", "none found" if data.sysid is None else f"system {data.sysid}"),
            ("max depth (estimate)", fmt_m(data.max_depth()))]
    if len(data.depth_truth):
        rows.append(("max depth (truth)", fmt_m(data.max_depth(truth=True))))
    for name, s in data.time_in_modes().items():
        rows.append((f"time {name}" if name == "armed" else f"time in {name}", f"{s:.1f} s"))
    rows += [(what, text) for what, text, _ in activity_rows(data)]
    rows.append(("alarms (WARNING or worse)", str(len(data.alarms))))
    rows.append(("status messages", str(len(data.texts))))
    rows.append(("damage", "none" if not data.damage
                 else "; ".join(str(d) for d in data.damage)))
    if data.other_sysids:
        rows.append(("other vehicles in the log", ", ".join(map(str, data.other_sysids))))
    return rows


def activity_rows(data: DiveData) -> list[tuple[str, str, str]]:
    """The thrusters' activity (:meth:`DiveData.activity`) as (what, value in words, value in
    columns) rows: empty without it, no energy row without the SITL's currents."""
    act = data.activity()
    if act is None:
        return []
    veh = vehicle_file()

    def per(values, fmt) -> tuple[str, str]:
        return (" · ".join(f"{n} {v:{fmt}}" for n, v in zip(MOTOR_NAMES, values, strict=True)),
                "".join(f"{v:>8{fmt}}" for v in values))

    out = [("thruster activity", f"over {60 * act.minutes:.1f} s with the motors powered", ""),
           ("code std, codes", *per(act.code_std, ".1f")),
           ("mean |code step|, codes per frame", *per(act.code_step_mean, ".2f")),
           (f"reversals beyond ±{veh.deadband_codes} codes, per min",
            *per(act.reversals_per_min, ".1f"))]
    if act.energy_wh_per_min is not None:
        words, cols = per(act.energy_wh_per_min, ".4f")
        total = float(act.energy_wh_per_min.sum())
        out.append(("thruster energy (SITL currents), Wh per min",
                    f"{words} · total {total:.4f}", f"{cols}   total {total:.4f}"))
    return out


@dataclass
class Still:
    """One video frame for the report."""

    t_s: float  #: the time asked for, s after the log's first record
    frame_t_s: float  #: the frame's own time, s after the log's first record (≤ t_s)
    png: bytes  #: the frame as a PNG file


def video_stills(data: DiveData, times_s: list[float]) -> tuple[list[Still], str | None]:
    """The frames shown at ``times_s`` in the video recorded beside the log, and one line
    when some or all are missing (no video, unreadable, a time before its first frame).

    Parameters
    ----------
    data : DiveData
        The extracted log (its path, first stamp and vehicle).
    times_s : list of float
        Times, s after the log's first record.
    """
    from video.recording import RecordedVideo, VideoFileError, find_recording, png_bytes

    path, problem = find_recording(data.path, data.sysid if data.sysid is not None else 1)
    if path is None:
        return [], problem
    try:
        video = RecordedVideo(path)
    except VideoFileError as e:
        return [], str(e)
    stills, before = [], []
    try:
        for t in times_s:
            index = video.index_at(data.start_unix_s + t)
            rgb = video.frame(index) if index is not None else None
            if rgb is None:
                before.append(f"{t:g}")
                continue
            stills.append(Still(t, video.times_s[index] - data.start_unix_s, png_bytes(rgb)))
    finally:
        video.close()
    if before:
        first = video.times_s[0] - data.start_unix_s
        problem = f"no still at {', '.join(before)} s: {path.name} starts at {first:.2f} s"
    return stills, problem or video.damage


def render_html(data: DiveData, png: bytes, stills: list[Still] = (),
                stills_note: str | None = None) -> str:
    """A self-contained page: the figure (PNG as base64), the summary table, the video's
    stills (:func:`video_stills`) if any, the messages."""
    esc = html.escape
    figures = "\n".join(
        f"<figure><img alt=\"video at {s.t_s:g} s\" src=\"data:image/png;base64,"
        f"{base64.b64encode(s.png).decode('ascii')}\"><figcaption>{s.t_s:g} s (frame of "
        f"{s.frame_t_s:.2f} s)</figcaption></figure>" for s in stills)
    if stills or stills_note:
        note = f"<p>{esc(stills_note)}</p>" if stills_note else ""
        figures = f"<h2>Video</h2>\n{note}\n<div class=\"stills\">{figures}</div>"
    table = "\n".join(f"<tr><th>{esc(k)}</th><td>{esc(v)}</td></tr>"
                      for k, v in summary_rows(data))
    texts = "\n".join(
        f"<tr class=\"{'alarm' if s.alarm else ''}\"><td>{s.t_s:.2f}</td>"
        f"<td>{s.severity}</td><td>{esc(s.text)}</td></tr>" for s in data.texts)
    image = base64.b64encode(png).decode("ascii")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>Dive report: {esc(data.path.name)}</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em; }}
table {{ border-collapse: collapse; margin-bottom: 1.5em; }}
th, td {{ border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; }}
tr.alarm td {{ color: #b00; }}
img {{ max-width: 100%; }}
.stills figure {{ display: inline-block; margin: 0 1em 1em 0; }}
</style></head><body>
<h1>Dive report: {esc(data.path.name)}</h1>
<table>
{table}
</table>
<img alt="depth, attitude, motor codes and events over time" src="data:image/png;base64,{image}">
{figures}
<h2>Status messages</h2>
<table><tr><th>t, s</th><th>severity</th><th>text</th></tr>
{texts}
</table>
</body></html>
"""


# ---- the command ---------------------------------------------------------------------------

def write_report(log: str | Path, out: str | Path | None = None, sysid: int | None = None,
                 stills: list[float] | None = None) -> tuple[Path, DiveData]:
    """Extract a tlog and write its report.

    Parameters
    ----------
    log : path
        The tlog.
    out : path, optional
        ``.png`` (default: the log's name with ``.png``), ``.svg``, ``.pdf`` or ``.html``.
    sysid : int, optional
        The vehicle to report (see :func:`extract`).
    stills : list of float, optional
        Put the video's frames at these times (s after the log's first record) into the
        page (``.html`` only; :func:`video_stills`).  Without a video the page says so in
        one line, and the report is made all the same.

    Returns
    -------
    (Path, DiveData)
        What was written, and what it shows.

    Raises
    ------
    UserError
        Missing or empty log, unknown output format, or an output that cannot be written.
    """
    log = Path(log)
    out = Path(out) if out is not None else log.with_suffix(".png")
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise UserError(f"cannot write {out}: the name must end in one of {', '.join(FORMATS)}")
    if stills and suffix != ".html":
        raise UserError(f"--stills go into an HTML page: give -o {out.with_suffix('.html')}")
    data = extract(log, sysid)
    image = render(data, "png" if suffix == ".html" else suffix[1:])
    shown, note = video_stills(data, list(stills)) if stills else ([], None)
    data.stills_note = note
    try:
        if suffix == ".html":
            out.write_text(render_html(data, image, shown, note), encoding="utf-8")
        else:
            out.write_bytes(image)
    except OSError as e:
        raise UserError(f"cannot write {out}: {e.strerror}") from None
    return out, data


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``rov report`` options."""
    p.add_argument("log", metavar="LOG.tlog", help="the tlog of the dive")
    p.add_argument("-o", "--output", metavar="OUT", default=None,
                   help="OUT.png (default: LOG.png beside the log), OUT.svg, OUT.pdf, or "
                        "OUT.html (the picture and a summary table in one file)")
    p.add_argument("--sysid", type=int, default=None,
                   help="the vehicle to report when the log has several")
    p.add_argument("--stills", type=_times, default=None, metavar="T1,T2,...",
                   help="with -o OUT.html: the video's frames at these times (s after the "
                        "log's start), from LOG.vehicleN.mp4 beside the log")


def _times(text: str) -> list[float]:
    try:
        times = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give times in s, e.g. 12.5,30") from None
    if not times or not all(math.isfinite(t) and t >= 0 for t in times):
        raise argparse.ArgumentTypeError(f"{text!r}: give times >= 0 s, e.g. 12.5,30")
    return times


def run(args: argparse.Namespace) -> int:
    """``rov report``: see the module docstring."""
    out, data = write_report(args.log, args.output, args.sysid, getattr(args, "stills", None))
    modes = ", ".join(f"{k} {v:.1f} s" for k, v in data.time_in_modes().items() if v >= 0.05)
    print(f"wrote {out}: {data.duration_s:.1f} s, max depth {data.max_depth():.2f} m, "
          f"{len(data.alarms)} alarm(s); {modes}")
    rows = activity_rows(data)
    if rows:
        width = max(len(what) for what, _, _ in rows[1:])
        print(f"  {rows[0][0]} {rows[0][1]}:")
        print(f"    {'':<{width}}{''.join(f'{n:>8}' for n in MOTOR_NAMES)}")
        for what, _, cols in rows[1:]:
            print(f"    {what:<{width}}{cols}")
    if data.other_sysids:
        print(f"  the log also has system(s) {', '.join(map(str, data.other_sysids))}; "
              "--sysid to report one")
    if data.unknown:
        print(f"  {data.unknown} records of message ids this dialect does not know, skipped")
    for d in data.damage:
        print(f"  tlog damage at {d}")
    if data.stills_note:
        print(f"  {data.stills_note}")
    return 0
