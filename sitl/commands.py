"""``rov sitl``: the simulated vehicle; ``rov sitl-fault``: inject a fault into a running one."""

from __future__ import annotations

import argparse
import math
import sys

from rovcore import UserError
from sitl.runner import TRUTH_PEER_TIMEOUT_S

#: Defaults shared with ``rov autopilot``: the SITL streams board frames to the
#: autopilot's board port, like a board on a serial line, and the autopilot answers
#: to the address the frames came from.
BOARD_LINK_DEFAULT = "udpout:127.0.0.1:14601"
#: The truth channel: the SITL binds it and serves every listener that says hello.
TRUTH_LINK_DEFAULT = "udpin:127.0.0.1:14602"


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
                commands in (ROV_SIM_FAULT, each answered by a STATUSTEXT); default
                %s: the SITL binds this port and sends the truth to
                every peer heard in the last %g s, so several listeners (the GCS's
                Simulation panel, `rov sitl-fault`, a camera process) can be served at
                once; a listener says hello by sending anything (a HEARTBEAT a second,
                as MAVProxy's --master udpout:127.0.0.1:14602 does).  udpout:HOST:PORT
                streams to one listener there instead (as before); 'none' disables it.

Modes:
  real time (default) steps at the board rate of the wall clock, for people at the
  GCS and for hardware-in-the-loop; --lockstep waits for the command that answers
  each frame before integrating further (deterministic, faster than real time).""" % (
            BOARD_LINK_DEFAULT, TRUTH_LINK_DEFAULT, TRUTH_PEER_TIMEOUT_S))
    p.add_argument("--board-link", default=BOARD_LINK_DEFAULT, metavar="ADDR")
    p.add_argument("--truth", default=TRUTH_LINK_DEFAULT, metavar="ADDR")
    p.add_argument("--lockstep", action="store_true", help="wait for each frame's answer")
    p.add_argument("--answer-timeout", type=float, default=0.5, metavar="S",
                   help="lockstep: wall seconds to wait for each frame's answer before going on")
    p.add_argument("--speed", type=float, default=1.0, help="real-time factor (real-time mode)")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds to run")
    p.add_argument("--rate", type=int, default=100, help="board loop and IMU rate, Hz")
    p.add_argument("--seed", type=int, default=0,
                   help="perturbation seed, and noise seed unless --noise-seed is given")
    p.add_argument("--perturb", type=float, default=0.0,
                   help="scale every model coefficient by a random factor within ±PERTURB")
    p.add_argument("--current", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                   metavar=("N", "E", "D"), help="water current in NED, m/s")
    p.add_argument("--world", default=None, help="world file (default: the packaged pool)")
    p.add_argument("--sonar", choices=("fixed", "scanning"), default="fixed",
                   help="the SONAR head: eight fixed beams and one down (default), or one "
                        "beam scanning round like a Ping360 and the down beam; its numbers "
                        "are in the vehicle file's [sonar] (sitl/sonar.py)")
    e = p.add_argument_group(
        "effects the controllers' model leaves out (SITL only; the defaults switch them off)")
    e.add_argument("--noise-seed", type=int, default=None, metavar="N",
                   help="seed of the sensor noise and biases, ≥ 0 (default: --seed)")
    e.add_argument("--reverse-thrust-ratio", type=float, default=1.0, metavar="R",
                   help="a negative thrust is multiplied by R, in (0, 1] (default 1)")
    e.add_argument("--actuation-delay-frames", type=int, default=0, metavar="N",
                   help="motor codes reach the motors N board frames late, 0..50 (default 0)")
    e.add_argument("--tether-drag", type=float, default=0.0, metavar="K",
                   help="tether drag −K·depth·|v_r|·v_r at the stern, K in N·s²/m³, ≥ 0 "
                        "(about 5 for an 8 mm tether; default 0)")
    e.add_argument("--pressure-lag-frames", type=int, default=0, metavar="N",
                   help="the pressure sensors report the depth of N frames ago, 0..50 "
                        "(default 0)")
    p.add_argument("--depth", type=float, default=0.3, help="start depth, m")
    p.add_argument("--sysid", type=int, default=1, help="MAVLink system id of the vehicle")
    p.add_argument("--tlog", default=None, help="write a tlog of the board link")
    p.add_argument("--board", choices=("python", "firmware"), default="python",
                   help="the board: the Python emulation (default) or the real firmware in "
                        "simavr (built on first use; its UART is bridged to --board-link)")
    p.add_argument("--camera", action="store_true",
                   help="also run `rov camera --sim` on this SITL's truth channel (H.264/RTP "
                        "to 127.0.0.1:5600 + 2 (sysid - 1)); it ends with the SITL")
    p.add_argument("--video-port", type=int, default=None, metavar="PORT",
                   help="--camera: UDP port of the stream (default 5600 + 2 (sysid - 1))")
    p.add_argument("--camera-gcs", default=None, metavar="ADDR",
                   help="--camera: the camera component's MAVLink link (default "
                        "udpout:127.0.0.1:14550, the GCS)")
    p.set_defaults(func=_sitl)
    _register_fault(sub)
    from sitl.camera_process import register as register_camera

    register_camera(sub)


def _sitl(args: argparse.Namespace) -> int:
    from rovcore.world import WorldFileError
    from rovlink.endpoint import Endpoint
    from rovlink.links import LinkError, open_transport
    from rovlink.protocol import COMP_BOARD
    from sitl.runner import LockstepRunner, RealtimeRunner, TruthChannel
    from sitl.sim import SimConfig, Simulation

    if not 1 <= args.rate <= 1000 or not 0 <= args.perturb < 1 or not args.speed > 0:
        raise UserError("--rate must be 1..1000 Hz, --perturb in [0, 1), --speed > 0")
    if not all(math.isfinite(c) for c in args.current):
        raise UserError("--current needs three finite numbers, m/s")
    try:
        config = SimConfig(seed=args.seed, perturb=args.perturb,
                           current_ned=tuple(args.current), world=args.world, loop_hz=args.rate,
                           start_pos_ned=(0.0, 0.0, args.depth), noise_seed=args.noise_seed,
                           reverse_thrust_ratio=args.reverse_thrust_ratio,
                           actuation_delay_frames=args.actuation_delay_frames,
                           tether_drag_coeff=args.tether_drag,
                           pressure_lag_frames=args.pressure_lag_frames,
                           sonar_head=args.sonar)
    except ValueError as e:  # the field, its range and unit: say it with the option's name
        raise UserError(_option_names(str(e))) from None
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
            transport = open_transport(args.truth, peer_timeout_s=TRUTH_PEER_TIMEOUT_S)
            truth = TruthChannel(Endpoint(transport, args.sysid, COMP_BOARD),
                                 every=max(1, args.rate // 50))
        sim = Simulation(board, config, board=firmware)
    except (LinkError, WorldFileError) as e:
        if firmware:
            firmware.close()
        raise UserError(str(e)) from None
    camera = None
    if args.camera:
        try:
            extra = [] if args.video_port is None else ["--port", str(args.video_port)]
            extra += [] if args.camera_gcs is None else ["--gcs", args.camera_gcs]
            camera = start_camera(args.truth, args.sysid, args.world, args.seed, extra)
        except UserError:
            board.close()
            if truth is not None:
                truth.endpoint.close()
            if firmware:
                firmware.close()
            raise
    if camera is not None:
        import signal

        # SIGTERM ends the SITL through `finally` (not at once), so its camera ends with it.
        signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))
    mode = "lockstep" if args.lockstep else f"real time x{args.speed:g}"
    print(f"rov sitl: {mode}, board link {args.board_link}, truth {args.truth}, "
          f"{args.rate} Hz, seed {args.seed}, SONAR {args.sonar}",
          flush=True)  # seen at once through a pipe
    if args.lockstep:
        runner = LockstepRunner(sim, truth, args.answer_timeout)
    else:
        runner = RealtimeRunner(sim, truth, args.speed)
    try:
        runner.run(args.duration)
    finally:
        if camera is not None:
            stop_child(camera)
        board.close()
        if truth is not None:
            truth.endpoint.close()
        if firmware:
            firmware.close()
    return 0


def _option_names(message: str) -> str:
    """A SimConfig error in terms of the command line (``--tether-drag must be ...``)."""
    field, _, rest = message.partition(" ")
    option = {"tether_drag_coeff": "tether-drag"}.get(field, field.replace("_", "-"))
    return f"--{option} {rest}"


def start_camera(truth: str, sysid: int, world: str | None = None, seed: int = 0,
                 extra: list[str] | None = None):
    """Start ``rov camera --sim`` as a child process following the truth channel ``truth``.

    The camera is its own process so the plant never waits for a frame.

    Returns
    -------
    subprocess.Popen

    Raises
    ------
    UserError
        When ``truth`` is not a truth channel the SITL serves (``udpin:HOST:PORT``).
    """
    import subprocess

    if not truth.startswith(("udpin:", "udp:")):
        raise UserError("--camera follows the truth channel: give --truth udpin:HOST:PORT "
                        f"(the default {TRUTH_LINK_DEFAULT}), not {truth!r}")
    cmd = [sys.executable, "-m", "autopilot.cli", "camera", "--sim", "--truth", truth,
           "--sysid", str(sysid), "--seed", str(seed)]
    if world:
        cmd += ["--world", str(world)]
    return subprocess.Popen(cmd + list(extra or []), preexec_fn=_end_with_parent)


def _end_with_parent() -> None:
    """In a child before exec: ask Linux to SIGTERM it when its parent dies, even by SIGKILL
    (prctl PR_SET_PDEATHSIG), so no camera outlives its SITL; elsewhere a no-op."""
    try:
        import ctypes
        import signal

        ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def stop_child(child, timeout_s: float = 5.0) -> None:
    """End a child process: SIGTERM, then SIGKILL if it has not gone within ``timeout_s``."""
    import subprocess

    child.terminate()
    try:
        child.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


# ---- rov sitl-fault ------------------------------------------------------------------------

FAULT_DESCRIPTION = """Inject a fault into a running `rov sitl` through its truth channel, and say
what the SITL answered: `injected leak` (exit 0), or why it refused (exit 2).  Bad input (an
unknown fault, a bad index, a value that is not a finite number in range) is refused here,
with one line and exit 2, and nothing is sent; no answer within --timeout is exit 1.

  rov sitl-fault leak                 the leak sensor reads wet (leak 0 clears it)
  rov sitl-fault motor_dead 2         motor 2 (yr) gives no thrust
  rov sitl-fault battery_drop 1 6     pack 1 loses 6 V
  rov sitl-fault buoyancy -10         10 N less buoyancy (B in Fossen's g(eta))
  rov sitl-fault current 0.3 90       a 0.3 m/s current flowing towards the east
  rov sitl-fault mag_burst 40 --for 2 a 40 uT burst for 2 simulated seconds
  rov sitl-fault thruster_weak 3 0.5  motor 3 (zf) gives half its thrust
  rov sitl-fault shock 20 90          a 20 m/s^2 push to starboard, 0.05 s (a bump)
  rov sitl-fault kidnap 2 180         the vehicle carried 2 m south by hand
  rov sitl-fault --clear leak         end one fault;  --clear alone ends every fault
  rov sitl-fault --list               every fault, its arguments and units

Indices count from 0.  --truth is the SITL's --truth address (its udpin: form is read as
where the SITL listens)."""


def _register_fault(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sitl-fault", help="inject a fault into a running `rov sitl`",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description=FAULT_DESCRIPTION)
    p.add_argument("name", nargs="?", metavar="NAME", help="the fault (see --list)")
    p.add_argument("args", nargs="*", metavar="ARG",
                   help="the fault's arguments in --list's order: INDEX, VALUE, DIRECTION")
    p.add_argument("--list", action="store_true", help="list the faults and exit")
    p.add_argument("--clear", action="store_true",
                   help="end fault NAME, or every fault when no NAME is given")
    p.add_argument("--for", dest="duration", type=float, default=0.0, metavar="S",
                   help="simulated seconds the fault lasts (default: until cleared)")
    p.add_argument("--truth", default=TRUTH_LINK_DEFAULT, metavar="ADDR",
                   help=f"the SITL's truth channel (default {TRUTH_LINK_DEFAULT})")
    p.add_argument("--timeout", type=float, default=3.0, metavar="S",
                   help="wall seconds to wait for the SITL's answer (default 3)")
    p.set_defaults(func=_sitl_fault)


def fault_list() -> str:
    """``rov sitl-fault --list``: one line per fault of :data:`sitl.faults.FAULTS`."""
    from sitl.faults import FAULTS

    return "\n".join([f"{'fault and arguments':<28} effect [arguments]"]
                     + [spec.describe() for spec in FAULTS.values()])


def parse_fault(name: str, args: list[str], duration_s: float) -> tuple[int, float, float]:
    """Read a fault's command-line arguments and check them as the SITL will.

    Returns
    -------
    (int, float, float)
        index, value (in the fault's unit) and direction (deg).

    Raises
    ------
    UserError
        With one line that says what is wrong (an unknown fault lists them all).
    """
    from sitl.faults import FAULTS, FaultError, check

    spec = FAULTS.get(name)
    if spec is None:
        raise UserError(f"unknown fault {name!r}; faults are:\n{fault_list()}")
    if len(args) > len(spec.args):
        raise UserError(f"{name} takes {' '.join(a.upper() for a in spec.args) or 'no arguments'}"
                        f", got {' '.join(args)}")
    given: dict[str, float] = {}
    for what, text in zip(spec.args, args, strict=False):
        try:
            given[what] = int(text) if what == "index" else float(text)
        except ValueError:
            kind = "an integer" if what == "index" else "a number"
            raise UserError(f"{name}: {what.upper()} must be {kind}, got {text!r}") from None
    if spec.indices and "index" not in given:
        raise UserError(f"{name}: needs an INDEX, 0..{len(spec.indices) - 1} "
                        f"({' '.join(spec.indices)})")
    try:
        _, value, _ = check(name, duration_s or None, int(given.get("index", 0)),
                         given.get("value"), given.get("direction", 0.0))
    except FaultError as e:
        raise UserError(str(e)) from None
    return int(given.get("index", 0)), value, float(given.get("direction", 0.0))


def _sitl_fault(args: argparse.Namespace) -> int:
    import time

    from rovlink.endpoint import Endpoint
    from rovlink.links import LinkError, client_address, open_transport
    from rovlink.protocol import COMP_GCS, mavlink
    from sitl.faults import CLEAR_ALL, FAULTS

    if args.list:
        print(fault_list())
        return 0
    if not args.name and not args.clear:
        raise UserError("name a fault (rov sitl-fault --list shows them), or give --clear")
    if not (args.duration >= 0 and math.isfinite(args.duration)):
        raise UserError("--for must be a finite number of seconds >= 0")
    if not 0 < args.timeout <= 60:
        raise UserError("--timeout must be between 0 and 60 s")
    if args.clear:
        if args.args:
            raise UserError("--clear takes at most a fault NAME")
        name = args.name or CLEAR_ALL
        if name != CLEAR_ALL and name not in FAULTS:
            raise UserError(f"unknown fault {name!r}; faults are:\n{fault_list()}")
        index, value, direction, duration = 0, 0.0, 0.0, -1.0
        expect = "cleared"
    else:
        name = args.name
        index, value, direction = parse_fault(name, args.args, args.duration)
        duration, expect = args.duration, None
    address = client_address(args.truth)
    try:
        ep = Endpoint(open_transport(address), 255, COMP_GCS)
    except LinkError as e:
        raise UserError(str(e)) from None
    request = ep.mav.rov_sim_fault_encode(name.encode(), index, value, duration, direction)
    word = "all faults" if name == CLEAR_ALL else name
    try:
        deadline = time.monotonic() + args.timeout
        next_send = 0.0
        while time.monotonic() < deadline:
            if time.monotonic() >= next_send:  # again every second: UDP may lose one
                ep.send(request)
                next_send = time.monotonic() + 1.0
            for m in ep.recv(timeout_s=0.05):
                if m.get_type() != "STATUSTEXT" or word not in m.text:
                    continue  # the truth stream, or another listener's answer
                if expect and not m.text.startswith(expect):
                    continue
                if m.severity <= mavlink.MAV_SEVERITY_WARNING:
                    print(f"rov sitl-fault: sitl {m.get_srcSystem()} refused: {m.text}",
                          file=sys.stderr)
                    return 2
                print(f"sitl {m.get_srcSystem()}: {m.text}")
                return 0
    finally:
        ep.close()
    print(f"rov sitl-fault: no answer from a SITL at {address} within {args.timeout:g} s: is "
          "`rov sitl` running with its --truth there?", file=sys.stderr)
    return 1
