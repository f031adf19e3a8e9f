"""The PNGs of a campaign's report (:mod:`autopilot.evaluate.report`): the pass rates, the
failures over the unmodelled effects, and each metric's distribution and sensitivity.

Drawn with matplotlib's Agg canvas, without pyplot; an infinite value is drawn at the edge of a
plot, with its count said.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from autopilot.evaluate.summary import (
    GOAL_CONTROLLER,
    GOAL_PASS_RATE,
    Results,
    Sensitivity,
    metric_summary,
    pass_counts,
    unit,
    values_of,
)

DPI = 72  #: small figures: the report of 800 runs × 8 manoeuvres renders in seconds
#: Effects drawn against each other first (the pairs whose interplay we expect: a delay and
#: a weak reverse thrust both eat phase margin; a pressure lag and tether drag both slow the
#: depth loop), then the others in pairs, in name order.
EFFECT_PAIRS = (("actuation_delay_frames", "reverse_thrust_ratio"),
                ("pressure_lag_frames", "tether_drag_coeff"),
                ("current_speed", "current_heading_deg"))
_COLORS = ("C0", "C1", "C2", "C4", "C5")  # one per controller, in the campaign's order
_FAILED = "#d62728"
_PASSED = "#a0a0a0"


def _label(manoeuvre: str, metric: str) -> str:
    u = unit(manoeuvre, metric)
    return f"{metric}, {u}" if u else metric



def _figure(width: float, height: float, rows: int = 1, cols: int = 1, bottom: float = 0.5,
            top: float = 0.55, **kw):
    """A Figure on its own Agg canvas, and its axes (rows × cols), ``width`` × ``height`` in,
    with ``bottom`` in for the x labels and ``top`` in for the titles.

    No pyplot, so no global figure to close and no display needed (each figure is garbage
    once saved).  Fixed margins, in inches, rather than the constrained layout, which draws
    every figure twice and took half the report's time.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    gap = 0.8  # in between rows: an x label and the next row's title
    h = (height - bottom - top - (rows - 1) * gap) / rows  # one axes' height, in
    fig.subplots_adjust(left=0.75 / width, right=1 - 0.15 / width, bottom=bottom / height,
                        top=1 - top / height, wspace=0.3, hspace=gap / max(h, 0.1))
    return fig, fig.subplots(rows, cols, squeeze=False, **kw)


def _save(fig, path: Path) -> None:
    from matplotlib.ticker import AutoLocator, MaxNLocator

    # Fewer ticks on a number axis (not on the names of a box plot or a bar chart): drawing
    # ticks is most of the report's time (each is a few artists), and these small panels
    # read no better with more.
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if type(axis.get_major_locator()) is AutoLocator:
                axis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
    fig.savefig(path, format="png", dpi=DPI)


def _color(res: Results, controller: str) -> str:
    i = res.controllers.index(controller) if controller in res.controllers else 0
    return _COLORS[i % len(_COLORS)]


def _log_scale(values: np.ndarray) -> bool:
    """Spread over more than 50× and positive: a linear axis would squash the small end
    (the LQ's rms beside the decentralized's, often ten times larger)."""
    v = values[np.isfinite(values)]
    return len(v) > 1 and v.min() > 0 and v.max() / v.min() > 50


def _jitter(x: np.ndarray) -> np.ndarray:
    """Integer effects (frames of delay) spread by ±0.2, so runs at one value do not hide each
    other; fixed, so the picture is the same every time."""
    if len(x) and np.all(x == np.round(x)) and len(np.unique(x)) <= 25:
        return x + np.random.default_rng(0).uniform(-0.2, 0.2, len(x))
    return x


def _boxplot(ax, data, labels) -> None:
    import matplotlib

    # Matplotlib 3.9 renamed labels to tick_labels, 3.10 vert=False to
    # orientation="horizontal", deprecating the old names; we accept 3.7 on.
    version = tuple(int(x) for x in matplotlib.__version__.split(".")[:2])
    kw = {"tick_labels" if version >= (3, 9) else "labels": labels}
    kw.update({"orientation": "horizontal"} if version >= (3, 10) else {"vert": False})
    ax.boxplot(data, widths=0.6, flierprops={"markersize": 3}, **kw)


def draw_metric(res: Results, manoeuvre: str, metric: str, sens: Sensitivity | None,
                path: Path) -> None:
    """One PNG: box plot and empirical CDF per controller, and the metric against its most
    sensitive column; the bound as a red dashed line, runs over it marked."""
    fig, axes = _figure(12, 3.0, 1, 3)
    ax_box, ax_cdf, ax_sens = axes[0]
    bound = res.bounds_of(manoeuvre).get(metric)
    every = values_of(res.select(manoeuvre, ok=True), metric)
    log = _log_scale(every)
    data, labels = [], []
    for ctl in res.controllers:
        y = values_of(res.select(manoeuvre, ctl, ok=True), metric)
        y = y[~np.isnan(y)]
        finite = np.sort(y[np.isfinite(y)])
        n_inf = len(y) - len(finite)
        if len(finite):
            data.append(finite)
            labels.append(ctl + (f"\n+{n_inf} inf" if n_inf else ""))
        if len(y):
            # Over all runs, so that the inf ones keep the curve below 1 at the right edge.
            frac = np.arange(1, len(finite) + 1) / len(y)
            s = metric_summary(res, manoeuvre, metric, ctl)
            label = f"{ctl}: {s.within}/{s.n} within" if bound is not None else ctl
            ax_cdf.step(np.r_[finite[:1], finite], np.r_[0.0, frac], where="post",
                        color=_color(res, ctl), label=label + (f", {n_inf} inf" if n_inf
                                                               else ""))
    if data:
        _boxplot(ax_box, data, labels)
    else:
        _no_data(ax_box)
    for ax in (ax_box, ax_cdf):
        if bound is not None:
            ax.axvline(bound, color=_FAILED, ls="--", lw=1.0)
        if log:
            ax.set_xscale("log")
        ax.set_xlabel(_label(manoeuvre, metric))
        ax.grid(True, lw=0.4, alpha=0.5)
    if data:  # one metric axis for both panels, so a box sits over its curve
        ax_box.set_xlim(ax_cdf.get_xlim())
    ax_cdf.set_ylim(0, 1.02)
    ax_cdf.set_ylabel("fraction of runs")
    if ax_cdf.lines:
        ax_cdf.legend(fontsize=7, loc="lower right")
    _draw_sensitivity(ax_sens, res, manoeuvre, metric, sens, bound, log)
    title = f"{manoeuvre}: {metric}"
    fig.suptitle(title + (f" (bound {bound:g})" if bound is not None else " (no bound)"),
                 fontsize=10)
    _save(fig, path)


def _draw_sensitivity(ax, res: Results, manoeuvre: str, metric: str,
                      sens: Sensitivity | None, bound: float | None, log: bool) -> None:
    from matplotlib.transforms import blended_transform_factory

    if sens is None:
        _no_data(ax, "too few runs, or a metric that does not vary")
        return
    top = blended_transform_factory(ax.transData, ax.transAxes)
    for ctl in res.controllers:
        rows = [r for r in res.select(manoeuvre, ctl, ok=True) if not math.isnan(r[metric])]
        if not rows:
            continue
        x, y = _jitter(values_of(rows, sens.column)), values_of(rows, metric)
        fin = np.isfinite(y)
        over = ~(y <= bound) if bound is not None else np.zeros(len(y), bool)
        rho = sens.rho.get(ctl)
        label = ctl + (f": rho {rho:+.2f}" if rho is not None else "")
        ax.scatter(x[fin], y[fin], s=10, color=_color(res, ctl), label=label, alpha=0.7,
                   linewidths=0)
        ring = over & fin
        if ring.any():  # over the bound: a red ring around the point
            ax.scatter(x[ring], y[ring], s=40, facecolors="none", edgecolors=_FAILED,
                       linewidths=1.0)
        if (~fin).any():  # inf: a triangle at the top edge
            ax.scatter(x[~fin], np.full((~fin).sum(), 0.97), s=24, marker="^",
                       color=_color(res, ctl), edgecolors=_FAILED, transform=top,
                       label=f"{ctl}: inf ({int((~fin).sum())})")
    if bound is not None:
        ax.axhline(bound, color=_FAILED, ls="--", lw=1.0)
    if log:
        ax.set_yscale("log")
    col = sens.column
    ax.set_xlabel(col + " (factor)" if col.startswith("coef_") else "effect: " + _effect_label(
        col[7:]))
    ax.set_ylabel(_label(manoeuvre, metric))
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(fontsize=7, loc="best")


def _effect_label(name: str) -> str:
    """An effect's name, with its unit where the name does not say it."""
    u = {"current_speed": "m/s", "reverse_thrust_ratio": "reverse/forward",
         "tether_drag_coeff": "N·s²/m³"}.get(name)
    return f"{name}, {u}" if u else name


def _no_data(ax, text: str = "no data") -> None:
    ax.set_axis_off()
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center",
            color="#888888", fontsize=11)


def effect_pairs(effects: list[str]) -> list[tuple[str, str]]:
    """The effects two by two: :data:`EFFECT_PAIRS` first, then the rest in order; a last
    odd one goes with the first effect."""
    left = list(effects)
    pairs = []
    for a, b in EFFECT_PAIRS:
        if a in left and b in left:
            pairs.append((a, b))
            left.remove(a)
            left.remove(b)
    while len(left) >= 2:
        pairs.append((left.pop(0), left.pop(0)))
    if left and effects and left[0] != effects[0]:
        pairs.append((left[0], effects[0]))
    return pairs


def failures_by_plant(res: Results, controller: str,
                      manoeuvre: str | None = None) -> tuple[list[dict], np.ndarray]:
    """One row per plant the controller flew (its effects), and how many of its runs there
    failed (did not pass, errors included)."""
    plants: dict[int, dict] = {}
    failed: dict[int, int] = {}
    for r in res.select(manoeuvre, controller):
        plants.setdefault(r["plant"], r)
        failed[r["plant"]] = failed.get(r["plant"], 0) + (not r["passed"])
    keys = sorted(plants)
    return [plants[k] for k in keys], np.array([failed[k] for k in keys], dtype=int)


def draw_effects(res: Results, pairs: list[tuple[str, str]], path: Path,
                 manoeuvre: str | None = None) -> None:
    """One PNG: a row per controller, a panel per pair of effects, a point per plant: grey if
    every run of it passed, else red, larger the more runs failed."""
    # The controllers meet the same plants: the same axes, row under row.
    fig, axes = _figure(3.3 * len(pairs), 2.9 * len(res.controllers), len(res.controllers),
                        len(pairs), sharex="col", sharey="col")
    for i, ctl in enumerate(res.controllers):
        plants, failed = failures_by_plant(res, ctl, manoeuvre)
        for j, (a, b) in enumerate(pairs):
            ax = axes[i][j]
            if not plants:
                _no_data(ax)
                continue
            x = _jitter(values_of(plants, f"effect_{a}"))
            y = _jitter(values_of(plants, f"effect_{b}"))
            ok = failed == 0
            ax.scatter(x[ok], y[ok], s=9, color=_PASSED, label="all passed")
            if (~ok).any():
                ax.scatter(x[~ok], y[~ok], s=12 + 14 * failed[~ok], color=_FAILED, alpha=0.75,
                           label="failed (size: runs)")
            ax.set_xlabel(_effect_label(a), fontsize=8)
            ax.set_ylabel(_effect_label(b), fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(True, lw=0.4, alpha=0.5)
            ax.set_title(f"{ctl}: {int((~ok).sum())} of {len(plants)} plants failed",
                         fontsize=8)
    fig.suptitle(f"{manoeuvre or 'every manoeuvre'}: failures over the unmodelled effects",
                 fontsize=10)
    _save(fig, path)


def draw_pass_rates(res: Results, path: Path) -> None:
    """One PNG: the headline as bars, pass rate by manoeuvre and controller, the goal as a
    line."""
    counts = pass_counts(res)
    fig, axes = _figure(max(6.0, 1.0 * len(res.manoeuvres) + 2), 3.2, bottom=0.75, top=0.35)
    ax = axes[0][0]
    width = 0.8 / max(len(res.controllers), 1)
    x = np.arange(len(res.manoeuvres))
    for i, ctl in enumerate(res.controllers):
        rates = [100 * counts[(m, ctl)].rate for m in res.manoeuvres]
        ax.bar(x + (i - (len(res.controllers) - 1) / 2) * width, np.nan_to_num(rates), width,
               color=_color(res, ctl), label=ctl)
    ax.axhline(100 * GOAL_PASS_RATE, color=_FAILED, ls="--", lw=1.0,
               label=f"goal ({GOAL_CONTROLLER})")
    ax.set_xticks(x, res.manoeuvres, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("pass rate, %")
    ax.set_ylim(0, 105)
    ax.grid(True, axis="y", lw=0.4, alpha=0.5)
    ax.legend(fontsize=7, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=4, frameon=False)
    _save(fig, path)

