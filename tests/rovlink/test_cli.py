"""The `rov` command and the package layout."""

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

REPO = Path(__file__).resolve().parents[2]


def rov(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "autopilot.cli", *args], capture_output=True,
                          text=True, timeout=120, cwd="/")


def test_help_lists_built_subcommands():
    out = rov("--help")
    assert out.returncode == 0
    assert "params" in out.stdout and "mavgen" in out.stdout


def test_unknown_subcommand_is_an_error():
    assert rov("fly-to-the-moon").returncode == 2


def test_params_lists_and_checks(tmp_path):
    out = rov("params")
    assert out.returncode == 0 and "SYSID_THISMAV" in out.stdout
    bad = tmp_path / "bad.param"
    bad.write_text("SYSID_THISMAV 300\n")
    out = rov("params", "--check", str(bad))
    assert out.returncode == 1 and "out of range" in out.stdout
    out = rov("params", "--check", str(tmp_path / "missing.param"))
    assert out.returncode == 2 and "Traceback" not in out.stderr


def test_control_is_our_package_not_python_control():
    """python-control also imports as `control`; this project's control/ must win."""
    import control

    assert Path(control.__file__).resolve().parent == REPO / "control"


def test_autopilot_params_file_in_a_missing_folder_is_one_line(tmp_path, capsys):
    from autopilot.cli import main

    assert main(["autopilot", "--params", str(tmp_path / "no" / "such" / "x.param"),
                 "--board", "udpin:127.0.0.1:0", "--duration", "0"]) == 2
    err = capsys.readouterr().err
    assert "cannot keep parameters" in err and err.count("\n") == 1


@pytest.mark.parametrize("command", [["autopilot", "--board"],
                                     ["sitl", "--truth", "none", "--board-link"]],
                         ids=["autopilot", "sitl"])
def test_a_vehicle_file_that_does_not_float_is_one_line(tmp_path, monkeypatch, capsys, command):
    """A student makes the vehicle heavier in rovcore/vehicle.toml: `rov autopilot` and `rov
    sitl` say what is wrong and what to do in one line, not with a traceback."""
    import socket

    import rovcore.vehicle
    from autopilot.cli import main

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:  # a free port to listen on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]

    text = rovcore.vehicle.DEFAULT_VEHICLE_FILE.read_text()
    heavy = tmp_path / "vehicle.toml"
    heavy.write_text(text.replace("m = 46.5893", "m = 47.5893", 1))
    assert heavy.read_text() != text
    monkeypatch.setattr(rovcore.vehicle, "DEFAULT_VEHICLE_FILE", heavy)
    assert main([*command, f"udpin:127.0.0.1:{port}", "--duration", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"rov {command[0]}: {heavy}: mass.m: the vehicle must float"), err
    assert err.count("\n") == 1, err
