"""The campaign report (``rov evaluate --report DIR``): pass rates, the goal, the worst runs
and their re-fly commands, the sensitivity pick, the figures, and one line for a bad folder.

Most tests read a synthetic campaign: the real row-making (``fly_run``, bounds, errors)
with the flight replaced by metrics we choose, so every number on the page is known.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
import shlex
from pathlib import Path

import pytest

from autopilot.cli import build_parser
from autopilot.cli import main as rov
from autopilot.evaluate import campaign as cp
from autopilot.evaluate import report as rp
from autopilot.evaluate import summary as sm
from autopilot.evaluate.commands import evaluate
from autopilot.evaluate.results import CAMPAIGN_FILE, ROW_LOG, ResultsDir
from rovcore.vehicle import Vehicle

pytestmark = pytest.mark.slow  # flies and reports small campaigns

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT / "campaigns" / "smoke.toml"
PLANTS = 20
SYNTHETIC = f"""\
[campaign]
name = "synthetic"
seed = 7
controllers = ["lq", "dec"]
manoeuvres = ["depth_step", "gcs_loss_surface", "pitch_step"]
plants = {PLANTS}
perturb = 0.25

[effects]
actuation_delay_frames = [0, 10]
reverse_thrust_ratio = [0.6, 1.0]

[bounds.depth_step]
overshoot_pct = 8.0

[bounds.gcs_loss_surface]
time_to_surface_s = 15.0
"""
# Run ids: controller outermost, then manoeuvre, then plant (campaign.run_spec).
LQ_DEPTH, LQ_GCS, DEC_DEPTH, DEC_GCS = 0, PLANTS, 3 * PLANTS, 4 * PLANTS


def _synthetic_flight(campaign):
    """A stand-in for the flight whose metrics follow from the plant alone.

    depth_step's overshoot_pct is 0.5 k % for the LQ and 12 − 0.5 k % for the decentralized,
    k the rank (0 … 19) of the plant's Z_w factor: pass rates 17/20 and 12/20 against 8 %,
    and Spearman's rho ±1 with coef_Z_w.  gcs_loss_surface's time_to_surface_s is
    7 + 0.1 plant s for the LQ (plant 3 never surfaces: inf) and 9 + 0.5 plant s for the
    decentralized (plant 5 raises): 19/20 and 12/19 against 15 s.
    """
    vehicle = Vehicle.load()  # the nominal vehicle the runs' plants are perturbed from
    seeds = [cp.run_spec(campaign, i).plant_seed for i in range(PLANTS)]
    zw = [vehicle.perturbation_factors(campaign.perturb, s)["Z_w"] for s in seeds]
    rank = {p: k for k, p in enumerate(sorted(range(PLANTS), key=zw.__getitem__))}

    def fly(spec, campaign, tlog=None):
        out = dict.fromkeys(cp.mv.ALL_METRICS, math.nan)
        k, p, lq = rank[spec.plant], spec.plant, spec.controller == "lq"
        if spec.manoeuvre in ("depth_step", "pitch_step"):
            out.update(rise_s=2.0 + 0.01 * p, overshoot_pct=0.5 * k if lq else 12 - 0.5 * k,
                       settle_s=5.0, rms=0.01 + 0.001 * p, iae=3.0 + p, peak_code=255.0)
        else:
            if not lq and p == 5:
                raise RuntimeError("synthetic failure")
            t = (math.inf if p == 3 else 7 + 0.1 * p) if lq else 9 + 0.5 * p
            out.update(time_to_surface_s=t, worst_pitch_deg=4.0 + 0.2 * p, peak_code=200.0,
                       float_overshoot_m=0.01, sink_back_m=0.01, float_settle_s=2.0)
        return out

    return fly, rank


def _run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = rov(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """The synthetic campaign "flown" into a folder and reported through the CLI, once."""
    base = tmp_path_factory.mktemp("synthetic")
    toml = base / "synthetic.toml"
    toml.write_text(SYNTHETIC)
    campaign = cp.load(toml)
    fly, rank = _synthetic_flight(campaign)
    out = base / "results"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cp, "fly_manoeuvre", fly)
        evaluate(campaign, out, workers=1, stream=io.StringIO())
    code, stdout, stderr = _run_cli(["evaluate", "--report", str(out)])
    assert code == 0, stderr
    page = (out / rp.REPORT_HTML).read_text()
    return {"dir": out, "toml": toml, "campaign": campaign, "rank": rank, "stdout": stdout,
            "html": page}


def test_the_headline_gives_pass_rates_by_manoeuvre_and_controller_and_the_goal(synthetic):
    lines = {line.split()[0]: line for line in synthetic["stdout"].splitlines() if line}
    assert re.search(r"depth_step\s+17/20 \(85\.0 %\)\s+12/20 \(60\.0 %\)", lines["depth_step"])
    assert re.search(r"gcs_loss_surface\s+19/20 \(95\.0 %\)\s+12/19 \(63\.2 %\) \+1 errored",
                     lines["gcs_loss_surface"])
    assert lines["pitch_step*"].split()[1:] == ["20/20", "(100.0", "%)", "20/20", "(100.0", "%)"]
    assert re.search(r"all\s+56/60 \(93\.3 %\)\s+44/59 \(74\.6 %\) \+1 errored", lines["all"])
    assert ("goal: at least 99 % of the LQ's runs inside the bounds: 56/60 (93.3 %): NOT met"
            in synthetic["stdout"])
    assert f"report={synthetic['dir'] / 'report.html'}" in synthetic["stdout"]
    page = synthetic["html"]  # the same table on the page
    assert "<td class=\"num\">17/20 (85.0 %)</td><td class=\"num\">12/20 (60.0 %)</td>" in page
    assert "12/19 (63.2 %) +1 errored" in page and "NOT met" in page


def test_the_goal_counts_an_errored_run_outside_and_says_when_it_is_met(synthetic):
    res = sm.load_results(synthetic["dir"])
    res.rows = [r for r in res.rows if r["controller"] == "dec" or r["passed"]]
    res.n_runs = 2 * 56  # as if the campaign held only the LQ runs that passed
    text, met = sm.goal(res)
    assert met is True and text.endswith(": 56/56 (100.0 %): met"), text
    res.rows[0] = dict(res.rows[0], status="error", passed=False, error="x")  # an LQ run
    text, met = sm.goal(res)
    assert met is False and text.endswith("55/56 (98.2 %) (1 errored, counted outside): NOT met")


def test_the_worst_five_are_the_largest_values_inf_first_each_with_its_rerun_command(synthetic):
    res = sm.load_results(synthetic["dir"])
    by_rank = {k: p for p, k in synthetic["rank"].items()}
    worst = sm.worst_runs(res, "depth_step", "overshoot_pct", "lq")
    assert [r["run_id"] for r in worst] == [LQ_DEPTH + by_rank[k] for k in (19, 18, 17, 16, 15)]
    assert [r["overshoot_pct"] for r in worst] == [9.5, 9.0, 8.5, 8.0, 7.5]
    worst = sm.worst_runs(res, "depth_step", "overshoot_pct", "dec")
    assert [r["run_id"] for r in worst] == [DEC_DEPTH + by_rank[k] for k in range(5)]
    gcs = sm.worst_runs(res, "gcs_loss_surface", "time_to_surface_s", "lq")
    assert [r["run_id"] for r in gcs] == [LQ_GCS + p for p in (3, 19, 18, 17, 16)]
    assert math.isinf(gcs[0]["time_to_surface_s"])
    page = synthetic["html"]
    for r in worst + gcs:
        cmd = sm.rerun_command(str(synthetic["toml"]), r["run_id"])
        assert f"<code>{cmd}</code>" in page
    # The inf run is over the bound, marked as such, and said in the distribution's table.
    assert re.search(rf"<tr class=\"fail\"><td class=\"num\">{LQ_GCS + 3}</td><td>lq</td>"
                     r"<td class=\"num\">3</td><td class=\"num\">inf</td>", page)
    assert "<td class=\"num\">19/20 (95.0 %)</td>" in page


def test_each_metric_is_plotted_against_the_column_it_is_most_sensitive_to(synthetic):
    res = sm.load_results(synthetic["dir"])
    sens = sm.sensitivity(res, "depth_step", "overshoot_pct")
    assert sens.column == "coef_Z_w"
    assert sens.rho == {"lq": pytest.approx(1.0), "dec": pytest.approx(-1.0)}
    assert sens.candidates == len(res.effects) + len(res.coefs) == 2 + 28
    assert sm.sensitivity(res, "depth_step", "settle_s") is None  # constant: nothing to say
    for r in res.rows:  # every other column constant: one candidate left
        r.update({k: 1.0 for k in r if k.startswith(("coef_", "effect_")) and k != "coef_Z_w"})
    sens = sm.sensitivity(res, "depth_step", "overshoot_pct")
    assert sens.column == "coef_Z_w" and sens.rho["dec"] == pytest.approx(-1.0)
    assert "Most sensitive to <b>coef_Z_w</b>" in synthetic["html"]
    assert "Most sensitive to <b>coef_Z_w</b>: lq rho +1.00 (p 0, ×30: 0); dec rho -1.00" \
        in synthetic["html"]


def test_the_rerun_command_parses_with_the_real_cli_and_names_the_stored_campaign(synthetic):
    meta = json.loads((synthetic["dir"] / CAMPAIGN_FILE).read_text())
    assert meta["file"] == str(synthetic["toml"])  # stored by the flight, outside the hash
    commands = re.findall(r"<code>(rov evaluate [^<]+)</code>", synthetic["html"])
    assert len(commands) >= 2 * 5 * 7  # five per controller and metric, and the errored run
    argv = shlex.split(commands[0])
    args = build_parser().parse_args(argv[1:])
    assert args.command == "evaluate" and args.campaign == str(synthetic["toml"])
    assert args.tlog == f"run-{args.rerun}.tlog" and args.report is None
    assert cp.load(args.campaign).hash == synthetic["campaign"].hash
    assert 0 <= args.rerun < synthetic["campaign"].n_runs


def test_the_page_is_self_contained_and_its_figures_are_real_pngs(synthetic):
    page, folder = synthetic["html"], synthetic["dir"]
    images = re.findall(r"<img [^>]*src=\"([^\"]+)\"", page)
    # pass rates, the effects overview and the two manoeuvres with failures, one per metric
    # (depth_step 6; gcs_loss_surface 3, and 3 of how it comes to rest; pitch_step 6)
    assert len(images) == 1 + 1 + 2 + 6 + (3 + 3) + 6
    assert {f"report/{n}" for n in ("pass-rates.png", "effects.png", "effects-depth_step.png",
                                    "depth_step-overshoot_pct.png",
                                    "gcs_loss_surface-time_to_surface_s.png")} <= set(images)
    for src in images:
        data = (folder / src).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 5_000, src
    assert sorted(p.name for p in (folder / "report").iterdir()) == sorted(
        Path(s).name for s in images)
    for outside in ("http://", "https://", "<script", "<link"):
        assert outside not in page
    assert "synthetic failure" in page  # the errored run's table


def test_a_folder_still_being_written_is_reported_and_left_untouched(synthetic, tmp_path):
    out = tmp_path / "flying"
    out.mkdir()
    src = synthetic["dir"]
    lines = (src / ROW_LOG).read_text().splitlines(keepends=True)
    meta = json.loads((src / CAMPAIGN_FILE).read_text())
    del meta["file"]  # flown before the folder named its campaign file
    (out / CAMPAIGN_FILE).write_text(json.dumps(meta))
    log = "".join(lines[:30]) + lines[30][:50]  # a row being written
    (out / ROW_LOG).write_text(log)
    code, stdout, _ = _run_cli(["evaluate", "--report", str(out)])
    assert code == 0
    assert (out / ROW_LOG).read_text() == log
    assert "synthetic: 30 of 120 runs" in stdout
    assert "(30 of its 60 runs flown so far): NOT met so far" in stdout
    page = (out / rp.REPORT_HTML).read_text()
    assert "<code>rov evaluate CAMPAIGN.toml --rerun 0 --tlog run-0.tlog</code>" in page
    assert "The folder does not name its campaign file" in page


def test_only_errored_runs_still_make_a_report_that_says_so(tmp_path):
    toml = tmp_path / "broken.toml"
    toml.write_text(SYNTHETIC.replace(f"plants = {PLANTS}", "plants = 2"))
    campaign = cp.load(toml)

    def broken(spec, campaign, tlog=None):
        raise RuntimeError("plant on fire")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cp, "fly_manoeuvre", broken)
        evaluate(campaign, tmp_path / "out", workers=1, stream=io.StringIO())
    code, stdout, _ = _run_cli(["evaluate", str(toml), "--report", str(tmp_path / "out")])
    assert code == 0
    assert re.search(r"depth_step\s+0/0 \(n/a\) \+2 errored\s+0/0 \(n/a\) \+2 errored", stdout)
    assert "0/6 (0.0 %) (6 errored, counted outside): NOT met" in stdout
    page = (tmp_path / "out" / rp.REPORT_HTML).read_text()
    assert "No run of depth_step flew (4 errored)" in page
    assert page.count("RuntimeError: plant on fire") == 12
    assert (tmp_path / "out" / "report" / "pass-rates.png").stat().st_size > 5_000


@pytest.mark.parametrize("case", ["missing", "empty", "foreign", "no_rows", "file"])
def test_a_folder_without_results_is_one_line(tmp_path, case):
    target = tmp_path / "dir"
    if case in ("empty", "foreign", "no_rows"):
        target.mkdir()
    if case == "foreign":
        (target / "notes.txt").write_text("hello")
    if case == "no_rows":
        ResultsDir(target, cp.load(SMOKE)).open()
    if case == "file":
        target.write_text("x")
    code, stdout, err = _run_cli(["evaluate", "--report", str(target)])
    assert code == 2 and stdout == ""
    assert len(err.strip().splitlines()) == 1, err
    words = {"missing": "does not exist", "empty": "is empty: fly a campaign into it first",
             "foreign": "holds no campaign.json: not a results folder",
             "no_rows": f"holds no finished run yet: fly them with rov evaluate {SMOKE} -o",
             "file": "is a file"}[case]
    assert err.startswith(f"rov evaluate: {target}") and words in err, err
    assert not (tmp_path / "dir" / rp.REPORT_HTML).exists()


def test_another_campaigns_file_or_a_flying_option_with_report_is_one_line(synthetic, tmp_path):
    other = tmp_path / "other.toml"
    other.write_text(SYNTHETIC.replace("seed = 7", "seed = 8"))
    code, _, err = _run_cli(["evaluate", str(other), "--report", str(synthetic["dir"])])
    assert code == 2 and len(err.splitlines()) == 1
    assert "holds the results of another campaign" in err
    code, _, err = _run_cli(["evaluate", "--report", str(synthetic["dir"]), "-o", "x",
                             "--workers", "2"])
    assert code == 2 and err.strip() == ("rov evaluate: --report DIR reads the results in DIR "
                                         "and flies nothing: drop -o, --workers")
    code, _, err = _run_cli(["evaluate", "-o", str(tmp_path / "y")])
    assert code == 2 and "give the campaign file" in err


def test_an_older_folder_learns_its_campaign_file_on_resume(tmp_path):
    campaign = cp.load(SMOKE)
    out = tmp_path / "old"
    ResultsDir(out, campaign).open()
    meta = json.loads((out / CAMPAIGN_FILE).read_text())
    del meta["file"]  # as rov evaluate wrote it before the report
    (out / CAMPAIGN_FILE).write_text(json.dumps(meta))
    ResultsDir(out, campaign).open()
    assert json.loads((out / CAMPAIGN_FILE).read_text()) == dict(meta, file=str(SMOKE))


def test_the_report_of_the_flown_smoke_campaign(tmp_path):
    out = tmp_path / "smoke"
    rows = evaluate(cp.load(SMOKE), out, workers=1, stream=io.StringIO())
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    code, stdout, err = _run_cli(["evaluate", "--report", str(out)])
    assert code == 0, err
    per = {c: sum(r["passed"] for r in rows if r["controller"] == c) for c in ("lq", "dec")}
    assert re.search(rf"depth_step\s+{per['lq']}/2 \(\d+\.\d %\)\s+{per['dec']}/2 ", stdout)
    page = (out / rp.REPORT_HTML).read_text()
    assert f"{SMOKE} holds this campaign" in page
    assert sm.rerun_command(str(SMOKE), 3) in page or sm.rerun_command(str(SMOKE), 2) in page
    assert (out / "report" / "depth_step-overshoot_pct.png").stat().st_size > 5_000
