"""The stream schedule (:class:`autopilot.telemetry.StreamSchedule`): each stream at its SR_*_HZ
rate in board time, SET_MESSAGE_INTERVAL overrides, parameter changes, no burst after a pause."""

from __future__ import annotations

from collections import Counter

import pytest

from autopilot.telemetry import STREAMS, StreamSchedule
from rovcore.params import ParamRegistry
from rovlink.protocol import mavlink

FRAME_US = 10_000  # the board's 100 Hz
ATTITUDE = mavlink.MAVLINK_MSG_ID_ATTITUDE
ATTITUDE_QUATERNION = mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
VFR_HUD = mavlink.MAVLINK_MSG_ID_VFR_HUD
ROV_STATUS = mavlink.MAVLINK_MSG_ID_ROV_STATUS


def _count(schedule: StreamSchedule, start_s: float, seconds: float) -> Counter:
    """How often each stream is due over ``seconds`` of 10 ms frames from ``start_s``."""
    start_us = round(start_s * 1e6)
    due = Counter()
    for k in range(round(seconds * 1e6 / FRAME_US)):
        due.update(schedule.due(start_us + k * FRAME_US))
    return due


def _rates(params: ParamRegistry) -> dict[int, float]:
    return {msg_id: params[name] for msg_id, name in STREAMS.items()}


def _assert_rates(due: Counter, rates: dict[int, float], seconds: float) -> None:
    for msg_id, hz in rates.items():
        name = mavlink.mavlink_map[msg_id].msgname
        assert abs(due[msg_id] - hz * seconds) <= 1, f"{due[msg_id]} {name} in {seconds} s, {hz} Hz"


def test_every_stream_comes_out_at_its_default_rate():
    """Over 10 s of 10 ms frames, each stream is due SR_*_HZ × 10 times (± 1)."""
    params = ParamRegistry()
    _assert_rates(_count(StreamSchedule(params), 0.0, 10.0), _rates(params), 10.0)


def test_rates_that_do_not_divide_the_frame_rate_keep_their_phase():
    """At 30 Hz (33.3 ms) or 7 Hz on 10 ms frames a stream is sent late by up to a frame, but
    the next one is scheduled from when it was due, not from when it went: no drift."""
    params = ParamRegistry()
    for name, hz in (("SR_ATTITUDE_HZ", 30.0), ("SR_DEPTH_HZ", 7.0), ("SR_SENSORS_HZ", 45.0),
                     ("SR_STATUS_HZ", 0.7), ("SR_MOTORS_HZ", 12.5), ("SR_REFS_HZ", 3.0)):
        params.set(name, hz)
    _assert_rates(_count(StreamSchedule(params), 12.345, 10.0), _rates(params), 10.0)


def test_set_interval_overrides_one_message_in_microseconds():
    """SET_MESSAGE_INTERVAL sets the period of that message only (not of the others on the
    same SR_* parameter); -1 turns it off; 0 gives the parameter's rate back."""
    params = ParamRegistry()
    s = StreamSchedule(params)
    assert s.set_interval(ATTITUDE, 200_000)
    due = _count(s, 0.0, 10.0)
    assert abs(due[ATTITUDE] - 50) <= 1 and abs(due[ATTITUDE_QUATERNION] - 500) <= 1
    assert s.set_interval(ATTITUDE, -1)
    due = _count(s, 10.0, 10.0)
    assert due[ATTITUDE] == 0 and abs(due[ATTITUDE_QUATERNION] - 500) <= 1
    assert s.set_interval(ATTITUDE, 0)
    assert abs(_count(s, 20.0, 10.0)[ATTITUDE] - 10 * params["SR_ATTITUDE_HZ"]) <= 1


def test_set_interval_refuses_a_message_that_is_not_a_stream():
    """HEARTBEAT, COMMAND_ACK or an unknown id are no streams: False, and nothing changes."""
    params = ParamRegistry()
    s = StreamSchedule(params)
    for msg_id in (mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_COMMAND_ACK, 99_999):
        assert s.set_interval(msg_id, 100_000) is False
        assert s.set_interval(msg_id, -1) is False
    assert s.interval_us == {}
    due = _count(s, 0.0, 10.0)
    assert set(due) == set(STREAMS)
    _assert_rates(due, _rates(params), 10.0)


def test_a_change_of_an_sr_rate_takes_effect():
    """SR_DEPTH_HZ changed from 25 to 10 Hz: its streams follow; 0 turns them off; the other
    streams and a message with its own interval do not change."""
    params = ParamRegistry()
    s = StreamSchedule(params)
    s.set_interval(mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 500_000)  # 2 Hz, its own
    _count(s, 0.0, 1.0)
    params.set("SR_DEPTH_HZ", 10.0)
    due = _count(s, 1.0, 10.0)
    assert abs(due[VFR_HUD] - 100) <= 1
    assert abs(due[mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED] - 20) <= 1
    assert abs(due[ATTITUDE] - 10 * params["SR_ATTITUDE_HZ"]) <= 1
    params.set("SR_DEPTH_HZ", 0.0)
    assert _count(s, 11.0, 5.0)[VFR_HUD] == 0
    params.set("SR_DEPTH_HZ", 25.0)
    assert abs(_count(s, 16.0, 10.0)[VFR_HUD] - 250) <= 1


@pytest.mark.parametrize("pause_s", [0.5, 30.0])
def test_no_stream_bursts_after_a_pause(pause_s):
    """After board time jumps (no frames for a while), every stream goes on at its rate:
    the missed messages are not sent in a burst to catch up."""
    params = ParamRegistry()
    s = StreamSchedule(params)
    _count(s, 0.0, 2.0)
    due = _count(s, 2.0 + pause_s, 1.0)
    for msg_id, hz in _rates(params).items():
        name = mavlink.mavlink_map[msg_id].msgname
        assert due[msg_id] <= hz * 1.0 + 1, f"{due[msg_id]} {name} in 1 s at {hz} Hz"
    assert abs(due[ATTITUDE] - 50) <= 1 and due[ROV_STATUS] >= 1


def test_a_command_for_another_component_of_the_vehicle_is_left_to_it():
    """MAVLink routing: the camera (component 100) answers the commands sent to it; the
    autopilot (component 1) neither answers nor acts on them."""
    from autopilot.lockstep import Lockstep
    from rovlink.protocol import mavlink

    ls = Lockstep()
    ls.run(0.2)

    def acks_for(component: int) -> list:
        start = len(ls.received)
        ls.gcs.send(ls.gcs.mav.command_long_encode(
            1, component, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
        ls.run(0.2)
        return [m for m in ls.received[start:] if m.get_type() == "COMMAND_ACK"]

    assert acks_for(mavlink.MAV_COMP_ID_CAMERA) == [] and not ls.ap.armed
    assert [a.command for a in acks_for(1)] == [mavlink.MAV_CMD_COMPONENT_ARM_DISARM]


def test_every_fixed_statustext_of_the_node_fits_mavlink_s_50_characters():
    """A STATUSTEXT longer than 50 bytes reaches the station cut ("...upright and a"): every
    text the node says as a literal fits.  (Texts built at run time are cut where they are
    built.)"""
    import ast
    from pathlib import Path

    long = []
    for path in sorted((Path(__file__).parents[2] / "autopilot").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "statustext"
                    and node.args):
                for part in ast.walk(node.args[0]):
                    if isinstance(part, ast.Constant) and isinstance(part.value, str) \
                            and len(part.value.encode()) > 50:
                        long.append(f"{path.name}:{node.lineno}: {part.value!r}")
    assert long == []
