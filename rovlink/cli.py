"""The ``rov`` command: one entry point with a subcommand per job.

Each subcommand lives beside the code it runs and is registered here by a
``register(subparsers)`` function; a subcommand whose module is not built yet
is simply not in :data:`SUBCOMMANDS`, so ``rov --help`` lists only what works.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from rovlink import UserError

#: (module, what it adds).  Each module has ``register(subparsers)``.
SUBCOMMANDS = [
    "rovlink.commands",  # params, mavgen, autopilot
    "sitl.commands",  # sitl, demo
    "gcs.commands",  # gcs
    "rovlink.offline.commands",  # replay, reestimate, sysid, report
]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every built subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="rov",
        description="Vehicle stack for a five-thruster torpedo ROV. `rov COMMAND --help` for more.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name != name:  # a real missing dependency, not a command not built yet
                raise
            continue
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``rov``; return the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except UserError as e:
        print(f"rov {args.command}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
