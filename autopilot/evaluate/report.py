"""The report of a campaign's results (``rov evaluate --report DIR``): where the runs pass,
where they fail, and the command that re-flies each of the worst.

It reads the results folder ``rov evaluate CAMPAIGN.toml -o DIR`` wrote (``campaign.json``
and the row log, or ``results.parquet``), also while the campaign is still flying, and writes

``DIR/report.html``     one page, self-contained with its figures (no script, no link out);
``DIR/report/*.png``    the figures, by relative path.

The page holds, in order:

- the headline table: the pass rate (every bound of the campaign file held) by manoeuvre and
  controller, and the goal line (at least :data:`GOAL_PASS_RATE` of the
  :data:`GOAL_CONTROLLER`'s runs inside the bounds, a run that errored counted outside);
- where the failures lie in the space of the unmodelled effects: the effects drawn per plant,
  two by two, each plant a point, red by how many of its runs failed;
- per manoeuvre and metric (a metric means a different thing in each manoeuvre: m for a depth
  step, deg for a heading step), per controller: the distribution (box and empirical CDF),
  the pass rate against the metric's bound, the metric against the column it is most
  sensitive to (:func:`sensitivity`), and the :data:`WORST` worst runs, each with the command
  that re-flies it and writes its tlog (for ``rov report`` and ``rov gcs --playback``);
- the runs that errored, with their error.

Every metric is "larger is worse" and every bound an upper bound (see
:mod:`autopilot.evaluate.campaign`).  A metric can be inf (a step never reached 90 %, a
vehicle that never surfaced): it counts as over any bound, ranks as the worst value, and is
drawn at the edge of a plot, with its count said.
"""

from __future__ import annotations

import functools
import html
import json
import math
import os
import shlex
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from autopilot.evaluate import manoeuvres as mv
from autopilot.evaluate import results as rs
from rovlink import UserError

GOAL_CONTROLLER = "lq"  #: the controller the campaigns' goal is about
GOAL_PASS_RATE = 0.99  #: the goal: this fraction of its runs inside the bounds
WORST = 5  #: worst runs listed per manoeuvre, metric and controller
REPORT_HTML = "report.html"
FIGURE_DIR = "report"  #: the PNGs, beside the page
DPI = 72  #: small figures: the report of 800 runs × 8 manoeuvres renders in seconds
CAMPAIGN_PLACEHOLDER = "CAMPAIGN.toml"  #: in the commands when the folder names no file
#: Effects drawn against each other first (the pairs whose interplay we expect: a delay and
#: a weak reverse thrust both eat phase margin; a pressure lag and tether drag both slow the
#: depth loop), then the others in pairs, in name order.
EFFECT_PAIRS = (("actuation_delay_frames", "reverse_thrust_ratio"),
                ("pressure_lag_frames", "tether_drag_coeff"),
                ("current_speed", "current_heading_deg"))
_COLORS = ("C0", "C1", "C2", "C4", "C5")  # one per controller, in the campaign's order
_FAILED = "#d62728"
_PASSED = "#a0a0a0"


# ---- the results ----------------------------------------------------------------------------

@dataclass
class Results:
    """One results folder, read by :func:`load_results`.

    Attributes
    ----------
    path : Path
    name, hash : str
        The campaign's name and hash.
    controllers, manoeuvres : tuple of str
        As the campaign file lists them.
    bounds : dict
        manoeuvre → {metric: upper bound}.
    n_runs : int
        Runs in the campaign (the rows may be fewer while it flies).
    file : str
        The campaign file as given when it was flown (or to ``--report``); "" if unknown.
    rows : list of dict
        One per finished run, sorted by run id (see
        :func:`~autopilot.evaluate.campaign.fly_run`).
    """

    path: Path
    name: str
    hash: str
    controllers: tuple[str, ...]
    manoeuvres: tuple[str, ...]
    bounds: dict[str, dict[str, float]]
    n_runs: int
    file: str
    rows: list[dict]

    def bounds_of(self, manoeuvre: str) -> dict[str, float]:
        """The bounds of ``manoeuvre``'s runs: its own, or a fault manoeuvre's
        ``[bounds.fault]`` (:func:`autopilot.evaluate.campaign.bounds_of`)."""
        own = self.bounds.get(manoeuvre)
        if own is None and manoeuvre.startswith(mv.FAULT_PREFIX):
            own = self.bounds.get("fault")
        return own or {}

    def select(self, manoeuvre: str | None = None, controller: str | None = None,
               ok: bool | None = None) -> list[dict]:
        """The rows of one manoeuvre and/or controller; ``ok`` True: flown without error."""
        return [r for r in self.rows
                if (manoeuvre is None or r["manoeuvre"] == manoeuvre)
                and (controller is None or r["controller"] == controller)
                and (ok is None or (r["status"] == "ok") == ok)]

    @property
    def effects(self) -> list[str]:
        """The unmodelled effects drawn (``effect_<name>`` columns), without the prefix."""
        return sorted({k[7:] for r in self.rows[:1] for k in r if k.startswith("effect_")})

    @property
    def coefs(self) -> list[str]:
        """The model coefficients perturbed (``coef_<name>`` columns), without the prefix."""
        return [k[5:] for r in self.rows[:1] for k in r if k.startswith("coef_")]


def load_results(path: str | Path, campaign=None) -> Results:
    """Read a results folder.

    Parameters
    ----------
    path : path
        The folder ``rov evaluate CAMPAIGN.toml -o DIR`` wrote.
    campaign : Campaign, optional
        The campaign the folder must hold; its file then names the re-fly commands.

    Raises
    ------
    UserError
        One line: no such folder, not a results folder, another campaign's, or no finished
        run yet.
    """
    path = Path(path)
    fly_first = "fly a campaign into it first: rov evaluate CAMPAIGN.toml -o"
    if not path.is_dir():
        what = "is a file" if path.exists() else "does not exist"
        raise UserError(f"{path} {what}: --report takes the results folder of "
                        f"`rov evaluate CAMPAIGN.toml -o DIR`")
    meta_path = path / rs.CAMPAIGN_FILE
    if not meta_path.exists():
        if not any(path.iterdir()):
            raise UserError(f"{path} is empty: {fly_first} {path}")
        raise UserError(f"{path} holds no {rs.CAMPAIGN_FILE}: not a results folder of "
                        "`rov evaluate CAMPAIGN.toml -o DIR`")
    try:
        meta = json.loads(meta_path.read_text())
        ident = meta["campaign"]
        theirs = meta["hash"]
    except (OSError, ValueError, KeyError, TypeError):
        raise UserError(f"{meta_path} is unreadable or damaged") from None
    if campaign is not None and campaign.hash != theirs:
        raise UserError(f"{path} holds the results of another campaign (hash {theirs}, "
                        f"{campaign.path} {campaign.hash})")
    rows = rs.read_rows(path)
    if not rows and (path / rs.PARQUET).exists():  # a table copied without its row log
        import pyarrow.parquet as pq

        rows = sorted(pq.read_table(path / rs.PARQUET).to_pylist(), key=lambda r: r["run_id"])
    file = campaign.path if campaign is not None else meta.get("file") or ""
    if not rows:
        raise UserError(f"{path} holds no finished run yet: fly them with rov evaluate "
                        f"{file or CAMPAIGN_PLACEHOLDER} -o {path}")
    n_runs = (len(ident["controllers"]) * len(ident["manoeuvres"]) * ident["plants"]
              * ident.get("noise_seeds", 1) * len(ident.get("currents", [0])))
    return Results(path=path, name=ident.get("name", ""), hash=theirs,
                   controllers=tuple(ident["controllers"]),
                   manoeuvres=tuple(ident["manoeuvres"]),
                   bounds={m: dict(b) for m, b in ident.get("bounds", {}).items()},
                   n_runs=n_runs, file=file, rows=rows)


def rerun_command(file: str, run_id: int) -> str:
    """The command that re-flies run ``run_id`` and writes its tlog, ``run-ID.tlog``.

    ``file`` is the campaign file as it was given (a relative path holds from where the
    campaign was flown); "" gives the placeholder ``CAMPAIGN.toml``.
    """
    return (f"rov evaluate {shlex.quote(file or CAMPAIGN_PLACEHOLDER)} --rerun {run_id} "
            f"--tlog run-{run_id}.tlog")


def unit(manoeuvre: str, metric: str) -> str:
    """The unit of ``metric`` in ``manoeuvre`` (a depth's rms is in m, a heading's in deg)."""
    angle = mv.BY_NAME[manoeuvre].signal != "depth" if manoeuvre in mv.BY_NAME else False
    if metric in mv.PER_THRUSTER:  # code_std_zf: as code_std
        metric = metric.rsplit("_", 1)[0]
    return {"rise_s": "s", "overshoot_pct": "% of the step", "settle_s": "s",
            "rms": "deg" if angle else "m", "iae": "deg·s" if angle else "m·s",
            "time_to_surface_s": "s", "worst_pitch_deg": "deg",
            "peak_code": "motor code", "code_std": "motor codes",
            "code_step_mean": "motor codes per frame", "reversals_per_min": "1/min",
            "energy_wh_per_min": "Wh/min", "float_overshoot_m": "m", "sink_back_m": "m",
            "float_settle_s": "s"}.get(metric, "")


def _label(manoeuvre: str, metric: str) -> str:
    u = unit(manoeuvre, metric)
    return f"{metric}, {u}" if u else metric


def _values(rows: list[dict], key: str) -> np.ndarray:
    """One column as floats; nan where a row lacks it (rows of an older version)."""
    return np.array([float(r.get(key, math.nan)) for r in rows], dtype=float)


# ---- the figures of the headline ------------------------------------------------------------

@dataclass
class PassCount:
    """Runs of one manoeuvre (or all) and controller."""

    passed: int = 0  #: flew, and every bound held
    ok: int = 0  #: flew without error
    errors: int = 0  #: raised, or gave a nan metric (see fly_run)

    @property
    def rate(self) -> float:
        """passed / ok, nan with no run flown."""
        return self.passed / self.ok if self.ok else math.nan

    def text(self) -> str:
        """``passed/ok (pct %)``, and the errors if any."""
        if not self.ok and not self.errors:
            return "no runs"
        s = f"{self.passed}/{self.ok} ({_pct(self.rate)})"
        return s + (f" +{self.errors} errored" if self.errors else "")


def _pct(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{100 * x:.1f} %"


def pass_counts(res: Results) -> dict[tuple[str, str], PassCount]:
    """(manoeuvre or "all", controller) → its :class:`PassCount`."""
    out = {(m, c): PassCount() for m in (*res.manoeuvres, "all") for c in res.controllers}
    for r in res.rows:
        for key in ((r["manoeuvre"], r["controller"]), ("all", r["controller"])):
            n = out.setdefault(key, PassCount())
            if r["status"] == "ok":
                n.ok += 1
                n.passed += bool(r["passed"])
            else:
                n.errors += 1
    return out


def goal(res: Results) -> tuple[str, bool | None]:
    """The goal line, and whether it is met (None: no run of the goal's controller).

    The rate is over every run of :data:`GOAL_CONTROLLER` finished, an errored run counted
    outside the bounds (it gave no figure to hold them).
    """
    rows = res.select(controller=GOAL_CONTROLLER)
    want = f"at least {100 * GOAL_PASS_RATE:g} % of the {GOAL_CONTROLLER.upper()}'s runs " \
           "inside the bounds"
    if not rows:
        return f"goal: {want}: no {GOAL_CONTROLLER} runs in these results", None
    passed = sum(r["status"] == "ok" and bool(r["passed"]) for r in rows)
    errors = sum(r["status"] != "ok" for r in rows)
    rate = passed / len(rows)
    met = rate >= GOAL_PASS_RATE
    total = res.n_runs // max(len(res.controllers), 1)
    notes = [f"{errors} errored, counted outside"] if errors else []
    if len(rows) < total:
        notes.append(f"{len(rows)} of its {total} runs flown so far")
    note = f" ({'; '.join(notes)})" if notes else ""
    verdict = ("met" if met else "NOT met") + (" so far" if len(rows) < total else "")
    return f"goal: {want}: {passed}/{len(rows)} ({_pct(rate)}){note}: {verdict}", met


def headline_text(res: Results) -> str:
    """The headline table as plain text (what ``rov evaluate --report`` prints), the goal
    line last."""
    counts = pass_counts(res)
    unbounded = [m for m in res.manoeuvres if not res.bounds_of(m)]
    names = [m + ("*" if m in unbounded else "") for m in res.manoeuvres] + ["all"]
    keys = [*res.manoeuvres, "all"]
    cells = [[counts[(m, c)].text() for c in res.controllers] for m in keys]
    w0 = max(len("manoeuvre"), *map(len, names))
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in
              enumerate(res.controllers)]
    lines = [f"{res.name}: {len(res.rows)} of {res.n_runs} runs; pass rate = runs inside every "
             "bound / runs flown",
             "  ".join([f"{'manoeuvre':<{w0}}", *(f"{c:<{w}}" for c, w in
                                                   zip(res.controllers, widths, strict=True))]
                       ).rstrip()]
    for name, row in zip(names, cells, strict=True):
        lines.append("  ".join([f"{name:<{w0}}", *(f"{x:<{w}}" for x, w in
                                                   zip(row, widths, strict=True))]).rstrip())
    if unbounded:
        lines.append("* no bounds in the campaign file: every run that flew passes")
    lines.append(goal(res)[0])
    return "\n".join(lines)


# ---- one metric -----------------------------------------------------------------------------

@dataclass
class MetricSummary:
    """One metric of one manoeuvre and controller, over the runs that flew.

    Values in the metric's unit (see :mod:`autopilot.evaluate.manoeuvres`); ``median``,
    ``p95`` and ``worst`` are values of the sample (inf included), nan with none.
    """

    controller: str
    n: int  #: runs that flew
    n_inf: int  #: of them, with an infinite value
    median: float
    p95: float
    worst: float
    bound: float | None  #: the campaign's upper bound; None: none
    within: int  #: runs with value <= bound (all n without a bound)

    @property
    def rate(self) -> float:
        """within / n, nan with no run."""
        return self.within / self.n if self.n else math.nan


def metric_summary(res: Results, manoeuvre: str, metric: str,
                   controller: str) -> MetricSummary:
    """The figures of one metric's table row."""
    y = _values(res.select(manoeuvre, controller, ok=True), metric)
    bound = res.bounds_of(manoeuvre).get(metric)
    n = len(y)

    def q(p: float) -> float:  # a value of the sample (inverted CDF): no inf − inf = nan
        return float(np.quantile(y, p, method="inverted_cdf")) if n else math.nan

    within = n if bound is None else int(np.sum(y <= bound))
    return MetricSummary(controller, n, int(np.sum(np.isinf(y))), q(0.5), q(0.95),
                         float(y.max()) if n else math.nan, bound, within)


@dataclass
class Sensitivity:
    """The column a metric is most sensitive to, by Spearman's rank correlation.

    Computed per controller over its runs that flew (the two controllers meet the same
    plants but answer them differently, so pooling them would blur both); the column picked
    is the one whose rho has the smallest p-value in either controller: the largest |rho|
    when both flew as many runs, and no pick by a controller with a handful of runs (a
    campaign still flying) on a large rho by chance.

    Attributes
    ----------
    column : str
        ``coef_<name>`` (the factor the coefficient was scaled by) or ``effect_<name>``.
    rho, p : dict
        controller → Spearman's rho and its two-sided p-value (uncorrected) on ``column``.
    candidates : int
        Columns tried: a p-value times this is the Bonferroni bound for having looked at
        them all.
    best : dict
        controller → (its own most correlated column, rho).
    """

    column: str
    rho: dict[str, float]
    p: dict[str, float]
    candidates: int
    best: dict[str, tuple[str, float]] = field(default_factory=dict)


def sensitivity(res: Results, manoeuvre: str, metric: str) -> Sensitivity | None:
    """The coefficient or effect ``metric`` of ``manoeuvre`` depends on most monotonically.

    An inf ranks above every finite value (it is the worst); a nan (no figure) is left out.
    Columns constant over a controller's runs are skipped.  None when no controller has
    three runs with differing values.
    """
    from scipy.stats import spearmanr

    columns = [f"effect_{e}" for e in res.effects] + [f"coef_{c}" for c in res.coefs]
    per: dict[str, dict[str, tuple[float, float]]] = {}
    for ctl in res.controllers:
        rows = [r for r in res.select(manoeuvre, ctl, ok=True) if not math.isnan(r[metric])]
        y = _values(rows, metric)
        if len(rows) < 3 or len(np.unique(y)) < 2:
            continue
        y = np.where(np.isinf(y), np.finfo(float).max, y)  # same rank as inf, finite algebra
        x = np.column_stack([_values(rows, c) for c in columns])
        varied = [i for i in range(len(columns)) if np.ptp(x[:, i]) > 0]
        if not varied:
            continue
        rho, p = spearmanr(np.column_stack([y, x[:, varied]]))
        if np.ndim(rho) == 0:  # two columns: spearmanr gives the one number, not a matrix
            rho, p = np.array([[1.0, rho], [rho, 1.0]]), np.array([[0.0, p], [p, 0.0]])
        per[ctl] = {columns[i]: (float(rho[0, j + 1]), float(p[0, j + 1]))
                    for j, i in enumerate(varied) if not math.isnan(rho[0, j + 1])}
    per = {c: d for c, d in per.items() if d}
    if not per:
        return None
    # Smallest p in any controller, then largest |rho| (p underflows to 0 at |rho| = 1);
    # ties to the first column (effects, then coefficients).
    strength = {col: max((-d[col][1], abs(d[col][0])) for d in per.values() if col in d)
                for col in columns if any(col in d for d in per.values())}
    column = max(strength, key=lambda col: (*strength[col], -columns.index(col)))
    best = {}
    for ctl, d in per.items():
        top = max(d, key=lambda col: (abs(d[col][0]), -columns.index(col)))
        best[ctl] = (top, d[top][0])
    return Sensitivity(column, {c: d[column][0] for c, d in per.items() if column in d},
                       {c: d[column][1] for c, d in per.items() if column in d},
                       len(columns), best)


def worst_runs(res: Results, manoeuvre: str, metric: str, controller: str,
               k: int = WORST) -> list[dict]:
    """The ``k`` runs that flew with the largest ``metric`` (inf first), ties by run id."""
    rows = [r for r in res.select(manoeuvre, controller, ok=True) if not math.isnan(r[metric])]
    return sorted(rows, key=lambda r: (-r[metric], r["run_id"]))[:k]


# ---- drawing --------------------------------------------------------------------------------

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
    every = _values(res.select(manoeuvre, ok=True), metric)
    log = _log_scale(every)
    data, labels = [], []
    for ctl in res.controllers:
        y = _values(res.select(manoeuvre, ctl, ok=True), metric)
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
        x, y = _jitter(_values(rows, sens.column)), _values(rows, metric)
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
            x, y = _jitter(_values(plants, f"effect_{a}")), _jitter(_values(plants, f"effect_{b}"))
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


# ---- the page -------------------------------------------------------------------------------

_CSS = """
body { font-family: sans-serif; margin: 1.5em; max-width: 90em; }
table { border-collapse: collapse; margin: 0.5em 0 1.2em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.15em 0.5em; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.fail td { color: #b00; }
code { font-size: 0.85em; }
pre { background: #f6f6f6; padding: 0.6em; }
img { max-width: 100%; }
.note { color: #555; }
.met { color: #070; font-weight: bold; } .notmet { color: #b00; font-weight: bold; }
"""


def _fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    return "inf" if math.isinf(x) else f"{x:.4g}"


def _table(header: list[str], rows: list[list[str]], classes: list[str] | None = None) -> str:
    """An HTML table of already escaped cells; a cell starting with a digit, "-" or "inf" is
    right-aligned."""
    def cell(x: str) -> str:
        num = x[:1].isdigit() or (x[:1] != "" and x[:1] in "-–") or x == "inf"
        return f"<td class=\"num\">{x}</td>" if num else f"<td>{x}</td>"
    head = "".join(f"<th>{h}</th>" for h in header)
    body = "\n".join(f"<tr class=\"{(classes or [''] * len(rows))[i]}\">"
                     + "".join(cell(x) for x in r) + "</tr>" for i, r in enumerate(rows))
    return f"<table><tr>{head}</tr>\n{body}\n</table>"


def _anchor(*words: str) -> str:
    return "-".join(words)


def _campaign_file_note(res: Results) -> str:
    """Does the campaign file the commands name still hold this campaign (from here)?"""
    from autopilot.evaluate import campaign as cp

    if not res.file:
        return (f"The folder does not name its campaign file: the commands below say "
                f"{CAMPAIGN_PLACEHOLDER}; or give it: rov evaluate CAMPAIGN.toml --report "
                f"{res.path}.")
    try:
        now = cp.load(res.file)
    except UserError:
        return (f"{res.file} is not readable from {os.getcwd()}: run the commands below from "
                "where the campaign was flown.")
    if now.hash != res.hash:
        return (f"{res.file} has changed since (hash {now.hash}, these results {res.hash}): "
                "the commands below would fly other runs.")
    return f"{res.file} holds this campaign (hash {res.hash})."


def render_html(res: Results, sections: list[str], headline: str) -> str:
    """The page around the sections (already HTML)."""
    esc = html.escape
    goal_text, met = goal(res)
    cls = "met" if met else "notmet" if met is False else "note"
    counts = pass_counts(res)
    head = ["manoeuvre", *map(esc, res.controllers)]
    rows = [[f"<a href=\"#{_anchor(m)}\">{esc(m)}</a>"
             + ("" if res.bounds_of(m) else " (no bounds)"),
             *(esc(counts[(m, c)].text()) for c in res.controllers)] for m in res.manoeuvres]
    rows.append(["all", *(esc(counts[("all", c)].text()) for c in res.controllers)])
    errors = len(res.select(ok=False))
    toc = " · ".join(f"<a href=\"#{_anchor(m)}\">{esc(m)}</a>" for m in res.manoeuvres)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>Campaign report: {esc(res.name)}</title>
<style>{_CSS}</style></head><body>
<h1>Campaign report: {esc(res.name)}</h1>
<p>{len(res.rows)} of {res.n_runs} runs finished ({errors} errored) in {esc(str(res.path))};
campaign hash {esc(res.hash)}. {esc(_campaign_file_note(res))}</p>
<h2 id="headline">Pass rates by manoeuvre and controller</h2>
<p class="note">A run passes when every bound of the campaign file holds for it; the rate is
over the runs that flew (an errored run gave no figures: counted beside it).</p>
{_table(head, rows)}
<p class="{cls}">{esc(goal_text)}</p>
<img alt="pass rate by manoeuvre and controller" src="{FIGURE_DIR}/pass-rates.png">
<p class="note">Below, per manoeuvre and metric and per controller over the runs that flew:
the distribution (box: quartiles, whiskers 1.5 IQR; the empirical CDF, whose curve stays under
1 by the runs with an infinite value), the share within the metric's bound (red dashed line),
the metric against the coefficient factor or effect it is most sensitive to (Spearman's rank
correlation rho per controller with every <code>coef_</code> and <code>effect_</code> column,
the column of the smallest p-value in either controller; the p-values uncorrected, then times
the columns tried, for having looked at them all; runs over the bound ringed red), and the
{WORST} worst runs with the command that re-flies each and writes its tlog, which
<code>rov report</code> and <code>rov gcs --playback</code> open.</p>
<p class="note">The same, as text (what the command printed):</p>
<pre>{esc(headline)}</pre>
<p>Manoeuvres: {toc} · <a href="#effects">effects</a> · <a href="#errors">errored runs</a></p>
{"".join(sections)}
</body></html>
"""


def _effects_section(res: Results, out: Path, written: list[str]) -> str:
    esc = html.escape
    pairs = effect_pairs(res.effects)
    text = ["<h2 id=\"effects\">Where the failures lie in the effects' space</h2>"]
    if not pairs:
        return text[0] + "<p>The campaign draws fewer than two unmodelled effects.</p>"
    text.append("<p class=\"note\">A point per plant (its drawn effects; integer effects "
                "spread by ±0.2 to be seen): grey if every run on it passed, red if some "
                "failed, larger the more; an errored run counts as failed.</p>")
    draw_effects(res, pairs, out / "effects.png")
    written.append("effects.png")
    text.append("<img alt=\"failures over the effects, every manoeuvre\" "
                f"src=\"{FIGURE_DIR}/effects.png\">")
    for m in res.manoeuvres:
        if all(r["passed"] for r in res.select(m)):
            continue  # all grey: nothing to see beyond the overview
        name = f"effects-{m}.png"
        draw_effects(res, pairs, out / name, m)
        written.append(name)
        text.append(f"<h3>{esc(m)}</h3><img alt=\"failures over the effects, {esc(m)}\" "
                    f"src=\"{FIGURE_DIR}/{name}\">")
    return "\n".join(text)


def _metric_section(res: Results, m: str, metric: str, out: Path, written: list[str]) -> str:
    esc = html.escape
    sens = sensitivity(res, m, metric)
    name = f"{m}-{metric}.png"
    draw_metric(res, m, metric, sens, out / name)
    written.append(name)
    bound = res.bounds_of(m).get(metric)
    rows = []
    for ctl in res.controllers:
        s = metric_summary(res, m, metric, ctl)
        rows.append([esc(ctl), str(s.n), str(s.n_inf), _fmt(s.median), _fmt(s.p95),
                     _fmt(s.worst), _fmt(bound) if bound is not None else "none",
                     f"{s.within}/{s.n} ({_pct(s.rate)})" if bound is not None else "–"])
    u = f" ({esc(unit(m, metric))})" if unit(m, metric) else ""
    text = [f"<h3 id=\"{_anchor(m, metric)}\">{esc(m)}: {esc(metric)}{u}</h3>",
            _table(["controller", "runs", "inf", "median", "95 %", "worst", "bound",
                    "within the bound"], rows),
            f"<img alt=\"{esc(m)} {esc(metric)}: distribution and sensitivity\" "
            f"src=\"{FIGURE_DIR}/{name}\">"]
    if sens is not None:
        k = sens.candidates
        per = []
        for c in sens.rho:
            own, rho = sens.best[c]
            per.append(f"{esc(c)} rho {sens.rho[c]:+.2f} (p {sens.p[c]:.2g}, ×{k}: "
                       f"{min(1.0, k * sens.p[c]):.2g})"
                       + ("" if own == sens.column else f", its own strongest {esc(own)} "
                          f"{rho:+.2f}"))
        text.append(f"<p>Most sensitive to <b>{esc(sens.column)}</b>: {'; '.join(per)}.</p>")
    wrows, classes = [], []
    for ctl in res.controllers:
        for r in worst_runs(res, m, metric, ctl):
            effects = ", ".join(f"{e}={_fmt(r[f'effect_{e}'])}" for e in res.effects)
            over = bound is not None and not r[metric] <= bound
            classes.append("fail" if over else "")
            wrows.append([str(r["run_id"]), esc(ctl), str(r["plant"]), _fmt(r[metric]),
                          esc(effects) or "–",
                          f"<code>{esc(rerun_command(res.file, r['run_id']))}</code>"])
    if wrows:
        text.append(f"<p>The {WORST} worst runs per controller (red: over the bound):</p>")
        text.append(_table(["run", "controller", "plant", esc(metric), "effects",
                            "re-fly it, write its tlog"], wrows, classes))
    return "\n".join(text)


def fault_summary(res: Results, manoeuvre: str, controller: str) -> list[str]:
    """One row of the faults table: runs, passed, detected, median detection time, the worst
    excursions, recovered (a finite recovery), surfaced and false alarms, as text."""
    rows = res.select(manoeuvre, controller, ok=True)
    if not rows:
        return [str(len(res.select(manoeuvre, controller))), "0"] + ["–"] * 7
    col = functools.partial(_values, rows)
    detect = col("detect_s")
    finite = detect[np.isfinite(detect)]
    return [str(len(rows)), str(sum(bool(r["passed"]) for r in rows)),
            f"{int(col('detected').sum())}",
            _fmt(float(np.median(finite))) if len(finite) else "–",
            _fmt(float(col("depth_excursion_m").max())),
            _fmt(float(col("heading_excursion_deg").max())),
            f"{int(np.isfinite(col('recovery_s')).sum())}",
            f"{int(col('surfaced').sum())}", f"{int(col('false_alarms').sum())}"]


def _faults_section(res: Results, faults: list[str]) -> str:
    """The fault manoeuvres in one table: a row per fault and controller (module docstring
    of :mod:`autopilot.evaluate.manoeuvres` for the figures)."""
    esc = html.escape
    bounds = res.bounds.get("fault", {})
    header = ["fault", "controller", "runs", "passed", "detected", "detect s (median)",
              "depth excursion m (max)", "heading excursion ° (max)", "recovered",
              "surfaced", "false alarms"]
    rows, classes = [], []
    for m in faults:
        for c in res.controllers:
            cells = fault_summary(res, m, c)
            rows.append([esc(m[len(mv.FAULT_PREFIX):]), esc(c)] + cells)
            classes.append("" if cells[0] == cells[1] else "failed")
    flown = [r for m in faults for r in res.select(m, ok=True)]
    recovered = sum(math.isfinite(r["recovery_s"]) for r in flown)
    passed = sum(bool(r["passed"]) for r in flown)
    head = (f"<h2 id=\"faults\">Faults</h2><p>{len(flown)} fault runs flown: {passed} "
            f"({_pct(passed / len(flown) if flown else math.nan)}) within their bounds, "
            f"{recovered} recovered or surfaced. Bounds of every fault run "
            f"(<code>[bounds.fault]</code>): "
            + (", ".join(f"{esc(k)} ≤ {v:g}" for k, v in bounds.items()) or "none") + ".</p>")
    return head + _table(header, rows, classes)


def _errors_section(res: Results) -> str:
    esc = html.escape
    bad = res.select(ok=False)
    text = ["<h2 id=\"errors\">Errored runs</h2>"]
    if not bad:
        return text[0] + "<p>None: every run flew.</p>"
    text.append(f"<p>{len(bad)} runs raised or gave a nan metric; none of their figures "
                "counts above.</p>")
    text.append(_table(["run", "controller", "manoeuvre", "plant", "error", "re-fly it"],
                       [[str(r["run_id"]), esc(r["controller"]), esc(r["manoeuvre"]),
                         str(r["plant"]), esc(r["error"]),
                         f"<code>{esc(rerun_command(res.file, r['run_id']))}</code>"]
                        for r in bad]))
    return "\n".join(text)


def write_report(path: str | Path, campaign=None) -> tuple[Path, Results]:
    """Read the results folder ``path`` and write its report (see the module docstring).

    Parameters
    ----------
    path : path
        The results folder.
    campaign : Campaign, optional
        The campaign it must hold (:func:`load_results`).

    Returns
    -------
    (Path, Results)
        The page written, and what it shows.

    Raises
    ------
    UserError
        See :func:`load_results`; or the folder cannot be written.
    """
    res = load_results(path, campaign)
    out = res.path / FIGURE_DIR
    try:
        out.mkdir(exist_ok=True)
    except OSError as e:
        raise UserError(f"cannot write the report into {res.path}: {e.strerror}") from None
    written = ["pass-rates.png"]
    with warnings.catch_warnings():
        # All-inf or single-value samples make numpy and matplotlib talk; the page says it.
        warnings.simplefilter("ignore", RuntimeWarning)
        draw_pass_rates(res, out / "pass-rates.png")
        sections = [_effects_section(res, out, written)]
        esc = html.escape
        faults = [m for m in res.manoeuvres if m.startswith(mv.FAULT_PREFIX)]
        if faults:
            sections.append(_faults_section(res, faults))
        for m in res.manoeuvres:
            if m in faults:
                continue
            flown = res.select(m, ok=True)
            sections.append(f"<h2 id=\"{_anchor(m)}\">{esc(m)}</h2>")
            if not flown:
                n = len(res.select(m))
                sections.append(f"<p>No run of {esc(m)} flew ({n} errored): nothing to show."
                                "</p>")
                continue
            bounds = res.bounds_of(m)
            sections.append("<p class=\"note\">Bounds: " + (", ".join(
                f"{esc(k)} ≤ {v:g}" for k, v in bounds.items()) or "none") + ".</p>")
            # Twenty per-thruster activity columns would bury the rest: shown when bounded,
            # else only their summaries (code_std, ...), and the table has them all.
            shown = [k for k in mv.METRICS.get(m, ())
                     if k not in mv.PER_THRUSTER or k in bounds]
            if len(shown) < len(mv.METRICS.get(m, ())):
                sections.append("<p class=\"note\">Each thruster's activity "
                                "(<code>code_std_zf</code>, …) is in results.parquet; bound "
                                "one in the campaign file to see it here.</p>")
            for metric in shown:
                sections.append(_metric_section(res, m, metric, out, written))
        sections.append(_errors_section(res))
    for stale in out.glob("*.png"):  # figures of an earlier report no page shows now
        if stale.name not in written:
            stale.unlink()
    page = res.path / REPORT_HTML
    tmp = page.with_name(page.name + ".tmp")
    tmp.write_text(render_html(res, sections, headline_text(res)), encoding="utf-8")
    os.replace(tmp, page)
    return page, res
