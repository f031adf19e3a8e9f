"""The board contract (docs/vehicle.md, "Board firmware"; sitl/board.py), checked on both boards.

Every test here runs twice: against the SITL's Python emulation and against the real
firmware in simavr (see conftest.py).  A frame is one loop: HEARTBEAT and ROV_BOARD_STATUS
when due, then ROV_BOARD_ANALOG, then RAW_IMU, which closes it.
"""

from __future__ import annotations

import random

import pytest

from rovlink.protocol import (
    COMP_BOARD,
    board_frame_ok,
    board_status_ok,
    mavlink,
    motor_command,
)
from sitl.board import HEARTBEAT_EVERY, LOOP_HZ, STATUS_EVERY, WATCHDOG_LOOPS
from sitl.firmware_board import SensorValues

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

STOP = 127
LOOP_US = 1_000_000 // LOOP_HZ


def of_type(frames, kind):
    return [m for m in frames if m.get_type() == kind]


def last_status(frames):
    statuses = of_type(frames, "ROV_BOARD_STATUS")
    assert statuses, f"no ROV_BOARD_STATUS in {[m.get_type() for m in frames]}"
    return statuses[-1]


def step_to_status(board, **command):
    """Step (with ``command`` each loop) until a loop sends ROV_BOARD_STATUS; return it."""
    for _ in range(STATUS_EVERY):
        frames = board.step(**command)
        if of_type(frames, "ROV_BOARD_STATUS"):
            return last_status(frames)
    raise AssertionError(f"{board.name}: no ROV_BOARD_STATUS in {STATUS_EVERY} loops")


def assert_outputs(board, codes, relays, lamps, when=""):
    out = board.outputs()
    seen = (list(out.codes), out.relays, out.lamps)
    assert seen == (list(codes), relays, lamps), (
        f"{board.name}{when}: expected codes/relays/lamps {list(codes)}/{relays}/{lamps}, "
        f"the board drives {seen}")


def assert_loops_run_on(frames, loops, name):
    """Exactly ``loops`` frames, their loop counts and times one loop apart: no reset."""
    imu = of_type(frames, "RAW_IMU")
    assert len(imu) == loops, f"{name}: {loops} loops gave {len(imu)} RAW_IMU frames"
    steps = {b.time_usec - a.time_usec for a, b in zip(imu, imu[1:], strict=False)}
    assert steps == {LOOP_US}, f"{name}: RAW_IMU time steps {sorted(steps)} us, want {LOOP_US}"
    counts = [s.loop_count for s in of_type(frames, "ROV_BOARD_STATUS")]
    assert counts == sorted(counts) and len(set(counts)) == len(counts), counts
    status = of_type(frames, "ROV_BOARD_STATUS")
    if len(status) >= 2:
        a, b = status[0], status[-1]
        assert (b.time_usec - a.time_usec) == (b.loop_count - a.loop_count) * LOOP_US, (
            f"{name}: loop_count and board time disagree: the loop did not run at its rate")


# ---- boot -------------------------------------------------------------------------------------

def test_boot_state_motors_stop_relays_lamps_off_watchdog_tripped(board):
    assert_outputs(board, [STOP] * 5, 0, 0, " before the first loop")
    frames = board.step()
    assert [m.get_type() for m in frames] == ["HEARTBEAT", "ROV_BOARD_STATUS",
                                              "ROV_BOARD_ANALOG", "RAW_IMU"]
    status = frames[1]
    assert list(status.code) == [STOP] * 5 and (status.relays, status.lamps) == (0, 0)
    assert status.watchdog_tripped == 1, "nothing has been commanded yet"
    assert (status.loop_count, status.cmd_received, status.cmd_dropped) == (1, 0, 0)
    assert status.loop_hz == LOOP_HZ
    assert frames[2].time_usec == frames[3].time_usec == status.time_usec
    assert_outputs(board, [STOP] * 5, 0, 0, " after the first loop")
    assert [round(d * 255) for d in board.duty()] == [STOP] * 5


def test_heartbeat_identifies_the_board_once_a_second(board):
    frames = board.step(3 * LOOP_HZ, codes=(STOP,) * 5)
    beats = of_type(frames, "HEARTBEAT")
    assert len(beats) == 3
    for hb in beats:
        assert hb.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER
        assert hb.autopilot == mavlink.MAV_AUTOPILOT_INVALID
        assert hb.system_status == mavlink.MAV_STATE_ACTIVE
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, COMP_BOARD)
    # They open loops 1, 101 and 201: count the RAW_IMU frames before each.
    loop_of = []
    loops = 0
    for m in frames:
        if m.get_type() == "HEARTBEAT":
            loop_of.append(loops + 1)
        elif m.get_type() == "RAW_IMU":
            loops += 1
    assert loop_of == [1, 1 + HEARTBEAT_EVERY, 1 + 2 * HEARTBEAT_EVERY]


# ---- sensor frames ------------------------------------------------------------------------------

def random_sensors(rng: random.Random) -> SensorValues:
    def i16():
        return rng.randrange(-32768, 32768)

    return SensorValues(
        acc=(i16(), i16(), rng.randrange(-32767, 32768)),  # -(-32768) does not fit a chip
        gyro=(i16(), i16(), rng.randrange(-32767, 32768)),
        mag=tuple(rng.randrange(-2048, 2048) for _ in range(3)),  # the HMC5883L's range
        temperature_cdeg=rng.randrange(-4000, 8500),  # the MPU-6000's operating range
        pressure=(rng.randrange(1024), rng.randrange(1024)),
        leak=rng.randrange(1024),
        battery=tuple(rng.randrange(1024) for _ in range(6)))


def test_sensor_frames_every_loop_carry_that_loops_inputs(board):
    rng = random.Random(3)
    given, frames = [], []
    corners = [SensorValues(acc=(32767, -32768, -32767), gyro=(-32768, 32767, 32767),
                            mag=(2047, -2048, 0), pressure=(0, 1023), leak=1023,
                            battery=(0, 1, 511, 512, 1022, 1023)),
               SensorValues()]
    for k in range(2 * LOOP_HZ):
        board.sensors = corners[k] if k < len(corners) else random_sensors(rng)
        given.append(board.sensors)
        frames += board.step(codes=(STOP,) * 5)
    assert_loops_run_on(frames, 2 * LOOP_HZ, board.name)
    imu, analog = of_type(frames, "RAW_IMU"), of_type(frames, "ROV_BOARD_ANALOG")
    assert len(analog) == len(imu) and 2 * LOOP_HZ // STATUS_EVERY <= len(
        of_type(frames, "ROV_BOARD_STATUS")) <= 2 * LOOP_HZ // STATUS_EVERY + 2
    order = [m.get_type() for m in frames if m.get_type() in ("ROV_BOARD_ANALOG", "RAW_IMU")]
    assert order == ["ROV_BOARD_ANALOG", "RAW_IMU"] * len(imu), "ANALOG, then RAW_IMU"
    for k, (v, i, a) in enumerate(zip(given, imu, analog, strict=True)):
        assert a.time_usec == i.time_usec
        seen = ((i.xacc, i.yacc, i.zacc), (i.xgyro, i.ygyro, i.zgyro), (i.xmag, i.ymag, i.zmag),
                tuple(a.pressure), a.leak, tuple(a.battery))
        want = (v.acc, v.gyro, v.mag, v.pressure, v.leak, v.battery)
        assert seen == want, f"{board.name} loop {k + 1}: got {seen}, injected {want}"
        # The MPU-6000 has 1/340 degC per count: 0.3 cdegC.
        assert abs(i.temperature - v.temperature_cdeg) <= 1, (k, i.temperature, v)
        # the ANALOG's check covers both messages of the frame (docs/link.md), and only them
        assert board_frame_ok(a, i), f"{board.name} loop {k + 1}: the frame's check is wrong"
        assert not board_frame_ok(a, imu[k - 1]), f"{board.name}: a check that covers nothing"
    statuses = of_type(frames, "ROV_BOARD_STATUS")
    assert all(board_status_ok(m) for m in statuses), f"{board.name}: a status's check is wrong"


# ---- outputs ------------------------------------------------------------------------------------

def test_motor_codes_give_their_duty_cycle(board):
    for codes in ([0, STOP, 255, 1, 254], [255, 0, STOP, 128, 126], [STOP] * 5):
        frames = board.step(STATUS_EVERY, codes=codes, relays=0b111)
        assert list(last_status(frames).code) == codes
        assert_outputs(board, codes, 0b111, 0)
        duty = board.duty()
        for motor, (code, d) in enumerate(zip(codes, duty, strict=True)):
            assert abs(d - code / 255) < 0.5 / 255, (
                f"{board.name}: motor {motor} code {code} wants duty {code / 255:.5f}, "
                f"got {d:.5f}")


def test_every_relay_and_lamp_combination(board):
    for relays in range(8):
        for lamps in range(4):
            board.step(codes=(150,) * 5, relays=relays, lamps=lamps)
            assert_outputs(board, [150] * 5, relays, lamps)
    status = step_to_status(board, codes=(150,) * 5, relays=0b010, lamps=0b01)
    assert (status.relays, status.lamps) == (0b010, 0b01)
    assert status.cmd_received == status.loop_count, "every loop had a command"


# ---- watchdog ---------------------------------------------------------------------------------

def test_watchdog_trips_after_20_quiet_loops_and_recovers(board):
    board.step(50, codes=(200, 60, 200, 60, 200), relays=0b111, lamps=0b11)
    assert_outputs(board, [200, 60, 200, 60, 200], 0b111, 0b11)
    for quiet in range(1, WATCHDOG_LOOPS):
        frames = board.step()
        assert_outputs(board, [200, 60, 200, 60, 200], 0b111, 0b11,
                       f" after {quiet} quiet loops (the watchdog tripped early)")
    frames = board.step()
    assert_outputs(board, [STOP] * 5, 0, 0, f" after {WATCHDOG_LOOPS} quiet loops")
    status = last_status(frames)  # a watchdog change is reported in that loop
    assert status.watchdog_tripped == 1 and list(status.code) == [STOP] * 5
    assert (status.relays, status.lamps) == (0, 0)
    frames = board.step(codes=(150,) * 5, relays=0b001, lamps=0b10)
    assert_outputs(board, [150] * 5, 0b001, 0b10, " after the first command")
    status = last_status(frames)
    assert status.watchdog_tripped == 0 and list(status.code) == [150] * 5


def test_any_valid_message_feeds_the_watchdog_but_only_a_command_rearms_it(board):
    board.step(5, codes=(180,) * 5)
    hb = board.pilot.mav.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_GENERIC,
                                          0, 0, mavlink.MAV_STATE_ACTIVE)
    for _ in range(3 * WATCHDOG_LOOPS):
        board.pilot.send(hb)
        board.step()
    assert_outputs(board, [180] * 5, 0b111, 0, " while the PC sent heartbeats only")
    frames = board.step(WATCHDOG_LOOPS)
    assert last_status(frames).watchdog_tripped == 1
    for _ in range(5):
        board.pilot.send(hb)
        frames = board.step()
    assert_outputs(board, [STOP] * 5, 0, 0, " after heartbeats on a tripped watchdog")


# ---- bad input ----------------------------------------------------------------------------------

def command_frame(board, seq, codes, relays, lamps) -> bytearray:
    mav = board.pilot.mav
    frame = bytearray(motor_command(mav, seq, codes, relays, lamps).pack(mav))
    mav.seq = (mav.seq + 1) & 0xFF
    return frame


def test_out_of_range_relay_or_lamp_bits_are_refused_and_counted(board):
    good = dict(codes=(140,) * 5, relays=0b011, lamps=0b01)
    board.step(5, **good)
    before = step_to_status(board, **good)
    bad = [(0b1000, 0), (0xFF, 0), (0, 0b100), (0b011, 0x80)]
    for relays, lamps in bad:
        board.command(codes=(255,) * 5, relays=relays, lamps=lamps)
        board.step()
    assert_outputs(board, [140] * 5, 0b011, 0b01, " after commands with undefined bits")
    after = step_to_status(board, **good)
    assert after.cmd_dropped - before.cmd_dropped == len(bad)
    loops = after.loop_count - before.loop_count
    assert after.cmd_received - before.cmd_received == loops - len(bad)


def test_a_command_whose_check_does_not_match_is_refused_and_feeds_no_watchdog(board):
    """A command whose CRC-16 passed (here: built so) but whose CRC-32 ``check`` does not match
    its fields is damage: it moves nothing, is counted, and is no sign of life, so the
    watchdog trips as if nothing had come."""
    board.step(5, codes=(140,) * 5, relays=0b011, lamps=0b01)
    before = step_to_status(board, codes=(140,) * 5, relays=0b011, lamps=0b01)
    mav = board.pilot.mav
    statuses = []
    for k in range(WATCHDOG_LOOPS):
        msg = motor_command(mav, 1000 + k, (250,) * 5, 0b111, 0b11)
        msg.check ^= 1 << k  # one bit off: the frame's own CRC is made over it
        board.pilot.send(msg)
        frames = board.step()
        statuses += of_type(frames, "ROV_BOARD_STATUS")
        if k < WATCHDOG_LOOPS - 1:
            assert_outputs(board, [140] * 5, 0b011, 0b01, f" after {k + 1} wrong checks")
    assert_outputs(board, [STOP] * 5, 0, 0, " after 20 loops of commands with wrong checks")
    assert statuses[-1].watchdog_tripped == 1
    assert statuses[-1].cmd_dropped - before.cmd_dropped == WATCHDOG_LOOPS
    assert statuses[-1].cmd_received == before.cmd_received


def test_a_payload_longer_than_its_message_is_refused_even_with_a_good_crc(board):
    """What a changed length byte makes of a frame once the CRC-16 passes by chance: the
    command's bytes and more.  Both boards refuse it, as MAVLink's C parser does with
    MAVLINK_CHECK_MESSAGE_LENGTH (pymavlink would take the first bytes and drop the rest)."""
    import struct

    board.step(5, codes=(140,) * 5)
    before = step_to_status(board, codes=(140,) * 5)
    mav = board.pilot.mav
    for k in range(5):
        frame = bytearray(motor_command(mav, 2000 + k, (250,) * 5, 0b111, 0b11).pack(mav))
        mav.seq = (mav.seq + 1) & 0xFF
        longer = frame[:-2] + bytes([0x55, k + 1])  # two bytes more than ROV_MOTOR_COMMAND has
        longer[1] += 2
        crc = mavlink.x25crc(longer[1:])
        crc.accumulate(bytes((mavlink.MAVLink_rov_motor_command_message.crc_extra,)))
        board.write(bytes(longer + struct.pack("<H", crc.crc)))
        board.command(codes=(140,) * 5)
        board.step()
        assert_outputs(board, [140] * 5, 0b111, 0, f" after {k + 1} over-long commands")
    after = step_to_status(board, codes=(140,) * 5)
    # each is counted; the parser then looks again from the byte after its start, and a 0xFD
    # inside it (the check is random bytes) can start a second refusal
    assert 5 <= after.cmd_dropped - before.cmd_dropped <= 10


def test_bad_crc_and_wrong_length_frames_change_nothing_and_are_counted(board):
    rng = random.Random(5)
    board.step(5, codes=(130,) * 5)
    before = step_to_status(board, codes=(130,) * 5)
    sent = 0
    for k in range(40):
        frame = command_frame(board, 9, (250,) * 5, 0b111, 0b11)
        if k % 2:  # a corrupt byte in the payload or the CRC: the length is still right
            frame[rng.randrange(10, len(frame))] ^= 1 << rng.randrange(8)
        else:  # the length byte says one to three bytes more or fewer than were sent
            frame[1] += rng.choice((-3, -2, -1, 1, 2, 3))
        # Filler that starts no frame, so a frame that claims more bytes ends inside it.
        board.write(bytes(frame) + b"\x55" * 8)
        sent += 1
        board.command(codes=(130,) * 5)
        board.step()
    assert_outputs(board, [130] * 5, 0b111, 0, " after corrupt frames")
    after = step_to_status(board, codes=(130,) * 5)
    assert after.cmd_dropped - before.cmd_dropped >= sent, (after.cmd_dropped, sent)
    loops = after.loop_count - before.loop_count
    assert after.cmd_received - before.cmd_received == loops, "a good command was lost"


def malformed_frame(board, rng: random.Random) -> tuple[int, bytearray]:
    """One of five kinds of bad input (kind, bytes)."""
    kind = rng.randrange(5)
    f = command_frame(board, rng.randrange(65536), [rng.randrange(256) for _ in range(5)],
                      rng.randrange(8), rng.randrange(4))
    if kind == 0:  # a bit flipped anywhere after the start byte
        f[rng.randrange(1, len(f))] ^= 1 << rng.randrange(8)
    elif kind == 1:  # a length byte that does not match
        f[1] = rng.choice([n for n in range(256) if n != f[1]])
    elif kind == 2:  # cut short
        f = f[:rng.randrange(1, len(f))]
    elif kind == 3:  # undefined relay or lamp bits in an otherwise perfect frame
        f = command_frame(board, 7, (255,) * 5, rng.randrange(8, 256), rng.randrange(4))
    else:  # noise
        f = bytearray(rng.randbytes(rng.randrange(1, 40)))
    return kind, f


def test_ten_thousand_malformed_frames_no_reset_no_motor_change(board):
    """Bad frames between the autopilot's commands, as fast as the board parses (the firmware
    parses at most 128 bytes a loop; more is the flood test's business)."""
    rng = random.Random(11)
    good = dict(codes=(141, 99, 200, 127, 57), relays=0b101, lamps=0b01)
    board.step(3, **good)
    first = step_to_status(board, **good)
    frames, kinds, loops = [], [0] * 5, 0
    while sum(kinds) < 10_000:
        chunk = bytearray()
        while True:
            kind, f = malformed_frame(board, rng)
            if len(chunk) + len(f) > 100:
                break
            chunk += f
            kinds[kind] += 1
        board.write(bytes(chunk))
        frames += board.step(**good)
        loops += 1
        assert_outputs(board, good["codes"], good["relays"], good["lamps"],
                       f" in loop {loops} of malformed input")
    frames += board.step(3, **good)
    last = step_to_status(board, **good)
    assert_outputs(board, good["codes"], good["relays"], good["lamps"], " afterwards")
    counts = [s.loop_count for s in of_type(frames, "ROV_BOARD_STATUS")] + [last.loop_count]
    assert counts == sorted(counts) and counts[0] > first.loop_count, "the board restarted"
    assert not any(s.watchdog_tripped for s in of_type(frames, "ROV_BOARD_STATUS"))
    dropped = last.cmd_dropped - first.cmd_dropped
    assert dropped >= (kinds[0] + kinds[1] + kinds[3]) // 2, (
        f"{board.name}: {dropped} frames counted as dropped out of {sum(kinds)} malformed "
        f"(kinds {kinds})")


def test_a_flood_of_bytes_never_stops_the_loop(board):
    """Ten times what the UART can carry, for a second: one frame per loop, on time."""
    rng = random.Random(2)
    start = step_to_status(board, codes=(160,) * 5)
    frames = []
    for _ in range(LOOP_HZ):
        board.write(rng.randbytes(5000))  # the UART carries 500 bytes per loop at 500 kbaud
        frames += board.step()
    frames += board.step()  # a loop's last frames may still be on the line when it ends
    t0 = start.time_usec
    window = [m for m in frames if getattr(m, "time_usec", 0) <= t0 + LOOP_HZ * LOOP_US]
    assert_loops_run_on(window, LOOP_HZ, board.name)
    statuses = of_type(window, "ROV_BOARD_STATUS")  # 10 Hz, and once as the watchdog trips
    assert len(statuses) == LOOP_HZ // STATUS_EVERY + 1
    last = statuses[-1]
    assert (last.time_usec - t0) == (last.loop_count - start.loop_count) * LOOP_US
    # After the flood the link works again within a few loops.
    frames = board.step(30, codes=(110,) * 5, relays=0b100)
    assert_outputs(board, [110] * 5, 0b100, 0, " after the flood")


# ---- sequence numbers ----------------------------------------------------------------------------

def test_frame_sequence_numbers_count_up_and_last_seq_follows_the_commands(board):
    frames = board.step(150, codes=(STOP,) * 5)
    seqs = [m.get_seq() for m in frames]
    assert len(seqs) > 300  # wraps at least once
    gaps = [(a, b) for a, b in zip(seqs, seqs[1:], strict=False) if b != (a + 1) % 256]
    assert not gaps, f"{board.name}: header sequence jumps {gaps[:5]}"
    assert last_status(frames).last_seq == board.seq
    for seq in (65534, 65535, 0, 1):
        board.command(codes=(STOP,) * 5, seq=seq)
        frames = board.step(STATUS_EVERY)
        assert last_status(frames).last_seq == seq


# ---- what the real-time SITL adds on the board link ---------------------------------------------

def test_no_board_text_of_its_own_but_the_realtime_sitls_lag_report_gets_through(board):
    """Neither board sends a STATUSTEXT of its own; when the real-time runner falls behind
    (stalled 0.3 s on a clock of the test's own), its report reaches the autopilot's end of
    the link beside either board's frames, between the frames of loops 20 and 21 (with the
    firmware through the SITL's own way onto the link, as its SONAR frames)."""
    import time

    from rovlink.protocol import sim_lag_text
    from sitl.runner import RealtimeRunner

    wall = {"t": 0.0}
    first = board.sim.steps

    def sleep(seconds: float) -> None:
        wall["t"] += seconds + (0.3 if board.sim.steps == first + 20 else 0.0)

    RealtimeRunner(board.sim, clock=lambda: wall["t"], sleep=sleep).run(0.4)
    frames, deadline = [], time.monotonic() + 5.0
    while len(of_type(frames, "RAW_IMU")) < 40 and time.monotonic() < deadline:
        frames += board.pilot.recv(timeout_s=0.05)
    texts = [(i, m) for i, m in enumerate(frames) if m.get_type() == "STATUSTEXT"]
    assert [(m.severity, m.text) for _, m in texts] == [
        (mavlink.MAV_SEVERITY_WARNING, sim_lag_text(0.3, 1))], f"{board.name}: {texts}"
    loops_before = len(of_type(frames[:texts[0][0]], "RAW_IMU"))
    assert loops_before == 20, f"{board.name}: the report came after loop {loops_before}"
