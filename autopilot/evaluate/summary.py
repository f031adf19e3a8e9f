"""The numbers of a campaign's report (:mod:`autopilot.evaluate.report`): the results folder
read (:func:`load_results`), the pass rates and the goal, each metric's summary, the column it
is most sensitive to and its worst runs, and the command that re-flies a run.

Every metric is "larger is worse" and every bound an upper bound; an infinite value counts as
over any bound and ranks as the worst.
"""

from __future__ import annotations

import json
import math
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from autopilot.evaluate import manoeuvres as mv
from autopilot.evaluate import results as rs
from rovcore import UserError

GOAL_CONTROLLER = "lq"  #: the controller the campaigns' goal is about
GOAL_PASS_RATE = 0.99  #: the goal: this fraction of its runs inside the bounds
WORST = 5  #: worst runs listed per manoeuvre, metric and controller
CAMPAIGN_PLACEHOLDER = "CAMPAIGN.toml"  #: in the commands when the folder names no file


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


def values_of(rows: list[dict], key: str) -> np.ndarray:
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
        s = f"{self.passed}/{self.ok} ({percent(self.rate)})"
        return s + (f" +{self.errors} errored" if self.errors else "")


def percent(x: float) -> str:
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
    return f"goal: {want}: {passed}/{len(rows)} ({percent(rate)}){note}: {verdict}", met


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
    y = values_of(res.select(manoeuvre, controller, ok=True), metric)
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
        y = values_of(rows, metric)
        if len(rows) < 3 or len(np.unique(y)) < 2:
            continue
        y = np.where(np.isinf(y), np.finfo(float).max, y)  # same rank as inf, finite algebra
        x = np.column_stack([values_of(rows, c) for c in columns])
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

