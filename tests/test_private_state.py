"""No module reads or writes another file's private attributes.

A name with a leading underscore is its file's business: another object's (``other._x``) is
never touched, and a class written over several files (the node and its mixins) keeps each
file's private state in that file, so that a change inside one file cannot break another.
The estimator's filter is the one class allowed to share its private state among the files it
is written in (``estimator/``): its state is one vector and one covariance that every update
writes, split over files by concern only.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("rovcore", "rovlink", "video", "estimator", "control", "logtools", "sitl", "gcs",
            "autopilot")
#: the one class that shares its private state among its files (module docstring)
SHARED_STATE = ("estimator",)
#: pymavlink's message internals, which the fast codec fills as pymavlink itself does
LIBRARY_INTERNALS = {"rovlink/fastcodec.py": {"_header", "_payload", "_msgbuf", "_crc"}}


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def privates(tree: ast.AST) -> tuple[set[str], set[str], set[str]]:
    """(defined, used on self, used on another object): the private names of one module."""
    defined, on_self, on_other = set(), set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            if _private(node.name):
                defined.add(node.name)
            if isinstance(node, ast.ClassDef):  # class attributes
                for item in node.body:
                    targets = (item.targets if isinstance(item, ast.Assign) else
                               [item.target] if isinstance(item, ast.AnnAssign) else [])
                    defined |= {t.id for t in targets if isinstance(t, ast.Name)
                                and _private(t.id)}
        elif isinstance(node, ast.Attribute) and _private(node.attr):
            is_self = isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")
            if is_self and isinstance(node.ctx, ast.Store):
                defined.add(node.attr)
            (on_self if is_self else on_other).add(node.attr)
    return defined, on_self, on_other


def crossings(root: Path = ROOT) -> list[str]:
    """One line per private name a module uses but does not define itself, where another of
    this project's modules defines it (a library's, such as ``argparse._SubParsersAction``,
    is the library's business)."""
    modules = {path.relative_to(root).as_posix(): privates(ast.parse(path.read_text()))
               for package in PACKAGES for path in sorted((root / package).rglob("*.py"))}
    ours = set().union(*(defined for defined, _, _ in modules.values()))
    lines = []
    for rel, (defined, on_self, on_other) in modules.items():
        foreign = on_other - defined - LIBRARY_INTERNALS.get(rel, set())
        if rel.split("/")[0] not in SHARED_STATE:
            foreign |= on_self - defined
        lines += [f"{rel}: {name} is another file's private attribute"
                  for name in sorted(foreign & ours)]
    return lines


def test_no_module_touches_another_files_private_attributes():
    found = crossings()
    assert not found, ("make it public (and document it) or move the code that uses it into "
                       "its file:\n" + "\n".join(found))


def test_the_check_sees_a_mixin_that_reads_its_hosts_private_state(tmp_path):
    pkg = tmp_path / "autopilot"
    pkg.mkdir()
    (pkg / "host.py").write_text("class Host:\n    def __init__(self):\n        self._due = 1\n")
    (pkg / "mixin.py").write_text("class Mixin:\n    def go(self, other):\n"
                                  "        return self._due + other._seen + other._nobodys\n")
    (pkg / "seen.py").write_text("class Seen:\n    _seen = 0\n")
    assert crossings(tmp_path) == ["autopilot/mixin.py: _due is another file's private attribute",
                                   "autopilot/mixin.py: _seen is another file's private attribute"]
