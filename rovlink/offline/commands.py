"""``rov replay``, ``rov reestimate``, ``rov sysid`` and ``rov report``."""

from __future__ import annotations

import argparse
import importlib

#: (subcommand, module in rovlink.offline, one-line help)
TOOLS = [
    ("replay", "replay", "stream a tlog to a ground station, keeping its timing"),
    ("reestimate", "reestimate", "re-run the estimator over a tlog's raw board frames"),
    ("sysid", "sysid", "fit the model's damping, added mass and thrust from tlogs"),
    ("report", "report", "write a picture summary of a dive (PNG or HTML)"),
]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the offline tools that are built to ``rov``."""
    for name, module_name, help_text in TOOLS:
        try:
            module = importlib.import_module(f"rovlink.offline.{module_name}")
        except ModuleNotFoundError as e:
            if e.name != f"rovlink.offline.{module_name}":
                raise
            continue
        p = sub.add_parser(name, help=help_text, description=module.__doc__.split("\n\n")[0],
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(func=module.run)
