"""rov reestimate --sweep: estimator settings over a set of tlogs, ranked against the logged
truth, the same table on every executor; bad sweeps and logs without truth are one line."""

from __future__ import annotations

import csv
import math

import pytest

from autopilot.cli import main
from autopilot.evaluate import sweep as sw
from autopilot.lockstep import Lockstep
from autopilot.offline import reestimate as re
from rovlink.protocol import mavlink
from rovlink.tlog import TlogReader, TlogWriter

#: The default hard iron x (4 µT, the SITL's) and a grossly wrong one: the heading goes astray.
MAG = "EKF_MAG_HX=4,60"
#: A little-wrong gyro scale, which should matter far less.
GYR = "EKF_GYR_SX=1,1.02"
#: What a re-estimate of each dive replayed of its change records (arming sets CTL_TYPE).
REPLAYED = ("replayed from the log: the start parameters, 1 parameter change, 0 calibrations "
            "(0 level, 0 pressure), 0 compass calibrations")


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """Two 4 s lockstep dives (different seeds) with a turn, logged with the truth."""
    paths = []
    for seed in (5, 6):
        path = tmp_path_factory.mktemp("sweep") / f"dive{seed}.tlog"
        loop = Lockstep(gcs_log=False, tlog=path, seed=seed)
        loop.run(1.0)
        loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, ctl_type=1)
        loop.ap.refi.refs.depth = 1.0
        loop.run(1.5)
        loop.ap.refi.refs.yaw = math.radians(45)
        loop.run(1.5)
        loop.close()
        paths.append(path)
    return paths


@pytest.fixture(scope="module")
def serial(logs):
    return re.sweep(logs, sw.parse([MAG, GYR], groups=sw.ESTIMATOR_GROUPS))


def test_a_sweep_ranks_the_settings_and_a_grossly_wrong_one_last(logs, serial):
    table, rows = serial
    assert [(r["setting"], r["log"]) for r in rows] == [(s, str(log)) for s in range(4)
                                                        for log in logs]
    assert sorted(e["setting"] for e in table) == [0, 1, 2, 3]
    assert [e["rank"] for e in table] == [1, 2, 3, 4]
    # Settings 2 and 3 have the wrong hard iron: both behind 0 and 1, far behind.
    assert {e["setting"] for e in table[2:]} == {2, 3}
    assert all(e["param_EKF_MAG_HX"] == 60.0 for e in table[2:])
    assert table[2]["yaw_rms_deg"] > 10 * table[1]["yaw_rms_deg"]
    scores = [e["score"] for e in table]
    assert scores == sorted(scores)
    for e in table:
        assert e["score"] == e["attitude_rms_deg"] + re.DEPTH_WEIGHT_DEG_PER_M * e["depth_rms_m"]
        mine = [r for r in rows if r["setting"] == e["setting"]]
        assert e["attitude_rms_deg"] == pytest.approx(
            sum(r["attitude_rms_deg"] for r in mine) / 2, rel=1e-12)
    # Setting 0 is the defaults: what a plain re-estimate of each log finds against truth.
    plain = re.reestimate(logs[1])
    r01 = rows[1]
    assert r01["yaw_rms_deg"] == pytest.approx(plain.rms("yaw") * 180 / math.pi, rel=1e-12)
    assert r01["depth_rms_m"] == plain.rms("depth") and 0 < r01["depth_rms_m"] < 0.05
    assert r01["attitude_rms_deg"] == pytest.approx(math.sqrt(sum(
        (plain.rms(s) * 180 / math.pi) ** 2 for s in ("roll", "pitch", "yaw")) / 3))


@pytest.fixture(scope="module")
def mag_serial(logs):
    return re.sweep(logs, sw.parse([MAG], groups=sw.ESTIMATOR_GROUPS))


def test_serial_and_a_process_pool_give_the_same_table(logs, mag_serial):
    pool = re.sweep(logs, sw.parse([MAG], groups=sw.ESTIMATOR_GROUPS), workers=2)
    assert pool == mag_serial  # floats bit for bit
    assert mag_serial[0][1]["param_EKF_MAG_HX"] == 60.0  # ... of a table worth comparing


def test_the_cli_prints_the_ranked_table_and_writes_csv(logs, mag_serial, tmp_path, capsys):
    out = tmp_path / "ranked.csv"
    assert main(["reestimate", "--sweep", MAG, *map(str, logs), "-o", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith("2 settings x 2 logs, ranked by score = attitude RMS deg + 10 x")
    assert printed[1].split()[:3] == ["rank", "setting", "param_EKF_MAG_HX"]
    assert printed[2].split()[:3] == ["1", "0", "4"] and printed[3].split()[:3] == ["2", "1", "60"]
    with open(out) as f:
        table = list(csv.DictReader(f))
    assert [t["param_EKF_MAG_HX"] for t in table] == ["4.0", "60.0"]
    assert [float(t["score"]) for t in table] == [e["score"] for e in mag_serial[0]]


def test_a_base_param_applies_to_every_setting(logs, serial):
    """--param sets the start of every setting: the wrong hard iron there, the gyro swept."""
    _, rows = re.sweep(logs[:1], sw.parse([GYR], groups=sw.ESTIMATOR_GROUPS),
                       base={"EKF_MAG_HX": 60.0})
    # Settings 2 and 3 of the full sweep are (60, 1) and (60, 1.02); log 0 is each's first row.
    assert [r["yaw_rms_deg"] for r in rows] == [serial[1][4]["yaw_rms_deg"],
                                                serial[1][6]["yaw_rms_deg"]]


@pytest.fixture(scope="module")
def no_truth(logs, tmp_path_factory):
    """The first dive without its ROV_STATE of source TRUTH: a real vehicle's log."""
    path = tmp_path_factory.mktemp("notruth") / "pool.tlog"
    with TlogWriter(path) as w:
        for t, m in TlogReader(logs[0]):
            if not (m.get_type() == "ROV_STATE" and m.source == mavlink.ROV_STATE_TRUTH):
                w.write(m.get_msgbuf(), t)
    return path


@pytest.mark.parametrize(("args", "says"), [
    (["--sweep", "EKF_WARP=1,2", "LOG"], "--sweep 'EKF_WARP=1,2': no parameter 'EKF_WARP'"),
    (["--sweep", "EKF_MAG_HX=4,900", "LOG"], "EKF_MAG_HX=900 out of range [-200, 200] uT"),
    (["--sweep", "EKF_MAG_HX=4,x", "LOG"], "--sweep 'EKF_MAG_HX=4,x': 'x' is not a number"),
    (["--sweep", "LQ_LAM1_D=1,2", "LOG"], "LQ_LAM1_D is in the lq group, not a parameter"),
    (["--sweep", MAG, "LOG", "NOTRUTH"], "holds no ground truth"),
    (["--sweep", MAG, "LOG", "/nonexistent.tlog"], "no log file /nonexistent.tlog"),
    (["LOG", "LOG"], "several logs go with --sweep"),
    (["LOG", "--workers", "2"], "--workers and --dask go with --sweep"),
])
def test_sweep_mistakes_are_one_line(args, says, logs, no_truth, tmp_path, capsys):
    out = tmp_path / "t.csv"
    names = {"LOG": str(logs[0]), "NOTRUTH": str(no_truth)}
    assert main(["reestimate", *[names.get(a, a) for a in args], "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and "\n" not in err, err
    assert not out.exists()


def test_a_log_without_truth_still_reestimates_alone(no_truth, tmp_path, capsys):
    assert not re.has_truth(no_truth)
    assert main(["reestimate", str(no_truth), "--no-plot", "-o", str(tmp_path / "a.npz")]) == 0
    assert "new-logged" in capsys.readouterr().out


@pytest.fixture(scope="module")
def old_and_damaged(logs, tmp_path_factory):
    """The first dive without its change records (a log from before they were written) and the
    second with a cut tail."""
    folder = tmp_path_factory.mktemp("notes")
    old = folder / "old.tlog"
    with TlogWriter(old) as w:
        for t, m in TlogReader(logs[0]):
            if m.get_type() != "ROV_CHANGE":
                w.write(m.get_msgbuf(), t)
    damaged = folder / "damaged.tlog"
    damaged.write_bytes(logs[1].read_bytes()[:-5])
    return old, damaged


def test_a_sweep_says_what_each_log_lacks_once(old_and_damaged, capsys):
    """The change replay's notes and the damage come back with the results, from a pool too,
    and each distinct one is printed once per log, however many settings ran on it."""
    old, damaged = old_and_damaged
    assert main(["reestimate", "--sweep", MAG, str(old), str(damaged), "--workers", "2"]) == 0
    printed = capsys.readouterr().out.splitlines()
    missing = [line for line in printed if "no change records" in line]
    assert len(missing) == 1 and missing[0].startswith(f"{old}: no change records in this log")
    assert "not replayed" in missing[0]
    cut = [line for line in printed if "damaged log" in line]
    assert len(cut) == 1 and cut[0].startswith(f"{damaged}: damaged log: byte ")
    replayed = [line for line in printed if "replayed from the log" in line]
    assert replayed == [f"{damaged}: {REPLAYED}"]
    # the swept value wins over the logged one, said once for all the settings
    swept = [line for line in printed if "win over the log" in line]
    assert swept == [f"{damaged}: the swept values win over the log's for EKF_MAG_HX "
                     "(the log: 4 at the start)"]


def test_the_rows_carry_each_logs_notes(logs, mag_serial):
    """The same notes for both settings (the swept note leaves the value out); the pool's rows
    are the serial ones, notes and all (test_serial_and_a_process_pool_give_the_same_table)."""
    _, rows = mag_serial
    swept = "the swept values win over the log's for EKF_MAG_HX (the log: 4 at the start)"
    assert [r["notes"] for r in rows] == [[REPLAYED, swept]] * 4
    assert re.log_notes(rows) == {str(log): [REPLAYED, swept] for log in logs}
