"""TIMESYNC, answered as ArduPilot answers it: a request (tc1 = 0) gets tc1 = the vehicle's time
in ns, which is the board time of its last frame, and the asker's ts1 back; an answer (tc1 ≠ 0)
is ignored.  In lockstep here; in real time through MAVProxy's ``link ping``
(``test_mavproxy.py``)."""

from __future__ import annotations

from autopilot.lockstep import Lockstep
from rovlink.endpoint import Endpoint
from rovlink.protocol import COMP_GCS

TS1_NS = 1_234_567_890_123_456_789  #: what a station stamps its request with (its own clock)


def _timesyncs(ls: Lockstep, start: int) -> list:
    return [m for m in ls.received[start:] if m.get_type() == "TIMESYNC"]


def test_a_timesync_request_is_answered_with_board_time_and_the_askers_ts1():
    """Asked at three moments, the answers carry the board time of the frame before each
    answer (ns; it is what ATTITUDE's time_boot_ms counts), each request's ts1 as sent, one
    answer per request; the board times grow with the simulated time, not the wall clock."""
    ls = Lockstep()
    ls.run(1.0)
    answers = []
    for k in range(3):
        start = len(ls.received)
        board_us = ls.ap.t_us  # the autopilot answers before it reads the next frame
        ls.gcs.send(ls.gcs.mav.timesync_encode(0, TS1_NS + k))
        ls.step()
        (answer,) = _timesyncs(ls, start)
        assert (answer.tc1, answer.ts1) == (board_us * 1000, TS1_NS + k)
        assert (answer.get_srcSystem(), answer.get_srcComponent()) == (1, 1)
        answers.append(answer.tc1)
        ls.run(0.5)
    assert [b - a for a, b in zip(answers[:-1], answers[1:], strict=True)] == [510_000_000] * 2


def test_timesync_answers_and_requests_for_no_one_are_not_answered():
    """An answer (tc1 set: someone else's exchange, or an echo of ours) gets nothing back, and
    the vehicle keeps answering requests from any station (another system id)."""
    ls = Lockstep()
    ls.run(0.5)
    start = len(ls.received)
    ls.gcs.send(ls.gcs.mav.timesync_encode(42, TS1_NS))
    ls.run(0.1)
    assert _timesyncs(ls, start) == []
    other = Endpoint(ls.gcs.transport, 200, COMP_GCS)  # a second station on the same link
    other.send(other.mav.timesync_encode(0, -5))
    ls.step()
    (answer,) = _timesyncs(ls, start)
    assert answer.ts1 == -5 and answer.tc1 > 0


def test_before_the_first_board_frame_tc1_is_1_ns_not_0():
    """Board time 0 (no frame yet) is sent as 1 ns: tc1 = 0 would make the answer a request."""
    ls = Lockstep()
    ls.gcs.send(ls.gcs.mav.timesync_encode(0, TS1_NS))
    ls.ap.process_gcs()
    (answer,) = [m for m in ls.gcs.recv() if m.get_type() == "TIMESYNC"]
    assert (answer.tc1, answer.ts1) == (1, TS1_NS)
