"""The ``rov`` command: one entry point with a subcommand per job.

Each package keeps its subcommands beside the code they run, in a module with a
``register(subparsers)`` function.  This registry lives in the top package, which may
know every package below it; the core (``rovcore``) names none above it.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from rovcore import UserError

#: (module, what it adds).  Each module has ``register(subparsers)``.
SUBCOMMANDS = [
    "rovcore.commands",  # map
    "rovlink.commands",  # params, mavgen
    "autopilot.commands",  # autopilot, demo
    "sitl.commands",  # sitl, sitl-fault
    "gcs.commands",  # gcs
    "logtools.commands",  # replay, report
    "autopilot.offline.commands",  # reestimate, sysid
    "autopilot.evaluate.commands",  # evaluate
]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every built subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="rov",
        description="Vehicle stack for a five-thruster torpedo ROV. `rov COMMAND --help` for more.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(name).register(sub)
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
        for line in str(e).splitlines():  # a world file's mistakes: one line each
            print(f"rov {args.command}: {line}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
