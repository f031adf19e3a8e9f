"""``rov replay`` and ``rov report``: the log tools that need no estimator."""

from __future__ import annotations

import argparse
import importlib

#: (subcommand, module in logtools, one-line help)
TOOLS = [
    ("replay", "replay", "stream a tlog to a ground station, keeping its timing"),
    ("report", "report", "write a picture summary of a dive (PNG or HTML)"),
]


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``replay`` and ``report`` to ``rov``."""
    register_tools(sub, "logtools", TOOLS)


def register_tools(sub: argparse._SubParsersAction, package: str, tools) -> None:
    """Add log tools to ``rov``: each ``(subcommand, module in package, help)`` of ``tools``
    names a module with ``add_arguments(parser)`` and ``run(args)``."""
    for name, module_name, help_text in tools:
        module = importlib.import_module(f"{package}.{module_name}")
        p = sub.add_parser(name, help=help_text, description=module.__doc__.split("\n\n")[0],
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(func=module.run)
