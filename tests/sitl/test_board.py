"""The emulated board: boot state, frames, watchdog, bad input (the firmware does the same)."""

import random

from rovlink.protocol import mavlink, motor_command


def test_boot_state_and_frame_layout(harness):
    h = harness()
    h.sim.step()
    frames = h.pilot.recv()
    assert [m.get_type() for m in frames] == ["HEARTBEAT", "ROV_BOARD_STATUS", "ROV_BOARD_ANALOG",
                                              "RAW_IMU"]
    status = frames[1]
    assert list(status.code) == [127] * 5 and status.relays == 0 and status.lamps == 0
    assert status.watchdog_tripped == 1  # nothing commanded yet
    assert frames[2].time_usec == frames[3].time_usec == 10_000


def test_rates_of_the_frames(harness):
    h = harness()
    h.run(2.0)
    assert len(h.of_type("RAW_IMU")) == 200 and len(h.of_type("ROV_BOARD_ANALOG")) == 200
    assert 20 <= len(h.of_type("ROV_BOARD_STATUS")) <= 22 and len(h.of_type("HEARTBEAT")) == 2
    assert len(h.of_type("DISTANCE_SENSOR")) == 9 * 8  # nine beams at 4 Hz


def test_commands_are_applied_and_reported(harness):
    h = harness()
    h.run(0.2, codes=(0, 127, 255, 130, 100), relays=0b101, lamps=0b10)
    s = h.of_type("ROV_BOARD_STATUS")[-1]
    assert (list(s.code), s.relays, s.lamps, s.watchdog_tripped) == ([0, 127, 255, 130, 100], 5,
                                                                     2, 0)
    assert s.last_seq == h.seq and s.cmd_received == 20


def test_watchdog_trips_after_20_quiet_loops_and_recovers(harness):
    h = harness()
    h.run(0.5, codes=(200,) * 5)
    quiet = 0
    while not h.sim.board.tripped and quiet < 25:
        h.sim.step()
        quiet += 1
    assert quiet == 20
    assert h.sim.board.out.codes == [127] * 5 and h.sim.board.out.relays == 0
    h.run(0.05, codes=(150,) * 5)
    assert not h.sim.board.tripped and h.sim.board.out.codes == [150] * 5


def test_bad_frames_and_out_of_range_bits_change_nothing_and_are_counted(harness):
    h = harness()
    h.run(0.1, codes=(140,) * 5)
    before = list(h.sim.board.out.codes)
    rng = random.Random(4)
    mav = h.pilot.mav
    for _ in range(200):
        frame = bytearray(motor_command(mav, 9, [255] * 5, 7, 0).pack(mav))
        frame[rng.randrange(1, len(frame))] ^= 1 << rng.randrange(8)  # corrupt one bit
        h.pilot.transport.write(bytes(frame))
    h.pilot.send(motor_command(mav, 10, [255] * 5, 0b1000, 0))  # relay 4 does not exist
    h.sim.step()
    assert h.sim.board.out.codes == before
    assert h.sim.board.cmd_dropped >= 190  # a flipped bit in the seq or a field still parses


def test_random_junk_never_moves_a_motor(harness):
    h = harness()
    h.run(0.1, codes=(127,) * 5)
    rng = random.Random(8)
    for _ in range(50):
        h.pilot.transport.write(bytes(rng.randrange(256) for _ in range(200)))
        h.command()  # valid stop commands keep the watchdog fed
        h.sim.step()
    assert h.sim.board.out.codes == [127] * 5 and not h.sim.board.tripped
    assert h.sim.board.cmd_dropped > 0


def test_heartbeat_identifies_the_board(harness):
    h = harness()
    (hb,) = [m for m in h.run(0.02) if m.get_type() == "HEARTBEAT"]
    assert hb.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER and hb.get_srcComponent() == 158
