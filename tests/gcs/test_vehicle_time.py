"""Messages placed at the vehicle's time of them, without Qt: what waited in a buffer while the
station stood still is placed where the vehicle sent it, the link's liveness keeps the arrival, a
restarted vehicle clock is followed, a slow one too."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.vehicle import VehicleState
from gcs.vehicle_time import BLOCK_S, MAX_RISE_S, STEP_S, VehicleClock
from rovlink.protocol import mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

OFFSET_S = 100.0  #: station time − vehicle time in these stories, s
LATENCY_S = 0.004  #: how long a message is on the way when nothing holds it, s
US = 0.5e-6  #: times are placed on whole microseconds, the tlog's resolution (rounded), s


def _stream(clock: VehicleClock, vt0: float, vt1: float, arrive, dt: float = 0.02) -> list:
    """(vehicle time, arrival, placed) of messages every ``dt`` s of vehicle time from
    ``vt0`` to ``vt1``, each arriving at ``arrive(vt)``."""
    out = []
    for vt in np.arange(vt0, vt1, dt):
        a = arrive(vt)
        out.append((vt, a, clock.place(vt, a)))
    return out


def _prompt(vt: float) -> float:
    # a little jitter, as polls every 10 ms give it
    return vt + OFFSET_S + LATENCY_S + 0.006 * (math.sin(37.0 * vt) + 1.0)


def test_a_prompt_stream_is_placed_at_its_arrival_or_just_before():
    clock = VehicleClock()
    for vt, a, placed in _stream(clock, 1.0, 20.0, _prompt):
        assert a - 0.013 <= placed <= a + US, (vt, a, placed)


@pytest.mark.parametrize("stall_s", [0.6, 1.2, 3.0, 5.0])
def test_what_waited_in_a_buffer_is_placed_where_the_vehicle_sent_it(stall_s):
    """The station stands still from 10 s: everything sent meanwhile arrives when it wakes.
    Each message is placed at its vehicle time (+ the offset), within the jitter, before,
    during and after."""
    clock = VehicleClock()
    resume = 10.0 + stall_s

    def arrive(vt: float) -> float:
        a = _prompt(vt)
        return max(a, resume + OFFSET_S + 0.001) if 10.0 <= vt < resume else a

    rows = _stream(clock, 1.0, resume + 10.0, arrive)
    for vt, a, placed in rows:
        assert placed == pytest.approx(vt + OFFSET_S, abs=0.013), (vt, a, placed)
    burst = [r for r in rows if 10.0 <= r[0] < resume]
    assert len({a for _, a, _ in burst}) == 1, "the story: all read at once"


def test_a_restarted_vehicle_clock_is_followed_at_once():
    clock = VehicleClock()
    _stream(clock, 1.0, 30.0, _prompt)
    # the vehicle restarts at station time 130 s: its clock begins again at 0.5 s
    rows = _stream(clock, 0.5, 5.0, lambda vt: vt + 130.0 - 0.5 + LATENCY_S)
    assert clock.restarts == 1
    for _vt, a, placed in rows:
        assert placed == pytest.approx(a, abs=US)


@pytest.mark.parametrize("rate", [0.999, 0.9, 0.6])
def test_a_slow_vehicle_clock_is_followed(rate):
    """A simulator that runs at ``rate`` of real time: its clock falls behind the station's;
    the messages still come at once, and are placed within two blocks' slip of arrival."""
    clock = VehicleClock()
    rows = _stream(clock, 1.0, 60.0, lambda vt: (vt - 1.0) / rate + 1.0 + OFFSET_S + LATENCY_S)
    slip = 2 * (1.0 / rate - 1.0) * BLOCK_S
    for vt, a, placed in rows[len(rows) // 10:]:
        assert a - slip - 0.03 <= placed <= a + US, (vt, a, placed)


def test_a_step_of_the_vehicle_clock_is_taken_after_step_s():
    """Its clock steps back by 0.5 s (less than a restart): for STEP_S the messages look late
    (they could be a stall), then the step is taken."""
    clock = VehicleClock()
    _stream(clock, 1.0, 20.0, _prompt)
    rows = _stream(clock, 19.5, 40.0, lambda vt: _prompt(vt) + 0.5)
    assert 0.5 > MAX_RISE_S
    late = [a - placed for vt, a, placed in rows if vt > 20.0 + STEP_S + 4 * BLOCK_S]
    assert max(late) < 0.013


def test_the_state_places_what_it_shows_and_keeps_the_arrival_for_the_link():
    """A VehicleState after a 3 s stall: the attitude history, a STATUSTEXT sent behind a
    timed message, and the alarm's time are the vehicle's; the link's silence is the
    arrival's."""
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)

    def arrived(encoded):
        out = mav.parse_char(encoded.pack(mav))
        mav.seq = (mav.seq + 1) % 256
        return out

    s = VehicleState(1)
    for k in range(100):  # 2 s at 50 Hz, prompt
        s.apply(arrived(mav.attitude_encode(20 * k + 20, 0, 0, 0, 0, 0, 0)), 0.02 * k + 0.005)
    resume = 5.0
    for k in range(100, 250):  # 2.0 .. 5.0 s sent during the stall, read at 5 s
        s.apply(arrived(mav.attitude_encode(20 * k + 20, 0, 0, 0, 0, 0, 0)), resume)
        if k == 150:
            s.apply(arrived(mav.statustext_encode(2, b"Leak Detected")), resume)
    t, _ = s.att_hist.latest()
    assert np.all(np.diff(t) > 0.019), "spread at the vehicle's times, not all at 5 s"
    assert t[-1] == pytest.approx(5.0 - 0.015, abs=0.011)
    leak = [x for x in s.log if x.text == "Leak Detected"][0]
    assert leak.t_s == pytest.approx(3.02 - 0.015, abs=0.011)
    assert s.t_last_s == resume and s.silent_s(resume + 0.1) == pytest.approx(0.1)
    assert s.data_age_s(resume) == pytest.approx(0.015, abs=0.011)


def test_a_playback_places_as_the_live_station_did_whatever_its_clock_starts_at():
    """Live, arrival times count from the station's start; in a playback, from the tlog's
    first record: the same whole microseconds, shifted.  Differences equal to the microsecond
    (a jittery link makes many) compare alike either way, so every message lands in the same
    place (tests/gcs/test_playback.py once failed under load on a tie that compared the other
    way in floats)."""
    rng = np.random.default_rng(7)
    live, played = VehicleClock(), VehicleClock()
    start_us = 1_735_084_800_123_457  # where the tlog's clock starts, µs since the epoch
    shift_us = 987_654_321  # the station started this much earlier than the tlog's first record
    places = []
    for k in range(3000):
        vt_us = 5_000_000 + 20_000 * k
        late_us = int(rng.choice([4000, 4001, 4400, 5000, 12_000]))  # a few values: ties
        arrival_us = start_us + vt_us + late_us
        a_live = (arrival_us - (start_us - shift_us)) * 1e-6  # as GcsLink.poll computes it
        a_play = arrival_us * 1e-6 - start_us * 1e-6  # as a playback does, from tlog stamps
        places.append((live.place(vt_us * 1e-6, a_live), played.place(vt_us * 1e-6, a_play)))
    p = np.array(places)
    np.testing.assert_allclose(np.diff(p[:, 0]), np.diff(p[:, 1]), atol=1.5e-6)
