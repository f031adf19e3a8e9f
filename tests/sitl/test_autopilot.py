"""The whole vehicle in lockstep, told as short stories (ArduPilot autotest style).

Every wait is in simulated time with a tolerance and a timeout; a failure says what was
expected and what was seen.  Every story starts from a vehicle of its own: a new one, or its
own fork of the vehicle the module dives once (``dived``), so no story sees what another did.
"""

import math
import random
import re
import struct
import types

import pytest
from rovtest.autotest import AutoTest, reachable

from rovlink.protocol import mavlink

LQ, DEC = 1, 0  # CTL_TYPE: the controller flying ALT_HOLD
MANUAL, SURFACE = mavlink.ROV_MODE_MANUAL, mavlink.ROV_MODE_SURFACE
ALT_HOLD = mavlink.ROV_MODE_ALT_HOLD
ACCEPTED, DENIED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED


@pytest.fixture(scope="module")
def dived_once():
    """A vehicle armed in LQ and at 2 m, dived once per module; never stepped afterwards:
    tests get a fork of it (``dived``)."""
    t = AutoTest(seed=1)
    t.run(2.0)
    t.arm()
    assert t.hold_with(LQ) == ACCEPTED
    t.dive_to(2.0)
    t.clear()
    t.statustexts.clear()
    return t


@pytest.fixture
def dived(dived_once):
    """A vehicle armed in LQ and at 2 m, this test's own: a fork of ``dived_once`` (which
    must be as it was after the test)."""
    def state():
        return dived_once.t, dived_once.sim.truth(), dived_once.ap.refi.mode, dived_once.ap.est

    before = state()
    yield dived_once.fork()
    assert state() == before, "the test changed the vehicle dived once for every test"


# ---- the forks the stories start from ---------------------------------------------------------


def _gcs_bytes(t: AutoTest) -> list[bytes]:
    return [bytes(m.get_msgbuf()) for m in t.received]


def test_a_fork_continues_exactly_as_the_original():
    """Stepped the same way (a dive, sticks, a leak), a fork and its original stay equal bit
    for bit: the same truth every frame, the same motor codes, the same bytes at the GCS.

    The original is a vehicle of this test, never a fork itself: a fork of a fork would
    repeat whatever a fork gets wrong."""
    a = AutoTest(seed=3)
    a.run(1.0)
    a.arm()
    assert a.hold_with(LQ) == ACCEPTED
    a.lq_ref(2.5, yaw_deg=30)
    a.run(1.0)
    b = a.fork()
    assert b is not a and b.sim is not a.sim and b.ap is not a.ap and b.gcs is not a.gcs
    for frame in range(300):
        for t in (a, b):
            if frame % 5 == 0:
                t.manual(y=300, z=400, r=-200)  # sticks in LQ move the references
            if frame == 200:
                t.sim.faults.inject("leak")
            t.step()
        assert b.sim.truth() == a.sim.truth(), f"the fork diverged at frame {frame}"
        assert b.ap.out.codes == a.ap.out.codes and b.sim.board.out == a.sim.board.out
    assert a.truth_depth() > 0.5 and a.ap.refi.mode == SURFACE  # the story did happen
    assert _gcs_bytes(b) == _gcs_bytes(a) and b.statustexts == a.statustexts
    assert b.ap.params.values == a.ap.params.values


def test_a_fork_shares_nothing_with_the_original(dived):
    """No mutable object is held by both a fork and its original; what one is told (a
    reference, a parameter, a leak) changes only that one, and each reports its own."""
    twin = dived.fork()
    held = {id(o) for o in reachable(dived)}
    shared = [o for o in reachable(twin) if id(o) in held and not _immutable(o)]
    assert not shared, f"shared with the original: {[type(o).__name__ for o in shared][:10]}"
    twin.lq_ref(3.0, yaw_deg=45)
    twin.gcs.send(twin.gcs.mav.param_set_encode(1, 1, b"DEC_DEPTH_KP", 1.25,
                                                mavlink.MAV_PARAM_TYPE_REAL32))
    twin.sim.faults.inject("leak")
    twin.run(0.5)
    dived.run(0.5)
    assert twin.ap.refi.mode == SURFACE and dived.ap.refi.mode == ALT_HOLD
    assert twin.ap.params["DEC_DEPTH_KP"] == 1.25 != dived.ap.params["DEC_DEPTH_KP"]
    assert twin.last("ROV_LQ_REF").psi == pytest.approx(math.radians(45))
    assert dived.last("ROV_LQ_REF").d == pytest.approx(dived.ap.refi.refs.depth)
    assert dived.last("ROV_LQ_REF").d != pytest.approx(3.0)


def _immutable(obj) -> bool:
    """What a fork may share: values that cannot change (a function, if it has no closure)."""
    if isinstance(obj, types.FunctionType):
        return obj.__closure__ is None
    return isinstance(obj, tuple | frozenset | range | struct.Struct | re.Pattern)


def test_command_returns_the_ack_of_its_own_command():
    """AutoTest.command answers with the COMMAND_ACK of the command it sent, even when the ACK
    of an earlier request still in flight arrives first, in the same frame: a command the
    node does not support, or a refused SET_MODE (acknowledged as MAV_CMD_DO_SET_MODE)."""
    t = AutoTest(seed=10)
    t.run(0.2)
    relay = mavlink.MAV_CMD_DO_SET_RELAY

    def acks(start):
        return [(m.command, m.result) for m in t.received[start:]
                if m.get_type() == "COMMAND_ACK"]

    start = len(t.received)
    t.send_command(31337)
    assert t.command(relay, 3, 1) == ACCEPTED
    assert acks(start) == [(31337, UNSUPPORTED), (relay, ACCEPTED)]
    start = len(t.received)
    t.gcs.send(t.gcs.mav.set_mode_encode(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 7))
    assert t.command(relay, 3, 0) == ACCEPTED
    assert acks(start) == [(mavlink.MAV_CMD_DO_SET_MODE, DENIED), (relay, ACCEPTED)]


# ---- the stories ------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", [LQ, DEC])
def test_arm_and_dive_then_hold_depth(mode):
    t = AutoTest(seed=2)
    t.run(2.0)
    t.arm()
    assert t.hold_with(mode) == ACCEPTED
    t.dive_to(2.0, timeout_s=30)
    t.wait_depth(2.0, tol=0.05, hold_s=10, timeout_s=30)


def test_heading_change(dived):
    t = dived
    t.lq_ref(2.0, yaw_deg=90)
    t.wait(lambda: abs(t.truth_euler_deg()[2] - 90) < 2, 20, "heading 90 deg",
           seen=lambda: f"{t.truth_euler_deg()[2]:.1f} deg")
    t.lq_ref(2.0, yaw_deg=0)
    t.wait(lambda: abs(t.truth_euler_deg()[2]) < 2, 20, "heading 0 deg")


def test_mode_changes_do_not_jump_in_depth(dived):
    t = dived
    t.wait_depth(2.0, tol=0.05, hold_s=2, timeout_s=20)
    for mode in (DEC, LQ, DEC, LQ):
        assert t.hold_with(mode) == ACCEPTED
        depths = []
        for _ in range(500):
            t.step()
            depths.append(t.truth_depth())
        assert max(abs(d - 2.0) for d in depths) <= 0.2, f"depth jumped in mode {mode}"


def test_stabilize_holds_the_attitude_while_the_pilot_drives_the_depth(dived):
    """ArduSub's STABILIZE: pitch and heading held by the PID controller, even with CTL_TYPE=1
    (LQ has no attitude-only form); heave is the pilot's alone, so the stick takes the vehicle
    down and no depth loop brings it back."""
    t = dived
    yaw0 = t.truth_euler_deg()[2]
    assert t.set_mode(mavlink.ROV_MODE_STABILIZE) == ACCEPTED and t.ap.params["CTL_TYPE"] == LQ
    t.wait(lambda: (s := t.last("ROV_STATUS")) is not None and s.mode == 0
           and s.controller == mavlink.ROV_CONTROLLER_PID, 1.0, "ROV_STATUS: STABILIZE, PID")
    assert any(text == "mode STABILIZE PID: by GCS" for _, text in t.statustexts)
    worst_pitch = worst_yaw = 0.0
    for _ in range(400):  # 4 s of full down (z 0: ArduSub's full down) at 25 Hz
        if t.ap.counters.frames % 4 == 0:
            t.manual(z=0)
        t.step()
        _, pitch, yaw = t.truth_euler_deg()
        worst_pitch = max(worst_pitch, abs(pitch))
        worst_yaw = max(worst_yaw, abs(yaw - yaw0))
    deep = t.truth_depth()
    assert deep > 2.5, f"the pilot's heave moved the vehicle only to {deep:.2f} m"
    assert worst_pitch < 3.0 and worst_yaw < 3.0, (worst_pitch, worst_yaw)
    for _ in range(100):  # sticks neutral: nothing holds the depth it reached, nor pulls back
        t.manual()
        t.step()
    assert t.ap.dec.depth_loop_on is False and t.truth_depth() > deep - 0.05


def test_gcs_heartbeats_stop_and_the_vehicle_surfaces_level():
    t = AutoTest(seed=4)
    t.run(2.0)
    t.arm()
    t.hold_with(LQ)
    t.dive_to(2.5)
    t.stop_heartbeats()
    t.wait(lambda: t.ap.refi.mode == SURFACE, 4.0, "SURFACE within the 2 s GCS timeout")
    worst_pitch = 0.0
    while t.truth_depth() >= 0.2:
        t.step()
        worst_pitch = max(worst_pitch, abs(t.truth_euler_deg()[1]))
        assert t.t < 120, f"still at {t.truth_depth():.2f} m after 2 minutes"
    assert worst_pitch <= 5.0, f"pitched {worst_pitch:.1f} deg while rising"
    hb = t.last("HEARTBEAT")
    assert hb.system_status == mavlink.MAV_STATE_CRITICAL and hb.custom_mode == SURFACE
    t.heartbeats = True  # the GCS comes back: the vehicle stays in SURFACE until told
    t.run(3.0)
    assert t.ap.refi.mode == SURFACE
    assert t.hold_with(LQ) == ACCEPTED


def test_pilot_input_lost_gives_neutral_sticks():
    t = AutoTest(seed=5)
    t.run(2.0)
    t.arm()
    for _ in range(50):
        t.manual(x=800)  # full-ish ahead in MANUAL
        t.step()
    assert t.ap.out.codes[0] > 150
    t.wait(lambda: t.ap.out.codes[0] == 127, 1.5, "neutral surge after the pilot went quiet")
    assert t.ap.failsafes.active & mavlink.ROV_FS_PILOT_LOST


def test_manual_control_out_of_range_is_refused_counted_and_moves_no_motor():
    """Axes beyond ArduSub's ranges: the message is dropped whole and counted, one STATUSTEXT a
    second says why, and the motors stay stopped (then the pilot-lost failsafe holds)."""
    t = AutoTest(seed=5)
    t.run(2.0)
    t.arm()
    t.statustexts.clear()
    refused = t.ap.counters.commands_refused
    for _ in range(100):  # 1 s of a broken pad: full ahead, heave out of its 0..1000 range
        t.manual(x=1000, z=1500)
        t.step()
        assert t.ap.out.codes == [127] * 5
    assert t.ap.counters.commands_refused - refused == 100
    texts = [s for _, s in t.statustexts if s.startswith("MANUAL_CONTROL refused")]
    assert texts and len(texts) <= 2 and "z=1500" in texts[0], t.statustexts
    t.manual(x=800)  # a good one is taken at once
    t.step()
    t.step()
    assert t.ap.out.codes[0] > 127


def test_leak_alarm_within_half_a_second_then_surfacing(dived):
    t = dived
    t.statustexts.clear()
    start = t.t
    t.sim.faults.inject("leak")
    t.wait(lambda: any("LEAK" in text for _, text in t.statustexts), 0.5, "a LEAK STATUSTEXT")
    assert t.t - start <= 0.5
    t.wait(lambda: t.ap.refi.mode == SURFACE, 0.5, "SURFACE after the leak")
    t.wait(lambda: t.truth_depth() < 0.3, 60, "at the surface", seen=lambda: t.truth_depth())


def test_killed_autopilot_the_board_watchdog_stops_the_motors():
    t = AutoTest(seed=6)
    t.run(2.0)
    t.arm()
    t.hold_with(LQ)
    t.lq_ref(3.0)
    t.run(1.0)
    assert t.sim.board.out.codes != [127] * 5
    t.autopilot_alive = False
    t.step()  # the board's next loop still applies the last answer the autopilot sent
    quiet = 0
    while quiet < 30 and not (t.sim.board.out.codes == [127] * 5 and t.sim.board.out.relays == 0):
        t.step()
        quiet += 1
    assert quiet <= 20, f"motors still running {quiet} board loops without a command"
    # Back to life: the board's report of the trip reaches the GCS as an alarm, and the next
    # commands bring the board back (ROV_STATUS says which outputs it reports on).
    t.autopilot_alive = True
    t.wait(lambda: any("watchdog tripped" in text for _, text in t.statustexts), 1.0,
           "a 'watchdog tripped' alarm", seen=lambda: t.statustexts[-3:])
    t.wait(lambda: (s := t.last("ROV_STATUS")) is not None and s.board_state == 1
           and s.relays == 0b111, 2.0, "ROV_STATUS with the board running, relays on",
           seen=lambda: t.last("ROV_STATUS"))


def test_parameters_round_trip_and_bad_values_are_refused(dived):
    t = dived
    t.clear()
    t.gcs.send(t.gcs.mav.param_set_encode(1, 1, b"DEC_DEPTH_KP", 1.25,
                                          mavlink.MAV_PARAM_TYPE_REAL32))
    t.wait(lambda: t.last("PARAM_VALUE") is not None, 1.0, "PARAM_VALUE")
    assert t.last("PARAM_VALUE").param_value == 1.25 and t.ap.params["DEC_DEPTH_KP"] == 1.25
    t.clear()
    t.gcs.send(t.gcs.mav.param_set_encode(1, 1, b"DEC_DEPTH_KP", -7.0,
                                          mavlink.MAV_PARAM_TYPE_REAL32))
    t.wait(lambda: t.last("PARAM_VALUE") is not None, 1.0, "PARAM_VALUE after a refusal")
    assert t.ap.params["DEC_DEPTH_KP"] == 1.25
    assert "out of range" in t.last("STATUSTEXT").text
    t.clear()
    t.gcs.send(t.gcs.mav.param_request_list_encode(1, 1))
    t.run(0.05)
    assert len([m for m in t.received if m.get_type() == "PARAM_VALUE"]) == len(t.ap.params)


def test_commands_are_acknowledged_with_reasons(dived):
    t = dived
    assert t.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 7) == DENIED  # ArduSub's CIRCLE: not ours
    assert t.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 3) == DENIED
    assert t.command(31337) == mavlink.MAV_RESULT_UNSUPPORTED
    assert t.command(mavlink.MAV_CMD_DO_SET_RELAY, 3, 1) == ACCEPTED  # lamp 1 on
    t.run(0.05)
    assert t.sim.board.out.lamps == 0b01
    assert t.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                     mavlink.MAVLINK_MSG_ID_ATTITUDE, 200_000) == ACCEPTED
    t.clear()
    t.run(2.0)
    n = len([m for m in t.received if m.get_type() == "ATTITUDE"])
    assert 9 <= n <= 11, f"{n} ATTITUDE in 2 s at 5 Hz"


def test_autopilot_version_answers_both_requests_as_ardupilot_does(dived):
    """REQUEST_MESSAGE(AUTOPILOT_VERSION) and MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES (what
    MAVProxy and QGroundControl send) are both answered; an id we don't send is refused."""
    from rovlink.protocol import dialect_fingerprint

    t = dived
    for command, p1 in ((mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
                        (mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)):
        t.clear()
        assert t.command(command, p1) == ACCEPTED
        t.wait(lambda: t.last("AUTOPILOT_VERSION") is not None, 1.0, "AUTOPILOT_VERSION")
        v = t.last("AUTOPILOT_VERSION")
        assert v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        assert v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        assert not v.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT  # no missions
        assert bytes(v.flight_custom_version) == bytes.fromhex(dialect_fingerprint()[:16])
        assert v.uid == 1
    assert t.command(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0) == DENIED
    assert t.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 12345) == mavlink.MAV_RESULT_UNSUPPORTED


def test_a_polled_unsupported_command_is_acked_every_time_but_said_once_in_ten_seconds(dived):
    """A station that polls a command this vehicle does not support (MAV_CMD_DO_SET_HOME: home
    is the map's origin) gets its UNSUPPORTED ACK every time, counted, but the status log is
    not flooded with the reason."""
    t = dived
    t.statustexts.clear()
    refused = t.ap.counters.commands_refused
    for _ in range(5):
        assert t.command(mavlink.MAV_CMD_DO_SET_HOME) == mavlink.MAV_RESULT_UNSUPPORTED
        t.run(1.0)
    assert t.ap.counters.commands_refused - refused == 5
    said = [s for _, s in t.statustexts if "is not supported" in s]
    assert len(said) == 1, t.statustexts
    t.run(6.0)  # ten seconds after the first: said again
    assert t.command(mavlink.MAV_CMD_DO_SET_HOME) == mavlink.MAV_RESULT_UNSUPPORTED
    t.run(0.05)
    assert len([s for _, s in t.statustexts if "is not supported" in s]) == 2


def test_references_out_of_range_are_clamped_and_reported(dived):
    t = dived
    t.statustexts.clear()
    t.lq_ref(250.0, pitch_deg=80)
    t.run(0.05)
    assert t.ap.refi.refs.depth == t.ap.params["REF_DEPTH_MAX"]
    assert abs(t.ap.refi.refs.pitch - math.radians(45)) < 1e-6
    assert any("clamped" in text for _, text in t.statustexts)


def test_signing_refuses_unsigned_and_wrongly_signed_commands():
    from rovlink.signing import enable_signing

    t = AutoTest(seed=7)
    enable_signing(t.ap.gcs, bytes(range(32)))
    t.run(1.0)
    t.send_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # unsigned
    t.run(0.1)
    assert not t.ap.armed and t.ap.gcs.parser.bad["signature"] >= 1
    enable_signing(t.gcs, bytes(32))  # the wrong key
    t.send_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    t.run(0.1)
    assert not t.ap.armed
    enable_signing(t.gcs, bytes(range(32)))  # the right key
    # Retried until acknowledged, as a GCS does: after refused frames the parser, like
    # pymavlink's, may take a start byte inside them for a long frame and wait for its bytes,
    # so the first good frame can sit behind it until more arrive.
    for _ in range(10):
        t.send_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        t.run(0.2)
        if t.ap.armed:
            break
    assert t.ap.armed


def test_fuzzed_gcs_frames_never_move_a_motor():
    t = AutoTest(seed=8)
    t.run(2.0)
    rng = random.Random(3)
    mav = t.gcs.mav
    frames = 0
    while frames < 100_000:
        burst = bytearray()
        for _ in range(1000):
            msg_id = rng.choice(list(mavlink.mavlink_map))
            payload = rng.randbytes(rng.randrange(256))
            header = bytes([0xFD, len(payload), 0, 0, rng.randrange(256), 255, 190,
                            msg_id & 0xFF, (msg_id >> 8) & 0xFF, msg_id >> 16])
            crc = rng.randrange(65536).to_bytes(2, "little")
            burst += header + payload + crc
            frames += 1
        # and some well-formed but hostile commands, none of them a valid arm request
        burst += mav.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 7.0,
                                         0, 0, 0, 0, 0, 0).pack(mav)
        burst += mav.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, math.nan,
                                         0, 0, 0, 0, 0, 0).pack(mav)
        t.gcs.transport.write(bytes(burst))
        t.step()
        assert t.sim.board.out.codes == [127] * 5 and not t.ap.armed
    assert t.ap.counters.frames > 90  # and the node kept stepping the whole time


def test_level_calibration_by_command_then_arming():
    """QGC's "level horizon" (MAV_CMD_PREFLIGHT_CALIBRATION, param5 = 2): accepted while
    disarmed, it learns the accelerometer's y bias in 2 s; arming waits for it; and it is
    refused while armed."""
    t = AutoTest(seed=9)
    t.sim.sensors.acc_bias[1] = 0.12  # m/s², would read as a 0.7° roll
    t.run(1.0)
    cal = mavlink.MAV_CMD_PREFLIGHT_CALIBRATION
    assert t.command(cal, 0, 0, 0, 0, 2) == mavlink.MAV_RESULT_ACCEPTED
    assert t.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == \
        mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    t.wait(lambda: any(s.startswith("calibrated") for _, s in t.statustexts), 3.0,
           "a 'calibrated' STATUSTEXT")
    assert t.ap.params["EKF_ACC_BY"] == pytest.approx(0.12, abs=0.02)
    t.arm()
    assert t.command(cal, 0, 0, 0, 0, 2) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert t.command(cal, 1, 0, 0, 0, 0) == mavlink.MAV_RESULT_UNSUPPORTED  # gyro: not offered


def test_parameter_changes_and_calibrations_are_kept_in_the_param_file(tmp_path):
    """As ArduPilot keeps parameters in EEPROM: a PARAM_SET and a level calibration reach the
    --params file (only what differs from the defaults), and a new start loads them."""
    from rovcore.params import ParamRegistry

    path = tmp_path / "vehicle.param"
    t = AutoTest(seed=4)
    t.ap.param_file = path
    t.sim.sensors.acc_bias[1] = 0.1
    t.run(1.0)
    t.gcs.send(t.gcs.mav.param_set_encode(1, 1, b"DEC_DEPTH_KP", 1.5,
                                          mavlink.MAV_PARAM_TYPE_REAL32))
    assert t.command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2) == \
        mavlink.MAV_RESULT_ACCEPTED
    t.wait(lambda: path.exists() and "EKF_ACC_BY" in path.read_text(), 5.0,
           "the calibration in the param file", seen=lambda: path.exists() and path.read_text())
    again = ParamRegistry()
    assert again.load(path) == []
    assert again["DEC_DEPTH_KP"] == 1.5
    assert again["EKF_ACC_BY"] == pytest.approx(t.ap.params["EKF_ACC_BY"], rel=1e-6)
    lines = path.read_text().splitlines()
    assert lines[0] == "# rov-params-format 2"  # what tells a later version how to read it
    assert len(lines) == 3  # nothing else differs from the defaults


def test_mavlink_ftp_is_refused_at_once_so_clients_fall_back_to_the_param_protocol(dived):
    """MAVProxy opens @PARAM/param.pck over MAVLink FTP before PARAM_REQUEST_LIST: the answer
    is a NAK (FileNotFound) with the next sequence number, not a timeout."""
    import struct

    t = dived
    request = struct.pack("<HBBBBBBI", 41, 7, 4, 15, 0, 0, 0, 0) + b"@PARAM/param.pck"
    start = len(t.received)
    t.gcs.send(t.gcs.mav.file_transfer_protocol_encode(0, 1, 1, request.ljust(251, b"\0")))
    t.wait(lambda: any(m.get_type() == "FILE_TRANSFER_PROTOCOL" for m in t.received[start:]),
           0.1, "an FTP answer")
    reply = next(m for m in t.received[start:] if m.get_type() == "FILE_TRANSFER_PROTOCOL")
    seq, session, opcode, size, req_opcode = struct.unpack_from("<HBBBB", bytes(reply.payload))
    assert (reply.target_system, seq, session, opcode, size, req_opcode) == (255, 42, 7, 129, 1, 4)
    assert reply.payload[12] == 10  # ERR_FileNotFound


def test_rc_channels_override_flies_as_the_same_manual_control_does():
    """MAVProxy's `rc` command and joystick module send RC_CHANNELS_OVERRIDE (ArduSub's
    channels: 1 pitch, 3 throttle, 4 yaw, 5 forward, 6 lateral; 1500 µs neutral, ±400 µs full):
    the motors get the codes the equivalent MANUAL_CONTROL gives; a wild channel is refused."""
    def codes_after(send) -> list[int]:
        t = AutoTest(seed=12)
        t.run(2.0)
        t.arm()
        for _ in range(30):
            send(t)
            t.step()
        return t, list(t.ap.out.codes)

    def rc(t, ch1=1500, ch3=1500, ch4=1500, ch5=1500, ch6=1500):
        t.gcs.send(t.gcs.mav.rc_channels_override_encode(1, 1, ch1, 0, ch3, ch4, ch5, ch6,
                                                         65535, 0))

    _, by_rc = codes_after(lambda t: rc(t, ch3=1700, ch4=1400, ch5=1900, ch6=1300))
    _, by_mc = codes_after(lambda t: t.manual(x=1000, y=-500, z=750, r=-250))
    assert by_rc == by_mc and by_rc[0] > 127
    t, released = codes_after(lambda t: rc(t, 0, 0, 0, 0, 0))  # every channel released
    assert released == [127] * 5 and t.ap.counters.commands_refused == 0
    t, _ = codes_after(lambda t: rc(t, ch5=3000))
    assert t.ap.counters.commands_refused > 0 and list(t.ap.out.codes) == [127] * 5
    said = [text for _, text in t.statustexts]
    assert "RC override refused: ch5=3000 us not in 800-2200" in said


def test_the_reason_for_the_mode_is_latched_in_every_rov_status(dived):
    """A station that missed every STATUSTEXT still learns why the vehicle surfaces: the
    reason stays in ROV_STATUS until the mode changes, with the board time it was entered."""
    t = dived
    t.wait(lambda: t.last("ROV_STATUS") is not None, 1.0, "a ROV_STATUS")
    assert t.last("ROV_STATUS").mode_reason == "by GCS"
    t.stop_heartbeats()
    t.wait(lambda: t.ap.refi.mode == SURFACE, 4.0, "SURFACE after the GCS timeout")
    entered_ms = t.ap.t_us // 1000
    t.clear()
    t.run(3.0)
    statuses = [m for m in t.received if m.get_type() == "ROV_STATUS"]
    assert len(statuses) >= 5
    assert {m.mode_reason for m in statuses} == {"FAILSAFE GCS lost"}
    assert {m.mode_since_ms for m in statuses} == {statuses[0].mode_since_ms}
    assert abs(statuses[0].mode_since_ms - entered_ms) <= 20
