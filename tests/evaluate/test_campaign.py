"""Campaigns (``rov evaluate``): the same rows on every executor, resuming, failed runs,
re-flying one run, and one clear line for a bad campaign or a foreign results folder."""

from __future__ import annotations

import json
import math
import socket
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from autopilot.cli import main as rov
from autopilot.evaluate import campaign as cp
from autopilot.evaluate import executors
from autopilot.evaluate.commands import evaluate
from autopilot.evaluate.results import ROW_LOG

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT / "campaigns" / "smoke.toml"


@pytest.fixture(scope="module")
def smoke():
    return cp.load(SMOKE)


@pytest.fixture(scope="module")
def serial_rows(smoke, tmp_path_factory):
    """The smoke campaign flown serially, once for the module."""
    out = tmp_path_factory.mktemp("serial")
    return out, evaluate(smoke, out, workers=1)


def _same_rows(a: list[dict], b: list[dict]) -> bool:
    """Equal, nan included, floats bit for bit (JSON keeps the shortest exact repr)."""
    return json.dumps(a) == json.dumps(b)


def test_run_spec_is_a_pure_function_of_campaign_and_run_id(smoke):
    specs = [cp.run_spec(smoke, i) for i in range(smoke.n_runs)]
    assert specs == [cp.run_spec(cp.load(SMOKE), i) for i in range(smoke.n_runs)]
    # Runs 0, 1 are lq on plants 0, 1; runs 2, 3 dec on the same plants.
    assert [s.controller for s in specs] == ["lq", "lq", "dec", "dec"]
    assert specs[0].plant_seed == specs[2].plant_seed != specs[1].plant_seed
    assert specs[0].effects == specs[2].effects != specs[1].effects
    assert specs[0].noise_seed != specs[0].plant_seed  # a stream of its own
    with pytest.raises(IndexError):
        cp.run_spec(smoke, smoke.n_runs)


@pytest.mark.realtime
def test_serial_pool_and_dask_give_identical_rows(smoke, serial_rows, tmp_path):
    out, serial = serial_rows
    assert [r["run_id"] for r in serial] == [0, 1, 2, 3]
    assert all(r["status"] == "ok" for r in serial), [r["error"] for r in serial]
    assert serial[0]["rms"] != serial[1]["rms"]  # the plants differ: the comparison means something
    pool = evaluate(smoke, tmp_path / "pool", workers=2)
    dask = evaluate(smoke, tmp_path / "dask", workers=2, dask="local")
    assert _same_rows(serial, pool)
    assert _same_rows(serial, dask)
    # The table says what the row log says (Table.equals would call nan unequal to itself).
    assert _same_rows(pq.read_table(tmp_path / "dask" / "results.parquet").to_pylist(), serial)
    assert (out / "results.csv").read_bytes() == (tmp_path / "pool" / "results.csv").read_bytes()


def test_resume_flies_only_the_missing_runs(smoke, serial_rows, tmp_path, monkeypatch):
    _, serial = serial_rows
    out = tmp_path / "resume"
    out.mkdir()
    src = serial_rows[0]
    for name in ("campaign.json", ROW_LOG):
        (out / name).write_bytes((src / name).read_bytes())
    lines = (out / ROW_LOG).read_text().splitlines(keepends=True)
    kept = [line for line in lines if json.loads(line)["run_id"] not in (1, 3)]
    # ... and a row torn by a kill in mid-write, which must not count nor corrupt the log.
    (out / ROW_LOG).write_text("".join(kept) + lines[1][:40])
    flown = []
    real = executors.fly_run
    monkeypatch.setattr(executors, "fly_run", lambda c, i: flown.append(i) or real(c, i))
    rows = evaluate(smoke, out, workers=1)
    assert flown == [1, 3]
    assert _same_rows(rows, serial)
    assert len((out / ROW_LOG).read_text().splitlines()) == 4
    flown.clear()
    evaluate(smoke, out, workers=1)
    assert flown == []


def test_a_run_that_raises_or_gives_nan_is_a_failed_row_and_the_rest_fly(smoke, tmp_path,
                                                                         monkeypatch):
    real = cp.fly_manoeuvre

    def sometimes_broken(spec, campaign, tlog=None):
        if spec.run_id == 1:
            raise RuntimeError("thruster model exploded")
        figures = real(spec, campaign, tlog)
        if spec.run_id == 2:
            figures["rms"] = math.nan
        return figures

    monkeypatch.setattr(cp, "fly_manoeuvre", sometimes_broken)
    rows = evaluate(smoke, tmp_path, workers=1)
    assert [r["status"] for r in rows] == ["ok", "error", "error", "ok"]
    assert rows[1]["error"] == "RuntimeError: thruster model exploded"
    assert rows[2]["error"] == "FloatingPointError: nan rms"
    assert not rows[1]["passed"] and not rows[2]["passed"]
    assert math.isfinite(rows[3]["rms"])
    assert pq.read_table(tmp_path / "results.parquet").num_rows == 4


def test_a_reflown_run_reproduces_its_row_and_writes_its_tlog(serial_rows, tmp_path, capsys):
    out, serial = serial_rows
    tlog = tmp_path / "run3.tlog"
    code = rov(["evaluate", str(SMOKE), "--rerun", "3", "--tlog", str(tlog), "-o", str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert "reproduces the stored row exactly" in printed
    assert f"run3.rms={serial[3]['rms']:.6g}" in printed
    assert tlog.stat().st_size > 10_000
    row = cp.fly_run(cp.load(SMOKE), 3)
    assert _same_rows([row], [serial[3]])
    # The tlog opens in `rov report` and in the station's playback, ending near the 2 m
    # the step dives to from the surface (6 s after arming: not yet settled).
    picture = tmp_path / "run3.png"
    assert rov(["report", str(tlog), "-o", str(picture)]) == 0
    assert picture.stat().st_size > 10_000
    from gcs.playback import TlogPlayer

    player = TlogPlayer(tlog)
    while not player.load_some():
        pass
    assert player.error is None
    player.seek(player.duration_s)
    assert 1.5 < player.fleet.vehicles[1].depth < 2.3


BAD = [  # (replace, by, expected line, words in the message)
    ('manoeuvres = ["depth_step"]', 'manoeuvres = ["depth_step",\n  "barrel_roll"]', 8,
     "unknown manoeuvre 'barrel_roll'"),
    ("noise_seeds = 1", "noise_seeds = 1\nwarp = 9", 11, "unknown key 'warp'"),
    ("perturb = 0.25", "perturb = 1.5", 9, "perturb = 1.5: must be in [0, 1)"),
    ("current_speed = [0.0, 0.2]", "current_speed = [0.0, 9.0]", 15, "out of range"),
    ("current_speed = [0.0, 0.2]", "current_speed = [0.0, 0.2]\ngremlins = [0, 1]", 16,
     "unknown effect 'gremlins'"),
    ("overshoot_pct = 8.0", "overshoot_pct = 8.0\nflatness = 1.0", 20, "unknown metric 'flatness'"),
    ("[bounds.depth_step]", "[bounds.loop]", 17, "bounds for unknown manoeuvre 'loop'"),
    ("seed = 2026", "seed = = 2026", 5, "Invalid"),
]


@pytest.mark.parametrize(("old", "new", "line", "words"), BAD)
def test_a_bad_campaign_is_one_line_with_file_and_line_and_writes_nothing(
        tmp_path, capsys, old, new, line, words):
    text = SMOKE.read_text()
    assert old in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new))
    out = tmp_path / "out"
    assert rov(["evaluate", str(bad), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"rov evaluate: {bad}:{line}: "), err
    assert words in err
    assert not out.exists()


def test_a_results_folder_of_another_campaign_is_refused_untouched(serial_rows, tmp_path, capsys):
    out, _ = serial_rows
    other = tmp_path / "other.toml"
    other.write_text(SMOKE.read_text().replace("seed = 2026", "seed = 2027"))
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert rov(["evaluate", str(other), "-o", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "holds the results of another campaign" in err and len(err.splitlines()) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.realtime
def test_an_unreachable_dask_scheduler_is_one_line_within_seconds(smoke, tmp_path):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    with pytest.raises(cp.UserError, match=f"no Dask scheduler at tcp://127.0.0.1:{port}"):
        executors.run_dask(smoke, [0], lambda row: None, f"tcp://127.0.0.1:{port}", 1)
    assert time.monotonic() - t0 < executors.DASK_CONNECT_TIMEOUT_S + 5


def test_the_robustness_campaign_loads_with_its_800_runs():
    c = cp.load(ROOT / "campaigns" / "robustness.toml")
    assert c.n_runs == 800 and len(c.manoeuvres) == 8 and c.plants == 50
    # Pinned, so that no change makes results folders stop resuming unnoticed.  It last moved
    # with the surfacing bounds (the bounds are part of what a campaign is; its
    # surfacing runs flown before were flown by the controller that bobbed).
    assert c.hash == "0da36785b2ee74fa"
    assert set(c.effects) == {"reverse_thrust_ratio", "actuation_delay_frames",
                              "pressure_lag_frames", "tether_drag_coeff", "current_speed"}


def test_a_row_names_the_factor_of_each_coefficient_of_its_plant(smoke, serial_rows):
    from rovcore.vehicle import Vehicle

    _, rows = serial_rows
    nominal = Vehicle.load()
    plant = nominal.perturbed(smoke.perturb, rows[1]["plant_seed"])
    assert rows[1]["coef_Z_w"] == pytest.approx(plant.linear_damping[2]
                                                / nominal.linear_damping[2], rel=1e-12)
    assert rows[1]["coef_Z_w"] == rows[3]["coef_Z_w"] != rows[0]["coef_Z_w"]  # same plant
    assert all(1 - smoke.perturb <= v <= 1 + smoke.perturb
               for k, v in rows[0].items() if k.startswith("coef_"))


def test_ctrl_c_keeps_every_finished_row(smoke, tmp_path, monkeypatch):
    real = executors.fly_run

    def interrupted_at_run_2(c, i):
        if i == 2:
            raise KeyboardInterrupt
        return real(c, i)

    monkeypatch.setattr(executors, "fly_run", interrupted_at_run_2)
    with pytest.raises(KeyboardInterrupt):
        evaluate(smoke, tmp_path, workers=1)
    assert [json.loads(line)["run_id"] for line in (tmp_path / ROW_LOG).read_text().splitlines()
            ] == [0, 1]
    assert pq.read_table(tmp_path / "results.parquet").column("run_id").to_pylist() == [0, 1]


@pytest.mark.realtime
@pytest.mark.parametrize("executor", [["--workers", "2"], ["--workers", "2", "--dask", "local"]],
                         ids=["pool", "dask"])
def test_a_real_ctrl_c_ends_the_campaign_and_keeps_its_finished_rows(executor, tmp_path):
    """SIGINT to the whole process group, as a terminal's Ctrl-C sends it: the command ends
    with 130 and one line, no worker prints a traceback, and the table has every row the log
    has."""
    import os
    import signal
    import subprocess
    import sys

    from rovtest.signals import new_session_with_default_sigint

    many = tmp_path / "many.toml"  # short runs, more than can finish before the signal
    many.write_text(SMOKE.read_text().replace("plants = 2", "plants = 20")
                    .replace("seconds = 6.0", "seconds = 1.0"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "autopilot.cli", "evaluate", str(many), "-o", str(out),
           *executor]
    proc = subprocess.Popen(cmd, preexec_fn=new_session_with_default_sigint,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        log = out / ROW_LOG
        deadline = time.monotonic() + 120
        while not (log.exists() and log.stat().st_size) and proc.poll() is None:
            assert time.monotonic() < deadline, "no run finished in 120 s"
            time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    logged = [json.loads(line)["run_id"] for line in log.read_text().splitlines()]
    assert proc.returncode == 130, err
    assert 1 <= len(logged) < 40
    assert "Traceback" not in err, err
    assert f"interrupted: {len(logged)} of 40 runs kept" in err
    table = pq.read_table(out / "results.parquet").column("run_id").to_pylist()
    assert table == sorted(logged)


HOLD = """[campaign]
name = "hold"
seed = 5
controllers = ["dec"]
manoeuvres = ["depth_hold"]
plants = 2
perturb = 0.1
seconds = 3.0
"""


@pytest.fixture(scope="module")
def hold(tmp_path_factory):
    """A campaign of two short depth holds (3 s, measured whole), and run 0 flown with its
    tlog."""
    folder = tmp_path_factory.mktemp("hold")
    path = folder / "hold.toml"
    path.write_text(HOLD)
    campaign = cp.load(path)
    tlog = folder / "run0.tlog"
    return campaign, cp.fly_run(campaign, 0, tlog=tlog), tlog


def test_a_hold_run_has_the_thrusters_activity_and_rov_report_agrees(hold):
    from autopilot.evaluate import manoeuvres as mv
    from logtools import dive_data
    from rovlink.protocol import MOTOR_NAMES

    _, row, tlog = hold
    assert row["status"] == "ok", row["error"]
    activity = {k: row[k] for k in mv.ACTIVITY_SUMMARY + mv.PER_THRUSTER}
    assert all(math.isfinite(v) for v in activity.values()), activity
    assert row["code_std_zf"] > 0.0 and row["energy_wh_per_min_zf"] > 0.0  # measured, not 0
    assert row["code_std"] == max(row["code_std_zf"], row["code_std_zr"])  # the verticals'
    assert row["energy_wh_per_min"] == pytest.approx(
        sum(row[f"energy_wh_per_min_{n}"] for n in MOTOR_NAMES), rel=1e-12)
    # The run's tlog, read by `rov report`, gives the same figures (its window is the run:
    # the frames the motors were powered); float32 currents and µs stamps differ a little.
    logged = dive_data.extract(tlog).activity().named(MOTOR_NAMES)
    assert logged == pytest.approx({k: row[k] for k in logged}, rel=1e-4, abs=1e-9)


def test_a_results_folder_from_before_the_activity_metrics_resumes_and_refly_compares(
        hold, tmp_path, capsys):
    """A row logged before the activity metrics lacks their columns: the folder resumes (the
    table keeps the new columns, empty in the old row) and --rerun compares what it has."""
    from autopilot.evaluate import manoeuvres as mv
    from autopilot.evaluate.results import ResultsDir

    campaign, row, _ = hold
    old = {k: v for k, v in row.items() if k not in mv.ACTIVITY_SUMMARY + mv.PER_THRUSTER}
    out = tmp_path / "old"
    results = ResultsDir(out, campaign)
    results.open()
    results.append(old)
    rows = evaluate(campaign, out, workers=1)  # flies run 1 only
    assert [r["run_id"] for r in rows] == [0, 1] and "code_std_zf" not in rows[0]
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert table[0]["code_std_zf"] is None and math.isfinite(table[1]["code_std_zf"])
    assert rov(["evaluate", campaign.path, "--rerun", "0", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "reproduces the stored row exactly (it predates 24 metrics, not compared" in printed
