"""What the vehicle says about its failsafes, on the whole vehicle in lockstep: a leak said at
once and every 20 s armed or not (as ArduSub says "Leak Detected"), and the severity of a
failsafe that starts and of one that ends."""

from __future__ import annotations

import pytest
from rovtest.autotest import AutoTest

from autopilot.failsafe import NAMES, Event
from autopilot.failsafe_actions import LEAK_REMINDER, LEAK_REPEAT_S
from rovlink.protocol import mavlink

EMERGENCY, CRITICAL = mavlink.MAV_SEVERITY_EMERGENCY, mavlink.MAV_SEVERITY_CRITICAL
INFO = mavlink.MAV_SEVERITY_INFO


def _listen(t: AutoTest, seconds: float) -> list[tuple[float, int, str]]:
    """Step ``seconds``; every STATUSTEXT the station got, as (board s, severity, text)."""
    lines = []
    for _ in range(round(seconds * t.sim.config.loop_hz)):
        start = len(t.received)
        t.step()
        lines += [(t.t, m.severity, m.text) for m in t.received[start:]
                  if m.get_type() == "STATUSTEXT"]
    return lines


def _leak_lines(lines):
    return [line for line in lines if "leak" in line[2].lower()]


@pytest.mark.parametrize("armed", [False, True], ids=["disarmed", "armed"])
def test_a_leak_is_said_at_once_and_every_20_s_armed_or_not(armed):
    """A vehicle waiting in the water (or diving, FS_LEAK_ENABLE 1 so it keeps holding): the
    leak is "FAILSAFE LEAK" (EMERGENCY) in the first frame it is seen, then "Leak Detected"
    (CRITICAL) every 20 board seconds, never two leak lines in one frame; ROV_STATUS carries the
    leak and the failsafe all along; dry again, "LEAK cleared" at INFO and no more reminders."""
    t = AutoTest(seed=5)
    t.run(1.0)
    if armed:
        assert t.set_param("FS_LEAK_ENABLE", 1) == 1
        t.arm()
    t.sim.faults.inject("leak")
    t0 = t.t
    lines = _leak_lines(_listen(t, 2 * LEAK_REPEAT_S + 5.0))
    assert [(sev, text) for _, sev, text in lines] == [
        (EMERGENCY, "FAILSAFE LEAK"), (CRITICAL, LEAK_REMINDER), (CRITICAL, LEAK_REMINDER)], lines
    first, *reminders = [s for s, _, _ in lines]
    assert first - t0 <= 0.03
    assert [s - first for s in reminders] == pytest.approx([LEAK_REPEAT_S, 2 * LEAK_REPEAT_S],
                                                           abs=0.011)
    status = t.last("ROV_STATUS")
    assert status.leak == 1 and status.failsafes & mavlink.ROV_FS_LEAK
    assert t.ap.armed == armed
    t.sim.faults.clear("leak")
    lines = _leak_lines(_listen(t, LEAK_REPEAT_S + 1.0))
    assert [(sev, text) for _, sev, text in lines] == [(INFO, "LEAK cleared")]


def test_with_fs_leak_enable_0_a_leak_is_no_alarm_but_rov_status_carries_it():
    """FS_LEAK_ENABLE 0 (off: no alarm): no leak line, not even after 20 s, and no failsafe
    flag; ROV_STATUS still reports the wet sensor, disarmed."""
    t = AutoTest(seed=5)
    t.run(1.0)
    assert t.set_param("FS_LEAK_ENABLE", 0) == 0
    t.sim.faults.inject("leak")
    assert _leak_lines(_listen(t, LEAK_REPEAT_S + 2.0)) == []
    status = t.last("ROV_STATUS")
    assert status.leak == 1 and not status.failsafes & mavlink.ROV_FS_LEAK and not t.ap.armed


def test_every_failsafe_that_ends_is_said_at_info_and_starts_at_its_severity():
    """The severity of every failsafe's line: its end is INFO (the vehicle is back to normal),
    its start CRITICAL but a leak (EMERGENCY) and a pilot input lost that only warns
    (WARNING, FS_PILOT_INPUT 1)."""
    ap = AutoTest(seed=5).ap
    for flag in NAMES:
        assert ap._severity(Event(flag, False)) == INFO, NAMES[flag]
    starts = {NAMES[flag]: ap._severity(Event(flag, True)) for flag in NAMES}
    assert starts == {"GCS lost": CRITICAL, "pilot input lost": mavlink.MAV_SEVERITY_WARNING,
                      "LEAK": EMERGENCY, "battery low": CRITICAL, "battery critical": CRITICAL,
                      "estimator unhealthy": CRITICAL, "board silent": CRITICAL}
