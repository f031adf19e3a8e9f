"""Tuning sweeps of ``rov evaluate``: parameter settings crossed with a campaign, in its hash
(resume), applied to each run, ranked by the stated score; bad sweeps are one line."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from autopilot.cli import main as rov
from autopilot.evaluate import campaign as cp
from autopilot.evaluate import executors
from autopilot.evaluate import sweep as sw
from autopilot.evaluate.commands import evaluate
from autopilot.evaluate.results import ROW_LOG
from rovcore.params import ParamRegistry

#: One run per setting: the LQ's depth step on one plant, 5 s after arming.
ONE = """\
[campaign]
name = "one"
seed = 7
controllers = ["lq"]
manoeuvres = ["depth_step"]
plants = 1
perturb = 0.1
seconds = 5.0

[bounds.depth_step]
overshoot_pct = 8.0
peak_code = 255.0
"""
#: LQ_LAM2_D: the default and ten times it, which overshoots the 2 m step more.
LAM2_DEFAULT = ParamRegistry()["LQ_LAM2_D"]
LAM2_TENFOLD = round(10 * LAM2_DEFAULT, 9)
LAM2 = f"LQ_LAM2_D={LAM2_DEFAULT},{LAM2_TENFOLD}"


@pytest.fixture(scope="module")
def one_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep") / "one.toml"
    path.write_text(ONE)
    return path


@pytest.fixture(scope="module")
def swept(one_file):
    return sw.apply(cp.load(one_file), [LAM2])


@pytest.fixture(scope="module")
def swept_rows(swept, tmp_path_factory):
    """The swept campaign flown serially, once for the module."""
    out = tmp_path_factory.mktemp("swept")
    return out, evaluate(swept, out, workers=1)


def test_settings_are_the_cross_product_first_name_outermost():
    sweep = sw.parse(["LQ_LAM1_D=0.1,0.2", "DEC_DEPTH_KP=1,2,3"])
    assert sw.n_settings(sweep) == 6
    assert [sw.setting(sweep, i) for i in range(6)] == sw.settings(sweep)
    assert sw.settings(sweep)[:4] == [
        {"LQ_LAM1_D": 0.1, "DEC_DEPTH_KP": 1.0}, {"LQ_LAM1_D": 0.1, "DEC_DEPTH_KP": 2.0},
        {"LQ_LAM1_D": 0.1, "DEC_DEPTH_KP": 3.0}, {"LQ_LAM1_D": 0.2, "DEC_DEPTH_KP": 1.0}]
    assert sw.settings(()) == [{}] and sw.n_settings(()) == 1
    with pytest.raises(IndexError):
        sw.setting(sweep, 6)


def test_the_settings_are_the_outermost_axis_of_the_runs(one_file, swept):
    smoke = cp.load(Path(__file__).resolve().parents[2] / "campaigns" / "smoke.toml")
    big = sw.apply(smoke, ["LQ_LAM1_D=0.1,0.2,0.4"])
    assert big.n_runs == 3 * smoke.n_runs == 12
    for run_id in range(big.n_runs):
        spec = cp.run_spec(big, run_id)
        base = cp.run_spec(smoke, run_id % smoke.n_runs)
        assert spec.setting == run_id // smoke.n_runs
        assert spec.params == {"LQ_LAM1_D": (0.1, 0.2, 0.4)[spec.setting]}
        # Every setting meets the same plants, noise and currents as the unswept campaign.
        assert (spec.controller, spec.plant_seed, spec.noise_seed, spec.effects) == (
            base.controller, base.plant_seed, base.noise_seed, base.effects)
    assert cp.run_spec(smoke, 0).params == {} and cp.run_spec(smoke, 0).param_registry() is None
    assert cp.run_spec(big, 4).param_registry()["LQ_LAM1_D"] == 0.2


def test_a_sweep_flies_each_setting_with_its_parameters(one_file, swept, swept_rows, tmp_path):
    _, rows = swept_rows
    assert swept.n_runs == 2 and [r["run_id"] for r in rows] == [0, 1]
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    assert [(r["setting"], r["param_LQ_LAM2_D"]) for r in rows] == [
        (0, LAM2_DEFAULT), (1, LAM2_TENFOLD)]
    assert rows[0]["plant_seed"] == rows[1]["plant_seed"]
    # The gain matters: ten times the acceleration weight overshoots the step more.
    assert rows[1]["overshoot_pct"] > rows[0]["overshoot_pct"] + 1.0
    # ... and setting 0 (the default value) flies exactly the unswept campaign's run.
    plain = evaluate(cp.load(one_file), tmp_path, workers=1)
    assert "setting" not in plain[0] and "param_LQ_LAM2_D" not in plain[0]
    assert all(plain[0][k] == rows[0][k] for k in ("overshoot_pct", "rms", "iae", "peak_code"))


def _row(setting, status="ok", passed=True, **metrics):
    return dict({k: math.nan for k in ("overshoot_pct", "peak_code", "rms")}, setting=setting,
                manoeuvre="depth_step", status=status, passed=passed, **metrics)


def test_ranking_is_pass_rate_then_bound_ratio_then_setting(one_file):
    c = sw.apply(cp.load(one_file), ["LQ_LAM2_D=0.01,0.02,0.03,0.04,0.05,0.06"])
    ok = {"peak_code": 200.0, "rms": 0.1}
    rows = [
        # setting 0: 1 of 2 passes, close to the bounds
        _row(0, overshoot_pct=4.0, **ok), _row(0, passed=False, overshoot_pct=9.0, **ok),
        # setting 1: both pass, far inside (ratios (1/8 + 200/255) / 2)
        _row(1, overshoot_pct=1.0, **ok), _row(1, overshoot_pct=1.0, **ok),
        # setting 2: both pass, nearer the bounds: ranks after 1
        _row(2, overshoot_pct=6.0, **ok), _row(2, overshoot_pct=6.0, **ok),
        # setting 3: a run with an error (counts as a failure, ratio at the cap)
        _row(3, overshoot_pct=0.0, **ok), _row(3, status="error", passed=False),
        # setting 4: an inf metric is capped, not infinite (0, 3 and 4 tie on pass rate)
        _row(4, overshoot_pct=math.inf, passed=False, **ok), _row(4, overshoot_pct=0.0, **ok),
        # setting 5: the same as setting 1, which the lower index puts first
        _row(5, overshoot_pct=1.0, **ok), _row(5, overshoot_pct=1.0, **ok),
    ]
    table = sw.rank_campaign(c, rows[::-1])  # any order in
    assert [e["setting"] for e in table] == [1, 5, 2, 0, 4, 3]
    assert [e["rank"] for e in table] == [1, 2, 3, 4, 5, 6]
    by = {e["setting"]: e for e in table}
    assert by[1]["pass_rate"] == 1.0 and by[0]["pass_rate"] == 0.5 == by[3]["pass_rate"]
    assert by[1]["bound_ratio"] == pytest.approx((1 / 8 + 200 / 255) / 2)
    cap = sw.RATIO_CAP
    assert by[3]["bound_ratio"] == pytest.approx(((0 + 200 / 255) / 2 + cap) / 2)
    assert by[4]["bound_ratio"] == pytest.approx(((cap + 200 / 255) / 2 + (200 / 255) / 2) / 2)
    assert by[0]["bound_ratio"] == pytest.approx(((4 / 8 + 200 / 255) / 2
                                                  + (9 / 8 + 200 / 255) / 2) / 2)
    assert by[3]["errors"] == 1 and by[3]["runs"] == 2 and by[3]["param_LQ_LAM2_D"] == 0.04
    assert by[2]["median_depth_step.overshoot_pct"] == 6.0
    assert by[3]["median_depth_step.rms"] == 0.1  # the error row (nan) is left out


def test_the_cli_prints_the_ranked_settings_and_writes_sweep_csv(one_file, swept_rows, tmp_path,
                                                                   capsys, monkeypatch):
    src, rows = swept_rows
    out = tmp_path / "cli"
    out.mkdir()
    for name in ("campaign.json", ROW_LOG):
        (out / name).write_bytes((src / name).read_bytes())
    flown = []
    monkeypatch.setattr(executors, "fly_run", lambda c, i: flown.append(i))
    assert rov(["evaluate", str(one_file), "-o", str(out), "--workers", "1",
                "--sweep", LAM2]) == 0
    assert flown == []  # resumed: both runs are in the row log
    printed = capsys.readouterr().out.splitlines()
    head = next(i for i, line in enumerate(printed) if line.split()[:2] == ["rank", "setting"])
    assert "pass rate" in printed[head - 1] and "bound ratio" in printed[head - 1]
    assert "param_LQ_LAM2_D" in printed[head].split()
    first, second = (printed[head + 1].split(), printed[head + 2].split())
    assert first[:3] == ["1", "0", str(LAM2_DEFAULT)]
    assert second[:3] == ["2", "1", str(LAM2_TENFOLD)]
    with open(out / "sweep.csv") as f:
        table = list(csv.DictReader(f))
    expected = sw.rank_campaign(sw.apply(cp.load(one_file), [LAM2]), rows)
    assert [int(e["setting"]) for e in table] == [e["setting"] for e in expected] == [0, 1]
    assert float(table[1]["median_depth_step.overshoot_pct"]) == rows[1]["overshoot_pct"]


def test_the_sweep_is_part_of_the_hash_and_resume_flies_only_the_missing_runs(
        one_file, swept, swept_rows, tmp_path, monkeypatch, capsys):
    plain = cp.load(one_file)
    assert "sweep" not in plain.identity()  # an unswept campaign keeps the hash it had
    other = sw.apply(plain, ["LQ_LAM2_D=0.03,0.2"])
    assert len({plain.hash, swept.hash, other.hash}) == 3
    src, rows = swept_rows
    out = tmp_path / "resume"
    out.mkdir()
    (out / "campaign.json").write_bytes((src / "campaign.json").read_bytes())
    assert json.loads((out / "campaign.json").read_text())["campaign"]["sweep"] == [
        ["LQ_LAM2_D", [LAM2_DEFAULT, LAM2_TENFOLD]]]
    (out / ROW_LOG).write_text((src / ROW_LOG).read_text().splitlines(keepends=True)[0])
    flown = []
    real = executors.fly_run
    monkeypatch.setattr(executors, "fly_run", lambda c, i: flown.append(i) or real(c, i))
    again = evaluate(swept, out, workers=1)
    assert flown == [1]
    assert json.dumps(again) == json.dumps(rows)
    # Another sweep is another campaign: its results do not go into this folder.
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert rov(["evaluate", str(one_file), "-o", str(out), "--sweep", "LQ_LAM2_D=0.03,0.2"]) == 2
    assert "holds the results of another campaign" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_sweep_table_in_the_file_merges_with_the_cli(tmp_path):
    path = tmp_path / "filed.toml"
    path.write_text(ONE + "\n[sweep]\nLQ_LAM1_D = [0.1, 0.2]\nLQ_LAM2_D = 0.03\n")
    c = cp.load(path)
    assert c.sweep == (("LQ_LAM1_D", (0.1, 0.2)), ("LQ_LAM2_D", (0.03,)))
    assert c.n_runs == 2
    merged = sw.apply(c, ["LQ_LAM2_D=0.01,0.05", "DEC_DEPTH_KP=2"])
    assert merged.sweep == (("LQ_LAM1_D", (0.1, 0.2)), ("LQ_LAM2_D", (0.01, 0.05)),
                            ("DEC_DEPTH_KP", (2.0,)))
    assert merged.n_runs == 4 and merged.hash != c.hash
    assert sw.apply(c, []) is c


@pytest.mark.parametrize(("sweep", "words"), [
    ("LQ_WARP=1,2", "no parameter 'LQ_WARP'"),
    ("LQ_LAM2_D=0.03,500", "LQ_LAM2_D=500 out of range [0.0001, 100]"),
    ("LQ_LAM2_D=0.03,fast", "'fast' is not a number"),
    ("LQ_LAM2_D", "write NAME=v1,v2,..."),
    ("LQ_LAM2_D=0.03,0.03", "LQ_LAM2_D: the value 0.03 twice"),
    ("CTL_TYPE=0,1", "CTL_TYPE cannot be swept"),
    ("LQ_FULL=0.5", "LQ_FULL=0.5 must be a whole number"),
])
def test_a_bad_sweep_is_one_line_naming_it_and_writes_nothing(one_file, tmp_path, capsys, sweep,
                                                              words):
    out = tmp_path / "out"
    assert rov(["evaluate", str(one_file), "-o", str(out), "--sweep", sweep]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"rov evaluate: --sweep '{sweep}': "), err
    assert words in err
    assert not out.exists()


@pytest.mark.parametrize(("table", "key", "words"), [
    ("LQ_LAM1_D = [0.1]\nLQ_WARP = [1, 2]\n", "LQ_WARP", "[sweep] no parameter 'LQ_WARP'"),
    ("LQ_LAM2_D = [0.03, 1e9]\n", "LQ_LAM2_D", "LQ_LAM2_D=1e+09 out of range"),
    ('LQ_LAM2_D = ["low"]\n', "LQ_LAM2_D", "LQ_LAM2_D: 'low' is not a number"),
])
def test_a_bad_sweep_table_is_one_line_with_file_and_line(tmp_path, capsys, table, key, words):
    bad = tmp_path / "bad.toml"
    text = ONE + "\n[sweep]\n" + table
    bad.write_text(text)
    line = 1 + next(i for i, t in enumerate(text.splitlines()) if t.startswith(key))
    assert line > 13
    out = tmp_path / "out"
    assert rov(["evaluate", str(bad), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"rov evaluate: {bad}:{line}: "), err
    assert words in err
    assert not out.exists()
