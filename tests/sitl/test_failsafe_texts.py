"""What the vehicle says about its failsafes, on the whole vehicle in lockstep: a leak said at
once and every 20 s armed or not (as ArduSub says "Leak Detected"), the severity of a failsafe
that starts and of one that ends, and a battery at its threshold that starts "battery low"
once instead of once a frame."""

from __future__ import annotations

import collections

import pytest
from rovtest.autotest import AutoTest

from autopilot.failsafe import Event
from autopilot.failsafe_actions import LEAK_REMINDER, LEAK_REPEAT_S
from rovlink.protocol import FAILSAFE_NAMES, mavlink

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
    leak is "FAILSAFE LEAK" (EMERGENCY) and "Leak Detected" (CRITICAL, ArduSub's words) in the
    first frame it is seen, then "Leak Detected" every 20 board seconds; ROV_STATUS carries the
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
        (EMERGENCY, "FAILSAFE LEAK"), (CRITICAL, LEAK_REMINDER), (CRITICAL, LEAK_REMINDER),
        (CRITICAL, LEAK_REMINDER)], lines
    first, at_once, *reminders = [s for s, _, _ in lines]
    assert first - t0 <= 0.03 and at_once == first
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
    for flag in FAILSAFE_NAMES:
        assert ap._severity(Event(flag, False)) == INFO, FAILSAFE_NAMES[flag]
    starts = {FAILSAFE_NAMES[flag]: ap._severity(Event(flag, True)) for flag in FAILSAFE_NAMES}
    assert starts == {"GCS lost": CRITICAL, "pilot input lost": mavlink.MAV_SEVERITY_WARNING,
                      "LEAK": EMERGENCY, "battery low": CRITICAL, "battery critical": CRITICAL,
                      "estimator unhealthy": CRITICAL, "board silent": CRITICAL}


def _hovering(t: AutoTest) -> float:
    """The lowest pack's most frequent reading over two seconds, V: a threshold it hovers at
    (the noise takes it one ADC count below, 29 mV, now and then)."""
    readings = collections.Counter()
    for _ in range(200):
        t.step()
        readings[t.ap.frame.battery_min_v] += 1
    (most, _), = readings.most_common(1)
    assert sum(n for v, n in readings.items() if v < most) >= 10, readings  # it does dip
    return most


@pytest.mark.parametrize("clear_s, starts", [(10.0, (1, 1)), (0.0, (20, None))],
                         ids=["BATT_CLR_TIMER 10 s (default)", "0 s: the flapping it stops"])
def test_a_pack_hovering_at_batt_low_volt_says_battery_low_once(clear_s, starts):
    """BATT_LOW_VOLT set at the reading the lowest pack hovers at: with BATT_CLR_TIMER's
    default, 20 s give one "FAILSAFE battery low" and no "cleared"; with 0 s (an instantaneous
    comparison, as before it existed) the station is flooded, a start every few frames."""
    t = AutoTest(seed=1)
    t.run(1.0)
    threshold_v = _hovering(t)
    assert t.set_param("BATT_CLR_TIMER", clear_s) == clear_s
    t.statustexts.clear()
    t.set_param("BATT_LOW_VOLT", threshold_v)
    t.run(20.0)
    said = collections.Counter(text for _, text in t.statustexts)
    low, most = starts
    assert said["FAILSAFE battery low"] >= low
    if most is not None:
        assert said["FAILSAFE battery low"] <= most and said["battery low cleared"] == 0, said
    assert t.ap.failsafes.active & mavlink.ROV_FS_BATT_LOW or most is None


def test_a_battery_failsafe_ends_batt_clr_timer_after_the_pack_recovers():
    """A pack drops 5 V for 2 s (below BATT_CRT_VOLT), disarmed: "battery low" and "battery
    critical" start at once, and end BATT_CLR_TIMER (10 s) after the pack is back, at INFO."""
    t = AutoTest(seed=1)
    t.run(1.0)
    t.sim.faults.inject("battery_drop", index=4, value=5.0, duration_s=2.0)
    lines = [(s, sev, text) for s, sev, text in _listen(t, 15.0) if "battery" in text]
    clear_s = t.ap.params["BATT_CLR_TIMER"]
    starts = [(sev, text) for _, sev, text in lines[:2]]
    assert sorted(starts) == [(CRITICAL, "FAILSAFE battery critical"),
                              (CRITICAL, "FAILSAFE battery low")]
    ends = lines[2:]
    assert sorted((sev, text) for _, sev, text in ends) == [
        (INFO, "battery critical cleared"), (INFO, "battery low cleared")], lines
    back_s = lines[0][0] + 2.0  # the fault lasts 2 s from the frame it began
    assert all(abs(s - (back_s + clear_s)) <= 0.05 for s, _, _ in ends), (back_s, ends)
