"""The failsafe table of :mod:`autopilot.failsafe`, row by row: the trigger and its threshold
(``failsafe`` parameters), the event reported once on and once off, the action each parameter
value asks for, and the values that turn a failsafe off."""

from __future__ import annotations

from dataclasses import replace

import pytest

from autopilot.failsafe import (
    ACTIONS,
    BATT_CRIT,
    BATT_LOW,
    BOARD_SILENT,
    EST_UNHEALTHY,
    GCS_LOST,
    LEAK,
    PILOT_LOST,
    Action,
    Event,
    Failsafes,
    Inputs,
)
from rovcore.params import ParamRegistry
from rovlink.protocol import FAILSAFE_NAMES

#: All well: every input on its safe side (and armed in MANUAL, so "pilot lost" can trigger).
NOMINAL = Inputs(gcs_age_s=0.0, pilot_age_s=0.0, pilot_drives=True, leak=False, battery_v=24.0,
                 estimator_healthy=True)

#: The rows of the table: flag, the input that triggers it, its bad value, the parameter whose
#: 0 turns it off (the enable, or the threshold of a battery failsafe).
ROWS = [
    (GCS_LOST, "gcs_age_s", 60.0, "FS_GCS_ENABLE"),
    (PILOT_LOST, "pilot_age_s", 60.0, "FS_PILOT_INPUT"),
    (LEAK, "leak", True, "FS_LEAK_ENABLE"),
    (BATT_LOW, "battery_v", 21.5, "BATT_LOW_VOLT"),
    (BATT_CRIT, "battery_v", 15.0, "BATT_CRT_VOLT"),
    (EST_UNHEALTHY, "estimator_healthy", False, "FS_EKF_ACTION"),
]
ROW_IDS = [FAILSAFE_NAMES[row[0]] for row in ROWS]


FRAME_S = 0.01  #: board time between two updates, s (100 Hz)


class Frames:
    """Updates of one Failsafes, a board frame apart (the battery's BATT_CLR_TIMER counts
    board time)."""

    def __init__(self, fs: Failsafes) -> None:
        self.fs, self.k = fs, 0

    def update(self, inputs: Inputs) -> list[Event]:
        self.k += 1
        return self.fs.update(replace(inputs, t_s=self.k * FRAME_S))

    @property
    def t_s(self) -> float:
        return self.k * FRAME_S


def _sweep(fs: Failsafes | Frames, field: str, values) -> list[tuple[float, Event]]:
    """Update once per value of ``field`` (the rest nominal), a frame apart; every event, with
    its value."""
    frames = fs if isinstance(fs, Frames) else Frames(fs)
    return [(v, e) for v in values for e in frames.update(replace(NOMINAL, **{field: v}))]


@pytest.mark.parametrize("flag, field, bad, enable", ROWS, ids=ROW_IDS)
def test_each_failsafe_is_raised_and_cleared_once(flag, field, bad, enable):
    """A bad input raises its flag with one ``on`` Event; held bad it repeats nothing; good
    again, one ``off`` Event clears it (a battery failsafe once BATT_CLR_TIMER has passed).
    Nothing else is raised (but a critical battery is also low)."""
    fs = Failsafes(ParamRegistry())
    frames = Frames(fs)
    assert frames.update(NOMINAL) == [] and fs.active == 0
    events = [e for _ in range(50) for e in frames.update(replace(NOMINAL, **{field: bad}))]
    assert events.count(Event(flag, True)) == 1
    expected = flag | BATT_LOW if flag == BATT_CRIT else flag
    assert fs.active == expected and len(events) == bin(expected).count("1")
    good_frames = round(ParamRegistry()["BATT_CLR_TIMER"] / FRAME_S) + 50
    events = [e for _ in range(good_frames) for e in frames.update(NOMINAL)]
    assert events.count(Event(flag, False)) == 1 and not fs.active & flag
    assert fs.active == 0


@pytest.mark.parametrize("flag, field, param, value", [
    (GCS_LOST, "gcs_age_s", "FS_GCS_TIMEOUT", 3.5),
    (PILOT_LOST, "pilot_age_s", "FS_PILOT_TIMEOUT", 0.7),
], ids=["GCS lost", "pilot input lost"])
def test_the_timeouts_trigger_at_their_parameter(flag, field, param, value):
    """An age sweeping up in 10 ms steps raises the flag at the first age past the timeout
    parameter (set away from its default, so the default cannot pass for it), not before."""
    params = ParamRegistry()
    params.set(param, value)
    ages = [k * 0.01 for k in range(1000)]
    on = [age for age, e in _sweep(Failsafes(params), field, ages) if e == Event(flag, True)]
    assert len(on) == 1
    assert value < on[0] <= value + 0.01 + 1e-9


def test_board_silence_starts_once_past_its_timeout_and_the_next_frame_ends_it():
    """Between frames, on the wall clock: a silence growing in 10 ms steps starts "board
    silent" once, at the first age past FS_BOARD_TIMEOUT (set away from its default); the
    other failsafes are left alone; the next frame's update ends it with one ``off`` Event."""
    params = ParamRegistry()
    params.set("FS_BOARD_TIMEOUT", 0.35)
    fs = Failsafes(params)
    frames = Frames(fs)
    frames.update(replace(NOMINAL, leak=True))
    starts = [(k * 0.01, e) for k in range(100) if (e := fs.board_silence(k * 0.01))]
    assert [e for _, e in starts] == [Event(BOARD_SILENT, True)]
    assert 0.35 < starts[0][0] <= 0.36 + 1e-9
    assert fs.active == BOARD_SILENT | LEAK
    assert frames.update(replace(NOMINAL, leak=True)) == [Event(BOARD_SILENT, False)]
    assert fs.active == LEAK


@pytest.mark.parametrize("flag, param, value", [
    (BATT_LOW, "BATT_LOW_VOLT", 22.4), (BATT_CRIT, "BATT_CRT_VOLT", 20.3),
], ids=["battery low", "battery critical"])
def test_the_battery_failsafes_trigger_below_their_voltage(flag, param, value):
    """A pack voltage falling in 10 mV steps a frame apart raises "battery low" just below
    BATT_LOW_VOLT and "battery critical" just below BATT_CRT_VOLT; rising again, each clears
    BATT_CLR_TIMER (set to 0.5 s: 50 frames, 0.5 V further up) after the first reading at or
    above it, with BATT_CLR_TIMER 0 at that reading."""
    for clear_s in (0.5, 0.0):
        params = ParamRegistry()
        params.set(param, value)
        params.set("BATT_CLR_TIMER", clear_s)
        down = [25.0 - k * 0.01 for k in range(800)]
        frames = Frames(Failsafes(params))
        on = [v for v, e in _sweep(frames, "battery_v", down) if e == Event(flag, True)]
        assert len(on) == 1 and value - 0.01 - 1e-9 <= on[0] < value
        off = [v for v, e in _sweep(frames, "battery_v", down[::-1]) if e == Event(flag, False)]
        first_good = min(v for v in down if v >= value)
        assert off == [pytest.approx(first_good + clear_s, abs=1e-9)]


def test_a_pack_hovering_at_the_threshold_starts_battery_low_once():
    """The lowest pack one ADC count (29 mV) below and above BATT_LOW_VOLT in turn, every frame
    for two minutes: one start, held (it never reads good for BATT_CLR_TIMER on end), where
    the instantaneous comparison gave a start and an end every two frames."""
    fs = Failsafes(ParamRegistry())
    low = fs.params["BATT_LOW_VOLT"]
    hovering = [low - 0.0293 if k % 2 else low + 0.0293 for k in range(12000)]
    events = [e for _, e in _sweep(fs, "battery_v", hovering)]
    assert events == [Event(BATT_LOW, True)] and fs.active == BATT_LOW


def test_battery_low_ends_only_after_batt_clr_timer_of_good_readings():
    """Good readings for less than BATT_CLR_TIMER, then one low reading: still on, and the
    count starts again; an unbroken BATT_CLR_TIMER of good readings ends it, on the frame the
    timer is up.  A NaN (no reading) is no good reading: it restarts the count too."""
    fs = Failsafes(ParamRegistry())
    frames = Frames(fs)
    clear_s, low = fs.params["BATT_CLR_TIMER"], fs.params["BATT_LOW_VOLT"]
    good, bad = replace(NOMINAL, battery_v=low + 0.5), replace(NOMINAL, battery_v=low - 0.5)
    assert frames.update(bad) == [Event(BATT_LOW, True)]
    n = round(clear_s / FRAME_S)
    for interruption in (bad, replace(NOMINAL, battery_v=float("nan"))):
        assert [e for _ in range(n - 1) for e in frames.update(good)] == []
        assert frames.update(interruption) == [] and fs.active == BATT_LOW
    assert [e for _ in range(n) for e in frames.update(good)] == []
    assert frames.update(good) == [Event(BATT_LOW, False)] and fs.active == 0


def test_a_critical_battery_is_also_low():
    """Below the critical voltage both flags are up, announced in one update."""
    fs = Failsafes(ParamRegistry())
    events = fs.update(replace(NOMINAL, battery_v=20.0))
    assert set(events) == {Event(BATT_LOW, True), Event(BATT_CRIT, True)}
    assert fs.active == BATT_LOW | BATT_CRIT


def test_pilot_input_lost_only_where_the_sticks_fly():
    """Old sticks matter only armed in MANUAL or STABILIZE (ALT_HOLD holds on its own)."""
    fs = Failsafes(ParamRegistry())
    assert fs.update(replace(NOMINAL, pilot_age_s=60.0, pilot_drives=False)) == []
    assert fs.update(replace(NOMINAL, pilot_age_s=60.0)) == [Event(PILOT_LOST, True)]
    assert fs.update(replace(NOMINAL, pilot_age_s=60.0, pilot_drives=False)) == \
        [Event(PILOT_LOST, False)]


def test_a_parameter_change_takes_effect_at_the_next_update():
    """A longer GCS timeout set while the GCS counts as lost clears the failsafe."""
    params = ParamRegistry()
    fs = Failsafes(params)
    assert fs.update(replace(NOMINAL, gcs_age_s=3.0)) == [Event(GCS_LOST, True)]
    params.set("FS_GCS_TIMEOUT", 5.0)
    assert fs.update(replace(NOMINAL, gcs_age_s=3.1)) == [Event(GCS_LOST, False)]


@pytest.mark.parametrize("flag, field, bad, enable", [r for r in ROWS if r[3]],
                         ids=[i for i, r in zip(ROW_IDS, ROWS, strict=True) if r[3]])
def test_a_parameter_at_0_turns_its_failsafe_off(flag, field, bad, enable):
    """FS_GCS_ENABLE, FS_PILOT_INPUT, FS_LEAK_ENABLE, FS_EKF_ACTION 0 and BATT_*_VOLT 0 V: the
    bad input does not raise it (a pack below the critical voltage is still low); set back to
    the default it does; set to 0 while active, it clears."""
    params = ParamRegistry()
    default = params[enable]
    params.set(enable, 0)
    fs = Failsafes(params)
    bad_inputs = replace(NOMINAL, **{field: bad})
    assert fs.update(bad_inputs) == ([Event(BATT_LOW, True)] if flag == BATT_CRIT else [])
    assert not fs.active & flag
    params.set(enable, default)
    assert Event(flag, True) in fs.update(bad_inputs)
    params.set(enable, 0)
    assert Event(flag, False) in fs.update(bad_inputs) and not fs.active & flag


def test_the_other_failsafes_go_on_while_one_is_disabled():
    """Disabling one failsafe leaves the others: FS_LEAK_ENABLE = 0 still loses the GCS."""
    params = ParamRegistry()
    params.set("FS_LEAK_ENABLE", 0)
    fs = Failsafes(params)
    assert fs.update(replace(NOMINAL, leak=True, gcs_age_s=60.0)) == [Event(GCS_LOST, True)]


#: Every value of every action parameter and what it must do (ArduSub's numbers, and ours).
ACTION_VALUES = [
    (GCS_LOST, "FS_GCS_ENABLE", 1, Action.WARN), (GCS_LOST, "FS_GCS_ENABLE", 2, Action.DISARM),
    (GCS_LOST, "FS_GCS_ENABLE", 3, Action.HOLD), (GCS_LOST, "FS_GCS_ENABLE", 4, Action.SURFACE),
    (PILOT_LOST, "FS_PILOT_INPUT", 1, Action.WARN),
    (PILOT_LOST, "FS_PILOT_INPUT", 2, Action.DISARM),
    (LEAK, "FS_LEAK_ENABLE", 1, Action.WARN), (LEAK, "FS_LEAK_ENABLE", 2, Action.SURFACE),
    (BATT_LOW, "BATT_FS_LOW_ACT", 0, Action.WARN), (BATT_LOW, "BATT_FS_LOW_ACT", 1, Action.WARN),
    (BATT_LOW, "BATT_FS_LOW_ACT", 2, Action.DISARM),
    (BATT_LOW, "BATT_FS_LOW_ACT", 3, Action.SURFACE),
    (BATT_CRIT, "BATT_FS_CRT_ACT", 0, Action.WARN), (BATT_CRIT, "BATT_FS_CRT_ACT", 1, Action.WARN),
    (BATT_CRIT, "BATT_FS_CRT_ACT", 2, Action.DISARM),
    (BATT_CRIT, "BATT_FS_CRT_ACT", 3, Action.SURFACE),
    (EST_UNHEALTHY, "FS_EKF_ACTION", 1, Action.WARN),
    (EST_UNHEALTHY, "FS_EKF_ACTION", 2, Action.DISARM),
    (EST_UNHEALTHY, "FS_EKF_ACTION", 3, Action.MANUAL),
]


@pytest.mark.parametrize("flag, param, value, action", ACTION_VALUES,
                         ids=[f"{p}={v}" for _, p, v, _ in ACTION_VALUES])
def test_each_action_value_asks_for_its_action(flag, param, value, action):
    params = ParamRegistry()
    params.set(param, value)
    assert Failsafes(params).action(flag) is action


def test_the_action_values_cover_every_allowed_value():
    """Every whole value an action parameter allows has its row above (but an enable's 0, which
    turns the failsafe off), so a value added to parameters.toml needs its action."""
    defs = ParamRegistry().defs
    for flag, (param, table) in ACTIONS.items():
        if param is None:
            continue
        d = defs[param]
        allowed = set(range(int(d.min), int(d.max) + 1))
        listed = {v for f, p, v, _ in ACTION_VALUES if f == flag}
        off = {0} if param in ("FS_GCS_ENABLE", "FS_PILOT_INPUT", "FS_LEAK_ENABLE",
                               "FS_EKF_ACTION") else set()
        assert d.integer and listed | off == allowed and set(table) == listed, param


@pytest.mark.parametrize("flag, param, action", [
    (GCS_LOST, "FS_GCS_ENABLE", Action.SURFACE), (PILOT_LOST, "FS_PILOT_INPUT", Action.WARN),
    (LEAK, "FS_LEAK_ENABLE", Action.SURFACE), (BATT_LOW, "BATT_FS_LOW_ACT", Action.WARN),
    (BATT_CRIT, "BATT_FS_CRT_ACT", Action.SURFACE),
    (EST_UNHEALTHY, "FS_EKF_ACTION", Action.MANUAL), (BOARD_SILENT, None, Action.WARN),
], ids=lambda x: x if isinstance(x, str) else None)
def test_the_defaults_keep_the_specifications_behaviour(flag, param, action):
    """Lost contact surfaces, lost sticks only warn (never a disarm at depth), a leak and a
    critical battery surface, a bad estimator leaves the holding modes."""
    assert Failsafes(ParamRegistry()).action(flag) is action


def test_the_events_say_what_happened():
    """An event's STATUSTEXT names the failsafe: "FAILSAFE <name>" on, "<name> cleared" off."""
    fs = Failsafes(ParamRegistry())
    (on,) = fs.update(replace(NOMINAL, leak=True))
    (off,) = fs.update(NOMINAL)
    assert on.text == "FAILSAFE LEAK" and off.text == "LEAK cleared"
    assert len(on.text) <= 50 and all(len(Event(f, True).text) <= 50 for f in FAILSAFE_NAMES)


def test_no_gcs_failsafe_before_a_gcs_was_heard_nor_one_that_starts_disarmed():
    """ArduSub's rule: an autopilot started before its station, or a disarmed vehicle whose
    station closes, raises no alarm; armed, it does, and disarming does not clear it until the
    GCS is heard again."""
    fs = Failsafes(ParamRegistry())
    silent = replace(NOMINAL, gcs_age_s=60.0)
    assert fs.update(replace(silent, gcs_heard=False)) == []
    assert fs.update(replace(silent, armed=False)) == []
    assert fs.update(silent) == [Event(GCS_LOST, True)]
    assert fs.update(replace(silent, armed=False)) == []  # still lost
    assert fs.update(replace(NOMINAL, armed=False)) == [Event(GCS_LOST, False)]


@pytest.mark.parametrize("fs_pilot_input, severity", [(1, "WARNING"), (2, "CRITICAL")])
def test_a_pilot_input_failsafe_that_only_warns_says_so_as_a_warning(fs_pilot_input, severity):
    """Armed in MANUAL with no pad: warn-only (FS_PILOT_INPUT 1, the default) neutralises the
    sticks and nothing else, so its STATUSTEXT is a WARNING; disarming (2) is CRITICAL."""
    from autopilot.lockstep import Lockstep
    from rovlink.protocol import mavlink

    ls = Lockstep()
    ls.ap.params.set("FS_PILOT_INPUT", fs_pilot_input)
    ls.run(0.5)
    ls.arm_now(mavlink.ROV_MODE_MANUAL)
    ls.run(ls.ap.params["FS_PILOT_TIMEOUT"] + 0.5)
    said = [m for m in ls.received
            if m.get_type() == "STATUSTEXT" and m.text == "FAILSAFE pilot input lost"]
    assert said, "the failsafe was announced"
    assert said[0].severity == getattr(mavlink, f"MAV_SEVERITY_{severity}")


def test_a_pack_that_falls_away_from_the_others_is_said_once_and_its_return_too():
    """Six packs in parallel read alike: one 3 V under the rest for a second is said (a sag
    shorter than that, or a 0.5 V spread, is not), and so is its return."""
    from autopilot.failsafe import PackBalance

    watch = PackBalance()
    packs = [25.0, 25.1, 24.9, 25.0, 25.0, 25.1]
    assert watch.update(packs, 0.0) == []
    sag = [22.0] + packs[1:]
    assert watch.update(sag, 1.0) == [] and watch.update(packs, 1.5) == []  # 0.5 s: a sag
    assert watch.update([24.5] + packs[1:], 2.0) == []  # 0.5 V under: within the margin
    assert watch.update(sag, 3.0) == []
    assert watch.update(sag, 4.0) == ["Battery pack 1 at 22.0 V, 3.0 V under the others"]
    assert watch.update(sag, 9.0) == []  # said once
    assert watch.update([24.7] + packs[1:], 10.0) == ["Battery pack 1 back in line at 24.7 V"]
    assert watch.update([float("nan")] * 6, 11.0) == []  # no reading: no news


@pytest.mark.parametrize("gap_s, said", [(0.1, False), (1.0, True)])
def test_board_frames_lost_on_the_way_are_said_when_they_come_back(gap_s, said):
    """In lockstep the wall-clock "board silent" failsafe cannot see a gap; the board's clock
    can: a gap beyond FS_BOARD_TIMEOUT (0.2 s) is said with its length, a shorter one is not."""
    from autopilot.lockstep import Lockstep

    loop = Lockstep(gcs_log=False, start_pos_ned=(0.0, 0.0, 2.0), seed=4)
    loop.run(2.0)
    loop.sim.faults.inject("link_tx_drop", gap_s)
    loop.run(2.0)
    texts = [text for _, text in loop.statustexts if text.startswith("board frames")]
    assert texts == ([f"board frames resumed after a {gap_s:.1f} s gap"] if said else [])
