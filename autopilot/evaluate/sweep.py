"""Tuning sweeps: parameter values crossed with a campaign (``rov evaluate --sweep``) or with
a set of tlogs (``rov reestimate --sweep``), and the settings ranked by a stated score.

A sweep is a list of ``(NAME, (v1, v2, …))``: parameters of the registry
(``rovcore/parameters.toml``) with the values to try, each checked against the parameter's
range and type.  Its *settings* are the cross product of the lists, the first name outermost:
``A=1,2 B=5,6`` gives the settings 0 … 3 = (1, 5), (1, 6), (2, 5), (2, 6).

A campaign's sweep comes from its ``[sweep]`` table (``NAME = [v1, v2]``) and ``--sweep
NAME=v1,v2,...`` options, which replace a name the file sweeps or add one after its names.
The settings are the campaign's outermost axis: run ids 0 … k−1 are setting 0 (k = the
campaign's own cross product), k … 2k−1 setting 1, and so on, and every setting meets the same
plants, noise and currents.  The sweep is part of the campaign's identity and hash, so a swept
campaign's results have their own folder and resume like any other.

The score of ``rov evaluate --sweep`` (:func:`rank_campaign`), per setting:

1. the **pass rate**: the share of its runs that hold every bound of the campaign (a run that
   failed with an error does not pass); higher is better;
2. to break ties, the **bound ratio**: the mean over its runs of the mean over the run's
   bounded metrics of metric / bound (bounds > 0 only), each ratio capped at
   :data:`RATIO_CAP` (an inf metric, or a run with an error, counts as the cap); lower is
   better, below 1 means inside the bounds on average;
3. then the lower setting index.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import itertools
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

from rovcore import UserError
from rovcore.params import ParamDef, ParamError, default_definitions

#: A sweep: (parameter name, the values to try) in order.
Sweep = tuple[tuple[str, tuple[float, ...]], ...]

#: Parameters a campaign's sweep may not set, and why.
NOT_SWEPT = {"CTL_TYPE": "the campaign's controllers choose it"}
#: Registry groups whose parameters the estimator reads (``rov reestimate --sweep``).
ESTIMATOR_GROUPS = ("estimator", "sensor")
RATIO_CAP = 10.0  #: a metric / bound ratio counts at most this much in the bound ratio
SWEEP_CSV = "sweep.csv"  #: the ranked settings, in a campaign's results folder
PRINTED_MEDIANS = 4  #: median columns printed of the ranked table (sweep.csv has them all)


class SweepError(UserError):
    """A bad ``--sweep`` or ``[sweep]``: one line naming the parameter and the problem."""


@functools.cache
def _definitions() -> dict[str, ParamDef]:
    return {d.name: d for d in default_definitions()}


def check(name: str, values: Iterable, groups: Sequence[str] | None = None
          ) -> tuple[float, ...]:
    """Check one swept parameter and its values against the registry.

    Parameters
    ----------
    name : str
        A parameter of ``rovcore/parameters.toml``.
    values : iterable of numbers
        The values to try, in the parameter's unit.
    groups : sequence of str, optional
        Only parameters of these registry groups (e.g. :data:`ESTIMATOR_GROUPS`); default any
        but :data:`NOT_SWEPT`.

    Returns
    -------
    tuple of float

    Raises
    ------
    ParamError
        One line naming the parameter: unknown, not of ``groups``, not sweepable, no values,
        a value that is no number, out of its range, not whole for an integer parameter, or
        given twice.
    """
    defs = _definitions()
    if name not in defs:
        raise ParamError(f"no parameter {name!r}; `rov params` lists them")
    d = defs[name]
    if groups is None and name in NOT_SWEPT:
        raise ParamError(f"{name} cannot be swept: {NOT_SWEPT[name]}")
    if groups is not None and d.group not in groups:
        raise ParamError(f"{name} is in the {d.group or '(none)'} group, not a parameter the "
                         f"estimator reads (the {' or '.join(groups)} group)")
    values = list(values)
    if not values:
        raise ParamError(f"{name}: no values to sweep")
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ParamError(f"{name}: {v!r} is not a number")
        out.append(d.check(v))
    twice = [v for i, v in enumerate(out) if v in out[:i]]
    if twice:
        raise ParamError(f"{name}: the value {twice[0]:g} twice")
    return tuple(out)


def parse(items: Sequence[str], groups: Sequence[str] | None = None,
          option: str = "--sweep") -> Sweep:
    """Parse ``NAME=v1,v2,...`` options into a checked sweep.

    Raises
    ------
    SweepError
        ``--sweep 'ITEM': what is wrong``, for the first bad item.
    """
    sweep: list[tuple[str, tuple[float, ...]]] = []
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        try:
            if not sep or not name or not text.strip():
                raise ParamError("write NAME=v1,v2,... with numbers")
            values = []
            for word in text.split(","):
                try:
                    values.append(float(word))
                except ValueError:
                    raise ParamError(f"{word.strip()!r} is not a number") from None
            if name in (n for n, _ in sweep):
                raise ParamError(f"{name} swept twice")
            sweep.append((name, check(name, values, groups)))
        except ParamError as e:
            raise SweepError(f"{option} {item!r}: {e}") from None
    return tuple(sweep)


def merge(base: Sweep, extra: Sweep) -> Sweep:
    """``base`` with each name of ``extra`` replacing its values there, or added after."""
    out = dict(base)
    out.update(extra)
    return tuple(out.items())


def n_settings(sweep: Sweep) -> int:
    """How many settings the sweep has (1 without a sweep: the registry's defaults)."""
    return math.prod(len(values) for _, values in sweep)


def setting(sweep: Sweep, index: int) -> dict[str, float]:
    """The parameter values of setting ``index`` (first name outermost); {} without a sweep.

    Raises
    ------
    IndexError
        If ``index`` is not in 0 … n_settings−1.
    """
    if not 0 <= index < n_settings(sweep):
        raise IndexError(f"setting {index} not in 0..{n_settings(sweep) - 1}")
    out = {}
    for name, values in reversed(sweep):
        index, i = divmod(index, len(values))
        out[name] = values[i]
    return dict(reversed(out.items()))


def settings(sweep: Sweep) -> list[dict[str, float]]:
    """Every setting, in index order (``[{}]`` without a sweep)."""
    names = [n for n, _ in sweep]
    return [dict(zip(names, combo, strict=True))
            for combo in itertools.product(*(v for _, v in sweep))]


def apply(campaign, items: Sequence[str]):
    """``campaign`` with the ``--sweep`` options ``items`` merged into its sweep.

    Raises
    ------
    SweepError
        One line naming the bad option.
    """
    if not items:
        return campaign
    return dataclasses.replace(campaign, sweep=merge(campaign.sweep, parse(items)))


# ---- ranking a campaign's settings ------------------------------------------------------------

def _ratio(value: float, bound: float) -> float:
    r = value / bound
    return RATIO_CAP if math.isnan(r) else min(r, RATIO_CAP)


def _median(xs: list[float]) -> float:
    xs = sorted(x for x in xs if not math.isnan(x))
    if not xs:
        return math.nan
    mid = len(xs) // 2
    return xs[mid] if len(xs) % 2 else 0.5 * (xs[mid - 1] + xs[mid])


def rank_campaign(campaign, rows: Sequence[dict]) -> list[dict]:
    """Rank the settings of a swept campaign by the score of the module docstring.

    Parameters
    ----------
    campaign : Campaign
    rows : sequence of dict
        Its rows (:func:`~autopilot.evaluate.campaign.fly_run`), any order.

    Returns
    -------
    list of dict, best first
        ``rank`` (1 = best), ``setting``, ``param_<NAME>`` per swept parameter, ``runs``,
        ``passed``, ``errors``, ``pass_rate`` (0 … 1), ``bound_ratio`` (nan: no bounded
        metric), and ``median_<manoeuvre>.<metric>`` for each bounded metric and each
        manoeuvre's ``rms`` (m or deg, in the metric's unit; nan: no run).
    """
    from autopilot.evaluate import manoeuvres as mv

    medians = []
    for man in campaign.manoeuvres:
        keys = list(campaign.bounds.get(man, {}))
        if "rms" in mv.metrics_of(man) and "rms" not in keys:
            keys.append("rms")
        medians += [(man, k) for k in keys]
    by_setting: dict[int, list[dict]] = {i: [] for i in range(n_settings(campaign.sweep))}
    for row in rows:
        by_setting[row.get("setting", 0)].append(row)
    table = []
    for index, runs in by_setting.items():
        ratios = []
        for r in runs:
            bounds = {k: b for k, b in campaign.bounds.get(r["manoeuvre"], {}).items() if b > 0}
            if not bounds:
                continue
            if r["status"] != "ok":
                ratios.append(RATIO_CAP)
            else:
                ratios.append(sum(_ratio(r[k], b) for k, b in bounds.items()) / len(bounds))
        passed = sum(bool(r["passed"]) for r in runs)
        entry = {"setting": index}
        entry.update({f"param_{k}": v for k, v in setting(campaign.sweep, index).items()})
        entry.update(runs=len(runs), passed=passed,
                     errors=sum(r["status"] != "ok" for r in runs),
                     pass_rate=passed / len(runs) if runs else 0.0,
                     bound_ratio=sum(ratios) / len(ratios) if ratios else math.nan)
        for man, k in medians:
            entry[f"median_{man}.{k}"] = _median([r[k] for r in runs
                                                  if r["manoeuvre"] == man and r["status"] == "ok"])
        table.append(entry)
    table.sort(key=lambda e: (-e["pass_rate"], _nan_last(e["bound_ratio"]), e["setting"]))
    return [dict(rank=i, **e) for i, e in enumerate(table, 1)]


def _nan_last(x: float) -> float:
    return math.inf if math.isnan(x) else x


# ---- tables ---------------------------------------------------------------------------------

def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def format_table(table: Sequence[dict], columns: Sequence[str] | None = None) -> list[str]:
    """Lines of a fixed-width text table of ``table``'s dicts (``columns``: which keys)."""
    if not table:
        return ["(no settings)"]
    columns = list(columns or table[0])
    cells = [[_cell(e[c]) for c in columns] for e in table]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(columns, widths, strict=True))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)) for row in cells]
    return lines


def write_csv(table: Sequence[dict], path: str | Path) -> Path:
    """Write ``table`` (dicts alike) as CSV at ``path``, atomically (a temporary file renamed)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(table[0]) if table else ["rank"])
        w.writeheader()
        for e in table:
            w.writerow({k: repr(v) if isinstance(v, float) else v for k, v in e.items()})
    os.replace(tmp, path)
    return path


def report_campaign(campaign, rows: Sequence[dict], out: str | Path, stream=None) -> Path:
    """Rank a swept campaign's settings, print the table (the first
    :data:`PRINTED_MEDIANS` medians) and write all of it to ``out/sweep.csv``; its path."""
    table = rank_campaign(campaign, rows)
    median_cols = [c for c in (table[0] if table else {}) if c.startswith("median_")]
    columns = [c for c in (table[0] if table else {}) if not c.startswith("median_")]
    print("settings ranked by pass rate (higher first), then bound ratio: mean metric/bound "
          f"(lower first, capped at {RATIO_CAP:g})", file=stream)
    for line in format_table(table, columns + median_cols[:PRINTED_MEDIANS]):
        print(line, file=stream)
    path = write_csv(table, Path(out) / SWEEP_CSV)
    print(f"sweep={path}", file=stream)
    return path
