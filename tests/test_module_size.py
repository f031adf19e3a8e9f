"""No Python module of the repository over :data:`MAX_LINES` physical lines.

A module that long holds several things a reader looks for separately; split it into
modules whose names say what each holds.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 700


def physical_lines(data: bytes) -> int:
    """Lines as an editor numbers them: each newline ends one, and a last line needs none."""
    return data.count(b"\n") + (not data.endswith(b"\n") and data != b"")


def oversized(root: Path, paths: list[str]) -> list[str]:
    """One line for each of ``paths`` (relative to ``root``) over :data:`MAX_LINES`."""
    out = []
    for path in paths:
        file = root / path
        if not file.is_file():  # deleted in the work tree, not yet in the index
            continue
        n = physical_lines(file.read_bytes())
        if n > MAX_LINES:
            out.append(f"{path}: {n} lines, over {MAX_LINES}: split the module into modules "
                       "whose names say what each holds")
    return out


def test_no_tracked_python_module_is_over_the_limit():
    listed = subprocess.run(["git", "ls-files", "-z", "*.py"], cwd=ROOT, capture_output=True,
                            check=True).stdout.decode().split("\0")
    paths = [p for p in listed if p]
    assert len(paths) > 100, "git ls-files listed almost nothing: not the repository's root?"
    too_long = oversized(ROOT, paths)
    assert not too_long, "\n" + "\n".join(too_long)


def test_the_limit_is_exact_and_a_last_line_without_newline_counts(tmp_path):
    (tmp_path / "at.py").write_text("x = 1\n" * MAX_LINES)
    (tmp_path / "over.py").write_text("x = 1\n" * MAX_LINES + "x = 1")
    (tmp_path / "empty.py").write_text("")
    assert oversized(tmp_path, ["at.py", "over.py", "empty.py", "gone.py"]) == [
        f"over.py: {MAX_LINES + 1} lines, over {MAX_LINES}: split the module into modules "
        "whose names say what each holds"]
