"""The report of a campaign's results (``rov evaluate --report DIR``): where the runs pass,
where they fail, and the command that re-flies each of the worst.

It reads the results folder ``rov evaluate CAMPAIGN.toml -o DIR`` wrote (``campaign.json``
and the row log, or ``results.parquet``), also while the campaign is still flying, and writes

``DIR/report.html``     one page, self-contained with its figures (no script, no link out);
``DIR/report/*.png``    the figures, by relative path.

The page holds, in order:

- the headline table: the pass rate (every bound of the campaign file held) by manoeuvre and
  controller, and the goal line (at least :data:`~autopilot.evaluate.summary.GOAL_PASS_RATE`
  of the :data:`~autopilot.evaluate.summary.GOAL_CONTROLLER`'s runs inside the bounds, a run
  that errored counted outside);
- where the failures lie in the space of the unmodelled effects: the effects drawn per plant,
  two by two, each plant a point, red by how many of its runs failed;
- per manoeuvre and metric (a metric means a different thing in each manoeuvre: m for a depth
  step, deg for a heading step), per controller: the distribution (box and empirical CDF),
  the pass rate against the metric's bound, the metric against the column it is most
  sensitive to (:func:`~autopilot.evaluate.summary.sensitivity`), and the
  :data:`~autopilot.evaluate.summary.WORST` worst runs, each with the command that re-flies it
  and writes its tlog (for ``rov report`` and ``rov gcs --playback``);
- the runs that errored, with their error.

The numbers are :mod:`autopilot.evaluate.summary`'s and the PNGs
:mod:`autopilot.evaluate.plots`'; this module writes the page around them.

Every metric is "larger is worse" and every bound an upper bound (see
:mod:`autopilot.evaluate.campaign`).  A metric can be inf (a step never reached 90 %, a
vehicle that never surfaced): it counts as over any bound, ranks as the worst value, and is
drawn at the edge of a plot, with its count said.
"""

from __future__ import annotations

import functools
import html
import math
import os
import warnings
from pathlib import Path

import numpy as np

from autopilot.evaluate import manoeuvres as mv
from autopilot.evaluate.plots import draw_effects, draw_metric, draw_pass_rates, effect_pairs
from autopilot.evaluate.summary import (
    CAMPAIGN_PLACEHOLDER,
    WORST,
    Results,
    goal,
    headline_text,
    load_results,
    metric_summary,
    pass_counts,
    percent,
    rerun_command,
    sensitivity,
    unit,
    values_of,
    worst_runs,
)
from rovcore import UserError

REPORT_HTML = "report.html"
FIGURE_DIR = "report"  #: the PNGs, beside the page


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
                     f"{s.within}/{s.n} ({percent(s.rate)})" if bound is not None else "–"])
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
    col = functools.partial(values_of, rows)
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
            f"({percent(passed / len(flown) if flown else math.nan)}) within their bounds, "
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
