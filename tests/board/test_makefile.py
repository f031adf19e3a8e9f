"""`make -C firmware` on a fresh clone: it finds a Python that can generate the MAVLink headers,
or says in one line what to run first."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(not shutil.which("make"), reason="needs make")


def _clone(tmp_path: Path, python3_script: str) -> tuple[Path, dict]:
    """The firmware and the dialect in a tree without .venv, and a PATH whose python3 runs
    ``python3_script``."""
    shutil.copytree(ROOT / "firmware", tmp_path / "firmware",
                    ignore=shutil.ignore_patterns("build"))
    shutil.copytree(ROOT / "rovlink", tmp_path / "rovlink",
                    ignore=shutil.ignore_patterns("__pycache__"))
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    stub = bin_dir / "python3"
    stub.write_text(python3_script)
    stub.chmod(0o755)
    env = {k: v for k, v in os.environ.items() if k != "PYTHON"}
    env["PATH"] = f"{bin_dir}{os.pathsep}/usr/bin{os.pathsep}/bin"
    return tmp_path / "firmware", env


def test_without_a_python_that_has_pymavlink_make_says_what_to_run(tmp_path):
    firmware, env = _clone(tmp_path, "#!/bin/sh\nexit 1\n")  # a python3 without pymavlink
    run = subprocess.run(["make", "-C", str(firmware), "build/mavlink/rov/mavlink.h"],
                         capture_output=True, text=True, env=env, timeout=60)
    assert run.returncode != 0
    lines = [line for line in run.stderr.splitlines() if line.startswith("make -C firmware")]
    assert len(lines) == 1 and "bash tools/run.sh test" in lines[0], run.stderr


def test_a_python3_with_pymavlink_on_the_path_generates_the_headers(tmp_path):
    firmware, env = _clone(tmp_path, f'#!/bin/sh\nexec "{sys.executable}" "$@"\n')
    run = subprocess.run(["make", "-C", str(firmware), "build/mavlink/rov/mavlink.h"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert (firmware / "build" / "mavlink" / "rov" / "mavlink.h").is_file()
