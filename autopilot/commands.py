"""``rov autopilot`` (the onboard node) and ``rov demo`` (SITL, autopilot and GCS together)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rovcore import UserError
from rovcore.world import World, WorldFileError


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``autopilot`` and ``demo`` to ``rov``."""
    a = sub.add_parser(
        "autopilot", help="run the onboard autopilot (board link + estimator + control + GCS)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="""Run the onboard autopilot.

Board link (--board): the APM board's USB serial port at the firmware's 500000 baud,
e.g. /dev/ttyACM0:500000, or the SITL: udpin:127.0.0.1:14601 (the default) is where
`rov sitl` streams by default.
GCS links (--gcs, repeat for several): telemetry goes to each address and commands are
heard on the same socket; the default udpout:127.0.0.1:14550 is where QGroundControl,
MAVProxy and `rov gcs` listen by default, as with ArduPilot's SITL.
Logs: --log-dir DIR writes each run to the next numbered tlog in DIR (00000001.tlog,
00000002.tlog, ...: the highest number present + 1, as ArduPilot numbers its logs) and
serves every log there to the ground stations (MAVProxy: `log list`, `log download N FILE`,
`log erase`, which removes all but the log being written and only while disarmed).
--tlog FILE writes one tlog and serves none.  Without either nothing is logged: an
onboard computer names its log folder (e.g. --log-dir logs) in the command that starts it.""")
    a.add_argument("--board", default="udpin:127.0.0.1:14601", metavar="ADDR")
    a.add_argument("--gcs", action="append", metavar="ADDR",
                   help="GCS address (default udpout:127.0.0.1:14550); repeat for more")
    a.add_argument("--sysid", type=int, default=None, help="MAVLink system id (SYSID_THISMAV)")
    a.add_argument("--params", metavar="FILE",
                   help="a .param file to load at start (one of an older format is read by "
                        "today's names, a note per value); parameter changes and calibrations "
                        "are kept in it (created if missing)")
    logs = a.add_mutually_exclusive_group()
    logs.add_argument("--log-dir", metavar="DIR",
                      help="log both links to the next numbered tlog in DIR and serve the "
                           "logs of DIR over MAVLink (default: no logs kept)")
    logs.add_argument("--tlog", metavar="FILE", help="log both links to this one tlog")
    a.add_argument("--signing-key", metavar="FILE",
                   help="sign the GCS link; refuse unsigned commands (64 hex digits or a phrase)")
    a.add_argument("--map", metavar="FILE",
                   help="the pool's world file (default: the packaged pool; `rov map check`)")
    a.add_argument("--duration", type=float, default=None, help="wall seconds to run")
    a.set_defaults(func=_autopilot)


    d = sub.add_parser(
        "demo", help="SITL + autopilot + ground station together (--headless: a scripted dive)",
        description="Start simulated vehicles, their autopilots and the ground station in real "
                    "time; drive with the GCS or an Xbox pad.  --headless runs a scripted dive "
                    "of the whole stack in lockstep instead and prints a table.")
    d.add_argument("--headless", action="store_true",
                   help="no ground station window: simulate in lockstep and print the table")
    d.add_argument("--vehicles", type=int, default=1, help="how many simulated vehicles (1-8)")
    d.add_argument("--cameras", type=int, default=1,
                   help="how many vehicles (the first K) get a simulated bow camera (default 1)")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--screenshot", metavar="PATH", help="write a PNG of the GCS and exit")
    d.add_argument("--after", type=float, default=5.0, metavar="S",
                   help="seconds before the screenshot")
    d.set_defaults(func=_demo)


def _autopilot(args: argparse.Namespace) -> int:
    from autopilot.node import Autopilot
    from autopilot.onboard_logs import LogFolder, LogFolderFull
    from rovcore.params import ParamRegistry
    from rovlink.endpoint import Endpoint
    from rovlink.links import LinkError, MultiTransport, open_transport
    from rovlink.protocol import COMP_AUTOPILOT
    from rovlink.signing import enable_signing, load_signing_key
    from rovlink.tlog import TlogWriter

    try:
        pool_map = World.load(args.map)
    except WorldFileError as e:  # every mistake, before anything starts
        raise UserError(str(e)) from None
    params = ParamRegistry()
    if args.params:
        if Path(args.params).is_file():
            notes: list[str] = []  # an older format's values, as read today
            for line in params.load(args.params, notes) + notes:
                print(f"rov autopilot: {line}")
        elif Path(args.params).is_dir() or not Path(args.params).parent.is_dir():
            raise UserError(f"cannot keep parameters in {args.params}: give a file path in an "
                            "existing folder")
        else:
            print(f"rov autopilot: {args.params} does not exist yet: defaults; changes go there")
    if args.sysid is not None:
        params.set("SYSID_THISMAV", args.sysid)
    sysid = int(params["SYSID_THISMAV"])
    folder = LogFolder(args.log_dir) if args.log_dir else None
    try:
        tlog = folder.start() if folder else TlogWriter(args.tlog) if args.tlog else None
    except LogFolderFull as e:
        raise UserError(str(e)) from None
    except OSError as e:
        raise UserError(f"cannot write the log {e.filename}: {e.strerror}") from None
    if folder:
        print(f"rov autopilot: log {folder.current} is {tlog.path}", flush=True)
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
          + (", signed" if args.signing_key else ""), flush=True)  # seen at once in a pipe
    try:
        Autopilot(board, gcs, params, param_file=args.params, log_folder=folder,
                  pool_map=pool_map).run(args.duration)
    finally:
        board.close()
        gcs.close()
    return 0


def _demo(args: argparse.Namespace) -> int:
    import os

    from autopilot.demo import run_demo, run_live_demo

    if not args.headless and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
                                  or os.environ.get("QT_QPA_PLATFORM") or args.screenshot):
        print("rov demo: no display; running the headless demo (see --help)")
        args.headless = True
    if args.headless:
        print(run_demo(seed=args.seed))
        return 0
    if not 1 <= args.vehicles <= 8:
        raise UserError("--vehicles must be 1..8")
    if not 0 <= args.cameras <= args.vehicles:
        raise UserError(f"--cameras must be 0..{args.vehicles} (one per vehicle at most)")
    return run_live_demo(args.vehicles, args.seed, args.screenshot, args.after, args.cameras)
