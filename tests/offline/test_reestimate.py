"""rov reestimate: the estimator re-run over a tlog's board frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.cli import main
from autopilot.lockstep import Lockstep
from autopilot.offline.reestimate import reestimate
from rovlink.protocol import mavlink
from rovlink.tlog import TlogReader


@pytest.fixture(scope="module")
def dive_log(tmp_path_factory):
    """A 12 s lockstep dive to 1 m with a turn, logged as the autopilot logs (plus truth)."""
    path = tmp_path_factory.mktemp("reest") / "dive.tlog"
    loop = Lockstep(gcs_log=False, tlog=path, seed=5)
    loop.run(1.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, ctl_type=1)
    loop.ap.refi.refs.depth = 1.0
    loop.run(5.0)
    loop.ap.refi.refs.yaw = math.radians(45)
    loop.run(6.0)
    loop.close()
    return path


def test_defaults_reproduce_what_the_autopilot_logged(dive_log):
    r = reestimate(dive_log)
    assert r.frames == pytest.approx(1200, abs=2)
    for sig in ("roll", "pitch", "yaw"):
        assert r.rms(sig, "new", "logged") < 1e-5  # float32 in ROV_STATE
    assert r.rms("depth", "new", "logged") < 1e-4
    # ... and the comparison against truth is a real one: small but not zero.
    assert 0.0 < r.rms("yaw", "new", "truth") < math.radians(3)
    assert 0.0 < r.rms("depth", "new", "truth") < 0.05


def test_other_parameters_give_another_estimate(dive_log):
    r = reestimate(dive_log, {"EKF_MAG_NSE": 1.0})  # hardly trust the compass
    assert r.rms("yaw", "new", "logged") > 1e-4


def test_a_damaged_log_is_read_past_the_damage(dive_log, tmp_path):
    data = bytearray(dive_log.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 300] = b"\x55" * 300
    bad = tmp_path / "bad.tlog"
    bad.write_bytes(bytes(data[:-7]))  # and a cut tail
    r = reestimate(bad)
    assert r.frames > 1100
    assert r.damage and any(d.offset <= middle + 300 and d.offset + d.length >= middle
                            for d in r.damage)
    assert r.damage[-1].reason.startswith("truncated")


def test_cli_writes_arrays_and_picture(dive_log, tmp_path, capsys):
    out, png = tmp_path / "re.npz", tmp_path / "re.png"
    assert main(["reestimate", str(dive_log), "-o", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "new-truth" in text and "x real time" in text
    with np.load(out) as z:
        assert z["q"].shape == (len(z["t"]), 4)
        assert len(z["truth_t"]) > 1000 and len(z["logged_t"]) > 500
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args, says", [
    (["/nonexistent.tlog"], "no log file"),
    (["LOG", "--param", "EKF_MAG_NSE"], "NAME=VALUE"),
    (["LOG", "--param", "EKF_MAG_NSE=1e9"], "out of range"),
])
def test_cli_mistakes_are_one_line(args, says, dive_log, capsys):
    args = [str(dive_log) if a == "LOG" else a for a in args]
    assert main(["reestimate", *args, "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and "\n" not in err


def test_a_log_without_board_frames_is_refused(tmp_path, capsys):
    empty = tmp_path / "gcs_only.tlog"
    empty.write_bytes(b"")
    assert main(["reestimate", str(empty), "--no-plot"]) == 2
    assert "no board frames" in capsys.readouterr().err


def test_reader_skips_unwanted_ids_but_still_finds_damage(dive_log):
    everything = TlogReader(dive_log)
    n_all = sum(1 for _ in everything)
    some = TlogReader(dive_log, only={mavlink.MAVLINK_MSG_ID_RAW_IMU})
    kinds = {m.get_type() for _, m in some}
    assert kinds == {"RAW_IMU"}
    assert some.count + some.skipped == n_all
