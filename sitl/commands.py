"""``rov sitl``: the simulated vehicle."""

from __future__ import annotations

import argparse
import math

from rovlink import UserError

#: Defaults shared with ``rov autopilot``: the SITL streams board frames to the
#: autopilot's board port, like a board on a serial line, and the autopilot answers
#: to the address the frames came from.
BOARD_LINK_DEFAULT = "udpout:127.0.0.1:14601"
TRUTH_LINK_DEFAULT = "udpout:127.0.0.1:14602"


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``sitl`` to ``rov``."""
    p = sub.add_parser(
        "sitl", help="run the simulated vehicle (board protocol over UDP or serial)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="""Run the simulated ROV: the plant, its sensors and an emulated APM board.

Endpoints (addresses as pymavlink writes them):
  --board-link  where the board frames go and the motor commands come from:
                udpout:HOST:PORT streams to an autopilot listening there (default
                %s, which `rov autopilot` listens on by default), udpin:HOST:PORT
                waits for an autopilot to send first, /dev/ttyUSB0:500000 acts as
                the board on a serial line (hardware-in-the-loop with a real onboard PC).
  --truth       ground truth out (ROV_STATE, source TRUTH, 50 Hz) and fault
                commands in (ROV_SIM_FAULT); default %s; 'none' to disable.

Modes:
  real time (default) steps at the board rate of the wall clock, for people at the
  GCS and for hardware-in-the-loop; --lockstep waits for the command that answers
  each frame before integrating further (deterministic, faster than real time).""" % (
            BOARD_LINK_DEFAULT, TRUTH_LINK_DEFAULT))
    p.add_argument("--board-link", default=BOARD_LINK_DEFAULT, metavar="ADDR")
    p.add_argument("--truth", default=TRUTH_LINK_DEFAULT, metavar="ADDR")
    p.add_argument("--lockstep", action="store_true", help="wait for each frame's answer")
    p.add_argument("--answer-timeout", type=float, default=0.5, metavar="S",
                   help="lockstep: wall seconds to wait for each frame's answer before going on")
    p.add_argument("--speed", type=float, default=1.0, help="real-time factor (real-time mode)")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds to run")
    p.add_argument("--rate", type=int, default=100, help="board loop and IMU rate, Hz")
    p.add_argument("--seed", type=int, default=0, help="noise and perturbation seed")
    p.add_argument("--perturb", type=float, default=0.0,
                   help="scale every model coefficient by a random factor within ±PERTURB")
    p.add_argument("--current", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                   metavar=("N", "E", "D"), help="water current in NED, m/s")
    p.add_argument("--world", default=None, help="world file (default: the packaged pool)")
    p.add_argument("--depth", type=float, default=0.3, help="start depth, m")
    p.add_argument("--sysid", type=int, default=1, help="MAVLink system id of the vehicle")
    p.add_argument("--tlog", default=None, help="write a tlog of the board link")
    p.add_argument("--board", choices=("python", "firmware"), default="python",
                   help="the board: the Python emulation (default) or the real firmware in "
                        "simavr (built on first use; its UART is bridged to --board-link)")
    p.set_defaults(func=_sitl)


def _sitl(args: argparse.Namespace) -> int:
    from rovlink.endpoint import Endpoint
    from rovlink.links import LinkError, open_transport
    from rovlink.protocol import COMP_BOARD
    from sitl.runner import LockstepRunner, RealtimeRunner, TruthChannel
    from sitl.sim import SimConfig, Simulation
    from sitl.world import WorldFileError

    if not 1 <= args.rate <= 1000 or not 0 <= args.perturb < 1 or not args.speed > 0:
        raise UserError("--rate must be 1..1000 Hz, --perturb in [0, 1), --speed > 0")
    if not all(math.isfinite(c) for c in args.current):
        raise UserError("--current needs three finite numbers, m/s")
    config = SimConfig(seed=args.seed, perturb=args.perturb, current_ned=tuple(args.current),
                       world=args.world, loop_hz=args.rate, start_pos_ned=(0.0, 0.0, args.depth))
    firmware = None
    if args.board == "firmware":
        if args.rate != 100 or args.sysid != 1 or args.tlog:
            raise UserError("--board firmware runs at 100 Hz as system 1, without --tlog "
                            "(the link runs inside simhost)")
        from sitl.firmware_board import start_firmware_board

        firmware = start_firmware_board(args.board_link)
    try:
        board = firmware.ep if firmware else Endpoint(open_transport(args.board_link),
                                                      args.sysid, COMP_BOARD, tlog=args.tlog)
        truth = None
        if args.truth != "none":
            truth = TruthChannel(Endpoint(open_transport(args.truth), args.sysid, COMP_BOARD),
                                 every=max(1, args.rate // 50))
        sim = Simulation(board, config, board=firmware)
    except (LinkError, WorldFileError) as e:
        if firmware:
            firmware.close()
        raise UserError(str(e)) from None
    mode = "lockstep" if args.lockstep else f"real time x{args.speed:g}"
    print(f"rov sitl: {mode}, board link {args.board_link}, truth {args.truth}, "
          f"{args.rate} Hz, seed {args.seed}", flush=True)  # seen at once through a pipe
    if args.lockstep:
        runner = LockstepRunner(sim, truth, args.answer_timeout)
    else:
        runner = RealtimeRunner(sim, truth, args.speed)
    try:
        runner.run(args.duration)
    finally:
        board.close()
        if firmware:
            firmware.close()
    return 0
