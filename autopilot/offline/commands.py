"""``rov reestimate`` and ``rov sysid``: the log tools that step the frame stepper."""

from __future__ import annotations

import argparse

from logtools.commands import register_tools

#: (subcommand, module in autopilot.offline, one-line help)
TOOLS = [
    ("reestimate", "reestimate", "re-run the estimator over a tlog's raw board frames"),
    ("sysid", "sysid", "fit the model's damping, added mass and thrust from tlogs"),
]


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``reestimate`` and ``sysid`` to ``rov``."""
    register_tools(sub, "autopilot.offline", TOOLS)
