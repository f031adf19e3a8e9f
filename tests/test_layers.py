"""The layers of docs/architecture.md hold: import-linter's contracts, and what importing costs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _lint_imports(config: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(Path(sys.executable).with_name("lint-imports")), "--config",
                           str(config), "--no-cache"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_import_contracts_are_kept():
    run = _lint_imports(ROOT / "pyproject.toml")
    assert "Contracts: 4 kept, 0 broken." in run.stdout, run.stdout[-3000:] + run.stderr
    assert run.returncode == 0


def test_the_linter_catches_a_broken_layer(tmp_path):
    """A floor module that imports the node breaks the layers contract: the check can fail."""
    pkg = tmp_path / "rovlink"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "floor.py").write_text("import autopilot.roof\n")
    top = tmp_path / "autopilot"
    top.mkdir()
    (top / "__init__.py").write_text("")
    (top / "roof.py").write_text("import rovlink.floor\n")
    config = tmp_path / "contracts.toml"
    config.write_text('[tool.importlinter]\nroot_packages = ["rovlink", "autopilot"]\n'
                      '[[tool.importlinter.contracts]]\nname = "layers"\ntype = "layers"\n'
                      'layers = ["autopilot", "rovlink"]\n')
    run = subprocess.run([str(Path(sys.executable).with_name("lint-imports")), "--config",
                          str(config), "--no-cache"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120, env={"PYTHONPATH": str(tmp_path)})
    assert run.returncode != 0 and "BROKEN" in run.stdout, run.stdout + run.stderr


@pytest.mark.parametrize("packages", ["estimator, control", "estimator", "control", "rovcore"])
def test_estimator_and_control_do_not_load_pymavlink(packages):
    code = (f"import sys; import {packages}; "
            "bad = sorted(m for m in sys.modules if m.startswith(('pymavlink', 'rovlink')));"
            "print(bad); sys.exit(1 if bad else 0)")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, f"import {packages} loaded {run.stdout.strip()} {run.stderr}"
