"""The onboard node's message handling, message by message, with no simulator.

The node runs on two in-memory links; the test plays both the board (frames built by hand,
as the firmware builds them) and the ground station, and judges the node by what it answers
on each link and by its public state.  Board time moves only with the frames the test sends,
and the wall clock is the test's own, so nothing here waits.
"""

from __future__ import annotations

import math

import pytest

from autopilot.modes import ALT_HOLD, MANUAL, MODE_LIST, SURFACE
from autopilot.node import Autopilot
from rovcore.params import ParamRegistry
from rovcore.vehicle import Vehicle
from rovcore.world import DEFAULT_WORLD, World
from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport
from rovlink.protocol import (
    COMP_AUTOPILOT,
    COMP_BOARD,
    COMP_GCS,
    FAILSAFE_NAMES,
    MOTOR_STOP_CODE,
    board_frame_check,
    board_status,
    mavlink,
    motor_command_ok,
)

VEHICLE = Vehicle.load()
L_POOL = DEFAULT_WORLD.with_name("l_pool.toml")  #: a map whose origin is not the default's
STATION, OTHER_STATION = 255, 254  #: SYSID_MYGCS's default, and a second station
ACCEPTED, DENIED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM

# A board at rest, level, 0.3 m down: MPU-6000 counts (1 g = 8192), HMC5883L counts, ADC counts
# (5 V reference: ~2.17 V on each pressure port, 23.5 V a pack, a dry leak sensor).
LEVEL_IMU = (0, 0, -8192, 0, 0, 0, 300, 30, 950)
PRESSURE_0_3_M = (444, 446)
DRY, WET = 10, 900  #: leak sensor counts: 0.05 V and 4.4 V (LEAK_V_WET is 2 V)
PACKS_OK = (800,) * 6  #: 23.5 V a pack
RAIL = 32767  #: an IMU count at the rail reads NaN: the estimator never aligns on it


class Node:
    """The node under test, the board and the station the test speaks for.

    Parameters
    ----------
    params : ParamRegistry, optional
        The node's parameters (defaults).
    """

    def __init__(self, params: ParamRegistry | None = None, pool_map: World | None = None
                 ) -> None:
        board_near, board_far = MemoryTransport.pair("board")
        gcs_near, gcs_far = MemoryTransport.pair("gcs")
        self.board = Endpoint(board_near, 1, COMP_BOARD)
        self.station = Endpoint(gcs_far, STATION, COMP_GCS)
        #: a second station on the same link (its replies reach :attr:`station`'s reader too)
        self.other = Endpoint(gcs_far, OTHER_STATION, COMP_GCS)
        self.wall_s = 0.0  #: the node's wall clock, s ("board silent" is never measured here)
        self.ap = Autopilot(Endpoint(board_far, 1, COMP_AUTOPILOT),
                            Endpoint(gcs_near, 1, COMP_AUTOPILOT), params, VEHICLE,
                            wall_clock=lambda: self.wall_s, pool_map=pool_map)
        self.t_us = 0  #: board time of the last frame sent, µs
        self.heard: list = []  #: everything the station received, in order

    # ---- the board -----------------------------------------------------------------------

    def frames(self, n: int = 1, imu=LEVEL_IMU, pressure=PRESSURE_0_3_M, leak: int = DRY,
               battery=PACKS_OK, damaged: bool = False) -> list:
        """Send ``n`` board frames (ROV_BOARD_ANALOG, then the RAW_IMU that closes it), the
        node handling each; return the motor commands the board got back.  ``damaged``: the
        ANALOG's check does not match (what the node must not step)."""
        commands = []
        for _ in range(n):
            self.t_us += 10_000
            check = board_frame_check(self.t_us, pressure, leak + damaged, battery, imu, 0, 2500)
            self.board.send(self.board.mav.rov_board_analog_encode(
                self.t_us, list(pressure), leak, list(battery), check))
            self.board.send(self.board.mav.raw_imu_encode(self.t_us, *imu, 0, 2500))
            self.ap.process_board()
            commands += [m for m in self.board.recv() if m.get_type() == "ROV_MOTOR_COMMAND"]
            self._listen()
        return commands

    def seconds(self, s: float, **frame) -> list:
        """Board frames for ``s`` board seconds (100 a second)."""
        return self.frames(round(100 * s), **frame)

    # ---- the station ---------------------------------------------------------------------

    def send(self, msg, sender: Endpoint | None = None) -> list:
        """``msg`` (from :attr:`station`'s ``mav``, or ``sender``'s) to the node, handled now;
        return what the station heard back."""
        (sender or self.station).send(msg)
        self.ap.process_gcs()
        return self._listen()

    def command(self, command: int, *params: float, sender: Endpoint | None = None,
                target: tuple[int, int] = (1, COMP_AUTOPILOT)) -> list:
        """A COMMAND_LONG; return what the station heard back."""
        mav = (sender or self.station).mav
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        return self.send(mav.command_long_encode(*target, command, 0, *p), sender)

    def beat(self, sender: Endpoint | None = None) -> list:
        """A ground station's HEARTBEAT."""
        mav = (sender or self.station).mav
        return self.send(mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                              0, 0, mavlink.MAV_STATE_ACTIVE), sender)

    def set_mode(self, mode: float) -> list:
        return self.send(self.station.mav.set_mode_encode(
            1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, int(mode)))

    def manual(self, x=0, y=0, z=500, r=0, sender: Endpoint | None = None) -> list:
        mav = (sender or self.station).mav
        return self.send(mav.manual_control_encode(1, x, y, z, r, 0), sender)

    def param_set(self, name: str, value: float) -> list:
        return self.send(self.station.mav.param_set_encode(
            1, COMP_AUTOPILOT, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))

    def _listen(self) -> list:
        new = self.station.recv()
        self.heard += new
        return new

    def ready(self) -> Node:
        """Heard from its station and a second of level frames: healthy, disarmed."""
        self.beat()
        self.seconds(1.0)
        assert self.ap.frame.healthy
        return self


def acks(msgs) -> list[tuple[int, int, int, int]]:
    """(command, result, target_system, target_component) of each COMMAND_ACK in ``msgs``."""
    return [(m.command, m.result, m.target_system, m.target_component) for m in msgs
            if m.get_type() == "COMMAND_ACK"]


def texts(msgs) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


def said(msgs) -> list[tuple[int, str]]:
    """(severity, text) of each STATUSTEXT in ``msgs``."""
    return [(m.severity, m.text) for m in msgs if m.get_type() == "STATUSTEXT"]


def last(msgs, kind: str):
    return next(m for m in reversed(msgs) if m.get_type() == kind)


@pytest.fixture
def node() -> Node:
    return Node().ready()


# ---- the board link ------------------------------------------------------------------------


def test_every_board_frame_is_answered_by_one_checked_motor_command():
    n = Node()
    commands = n.frames(5)
    assert len(commands) == 5 and all(motor_command_ok(c) for c in commands)
    assert [c.seq for c in commands] == [1, 2, 3, 4, 5]
    assert all(list(c.code) == [MOTOR_STOP_CODE] * 5 and c.relays == 0 for c in commands)
    assert n.ap.counters.frames == 5 and n.ap.t_us == n.t_us


def test_a_damaged_frame_or_an_imu_without_its_analog_is_counted_and_not_stepped(node):
    frames_before = node.ap.counters.frames
    assert node.frames(1, damaged=True) == []
    # a RAW_IMU alone: its ANALOG lost on the way (the last ANALOG was for another frame)
    node.t_us += 10_000
    node.board.send(node.board.mav.raw_imu_encode(node.t_us, *LEVEL_IMU, 0, 2500))
    node.ap.process_board()
    assert node.board.recv() == []
    assert node.ap.counters.board_bad == 2 and node.ap.counters.frames == frames_before
    assert len(node.frames(1)) == 1  # the next whole frame is stepped again


def test_bytes_that_are_no_frame_on_the_board_link_are_counted_and_dropped(node):
    frame = bytearray(node.board.mav.raw_imu_encode(1, *LEVEL_IMU, 0, 2500).pack(node.board.mav))
    frame[-1] ^= 0xFF  # its CRC broken
    node.board.transport.write(bytes(frame))
    node.ap.process_board()
    assert node.ap.counters.board_bad == 1 and node.board.recv() == []


def test_the_boards_status_is_taken_when_its_check_matches_and_counted_when_not(node):
    status = board_status(node.board.mav, node.t_us, 100, 90, 0, 90, 100, [127] * 5, 0b111,
                          0b01, 0)
    node.board.send(status)
    node.ap.process_board()
    assert node.ap.board_outputs == (0b111, 0b01, 1)  # relays, lamps, running
    status.check ^= 1
    node.board.send(status)
    node.ap.process_board()
    assert node.ap.counters.board_bad == 1 and node.ap.board_outputs == (0b111, 0b01, 1)


def test_the_node_beats_to_its_stations_once_a_board_second():
    n = Node()
    n.frames(1)
    assert len(_beats(n)) == 1  # in the first frame's board second
    n.frames(98)  # to 0.99 s
    assert len(_beats(n)) == 1
    n.frames(1)  # 1.00 s: the next second
    beats = _beats(n)
    assert len(beats) == 2 and beats[-1].type == mavlink.MAV_TYPE_SUBMARINE
    assert beats[-1].custom_mode == MANUAL and beats[-1].system_status == mavlink.MAV_STATE_STANDBY


def _beats(n: Node) -> list:
    return [m for m in n.heard if m.get_type() == "HEARTBEAT"]


# ---- heartbeats of the stations ------------------------------------------------------------


def test_every_stations_heartbeat_is_heard_but_only_sysid_mygcs_keeps_the_gcs_failsafe_off():
    n = Node()
    n.frames(10)
    n.beat(n.other)
    assert set(n.ap.stations_heard_s) == {OTHER_STATION}
    assert n.ap.my_gcs_heard_s == {}
    n.beat()
    assert set(n.ap.stations_heard_s) == {STATION, OTHER_STATION}
    assert list(n.ap.my_gcs_heard_s) == [(STATION, COMP_GCS)]


def test_a_heartbeat_of_a_vehicle_is_no_station():
    n = Node()
    n.send(n.station.mav.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE,
                                          mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0))
    assert n.ap.stations_heard_s == {}


# ---- arming --------------------------------------------------------------------------------


def test_arming_before_any_board_frame_is_refused_to_the_asker_with_its_reason():
    n = Node()
    heard = n.command(ARM, 1)
    assert acks(heard) == [(ARM, DENIED, STATION, COMP_GCS)]
    assert texts(heard) == ["arming refused: no board frames yet"]
    assert not n.ap.armed and n.ap.counters.commands_refused == 1


def test_arm_and_disarm_are_accepted_and_the_motors_get_their_relays(node):
    assert acks(node.command(ARM, 1)) == [(ARM, ACCEPTED, STATION, COMP_GCS)]
    assert node.ap.armed
    (command,) = node.frames(1)
    assert command.relays == 0b111
    assert acks(node.command(ARM, 0)) == [(ARM, ACCEPTED, STATION, COMP_GCS)]
    (command,) = node.frames(1)
    assert not node.ap.armed and command.relays == 0
    assert list(command.code) == [MOTOR_STOP_CODE] * 5
    assert node.ap.counters.commands_refused == 0


def test_each_station_gets_the_answer_to_its_own_command(node):
    heard = node.command(ARM, 1, sender=node.other)
    assert acks(heard) == [(ARM, ACCEPTED, OTHER_STATION, COMP_GCS)]


@pytest.mark.parametrize("param1, reason", [
    (0.5, "arm: param1 must be 1 (arm) or 0 (disarm)"),
    (math.nan, "refused: a parameter is not finite"),
])
def test_an_arm_command_with_a_bad_parameter_is_refused(node, param1, reason):
    heard = node.command(ARM, param1)
    assert acks(heard) == [(ARM, DENIED, STATION, COMP_GCS)] and texts(heard) == [reason]
    assert not node.ap.armed and node.ap.counters.commands_refused == 1


def test_arming_is_refused_with_a_leak_and_with_an_estimator_that_never_aligned(node):
    node.frames(1, leak=WET)
    heard = node.command(ARM, 1)
    assert acks(heard) == [(ARM, DENIED, STATION, COMP_GCS)]
    assert "arming refused: leak" in texts(heard)
    unaligned = Node()
    unaligned.frames(20, imu=(RAIL, RAIL, RAIL, 0, 0, 0, 300, 30, 950))
    heard = unaligned.command(ARM, 1)
    assert texts(heard) == ["arming refused: estimator unhealthy: not aligned"]
    assert not node.ap.armed and not unaligned.ap.armed


def test_a_refusal_said_once_is_counted_every_time_but_not_said_again_at_once(node):
    node.frames(1, leak=WET)
    node.command(ARM, 1)
    heard = node.command(ARM, 1)
    assert acks(heard) == [(ARM, DENIED, STATION, COMP_GCS)] and texts(heard) == []
    assert node.ap.counters.commands_refused == 2


# ---- modes ---------------------------------------------------------------------------------


def test_set_mode_and_do_set_mode_are_accepted_and_the_heartbeat_says_the_mode(node):
    heard = node.set_mode(ALT_HOLD)
    assert acks(heard) == [(mavlink.MAV_CMD_DO_SET_MODE, ACCEPTED, STATION, COMP_GCS)]
    assert texts(heard) == ["mode ALT_HOLD PID: by GCS"]
    assert node.ap.refi.mode == ALT_HOLD and node.ap.mode_reason == "by GCS"
    custom = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert acks(node.command(mavlink.MAV_CMD_DO_SET_MODE, custom, SURFACE))[0][1] == ACCEPTED
    node.seconds(1.0)
    assert last(node.heard, "HEARTBEAT").custom_mode == SURFACE


@pytest.mark.parametrize("send, reason", [
    (lambda n: n.set_mode(7), "no mode 7: " + MODE_LIST),
    (lambda n: n.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                         2.5), "no mode 2.5: " + MODE_LIST),
    (lambda n: n.command(mavlink.MAV_CMD_DO_SET_MODE, 0, ALT_HOLD),
     "set mode: use a custom mode (MANUAL, ALT_HOLD, ...)"),
], ids=["unknown mode", "not a whole number", "no custom mode flag"])
def test_a_mode_that_is_no_mode_is_refused_with_the_reason(node, send, reason):
    heard = send(node)
    assert acks(heard) == [(mavlink.MAV_CMD_DO_SET_MODE, DENIED, STATION, COMP_GCS)]
    assert texts(heard) == [reason[:50]]  # a STATUSTEXT holds 50 characters
    assert node.ap.refi.mode == MANUAL and node.ap.counters.commands_refused == 1


def test_a_holding_mode_is_refused_while_the_estimator_is_unhealthy():
    n = Node()
    n.frames(20, imu=(RAIL, RAIL, RAIL, 0, 0, 0, 300, 30, 950))
    heard = n.set_mode(ALT_HOLD)
    assert acks(heard) == [(mavlink.MAV_CMD_DO_SET_MODE, DENIED, STATION, COMP_GCS)]
    assert texts(heard) == ["mode refused: estimator unhealthy: not aligned"]
    assert n.ap.refi.mode == MANUAL
    assert acks(n.set_mode(SURFACE))[0][1] == ACCEPTED  # SURFACE holds nothing: no estimate


def test_a_holding_mode_is_refused_before_the_first_board_frame_and_manual_is_not():
    n = Node()
    heard = n.set_mode(ALT_HOLD)
    assert acks(heard) == [(mavlink.MAV_CMD_DO_SET_MODE, DENIED, STATION, COMP_GCS)]
    assert texts(heard) == ["mode refused: estimator unhealthy: no frames yet"]
    assert n.ap.refi.mode == MANUAL
    assert acks(n.set_mode(SURFACE))[0][1] == ACCEPTED


# ---- other commands ------------------------------------------------------------------------


@pytest.mark.parametrize("ask", [
    (mavlink.MAV_CMD_GET_HOME_POSITION,), (mavlink.MAV_CMD_REQUEST_MESSAGE, 242),
    (mavlink.MAV_CMD_REQUEST_MESSAGE, 49)], ids=["GET_HOME_POSITION", "HOME", "ORIGIN"])
def test_home_and_the_global_origin_are_the_pool_maps_origin(ask):
    n = Node(pool_map=World.load(L_POOL))
    heard = n.command(*ask)
    assert acks(heard)[0][1] == ACCEPTED
    lat, lon = World.load(L_POOL).origin
    where = last(heard, "GPS_GLOBAL_ORIGIN" if ask[-1] == 49 else "HOME_POSITION")
    assert (where.latitude, where.longitude, where.altitude) == (round(lat * 1e7),
                                                                 round(lon * 1e7), 0)
    assert lat != 0.0 and World.load(L_POOL).origin != World.load().origin  # not a default


def test_an_unknown_command_is_unsupported():
    n = Node()
    heard = n.command(31337)
    assert acks(heard) == [(31337, mavlink.MAV_RESULT_UNSUPPORTED, STATION, COMP_GCS)]
    assert texts(heard) == ["command 31337 is not supported"]


def test_a_command_for_another_vehicle_or_component_is_left_alone(node):
    assert node.command(ARM, 1, target=(2, COMP_AUTOPILOT)) == []
    assert node.command(ARM, 1, target=(1, 100)) == []  # this vehicle's camera
    assert not node.ap.armed and node.ap.counters.commands_refused == 0
    assert acks(node.command(ARM, 1, target=(0, 0)))[0][1] == ACCEPTED  # broadcast: ours too


# ---- parameters ----------------------------------------------------------------------------


def test_a_param_set_in_range_is_taken_and_said_to_the_stations(node):
    heard = node.param_set("REF_SPEED_MAX", 0.4)
    value = last(heard, "PARAM_VALUE")
    assert value.param_id == "REF_SPEED_MAX" and value.param_value == pytest.approx(0.4)
    assert node.ap.params["REF_SPEED_MAX"] == pytest.approx(0.4) and texts(heard) == []


@pytest.mark.parametrize("value", [1e9, math.nan], ids=["out of range", "NaN"])
def test_a_param_set_out_of_range_or_nan_is_refused_counted_and_the_old_value_said(node, value):
    old = node.ap.params["REF_SPEED_MAX"]
    heard = node.param_set("REF_SPEED_MAX", value)
    (text,) = texts(heard)
    assert text.startswith("refused: ") and "REF_SPEED_MAX" in text
    assert last(heard, "PARAM_VALUE").param_value == pytest.approx(old)
    assert node.ap.params["REF_SPEED_MAX"] == old and node.ap.counters.commands_refused == 1


def test_a_param_set_of_an_unknown_name_is_refused_and_counted(node):
    heard = node.param_set("NO_SUCH_PARAM", 1.0)
    (text,) = texts(heard)
    assert text.startswith("refused: ") and "NO_SUCH_PARAM" in text
    assert [m for m in heard if m.get_type() == "PARAM_VALUE"] == []
    assert "NO_SUCH_PARAM" not in node.ap.params and node.ap.counters.commands_refused == 1


# ---- the sticks ----------------------------------------------------------------------------


def test_manual_control_moves_the_sticks_and_drives_the_motors_when_armed(node):
    node.command(ARM, 1)
    node.manual(x=500)
    assert node.ap.refi.pilot.surge > 0 and node.ap.refi.pilot.heave == 0
    (command,) = node.frames(1)
    assert command.code[0] > MOTOR_STOP_CODE  # T, the surge thruster, pushes forward


@pytest.mark.parametrize("axes, reason", [
    (dict(x=1001), "MANUAL_CONTROL refused: x=1001 not in [-1000, 1000]"),
    (dict(z=-1), "MANUAL_CONTROL refused: z=-1 not in [0, 1000]"),
])
def test_manual_control_out_of_range_is_dropped_whole_counted_and_said(node, axes, reason):
    node.manual(y=300)
    before = node.ap.refi.pilot
    heard = node.manual(**axes)
    assert texts(heard) == [reason[:50]]  # a STATUSTEXT holds 50 characters
    assert node.ap.refi.pilot == before and node.ap.counters.commands_refused == 1


def test_manual_control_of_another_station_is_ignored_counted_and_said_once(node):
    heard = node.manual(x=800, sender=node.other) + node.manual(x=800, sender=node.other)
    assert texts(heard) == [f"MANUAL_CONTROL from {OTHER_STATION} ignored: SYSID_MYGCS {STATION}"]
    assert node.ap.refi.pilot.surge == 0 and node.ap.counters.not_my_gcs == 2


# ---- what the ground-station link brings that is no message for us --------------------------


def test_damaged_bytes_from_a_station_are_counted_dropped_and_reported(node):
    frame = bytearray(node.station.mav.command_long_encode(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
                      .pack(node.station.mav))
    frame[-1] ^= 0xFF  # its CRC broken
    node.station.transport.write(bytes(frame))
    node.ap.process_gcs()
    assert not node.ap.armed and node.ap.gcs.parser.bad_frames == 1
    node.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_ROV_STATUS)
    assert last(node.heard, "ROV_STATUS").gcs_refused == 1


# ---- the failsafes, as the station hears them ----------------------------------------------


EMERGENCY, CRITICAL = mavlink.MAV_SEVERITY_EMERGENCY, mavlink.MAV_SEVERITY_CRITICAL
WARNING, INFO = mavlink.MAV_SEVERITY_WARNING, mavlink.MAV_SEVERITY_INFO


def _failsafe_lines(msgs) -> list[tuple[int, str]]:
    return [(sev, text) for sev, text in said(msgs)
            if text.startswith("FAILSAFE") or text.endswith("cleared")]


def test_every_failsafe_starts_at_its_severity_and_ends_at_info():
    """Its start CRITICAL, but a leak (EMERGENCY) and a pilot input lost that only warns
    (WARNING, FS_PILOT_INPUT 1); its end INFO: the vehicle is back to normal. (Board silent,
    measured on the wall clock, has its lines in tests/sitl/test_realtime_lag.py.)"""
    params = ParamRegistry()
    params.set("FS_GCS_ENABLE", 1)  # warn only: the vehicle stays in MANUAL, armed
    params.set("FS_EKF_ACTION", 1)
    params.set("BATT_CLR_TIMER", 0)
    n = Node(params).ready()
    n.command(ARM, 1)
    n.manual()
    start = len(n.heard)

    for _ in range(22):  # sticks every 0.1 s, no station heartbeat for over FS_GCS_TIMEOUT
        n.manual()
        n.frames(10)
    n.beat()
    n.seconds(1.2)  # no sticks for over FS_PILOT_TIMEOUT
    n.manual()
    n.frames(2, leak=WET)
    n.frames(2)
    n.frames(2, battery=(735,) * 6)  # 21.6 V: under BATT_LOW_VOLT
    n.frames(2, battery=(700,) * 6)  # 20.5 V: under BATT_CRT_VOLT too
    n.frames(2)
    n.beat()
    n.manual()
    n.seconds(0.9, pressure=(0, 0))  # both pressure ports open: no depth
    n.manual()
    n.seconds(0.9)
    assert _failsafe_lines(n.heard[start:]) == [
        (CRITICAL, "FAILSAFE GCS lost"), (INFO, "GCS lost cleared"),
        (WARNING, "FAILSAFE pilot input lost"), (INFO, "pilot input lost cleared"),
        (EMERGENCY, "FAILSAFE LEAK"), (INFO, "LEAK cleared"),
        (CRITICAL, "FAILSAFE battery low"),
        (CRITICAL, "FAILSAFE battery critical"),
        (INFO, "battery low cleared"), (INFO, "battery critical cleared"),
        (CRITICAL, "FAILSAFE estimator unhealthy: no pressure"),
        (INFO, "estimator unhealthy cleared"),
    ]
    started = {text.removeprefix("FAILSAFE ").split(":")[0]
               for _, text in _failsafe_lines(n.heard[start:]) if text.startswith("FAILSAFE")}
    assert started == set(FAILSAFE_NAMES.values()) - {"board silent"}  # a new failsafe belongs here
    assert n.ap.armed and n.ap.failsafes.active == 0
