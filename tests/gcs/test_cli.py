"""``rov gcs``'s command line: registration, options, and one-line errors instead of tracebacks."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from gcs.commands import parse_size, parse_vehicles, register
from rovcore import UserError

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

ROOT = Path(__file__).resolve().parents[2]


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rov")
    register(p.add_subparsers(dest="command"))
    return p


def test_rov_lists_the_gcs_subcommand():
    from autopilot.cli import SUBCOMMANDS

    assert "gcs.commands" in SUBCOMMANDS, \
        "add \"gcs.commands\" to SUBCOMMANDS in autopilot/cli.py so that `rov gcs` exists"


def test_options_and_defaults():
    args = parser().parse_args(["gcs"])
    assert args.connect is None and args.after == 2.0 and args.screenshot is None
    args = parser().parse_args(["gcs", "--connect", "udpin:0.0.0.0:14550", "--connect",
                                "udpin:0.0.0.0:14551", "--vehicles", "2", "--screenshot",
                                "x.png", "--after", "3", "--gamepad-map", "pad.toml"])
    assert args.connect == ["udpin:0.0.0.0:14550", "udpin:0.0.0.0:14551"]
    assert (args.vehicles, args.screenshot, args.after) == ("2", "x.png", 3.0)
    assert args.sim_truth is None
    args = parser().parse_args(["gcs", "--sim-truth", "udpin:127.0.0.1:14602", "--sim-truth",
                                "udpin:127.0.0.1:14612"])
    assert args.sim_truth == ["udpin:127.0.0.1:14602", "udpin:127.0.0.1:14612"]


def test_vehicles_and_size_parsing():
    assert parse_vehicles("2") == [1, 2]
    assert parse_vehicles("1,3") == [1, 3]
    assert parse_vehicles(None) == []
    assert parse_size("1024x768") == (1024, 768)
    for bad in ("two", "0", "1,300"):
        with pytest.raises(UserError, match="--vehicles"):
            parse_vehicles(bad)
    with pytest.raises(UserError, match="WIDTHxHEIGHT"):
        parse_size("big")


def run_gcs(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    """``rov gcs ARGS`` in a subprocess."""
    return subprocess.run([sys.executable, "-m", "autopilot.cli", "gcs", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=60, env=env)


def test_print_gamepad_map_prints_the_documented_default():
    from gcs.gamepad import DEFAULT_MAP, GamepadMap

    out = run_gcs("--print-gamepad-map")
    assert out.returncode == 0
    assert GamepadMap.from_dict(tomllib.loads(out.stdout), "printed") == DEFAULT_MAP


def test_no_display_is_a_one_line_message():
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    out = run_gcs("--no-gamepad", env=env)
    assert out.returncode == 2
    assert "no display" in out.stderr and "--screenshot" in out.stderr
    assert "Traceback" not in out.stderr


def test_bad_option_values_are_one_line_messages():
    out = run_gcs("--vehicles", "x")
    assert out.returncode == 2 and "rov gcs: --vehicles" in out.stderr
    assert "Traceback" not in out.stderr


def test_python_dash_m_gcs_is_rov_gcs():
    out = subprocess.run([sys.executable, "-m", "gcs", "--size", "tiny"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "rov gcs: --size" in out.stderr
