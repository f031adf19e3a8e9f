"""``rov params`` and ``rov mavgen``."""

from __future__ import annotations

import argparse
from pathlib import Path

from rovlink import UserError


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's subcommands to ``rov``."""
    p = sub.add_parser("params", help="list the parameter registry, or write/check a .param file")
    p.add_argument("--save", metavar="FILE", help="write the defaults as a .param file")
    p.add_argument("--check", metavar="FILE", help="check a .param file against the registry")
    p.set_defaults(func=_params)

    a = sub.add_parser(
        "autopilot", help="run the onboard autopilot (board link + estimator + control + GCS)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="""Run the onboard autopilot.

Board link (--board): the APM board's USB serial port at the firmware's 500000 baud,
e.g. /dev/ttyACM0:500000, or the SITL: udpin:127.0.0.1:14601 (the default) is where
`rov sitl` streams by default.
GCS links (--gcs, repeat for several): telemetry goes to each address and commands are
heard on the same socket; the default udpout:127.0.0.1:14550 is where QGroundControl,
MAVProxy and `rov gcs` listen by default, as with ArduPilot's SITL.""")
    a.add_argument("--board", default="udpin:127.0.0.1:14601", metavar="ADDR")
    a.add_argument("--gcs", action="append", metavar="ADDR",
                   help="GCS address (default udpout:127.0.0.1:14550); repeat for more")
    a.add_argument("--sysid", type=int, default=None, help="MAVLink system id (SYSID_THISMAV)")
    a.add_argument("--params", metavar="FILE",
                   help="a .param file to load at start; parameter changes and calibrations "
                        "are kept in it (created if missing)")
    a.add_argument("--tlog", metavar="FILE", help="log both links to this tlog")
    a.add_argument("--signing-key", metavar="FILE",
                   help="sign the GCS link; refuse unsigned commands (64 hex digits or a phrase)")
    a.add_argument("--duration", type=float, default=None, help="wall seconds to run")
    a.set_defaults(func=_autopilot)

    g = sub.add_parser("mavgen", help="generate MAVLink bindings from rovlink/dialect/rov.xml")
    g.add_argument("--lang", choices=["C", "Python3"], default="C")
    g.add_argument("out", help="output folder (C) or .py file (Python3)")
    g.set_defaults(func=_mavgen)


def _params(args: argparse.Namespace) -> int:
    from rovlink.params import ParamError, ParamRegistry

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
        problems = reg.load(args.check)
        for line in problems:
            print(line)
        print(f"{args.check}: {len(problems)} problem(s)")
        return 1 if problems else 0
    for name in reg:
        d = reg.defs[name]
        rng = f"[{d.min:g}, {d.max:g}]"
        print(f"{name:<16} {reg[name]:<10g} {rng:<16} {d.unit:<8} {d.description}")
    return 0


def _autopilot(args: argparse.Namespace) -> int:
    from rovlink.autopilot import Autopilot, enable_signing, load_signing_key
    from rovlink.endpoint import Endpoint
    from rovlink.links import LinkError, MultiTransport, open_transport
    from rovlink.params import ParamRegistry
    from rovlink.protocol import COMP_AUTOPILOT
    from rovlink.tlog import TlogWriter

    params = ParamRegistry()
    if args.params:
        if Path(args.params).is_file():
            for problem in params.load(args.params):
                print(f"rov autopilot: {problem}")
        elif Path(args.params).is_dir() or not Path(args.params).parent.is_dir():
            raise UserError(f"cannot keep parameters in {args.params}: give a file path in an "
                            "existing folder")
        else:
            print(f"rov autopilot: {args.params} does not exist yet: defaults; changes go there")
    if args.sysid is not None:
        params.set("SYSID_THISMAV", args.sysid)
    sysid = int(params["SYSID_THISMAV"])
    tlog = TlogWriter(args.tlog) if args.tlog else None
    try:
        board = Endpoint(open_transport(args.board), sysid, COMP_AUTOPILOT, tlog=tlog)
        gcs_addrs = args.gcs or ["udpout:127.0.0.1:14550"]
        gcs = Endpoint(MultiTransport([open_transport(a) for a in gcs_addrs]), sysid,
                       COMP_AUTOPILOT, tlog=tlog)
    except LinkError as e:
        raise UserError(str(e)) from None
    if args.signing_key:
        try:
            enable_signing(gcs, load_signing_key(args.signing_key))
        except OSError as e:
            raise UserError(f"cannot read the signing key: {e.strerror}") from None
    print(f"rov autopilot: system {sysid}, board {args.board}, GCS {', '.join(gcs_addrs)}"
          + (", signed" if args.signing_key else ""))
    try:
        Autopilot(board, gcs, params, param_file=args.params).run(args.duration)
    finally:
        board.close()
        gcs.close()
    return 0


def _mavgen(args: argparse.Namespace) -> int:
    from rovlink.protocol import generate

    print(f"generated {generate(args.out, args.lang)}")
    return 0
