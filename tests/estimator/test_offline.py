"""``python -m estimator.offline IN.npz OUT.npz`` on a small generated file, and bad input."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from est_helpers import wrap_deg

from estimator import CountsConverter
from estimator.offline import main
from rovcore.kinematics import euler_from_quat
from rovcore.params import ParamRegistry

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def si_file(tmp_path_factory, static_data):
    """The static SITL run as the IN format: SI samples, a few rows of each sensor missing."""
    cv = CountsConverter.from_params(ParamRegistry())
    data = static_data
    gyr = np.array([cv.gyro(c) for c in data["gyr"].tolist()])
    acc = np.array([cv.acc(c) for c in data["acc"].tolist()])
    mag = np.array([cv.mag(c) for c in data["mag"].tolist()])
    pressure = np.array([cv.pressure(c) for c in data["prs"].tolist()])
    mag[300:320] = np.nan  # missing samples
    acc[500:505] = np.nan
    pressure[700:710, 1] = np.nan
    path = tmp_path_factory.mktemp("offline") / "in.npz"
    np.savez(path, t=data["t"], gyr=gyr, acc=acc, mag=mag, pressure=pressure)
    return path


def check_output(out_path, static_data, depth=True):
    with np.load(out_path) as out:
        n = len(static_data["t"])
        assert out["t"].shape == (n,) and out["q"].shape == (n, 4)
        assert np.isfinite(out["q"]).all()  # aligned on the first row
        assert np.allclose(np.linalg.norm(out["q"], axis=1), 1.0)
        euler = np.degrees([euler_from_quat(q) for q in out["q"][200:]])
        err = wrap_deg(euler - static_data["euler_deg"][200:])
        assert np.abs(err).max(axis=0) == pytest.approx([0, 0, 0], abs=1.0)
        assert ("depth" in out.files) == depth
        if depth:
            assert out["depth"].shape == (n,)
            assert np.abs(out["depth"][200:] - static_data["depth"][200:]).max() < 0.03


def test_runner_on_a_generated_file(si_file, static_data, tmp_path, capsys):
    out = tmp_path / "out.npz"
    assert main([str(si_file), str(out)]) == 0
    assert "2000 rows" in capsys.readouterr().out
    check_output(out, static_data)


def test_runner_with_one_pressure_column_and_without_pressure(si_file, static_data, tmp_path):
    with np.load(si_file) as f:
        arrays = {k: f[k] for k in f.files}
    one = tmp_path / "one.npz"
    np.savez(one, **{**arrays, "pressure": arrays["pressure"][:, 0]})
    assert main([str(one), str(tmp_path / "o1.npz"), "-q"]) == 0
    check_output(tmp_path / "o1.npz", static_data)
    none = tmp_path / "none.npz"
    np.savez(none, **{k: v for k, v in arrays.items() if k != "pressure"})
    assert main([str(none), str(tmp_path / "o2.npz"), "-q"]) == 0
    check_output(tmp_path / "o2.npz", static_data, depth=False)


def test_runner_takes_the_surge_force(si_file, static_data, tmp_path):
    """A file with ``surge_force`` reaches the surge model: a 40 N push that the accelerometer
    does not feel (the samples are of a vehicle at rest) still moves the estimate forward."""
    from estimator import AttitudeDepthEKF
    from estimator.offline import load_input, run

    data = load_input(si_file)
    n = len(data["t"])
    still, pushed = AttitudeDepthEKF(), AttitudeDepthEKF()
    run({**data, "surge_force": np.zeros(n)}, ekf=still)
    run({**data, "surge_force": np.full(n, 40.0)}, ekf=pushed)
    assert pushed.estimate().surge_m_s > still.estimate().surge_m_s + 0.15


def test_runner_takes_the_sway_force(si_file, static_data, tmp_path):
    """A file with ``sway_force`` reaches the sway model: 40 N of strafe is a sway
    acceleration the accelerometer of this vehicle at rest never felt, and the attitude
    found differs; a force of 0 N changes nothing."""
    from estimator.offline import load_input, run

    data = load_input(si_file)
    n = len(data["t"])
    still = run(data)
    idle = run({**data, "sway_force": np.zeros(n), "lateral_thrust": np.zeros(n)})
    strafed = run({**data, "sway_force": np.full(n, 40.0), "lateral_thrust": np.zeros(n)})
    np.testing.assert_array_equal(idle["q"], still["q"])
    aligned = np.isfinite(still["q"][:, 0])
    assert aligned.any() and np.array_equal(aligned, np.isfinite(strafed["q"][:, 0]))
    assert np.abs(strafed["q"][aligned] - still["q"][aligned]).max() > 0.01  # a degree or more


def test_runner_as_a_subprocess(si_file, static_data, tmp_path):
    out = tmp_path / "out.npz"
    proc = subprocess.run([sys.executable, "-m", "estimator.offline", str(si_file), str(out),
                           "--param", "EKF_MAG_DECL=0.1101"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    check_output(out, static_data)


def bad(tmp_path, **arrays):
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    return path


@pytest.fixture
def good_arrays():
    n = 50
    return {"t": np.arange(n) * 0.01, "gyr": np.zeros((n, 3)),
            "acc": np.tile([0.0, 0.0, -9.81], (n, 1)), "mag": np.tile([15.45, 1.71, 49.0], (n, 1))}


@pytest.mark.parametrize("case, expect", [
    ("missing_file", "no such file"),
    ("not_npz", "not a numpy .npz file"),
    ("missing_array", "missing array(s) mag"),
    ("wrong_shape", "'gyr' must have shape (50, 3)"),
    ("short_array", "'acc' must have shape (50, 3)"),
    ("bad_pressure", "'pressure' must have shape"),
    ("bad_force", "'surge_force' must have shape"),
    ("bad_sway", "'sway_force' must have shape"),
    ("text", "holds <U"),
    ("empty", "N > 0"),
    ("bad_param", "--param"),
])
def test_bad_input_is_one_line_and_exit_2(case, expect, tmp_path, good_arrays, capsys):
    a = dict(good_arrays)
    args = []
    if case == "missing_file":
        path = tmp_path / "nope.npz"
    elif case == "not_npz":
        path = tmp_path / "text.npz"
        path.write_text("hello")
    elif case == "missing_array":
        path = bad(tmp_path, **{k: v for k, v in a.items() if k != "mag"})
    elif case == "wrong_shape":
        path = bad(tmp_path, **{**a, "gyr": a["gyr"][:, :2]})
    elif case == "short_array":
        path = bad(tmp_path, **{**a, "acc": a["acc"][:-1]})
    elif case == "bad_pressure":
        path = bad(tmp_path, **a, pressure=np.zeros((50, 3)))
    elif case == "bad_force":
        path = bad(tmp_path, **a, surge_force=np.zeros((50, 2)))
    elif case == "bad_sway":
        path = bad(tmp_path, **a, sway_force=np.zeros(49))
    elif case == "text":
        path = bad(tmp_path, **{**a, "t": np.array(["x"] * 50)})
    elif case == "empty":
        path = bad(tmp_path, t=np.zeros(0), gyr=np.zeros((0, 3)), acc=np.zeros((0, 3)),
                   mag=np.zeros((0, 3)))
    else:
        path = bad(tmp_path, **a)
        args = ["--param", "EKF_NOPE=1"]
    assert main([str(path), str(tmp_path / "out.npz"), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expect in err, err
    assert not (tmp_path / "out.npz").exists()


def test_bad_input_from_the_command_line_has_no_traceback(tmp_path, good_arrays):
    path = bad(tmp_path, **{k: v for k, v in good_arrays.items() if k != "acc"})
    proc = subprocess.run([sys.executable, "-m", "estimator.offline", str(path),
                           str(tmp_path / "out.npz")], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1
    assert "missing array(s) acc" in proc.stderr
