"""The station's model without Qt: ring buffers, vehicle state from messages, alarms, params."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.alarms import ALARM_DEBOUNCE_S, AlarmBoard
from gcs.fleet import Fleet
from gcs.params import ParamTable
from gcs.ringbuffer import RingBuffer
from gcs.vehicle import LINK_LOST_S, VehicleState
from rovcore.params import ParamError
from rovlink.protocol import DIALECT_VERSION, mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

MAV = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
GCS = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)


def msg(encoded, mav=MAV):
    """A message as it arrives: packed and decoded, so it has a source id and sequence."""
    out = mav.parse_char(encoded.pack(mav))
    mav.seq = (mav.seq + 1) % 256  # as sending does
    return out


# ---- ring buffer -----------------------------------------------------------------------------

def test_ring_buffer_keeps_the_newest_samples_contiguous_after_wrapping():
    buf = RingBuffer(5, 2)
    for i in range(12):
        buf.append(float(i), (i, -i))
    t, y = buf.latest()
    np.testing.assert_array_equal(t, [7, 8, 9, 10, 11])
    np.testing.assert_array_equal(y[1], [-7, -8, -9, -10, -11])
    assert buf.count == 5
    t, y = buf.since(9.5)
    np.testing.assert_array_equal(t, [10, 11])
    assert buf.last()[0] == 11.0


def test_ring_buffer_views_cannot_be_written_by_a_plot():
    buf = RingBuffer(4, 1)
    buf.append(0.0, (1.0,))
    t, _ = buf.latest()
    with pytest.raises(ValueError):
        t[0] = 5.0


# ---- vehicle state -----------------------------------------------------------------------------

def test_named_values_are_kept_by_name_as_the_vehicle_last_sent_them():
    s = VehicleState(1)
    for name, value in ((b"PilotGain", 0.5), (b"Lights1", 1.0), (b"PilotGain", 0.75),
                        (b"Lights2", math.nan)):  # not a value: kept out
        s.apply(msg(MAV.named_value_float_encode(10, name, value)), 0.1)
    assert s.named_values == {"PilotGain": 0.75, "Lights1": 1.0}


def test_telemetry_fills_the_state_in_si_units():
    s = VehicleState(1)
    s.apply(msg(MAV.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_GENERIC,
                                     mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                                     | mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
                                     mavlink.ROV_MODE_ALT_HOLD, mavlink.MAV_STATE_ACTIVE,
                                     DIALECT_VERSION)), 0.0)
    s.apply(msg(MAV.attitude_encode(10, 0.1, -0.2, 1.5, 0.01, 0.02, 0.03)), 0.1)
    s.apply(msg(MAV.rov_state_encode(10, mavlink.ROV_STATE_ESTIMATE, [1, 0, 0, 0], [0, 0, 0],
                                     [math.nan, math.nan, 2.5], [math.nan, math.nan, -0.1],
                                     [math.nan] * 3)), 0.1)
    pwm = [round(1500 + 400 * (c - 127) / 128) for c in (127, 200, 0, 255, 100)]
    s.apply(msg(MAV.servo_output_raw_encode(0, 0, *pwm, 0, 0, 0)), 0.1)
    s.apply(msg(MAV.battery_status_encode(0, 0, 0, 32767, [24100, 23900, 24000, 24200, 24000,
                                                           21500, 65535, 65535, 65535, 65535],
                                          -1, -1, -1, -1)), 0.1)
    s.apply(msg(MAV.rov_lq_ref_encode(1, 0, math.nan, math.nan, 3.0, 0.05, 1.0, 0.2, 0.0)), 0.1)
    assert s.armed and s.mode == mavlink.ROV_MODE_ALT_HOLD and s.mode_name == "ALT_HOLD"
    assert s.roll == pytest.approx(0.1) and s.yaw == pytest.approx(1.5)
    assert s.depth == pytest.approx(2.5) and s.depth_rate == pytest.approx(-0.1)
    assert s.motor_codes == [127, 200, 0, 255, 100]
    assert s.battery_v[5] == pytest.approx(21.5) and s.battery_min_v == pytest.approx(21.5)
    assert s.refs_in_use() == pytest.approx({"depth": 3.0, "pitch": 0.05, "yaw": 1.0, "u": 0.2,
                                             "v": 0.0})
    t, y = s.att_hist.latest()
    assert y[0][-1] == pytest.approx(math.degrees(0.1), rel=1e-6)  # plotted in degrees


def test_vfr_hud_depth_only_when_rov_state_is_not_streaming():
    s = VehicleState(1)
    s.apply(msg(MAV.rov_state_encode(0, 0, [1, 0, 0, 0], [0, 0, 0], [0, 0, 2.0], [0, 0, 0],
                                     [0, 0, 0])), 0.0)
    s.apply(msg(MAV.vfr_hud_encode(0, 0, 0, 0, -9.0, 0.0)), 0.5)
    assert s.depth == pytest.approx(2.0)
    s.apply(msg(MAV.vfr_hud_encode(0, 0, 0, 0, -3.0, 0.1)), 2.0)
    assert s.depth == pytest.approx(3.0) and s.depth_rate == pytest.approx(-0.1)


def test_sonar_out_of_range_is_nothing_not_a_distance():
    s = VehicleState(1)
    s.apply(msg(MAV.distance_sensor_encode(0, 30, 2000, 2001, 0, 0, 2, 255, 0.1, 0.1,
                                           [0.0] * 4, 100)), 0.0)
    s.apply(msg(MAV.distance_sensor_encode(0, 30, 2000, 345, 0, 1, 0, 255, 0.1, 0.1,
                                           [0.0] * 4, 100)), 0.0)
    assert math.isinf(s.sonar[2].range_m)
    assert s.sonar[0].range_m == pytest.approx(3.45)


def test_link_stats_count_rate_and_losses_from_sequence_numbers():
    s = VehicleState(1)
    for i in range(100):
        if i % 10 == 9:
            MAV.seq = (MAV.seq + 1) % 256  # one frame in ten lost on the way
        s.apply(msg(MAV.attitude_encode(0, 0, 0, 0, 0, 0, 0)), i * 0.02)
    assert s.link.rate_hz(2.0) == pytest.approx(50, abs=6)
    assert s.link.loss_pct(2.0) == pytest.approx(10.0, abs=3.0)


def test_alarm_conditions_name_leak_link_battery_and_failsafes():
    s = VehicleState(1)
    assert s.alarm_conditions(0.0) == {}
    s.apply(msg(MAV.rov_status_encode(0, 0, 1, mavlink.ROV_FS_LEAK | mavlink.ROV_FS_PILOT_LOST,
                                      1, 0, 0, 0, 0, 21.0)), 0.0)
    cond = s.alarm_conditions(0.1)
    assert set(cond) == {"leak", "battery", f"failsafe:{mavlink.ROV_FS_PILOT_LOST}"}
    assert "21.0 V" in cond["battery"]
    assert "link" in s.alarm_conditions(LINK_LOST_S + 0.1)


def test_the_pilot_input_alarm_hidden_a_while_by_the_stations_rule_is_the_same_alarm():
    """The vehicle reports "pilot input lost" all along while the station drives it: the
    station stands still 0.8 s (its MANUAL_CONTROL stop: the alarm's rule hides it), then
    drives on — the same failsafe of the vehicle, so the same alarm, still acknowledged, no
    second ALARM line.  The vehicle's failsafe ending and starting again is a new alarm."""
    from gcs.alarms import AlarmFeed

    board = AlarmBoard()
    feed = AlarmFeed(board, lambda sysid: f"vehicle {sysid}", lambda t: t)
    s = VehicleState(1)
    s.apply(msg(MAV.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_GENERIC,
                                     0, 0, 0, DIALECT_VERSION)), 0.0)
    stick = GCS.manual_control_encode(1, 0, 0, 500, 0, 0)
    lost = mavlink.ROV_FS_PILOT_LOST

    def run(t0: float, t1: float, bits) -> None:  # 25 Hz sticks, 2 Hz ROV_STATUS
        for k in range(round((t1 - t0) / 0.04)):
            t = t0 + 0.04 * k
            s.sent(stick, t)
            if k % 12 == 0:
                m = _status(bits(t))
                s.apply(m, t)
                feed.after(s, m, t)
            feed.check(s, t)

    run(0.0, 3.0, lambda t: lost if t >= 1.5 else 0)
    [alarm] = board.unacknowledged()
    board.acknowledge()
    for k in range(8):  # the station stands still: no sticks for 0.8 s (only its ticks' checks)
        feed.check(s, 3.0 + 0.1 * k)
    assert not board.alarms[("vehicle 1", alarm.key)].active, "hidden: nothing drives"
    run(3.8, 6.0, lambda t: lost)
    assert board.alarms[("vehicle 1", alarm.key)] is alarm and alarm.active and alarm.acknowledged
    run(6.0, 9.0, lambda t: 0 if t < 6.5 else lost)  # ended, and started again
    assert board.alarms[("vehicle 1", alarm.key)] is not alarm
    assert [x.text.split(":")[0] for x in s.log if x.text.startswith("ALARM")] == [
        "ALARM FAILSAFE", "ALARM FAILSAFE"]

    def overs() -> int:
        return sum(x.text.startswith("alarm over: FAILSAFE: pilot") for x in s.log)

    assert overs() == 1, "the first: over when the vehicle's failsafe ended"
    for k in range(8):  # hidden again: not over while the vehicle's failsafe goes on ...
        feed.check(s, 9.0 + 0.1 * k)
    assert overs() == 1
    m = _status(0)
    s.apply(m, 9.8)
    feed.after(s, m, 9.8)
    assert overs() == 2, "... and over as soon as it ends"


def test_a_debounced_alarm_that_comes_back_as_a_new_one_is_over_first():
    """The station's own low-pack alarm ends and waits out its debounce; the vehicle's battery
    failsafe then raises the same key, which is not debounced: a new alarm, and the old one is
    over at that moment (its "alarm over" line is not lost), once."""
    board = AlarmBoard()
    board.apply("vehicle 1", {"battery": "BATTERY LOW: 21.7 V"}, 0.0, debounced={"battery"})
    ended = board.apply("vehicle 1", {}, 1.0)
    [old] = ended.ended
    assert not ended.over  # within the debounce: it may yet come back as the same
    back = board.apply("vehicle 1", {"battery": "FAILSAFE: battery low"}, 2.0)
    assert back.over == [old]
    [new] = back.raised
    assert new is not old and new.active and board.alarms[("vehicle 1", "battery")] is new
    later = board.apply("vehicle 1", {"battery": "FAILSAFE: battery low"},
                        2.0 + 2 * ALARM_DEBOUNCE_S)
    assert not later.over and not later.raised


def test_battery_critical_after_battery_low_is_a_new_alarm():
    """"FAILSAFE battery critical" (the vehicle surfaces, by default) after a BATTERY LOW that
    was acknowledged is an alarm of its own, raised unacknowledged; the low one holds on."""
    from gcs.alarms import AlarmFeed

    board = AlarmBoard()
    feed = AlarmFeed(board, lambda sysid: f"vehicle {sysid}", lambda t: t)
    s = VehicleState(1)
    for t, bits, pack_v in ((0.0, mavlink.ROV_FS_BATT_LOW, 21.5),
                            (5.0, mavlink.ROV_FS_BATT_LOW | mavlink.ROV_FS_BATT_CRIT, 21.0)):
        m = msg(MAV.rov_status_encode(0, 0, 1, bits, 0, 0, 0, 0, 0, pack_v))
        s.apply(m, t)
        feed.after(s, m, t)
        if t == 0.0:
            assert [a.key for a in board.unacknowledged()] == ["battery"]
            board.acknowledge()
    assert set(s.alarm_conditions(5.0)) == {"battery", "battery_critical"}
    [critical] = board.unacknowledged()
    assert critical.key == "battery_critical" and critical.text.startswith("BATTERY CRITICAL")
    low = board.alarms[("vehicle 1", "battery")]
    assert low.active and low.acknowledged and low.text.startswith("BATTERY LOW")
    assert [x.text.split(":")[0] for x in s.log if x.text.startswith("ALARM")] == [
        "ALARM BATTERY LOW", "ALARM BATTERY CRITICAL"]


def test_a_critical_heartbeat_is_an_alarm_only_from_a_vehicle_that_gives_no_details():
    """The autopilot's heartbeat says CRITICAL while a failsafe is active, once a second;
    ROV_STATUS says which failsafe, on every change.  When a failsafe ends, the last heartbeat
    still says CRITICAL for up to a second: that is no alarm (the pilot's tour met it when the
    pilot-input failsafe ended).  A vehicle with no ROV_STATUS has only its heartbeat."""
    def heartbeat(s: VehicleState, state: int, t_s: float) -> None:
        s.apply(msg(MAV.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE,
                                         mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, state,
                                         DIALECT_VERSION)), t_s)

    ours = VehicleState(1)
    heartbeat(ours, mavlink.MAV_STATE_CRITICAL, 0.0)  # sent while pilot input was lost
    ours.apply(msg(MAV.rov_status_encode(200_000, 0, 1, 0, 0, 0, 0, 0, 0, 24.0)), 0.2)  # ended
    assert ours.alarm_conditions(0.3) == {}
    stock = VehicleState(2)
    heartbeat(stock, mavlink.MAV_STATE_CRITICAL, 0.0)
    assert set(stock.alarm_conditions(0.1)) == {"critical"}
    heartbeat(stock, mavlink.MAV_STATE_STANDBY, 1.0)
    assert stock.alarm_conditions(1.1) == {}


def test_fleet_routes_by_system_id_and_ignores_ground_stations():
    fleet = Fleet(own_sysid=255)
    other = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
    fleet.route(msg(MAV.attitude_encode(0, 0, 0, 0, 0, 0, 0)), 0.0)
    fleet.route(msg(other.attitude_encode(0, 0, 0, 0, 0, 0, 0), other), 0.0)
    fleet.route(msg(GCS.heartbeat_encode(mavlink.MAV_TYPE_GCS, 0, 0, 0, 0), GCS), 0.0)
    third = mavlink.MAVLink(None, srcSystem=42, srcComponent=190)
    fleet.route(msg(third.manual_control_encode(1, 0, 0, 500, 0, 0), third), 0.0)
    fleet.route(msg(third.heartbeat_encode(mavlink.MAV_TYPE_GCS, 0, 0, 0, 0), third), 0.0)
    assert sorted(fleet.vehicles) == [1, 2]
    assert fleet.new == [1, 2]


# ---- alarms ------------------------------------------------------------------------------------

def test_an_alarm_stays_until_acknowledged_even_after_it_cleared():
    board = AlarmBoard()
    raised = board.update("vehicle 1", {"leak": "LEAK"}, 0.0)
    assert [a.key for a in raised] == ["leak"]
    board.update("vehicle 1", {}, 0.1)  # the leak reading went away
    shown = board.unacknowledged()
    assert len(shown) == 1 and not shown[0].active
    assert board.acknowledge() == 1
    assert board.unacknowledged() == []
    assert board.update("vehicle 1", {"leak": "LEAK"}, 0.2), "a new leak raises a new alarm"


def test_a_flapping_threshold_is_debounced_and_a_vehicle_failsafe_never():
    """A pack flapping around BATT_LOW_VOLT (the station's own comparison: 2 Hz, for 20 s)
    raises one alarm, which stays acknowledged once it was; it is a new alarm once it stayed
    away for the debounce.  A vehicle's failsafe that starts again is a new alarm every time,
    at once, acknowledged or not, and over as soon as it ends."""
    board = AlarmBoard()
    low = {"battery": "BATTERY LOW"}
    raised = []
    for k in range(40):
        raised += board.update("vehicle 1", low if k % 2 == 0 else {}, 0.5 * k,
                               debounced={"battery"})
        if k == 5:
            board.acknowledge()
    assert [a.key for a in raised] == ["battery"]
    assert board.alarms[("vehicle 1", "battery")].acknowledged
    later = 19.5 + ALARM_DEBOUNCE_S + 0.5
    assert board.update("vehicle 1", low, later, debounced={"battery"}), "stayed away: news"

    gcs = {"failsafe:1": "FAILSAFE: GCS lost"}
    first = board.update("vehicle 2", gcs, 100.0)
    board.acknowledge()
    changes = board.apply("vehicle 2", {}, 100.5)
    assert changes.ended == changes.over == first, "over at once"
    second = board.update("vehicle 2", gcs, 100.6)  # back within the debounce: news all the same
    assert len(first) == len(second) == 1 and first[0] is not second[0]
    assert second[0].active and not second[0].acknowledged
    board.update("vehicle 2", {}, 101.0)
    assert board.update("vehicle 2", gcs, 121.0), "and 20 s later"


def test_an_alarm_is_over_once_it_stayed_away_for_the_debounce():
    board = AlarmBoard()
    board.update("vehicle 1", {"link": "LINK LOST"}, 0.0, debounced={"link"})
    changes = board.apply("vehicle 1", {}, 1.0)
    assert [a.key for a in changes.ended] == ["link"] and not changes.over
    assert not board.apply("vehicle 1", {}, 1.0 + ALARM_DEBOUNCE_S - 0.1).over
    over = board.apply("vehicle 1", {}, 1.0 + ALARM_DEBOUNCE_S + 0.1).over
    assert [a.key for a in over] == ["link"]
    assert not board.apply("vehicle 1", {}, 30.0).over, "said once"
    assert board.unacknowledged(), "still in the band, cleared, until acknowledged"


def _status(failsafes: int = 0, pack_v: float = 24.0, leak: bool = False):
    return msg(MAV.rov_status_encode(0, 0, 1, failsafes, int(leak), 0, 0, 0, 0, pack_v))


def test_the_feed_debounces_only_the_stations_own_thresholds():
    """By the station's rules (gcs.alarms.AlarmFeed), on the vehicle's time: a leak and a GCS
    loss that come back 0.5 s after they ended are new alarms, though the first was
    acknowledged; the lowest pack flapping around BATT_LOW_VOLT with no battery failsafe from
    the vehicle is one alarm, and so is a link that keeps going silent; the vehicle's own
    battery failsafe (debounced by the vehicle: BATT_CLR_TIMER) is a new alarm each start."""
    from gcs.alarms import AlarmFeed

    board = AlarmBoard()
    feed = AlarmFeed(board, lambda sysid: f"vehicle {sysid}", lambda t: t)
    s = VehicleState(1)
    t = [0.0]

    def send(m, dt: float = 0.5) -> None:
        t[0] += dt
        s.apply(m, t[0])
        feed.after(s, m, t[0])

    def alarms(key: str) -> list[str]:
        return [x.text for x in s.log if x.text.startswith("ALARM " + key)]

    for _ in range(2):  # a leak, acknowledged, then again 0.5 s after it ended
        send(_status(mavlink.ROV_FS_LEAK, leak=True))
        board.acknowledge()
        send(_status())
    send(_status(mavlink.ROV_FS_LEAK, leak=True))
    assert len(alarms("LEAK")) == 3
    assert not board.alarms[("vehicle 1", "leak")].acknowledged
    for k in range(6):  # GCS lost, every other 0.5 s
        send(_status(mavlink.ROV_FS_GCS_LOST if k % 2 == 0 else 0))
    assert len(alarms("FAILSAFE: GCS lost")) == 3
    for k in range(20):  # the pack alone, around 21.8 V
        send(_status(pack_v=21.7 if k % 2 == 0 else 21.9))
    assert len(alarms("BATTERY LOW")) == 1
    for k in range(6):  # the vehicle's battery failsafe, starting three times
        send(_status(mavlink.ROV_FS_BATT_LOW if k % 2 == 0 else 0, pack_v=21.9))
    assert len(alarms("BATTERY LOW")) == 4
    for _ in range(3):  # the link silent for 2 s, then heard again, three times
        t[0] += 2.0
        feed.check(s, t[0])
        send(_status(), 0.1)
    assert len(alarms("LINK LOST")) == 1


def test_an_acknowledged_alarm_that_still_holds_is_not_raised_again():
    board = AlarmBoard()
    board.update("vehicle 1", {"link": "LINK LOST"}, 0.0)
    board.acknowledge()
    assert board.update("vehicle 1", {"link": "LINK LOST: 3 s"}, 1.0) == []
    assert [a.key for a in board.active("vehicle 1")] == ["link"]


# ---- parameters --------------------------------------------------------------------------------

def test_param_check_refuses_out_of_range_with_range_and_unit():
    table = ParamTable()
    assert table.check("FS_GCS_TIMEOUT", 3.0) == 3.0
    with pytest.raises(ParamError, match=r"out of range \[.*\] s"):
        table.check("FS_GCS_TIMEOUT", 1e6)
    with pytest.raises(ParamError, match="not finite"):
        table.check("FS_GCS_TIMEOUT", math.nan)
    with pytest.raises(ParamError, match="not finite"):
        table.check("SOME_NEWER_PARAM", math.inf)


def test_param_file_lines_are_checked_before_anything_is_sent(tmp_path):
    table = ParamTable()
    path = tmp_path / "x.param"
    path.write_text("FS_GCS_TIMEOUT 3\nFS_GCS_TIMEOUT_X 1\nREF_DEPTH_MAX 1e9\nbad line here\n")
    values, problems = table.read_file(path)
    assert values == {"FS_GCS_TIMEOUT": 3.0, "FS_GCS_TIMEOUT_X": 1.0}
    assert len(problems) == 2 and any("REF_DEPTH_MAX" in p for p in problems)


def test_param_set_retries_then_gives_up():
    table = ParamTable()
    table.sent("DEC_PR_KP", 2.0, 0.0)
    resend, lost = table.due(1.1)
    assert resend == [("DEC_PR_KP", 2.0)] and not lost
    table.sent("DEC_PR_KP", 2.0, 1.1)
    table.sent("DEC_PR_KP", 2.0, 2.2)
    resend, lost = table.due(3.5)
    assert lost == ["DEC_PR_KP"] and not table.pending


def test_an_old_param_file_is_sent_by_todays_names_with_notes(tmp_path):
    """A file saved before the failsafe parameters took ArduSub's names: the station sends
    what the vehicle understands today, and says how it read each old value."""
    table = ParamTable()
    path = tmp_path / "old.param"
    path.write_text("FS_GCS_ENABLE 1\nFS_BATT_CRIT_V 20.8\n")
    notes: list[str] = []
    values, problems = table.read_file(path, notes)
    assert problems == [] and values == {"FS_GCS_ENABLE": 4.0, "BATT_CRT_VOLT": 20.8}
    assert len(notes) == 2 and "read as BATT_CRT_VOLT 20.8 V" in notes[1]


def test_a_restarted_autopilot_is_announced_with_its_mode_and_arming():
    """Its board clock begins again: the station says so, with the state it restarted in."""
    s = VehicleState(1)

    def status(t_s: float, mode: int, armed: int):
        s.apply(msg(MAV.rov_status_encode(int(t_s * 1e6), mode, armed, 0, 0, 0, 0, 0, 0, 24.0)),
                t_s)

    status(100.0, mavlink.ROV_MODE_ALT_HOLD, 1)
    status(100.5, mavlink.ROV_MODE_ALT_HOLD, 1)
    assert not any("restarted" in line.text for line in s.log)
    status(1.0, mavlink.ROV_MODE_MANUAL, 0)
    assert [line.text for line in s.log if "restarted" in line.text] == [
        "autopilot 1 restarted (its clock began again): MANUAL, disarmed"]


def test_the_latched_reason_for_the_mode_is_kept_and_shown_with_surface():
    s = VehicleState(1)
    s.apply(msg(MAV.rov_status_encode(5_000_000, mavlink.ROV_MODE_SURFACE, 1, 0, 0, 0, 0, 0, 0,
                                      24.0, 0, 0, 1, mavlink.ROV_CONTROLLER_SURFACE, 3_000,
                                      b"FAILSAFE GCS lost")), 5.0)
    assert s.mode_reason == "FAILSAFE GCS lost"
    s.apply(msg(MAV.rov_status_encode(6_000_000, mavlink.ROV_MODE_MANUAL, 0, 0, 0, 0, 0, 0, 0,
                                      24.0)), 6.0)  # an older autopilot: no reason
    assert s.mode_reason == ""


def test_a_critical_heartbeat_is_an_alarm_only_from_a_vehicle_without_rov_status():
    """Our vehicle details its failsafes in ROV_STATUS, and its 1 Hz heartbeat can still say
    CRITICAL just after one cleared: that lag is no alarm.  A vehicle with only the heartbeat
    (a real ArduSub) gets the generic one."""
    hb = MAV.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                              0, 0, mavlink.MAV_STATE_CRITICAL, 3)
    ardusub = VehicleState(1)
    ardusub.apply(msg(hb), 0.0)
    assert set(ardusub.alarm_conditions(0.1)) == {"critical"}
    ours = VehicleState(2)
    ours.apply(msg(MAV.rov_status_encode(0, 0, 1, 0, 0, 0, 0, 0, 0, 24.0)), 0.0)
    ours.apply(msg(hb), 0.05)
    assert ours.alarm_conditions(0.1) == {}


def test_an_autopilot_restarted_under_a_running_board_is_announced():
    """Only the autopilot restarted (the board, and so ROV_STATUS's clock, ran on): its mode
    is latched anew with the reason "start", after one the pilot or a failsafe chose."""
    s = VehicleState(1)

    def status(t_s: float, mode: int, armed: int, reason: str):
        s.apply(msg(MAV.rov_status_encode(int(t_s * 1e6), mode, armed, 0, 0, 0, 0, 0, 0, 24.0,
                                          0, 0, 0, 0, 0, reason.encode())), t_s)

    status(10.0, mavlink.ROV_MODE_MANUAL, 0, "start")
    status(20.0, mavlink.ROV_MODE_ALT_HOLD, 1, "by GCS")
    assert not any("restarted" in line.text for line in s.log)
    status(30.0, mavlink.ROV_MODE_MANUAL, 0, "start")
    assert [line.text for line in s.log if "restarted" in line.text] == [
        "autopilot 1 restarted: MANUAL, disarmed"]


def test_an_alarm_whose_text_changes_is_shown_anew():
    """LINK LOST counts its age on: the banner must see the new text, without a new alarm."""
    board = AlarmBoard()
    board.update("vehicle 1", {"link": "LINK LOST: nothing heard for 1.5 s"}, 0.0)
    serial = board.serial
    assert board.update("vehicle 1", {"link": "LINK LOST: nothing heard for 4.0 s"}, 2.5) == []
    assert board.serial != serial
    assert [a.text for a in board.shown()] == ["LINK LOST: nothing heard for 4.0 s"]
