"""``rov params`` and ``rov mavgen``."""

from __future__ import annotations

import argparse
from pathlib import Path

from rovcore import UserError


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's subcommands to ``rov``."""
    p = sub.add_parser("params", help="list the parameter registry, or write/check a .param file")
    p.add_argument("--save", metavar="FILE", help="write the defaults as a .param file")
    p.add_argument("--check", metavar="FILE", help="check a .param file against the registry")
    p.set_defaults(func=_params)

    g = sub.add_parser("mavgen", help="generate MAVLink bindings from rovlink/dialect/rov.xml")
    g.add_argument("--lang", choices=["C", "Python3"], default="C")
    g.add_argument("out", help="output folder (C) or .py file (Python3)")
    g.set_defaults(func=_mavgen)


def _params(args: argparse.Namespace) -> int:
    from rovcore.params import ParamError, ParamRegistry

    try:
        reg = ParamRegistry()
    except ParamError as e:
        raise UserError(str(e)) from None
    if args.save:
        reg.save(args.save)
        print(f"wrote {len(reg)} parameters to {args.save}")
        return 0
    if args.check:
        if not Path(args.check).is_file():
            raise UserError(f"no file {args.check}")
        notes: list[str] = []  # how an older format's values are read today
        problems = reg.load(args.check, notes)
        for line in problems + notes:
            print(line)
        print(f"{args.check}: {len(problems)} problem(s)")
        return 1 if problems else 0
    for name in reg:
        d = reg.defs[name]
        rng = ("{" + ", ".join(f"{v:g}" for v in d.values) + "}" if d.values
               else f"[{d.min:g}, {d.max:g}]")
        print(f"{name:<16} {reg[name]:<10g} {rng:<16} {d.unit:<8} {d.description}")
    return 0


def _mavgen(args: argparse.Namespace) -> int:
    from rovlink.protocol import generate

    print(f"generated {generate(args.out, args.lang)}")
    return 0
