"""Damaged traffic thrown at the parsers that can move a motor: does any of it get through?

Each target gets the real traffic of its link and, between its frames, damage made from that
traffic by :class:`sitl.link_damage.LinkDamage` (the corruption model of ``docs/link.md``: bit
flips, changed lengths, cuts, noise, splices, shuffles; never a whole real frame).  The seed
is fresh every run and printed; ``--seed`` repeats a run.

Targets (``--targets``, default all):

- ``sitl_board``: the SITL's board (:class:`sitl.board.BoardEmulator`) behind its parser, fed
  the autopilot's commands, one a loop, with at most ~100 bytes of damage between them (what the
  firmware parses in a loop).  A **false accept** is a command the board applied that was never
  sent; a **motor change** is a loop after which the board drives other codes, relays or lamps
  than the real commands said.
- ``autopilot_board``: the autopilot's board port (:class:`rovlink.fastcodec.FastParser`, as
  the node's endpoint uses it), fed the board's frames, then the node's own checks
  (:class:`rovlink.protocol.BoardFrames`, :func:`rovlink.protocol.board_status_ok`).  A
  **false accept** is something the node would act on that the board never sent: a frame it
  would step, a status, a text or a distance it would pass on.  A HEARTBEAT, which the node
  ignores, is not one.
- ``autopilot_gcs``: the autopilot's ground-station port, signed (MAVLink 2 signing, as
  ``rov autopilot --signing-key`` and ``rov gcs --signing-key`` set it up), fed a station's
  messages.  A **false accept** is a decoded message that was never sent.
  ``autopilot_gcs_unsigned`` is the same port without signing: MAVLink's CRC-16 alone, as
  ArduSub's; it is printed for comparison and not counted in the totals.

Prints ``key=value`` lines: ``seed``, per target ``<target>_frames`` (damaged frames thrown),
``<target>_false_accepts``, ``<target>_motor_changes`` and ``<target>_watchdog_stops``
(boards only: loops spent all off, :data:`_ALL_OFF`, a stop and not a change) and what the parser
refused by kind; then ``false_accepts`` and ``motor_changes`` over all targets (both must be 0).

- ``firmware``: the firmware in simavr (``sitl.firmware_board``), as ``sitl_board``, with
  10⁵ damaged frames (:func:`fuzz_firmware` says how it is judged without a hook inside).

Run: ``.venv/bin/python bench/fuzz.py`` (10⁶ damaged frames a target, 10⁵ at the firmware:
tens of minutes), or ``--frames 20000`` for a quick look.  It is not part of the test suite.
"""

from __future__ import annotations

import argparse
import itertools
import random
import time
from collections import Counter

from rovlink.endpoint import Endpoint
from rovlink.fastcodec import FastParser
from rovlink.links import MemoryTransport
from rovlink.protocol import (
    COMP_AUTOPILOT,
    COMP_BOARD,
    COMP_GCS,
    BoardFrames,
    board_status_ok,
    mavlink,
    motor_command,
)
from sitl.board import BoardEmulator
from sitl.firmware_board import FirmwareUnavailable
from sitl.link_damage import LinkDamage
from sitl.sim import SimConfig, Simulation

TARGETS = ("sitl_board", "autopilot_board", "autopilot_gcs", "autopilot_gcs_unsigned",
           "firmware")
FIRMWARE_FRAMES = 100_000  #: at the firmware, unless --frames is smaller: it parses 128 bytes a
#: loop, so 10^6 would take about 40 board-minutes
COMPARISONS = ("autopilot_gcs_unsigned",)  #: printed, not counted in the totals
#: What a board drives while its watchdog holds everything off: motors stopped, relays and
#: lamps off.  A loop spent so is a **watchdog stop**, counted apart from a motor change: the
#: board heard no valid command for 20 loops (damage swallowed them) and did the safe thing.
_ALL_OFF = ([127] * 5, 0, 0)
DAMAGE_BYTES_PER_LOOP = 100  #: about what the firmware's 128-byte loop budget leaves
WINDOW = 32  #: the most recent real frames that damage is made from


def _damage_for_loop(damage: LinkDamage, rng: random.Random, window: list[bytes]
                     ) -> tuple[bytes, int]:
    """Damage of up to :data:`DAMAGE_BYTES_PER_LOOP` bytes made from ``window``; and how many
    damaged frames it holds."""
    damage.traffic = window
    out, n = bytearray(), 0
    while True:
        piece = damage.damage(rng.choice(window))
        if out and len(out) + len(piece) > DAMAGE_BYTES_PER_LOOP:
            return bytes(out), n
        out += piece
        n += 1


def fuzz_sitl_board(frames: int, rng: random.Random) -> dict[str, int]:
    """Damage between real commands at the SITL's board (module docstring)."""
    a, b = MemoryTransport.pair("board")
    sim = Simulation(Endpoint(a, 1, COMP_BOARD), SimConfig(sonar=False, seed=rng.randrange(2**31)))
    pilot = Endpoint(b, 1, COMP_AUTOPILOT)
    codes, relays, lamps = [141, 99, 200, 127, 57], 0b101, 0b01
    sent: set[tuple] = set()
    applied_false = 0
    original = BoardEmulator._apply

    def applying(board, m):  # what the board takes: was it sent?
        nonlocal applied_false
        before = board.cmd_received
        original(board, m)
        fields = (m.seq, tuple(m.code), m.relays, m.lamps)
        if board.cmd_received > before and fields not in sent:
            applied_false += 1

    sim.board._apply = applying.__get__(sim.board)
    window: list[bytes] = []
    damage = LinkDamage(rng, [b"\xfd\x00" * 8, b"\xfd\x01" * 8])  # real traffic comes next
    thrown = changes = seq = trips = 0
    while thrown < frames:
        seq = (seq + 1) & 0xFFFF
        msg = motor_command(pilot.mav, seq, codes, relays, lamps)
        sent.add((seq, tuple(codes), relays, lamps))
        frame = pilot.send(msg)
        window = (window + [frame])[-WINDOW:]
        if len(window) >= 2:
            junk, n = _damage_for_loop(damage, rng, window)
            b.write(junk)
            thrown += n
        sim.step()
        pilot.recv()
        out = sim.board.out
        driven = (list(out.codes), out.relays, out.lamps)
        if driven != (codes, relays, lamps) and seq > 1:
            # the next real command puts it right; count each loop it is wrong
            if driven == _ALL_OFF:
                trips += 1
            else:
                changes += 1
    bad = sim.board.ep.parser.bad
    return {"frames": thrown, "false_accepts": applied_false, "motor_changes": changes,
            "watchdog_stops": trips, **{f"refused_{k}": v for k, v in sorted(bad.items())}}


def fuzz_firmware(frames: int, rng: random.Random) -> dict[str, int]:
    """Damage between real commands at the firmware in simavr, over its UDP bridge, as
    :func:`fuzz_sitl_board` does at the SITL's board.  The firmware cannot be hooked, so a
    **false accept** is read from its ROV_BOARD_STATUS: each time ``cmd_received`` grew by more
    than the commands sent since the status before (a damaged real command that is refused
    hides one, so this can only undercount when both happen within ten loops); a **motor
    change** is a loop after which its pins drive other codes, relays or lamps."""
    from rovlink.links import open_transport
    from sitl.firmware_board import FirmwareBoard, SimHost, ensure_built

    board = FirmwareBoard(SimHost(*ensure_built()))
    _, host, port = board.uart_address.split(":")
    pilot = Endpoint(open_transport(f"udpout:{host}:{port}"), 1, COMP_AUTOPILOT)
    pilot.transport.sock.sendto(b"", (host, int(port)))  # tells the bridge where we are
    sim = Simulation(None, SimConfig(sonar=False, seed=rng.randrange(2**31)), board=board)
    codes, relays, lamps = [141, 99, 200, 127, 57], 0b101, 0b01
    window: list[bytes] = []
    damage = LinkDamage(rng, [b"\xfd\x00" * 8, b"\xfd\x01" * 8])
    thrown = changes = seq = false = trips = 0
    last_received = last_sent = None
    examples: list[str] = []
    try:
        while thrown < frames:
            seq = (seq + 1) & 0xFFFF
            frame = pilot.send(motor_command(pilot.mav, seq, codes, relays, lamps))
            window = (window + [frame])[-WINDOW:]
            if len(window) >= 2:
                junk, n = _damage_for_loop(damage, rng, window)
                pilot.transport.write(junk)
                thrown += n
            board.wait_for_command(1.0)
            sim.step()
            for m in pilot.recv():
                if m.get_type() != "ROV_BOARD_STATUS":
                    continue
                if last_received is not None:
                    false += max(0, (m.cmd_received - last_received) - (seq - last_sent))
                last_received, last_sent = m.cmd_received, seq
            out = board.out
            driven = (list(out.codes), out.relays, out.lamps)
            if driven != (codes, relays, lamps) and seq > 2:
                if driven == _ALL_OFF:
                    trips += 1
                else:
                    changes += 1
                    if len(examples) < 5:
                        examples.append(f"loop {seq}: codes {driven[0]} relays {driven[1]} "
                                        f"lamps {driven[2]}")
    finally:
        pilot.close()
        board.close()
    for line in examples:
        print(f"firmware_change: {line}")
    return {"frames": thrown, "false_accepts": false, "motor_changes": changes,
            "watchdog_stops": trips}


def _board_traffic(loops: int, seed: int) -> list[bytes]:
    """The frames a SITL board sends in ``loops`` loops (its real traffic, values varying)."""
    a, b = MemoryTransport.pair("board")
    sim = Simulation(Endpoint(a, 1, COMP_BOARD), SimConfig(sonar=False, seed=seed,
                                                           start_pos_ned=(0.0, 0.0, 2.0)))
    pilot = Endpoint(b, 1, COMP_AUTOPILOT)
    rng = random.Random(seed)
    frames: list[bytes] = []
    parser = FastParser(mavlink.MAVLink(None))
    for k in range(loops):
        pilot.send(motor_command(pilot.mav, k + 1, [rng.randrange(100, 156) for _ in range(5)],
                                 0b111, 0))
        sim.step()
        frames += [bytes(m.get_msgbuf()) for m in parser.feed(b.read())]
    return frames


def _gcs_traffic(n: int, seed: int, key: bytes | None = None) -> list[bytes]:
    """What a station sends an autopilot: heartbeats, sticks, commands, parameters; signed
    with ``key`` if given."""
    rng = random.Random(seed)
    mav = mavlink.MAVLink(None, 255, COMP_GCS)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
        mav.signing.timestamp = 1
    out: list[bytes] = []
    for k in range(n):
        r = k % 10
        if r == 0:
            msg = mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                       mavlink.MAV_STATE_ACTIVE)
        elif r == 5:
            msg = mav.command_long_encode(1, 1, rng.choice((400, 176, 511)), 0,
                                          *(float(rng.randrange(3)) for _ in range(7)))
        elif r == 7:
            msg = mav.param_set_encode(1, 1, b"SURF_DEPTH", rng.uniform(0.1, 1.0),
                                       mavlink.MAV_PARAM_TYPE_REAL32)
        else:
            msg = mav.manual_control_encode(1, *(rng.randrange(-1000, 1001) for _ in range(2)),
                                            rng.randrange(0, 1001), rng.randrange(-1000, 1001),
                                            rng.randrange(65536))
        out.append(bytes(msg.pack(mav)))
        mav.seq = (mav.seq + 1) % 256
    return out


class _NodeOnBoardPort:
    """What the node takes from its board port (``autopilot.node.Autopilot.process_board``):
    counts a false accept for each thing it would act on that the board never sent."""

    def __init__(self, traffic: list[bytes]) -> None:
        self.frames = BoardFrames()
        self.real_pairs: set[tuple[bytes, bytes]] = set()
        self.real = set(traffic)
        for analog, imu in zip(traffic, traffic[1:], strict=False):
            self.real_pairs.add((analog, imu))
        self.false = 0

    def take(self, m) -> None:
        kind = m.get_type()
        if kind == "RAW_IMU":
            if self.frames.close(m):
                pair = (bytes(self.frames.analog.get_msgbuf()), bytes(m.get_msgbuf()))
                self.false += pair not in self.real_pairs
        elif kind == "ROV_BOARD_ANALOG":
            self.frames.take_analog(m)
        elif kind == "ROV_BOARD_STATUS":
            self.false += board_status_ok(m) and bytes(m.get_msgbuf()) not in self.real
        elif kind in ("STATUSTEXT", "DISTANCE_SENSOR"):
            self.false += bytes(m.get_msgbuf()) not in self.real


def fuzz_port(frames: int, rng: random.Random, traffic: list[bytes], key: bytes | None = None,
              node: bool = False) -> dict[str, int]:
    """Real ``traffic`` in a loop with damage between its frames, into one FastParser (the
    autopilot's port; its protocol object checks signatures with ``key``): what comes out
    that was never sent, or with ``node``, what the node would act on that was never sent."""
    mav = mavlink.MAVLink(None)
    if key is not None:
        mav.signing.secret_key, mav.signing.allow_unsigned_callback = key, None
    parser = FastParser(mav)
    judge = _NodeOnBoardPort(traffic) if node else None
    real = set(traffic)
    damage = LinkDamage(rng, traffic[:2])
    window: list[bytes] = []
    thrown = false = 0
    for k in itertools.count():
        if thrown >= frames:
            break
        frame = traffic[k % len(traffic)]
        window = (window + [frame])[-WINDOW:]
        junk = b""
        if len(window) >= 2:
            junk, n = _damage_for_loop(damage, rng, window)
            thrown += n
        for m in parser.feed(frame + junk):
            if judge is not None:
                judge.take(m)
            elif bytes(m.get_msgbuf()) not in real:
                false += 1
    if judge is not None:
        false = judge.false
    return {"frames": thrown, "false_accepts": false,
            **{f"refused_{kind}": v for kind, v in sorted(parser.bad.items())}}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=1_000_000,
                   help="damaged frames per target (default 10^6)")
    p.add_argument("--seed", type=int, default=None, help="repeat a run (default: a fresh one)")
    p.add_argument("--targets", default=",".join(TARGETS),
                   help=f"comma-separated, of {', '.join(TARGETS)}")
    args = p.parse_args(argv)
    seed = args.seed if args.seed is not None else random.SystemRandom().randrange(2**31)
    targets = [t for t in args.targets.split(",") if t]
    unknown = sorted(set(targets) - set(TARGETS))
    if unknown:
        p.error(f"unknown target(s) {', '.join(unknown)}; targets are {', '.join(TARGETS)}")
    print(f"seed={seed}")
    totals: Counter[str] = Counter()
    for name in targets:
        rng = random.Random(f"{seed}:{name}")
        start = time.perf_counter()
        if name == "sitl_board":
            figures = fuzz_sitl_board(args.frames, rng)
        elif name == "firmware":
            try:
                figures = fuzz_firmware(min(args.frames, FIRMWARE_FRAMES), rng)
            except FirmwareUnavailable as e:
                raise SystemExit(f"fuzz: the firmware target needs its toolchain: {e} "
                                 "(or leave it out: --targets sitl_board,...)") from None
        elif name == "autopilot_board":
            figures = fuzz_port(args.frames, rng, _board_traffic(300, rng.randrange(2**31)),
                                node=True)
        elif name == "autopilot_gcs":
            key = bytes(rng.randrange(256) for _ in range(32))
            figures = fuzz_port(args.frames, rng,
                                _gcs_traffic(300, rng.randrange(2**31), key), key=key)
        else:
            figures = fuzz_port(args.frames, rng, _gcs_traffic(300, rng.randrange(2**31)))
        for key, value in figures.items():
            print(f"{name}_{key}={value}")
        print(f"{name}_wall_s={time.perf_counter() - start:.1f}")
        if name in COMPARISONS:
            continue
        totals["false_accepts"] += figures["false_accepts"]
        totals["motor_changes"] += figures.get("motor_changes", 0)
    print(f"false_accepts={totals['false_accepts']}")
    print(f"motor_changes={totals['motor_changes']}")


if __name__ == "__main__":
    main()
