"""The failsafes' actions, each parameter value that matters, on the whole vehicle in lockstep
(ArduPilot autotest style): what the operator sets with a PARAM_SET, then the fault, then what
the vehicle does, judged on the simulator's truth.

The default actions (GCS lost → SURFACE, a leak → SURFACE, old sticks → neutral) have their
stories in ``test_autopilot.py``; here are the other values, and SYSID_MYGCS.
"""

from __future__ import annotations

import pytest
from rovtest.autotest import AutoTest

from rovlink.endpoint import Endpoint
from rovlink.protocol import COMP_GCS, mavlink

LQ = 1  # CTL_TYPE
MANUAL, STABILIZE = mavlink.ROV_MODE_MANUAL, mavlink.ROV_MODE_STABILIZE
ALT_HOLD, SURFACE = mavlink.ROV_MODE_ALT_HOLD, mavlink.ROV_MODE_SURFACE
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DEPTH_M = 2.0


@pytest.fixture(scope="module")
def dived_once():
    """Armed in ALT_HOLD (LQ) at 2 m, dived once for the module; tests take a fork."""
    t = AutoTest(seed=11)
    t.run(2.0)
    t.arm()
    assert t.hold_with(LQ) == ACCEPTED
    t.dive_to(DEPTH_M)
    t.wait_depth(DEPTH_M, tol=0.05, hold_s=1.0, timeout_s=20)
    t.clear()
    t.statustexts.clear()
    return t


@pytest.fixture
def dived(dived_once):
    return dived_once.fork()


def _said(t: AutoTest, text: str) -> bool:
    return any(s == text for _, s in t.statustexts)


def _set(t: AutoTest, name: str, value: float) -> None:
    assert t.set_param(name, value) == value, f"{name} {value} refused: {t.statustexts[-2:]}"


def _stays(t: AutoTest, seconds: float, mode: int, armed: bool = True, tol_m: float = 0.1):
    """Step ``seconds``; fail at the first frame the mode, arming or depth is not as told."""
    for _ in range(round(seconds * 100)):
        t.step()
        assert (t.ap.refi.mode, t.ap.armed) == (mode, armed), t.statustexts[-4:]
        assert abs(t.truth_depth() - DEPTH_M) <= tol_m, f"depth {t.truth_depth():.2f} m"


# ---- FS_GCS_ENABLE --------------------------------------------------------------------------


def test_gcs_lost_with_fs_gcs_enable_1_only_warns_and_keeps_holding(dived):
    t = dived
    _set(t, "FS_GCS_ENABLE", 1)
    t.stop_heartbeats()
    t.wait(lambda: _said(t, "FAILSAFE GCS lost"), 3.0, "the GCS-lost warning")
    assert t.ap.failsafes.active & mavlink.ROV_FS_GCS_LOST
    _stays(t, 10.0, ALT_HOLD)
    t.wait(lambda: (hb := t.last("HEARTBEAT")) is not None
           and hb.system_status == mavlink.MAV_STATE_CRITICAL, 1.5, "a CRITICAL heartbeat")


def test_gcs_lost_with_fs_gcs_enable_2_disarms(dived):
    t = dived
    _set(t, "FS_GCS_ENABLE", 2)
    t.stop_heartbeats()
    t.wait(lambda: not t.ap.armed, 3.0, "disarmed after the 2 s GCS timeout")
    assert _said(t, "disarmed: FAILSAFE GCS lost") and t.ap.refi.mode == ALT_HOLD
    t.run(0.1)
    assert t.sim.board.out.codes == [127] * 5 and t.sim.board.out.relays == 0


def test_gcs_lost_with_fs_gcs_enable_3_holds_the_depth_it_is_at(dived):
    """In STABILIZE nothing holds the depth (the slightly buoyant vehicle creeps up); with
    FS_GCS_ENABLE 3 the lost GCS puts it in ALT_HOLD, which holds the depth of that moment."""
    t = dived
    assert t.set_mode(STABILIZE) == ACCEPTED
    _set(t, "FS_GCS_ENABLE", 3)
    t.stop_heartbeats()
    t.wait(lambda: t.ap.refi.mode == ALT_HOLD, 3.0, "ALT_HOLD after the 2 s GCS timeout")
    assert _said(t, "mode ALT_HOLD LQ: FAILSAFE GCS lost") and t.ap.armed
    held = t.truth_depth()
    t.wait_depth(held, tol=0.05, hold_s=10.0, timeout_s=12.0)
    assert t.ap.refi.mode == ALT_HOLD


def test_gcs_lost_with_fs_gcs_enable_3_never_leaves_surface(dived):
    """Surfacing (a leak, the operator) outranks holding: the failsafe leaves SURFACE alone."""
    t = dived
    _set(t, "FS_GCS_ENABLE", 3)
    assert t.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == ACCEPTED
    t.stop_heartbeats()
    t.wait(lambda: _said(t, "FAILSAFE GCS lost"), 3.0, "the GCS-lost warning")
    t.run(1.0)
    assert t.ap.refi.mode == SURFACE and t.truth_depth() < DEPTH_M - 0.1


def test_gcs_lost_with_fs_gcs_enable_3_surfaces_when_no_depth_can_be_held(dived):
    """ALT_HOLD needs a healthy estimator; with one pressure port open and the other stuck it
    has no depth (FS_EKF_ACTION 1 only warns of it, so STABILIZE goes on): the lost GCS
    surfaces the vehicle instead."""
    t = dived
    assert t.set_mode(STABILIZE) == ACCEPTED
    _set(t, "FS_GCS_ENABLE", 3)
    _set(t, "FS_EKF_ACTION", 1)
    t.sim.faults.inject("pressure_open", index=0)
    t.sim.faults.inject("pressure_stuck", index=1)
    t.wait(lambda: _said(t, "FAILSAFE estimator unhealthy: no pressure"), 3.0,
           "the estimator without depth", seen=lambda: t.statustexts[-5:])
    t.stop_heartbeats()
    t.wait(lambda: t.ap.refi.mode == SURFACE, 3.0, "SURFACE after the 2 s GCS timeout")
    assert _said(t, "mode SURFACE: FAILSAFE GCS lost, estimator bad") and t.ap.armed


# ---- FS_PILOT_INPUT -------------------------------------------------------------------------


def _armed_in_manual_with_sticks(seed: int) -> AutoTest:
    t = AutoTest(seed=seed)
    t.run(2.0)
    t.arm()
    for _ in range(50):
        t.manual(x=300)
        t.step()
    assert t.ap.out.codes[0] > 127 and t.ap.refi.mode == MANUAL
    return t


def test_pilot_input_lost_with_fs_pilot_input_2_disarms():
    t = _armed_in_manual_with_sticks(seed=12)
    _set(t, "FS_PILOT_INPUT", 2)
    t.wait(lambda: not t.ap.armed, 1.5, "disarmed after the 1 s pilot timeout")
    assert _said(t, "FAILSAFE pilot input lost") and _said(t, "disarmed: FAILSAFE pilot input lost")


def test_pilot_input_lost_by_default_warns_and_never_disarms():
    t = _armed_in_manual_with_sticks(seed=12)
    t.wait(lambda: _said(t, "FAILSAFE pilot input lost"), 1.5, "the pilot-lost warning")
    t.run(3.0)
    assert t.ap.armed and t.ap.out.codes == [127] * 5


def test_fs_pilot_input_2_does_not_disarm_in_alt_hold_flown_by_references(dived):
    """ALT_HOLD holds on its own and is flown here by ROV_LQ_REF alone, with no MANUAL_CONTROL
    ever: that silence is no failsafe, whatever FS_PILOT_INPUT says."""
    t = dived
    _set(t, "FS_PILOT_INPUT", 2)
    _stays(t, 3.0, ALT_HOLD)
    assert not t.ap.failsafes.active & mavlink.ROV_FS_PILOT_LOST


def test_old_sticks_stop_moving_the_references_in_alt_hold(dived):
    """With LQ, a held stick moves the depth reference; when the sticks stop coming it stops
    there (neutral after FS_PILOT_TIMEOUT), instead of diving on to REF_DEPTH_MAX."""
    t = dived
    for _ in range(50):  # 0.5 s of full down
        t.manual(z=0)
        t.step()
    deeper = t.ap.refi.refs.depth
    assert deeper > DEPTH_M + 0.05
    stale_s = t.ap.params["FS_PILOT_TIMEOUT"] + 0.05
    t.run(stale_s)
    stopped = t.ap.refi.refs.depth
    t.run(2.0)
    assert t.ap.refi.refs.depth == stopped <= deeper + t.ap.params["REF_SPEED_MAX"] * stale_s


# ---- FS_LEAK_ENABLE -------------------------------------------------------------------------


def test_leak_with_fs_leak_enable_1_only_warns(dived):
    t = dived
    _set(t, "FS_LEAK_ENABLE", 1)
    t.sim.faults.inject("leak")
    t.wait(lambda: _said(t, "FAILSAFE LEAK"), 0.5, "the LEAK alarm")
    _stays(t, 5.0, ALT_HOLD)


def test_leak_with_fs_leak_enable_0_is_not_even_an_alarm(dived):
    t = dived
    _set(t, "FS_LEAK_ENABLE", 0)
    t.sim.faults.inject("leak")
    _stays(t, 2.0, ALT_HOLD)
    assert not any("LEAK" in s for _, s in t.statustexts) and t.ap.frame.leak


# ---- BATT_FS_CRT_ACT ------------------------------------------------------------------------


@pytest.mark.parametrize("action, mode, armed, said", [
    (0, ALT_HOLD, True, "battery critical: surface soon"),
    (2, ALT_HOLD, False, "disarmed: FAILSAFE battery critical"),
    (3, SURFACE, True, "mode SURFACE: FAILSAFE battery critical"),
], ids=["0 warn", "2 disarm", "3 surface (default)"])
def test_battery_critical_does_what_batt_fs_crt_act_says(dived, action, mode, armed, said):
    """One pack drops 5 V (below BATT_CRT_VOLT, 21.2 V): the lowest pack decides."""
    t = dived
    if action != t.ap.params["BATT_FS_CRT_ACT"]:
        _set(t, "BATT_FS_CRT_ACT", action)
    t.sim.faults.inject("battery_drop", index=4, value=5.0)
    t.wait(lambda: t.ap.failsafes.active & mavlink.ROV_FS_BATT_CRIT, 1.0, "battery critical")
    t.wait(lambda: _said(t, said), 0.5, repr(said), seen=lambda: t.statustexts[-4:])
    assert (t.ap.refi.mode, t.ap.armed) == (mode, armed)


# ---- SYSID_MYGCS ----------------------------------------------------------------------------


def test_heartbeats_of_another_system_do_not_keep_the_gcs_failsafe_off(dived):
    """SYSID_MYGCS 200: the test station (system 255) still beats every second, and may still
    set parameters, but the vehicle counts it as lost and surfaces; heartbeats from 200 would
    have kept it diving."""
    t = dived
    other = dived.fork()
    for vehicle in (t, other):
        _set(vehicle, "SYSID_MYGCS", 200)
    station_200 = Endpoint(other.gcs.transport, 200, COMP_GCS)
    t.wait(lambda: t.ap.refi.mode == SURFACE, 3.0, "SURFACE: 255's heartbeats do not count")
    for frame in range(300):
        if frame % 100 == 0:  # once a second, from the first frame on
            station_200.send(station_200.mav.heartbeat_encode(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                mavlink.MAV_STATE_ACTIVE))
        other.step()
        assert other.ap.refi.mode == ALT_HOLD, "system 200's heartbeats should count"


def test_manual_control_of_another_system_is_ignored_and_counted():
    """Armed in MANUAL with SYSID_MYGCS 200: full ahead from system 255 moves no motor, is
    counted and said once; the same sticks from system 200 drive."""
    t = AutoTest(seed=13)
    t.run(2.0)
    t.arm()
    _set(t, "SYSID_MYGCS", 200)
    station_200 = Endpoint(t.gcs.transport, 200, COMP_GCS)
    t.statustexts.clear()
    for _ in range(100):
        t.manual(x=800)
        t.step()
        assert t.ap.out.codes == [127] * 5 and t.sim.board.out.codes == [127] * 5
    assert t.ap.counters.not_my_gcs == 100
    ignored = [s for _, s in t.statustexts if "ignored" in s]
    assert ignored == ["MANUAL_CONTROL from 255 ignored: SYSID_MYGCS 200"]
    t.gcs.send(t.gcs.mav.rov_motor_manual_encode(1, 1, [0.5] * 5))
    for _ in range(20):
        station_200.send(station_200.mav.manual_control_encode(1, 800, 0, 500, 0, 0, 0, 0, 0))
        t.step()
    assert t.ap.counters.not_my_gcs == 101
    assert t.ap.out.codes[0] > 150 and t.ap.out.codes[3:] == [127, 127]  # sticks, not sliders


def test_an_autopilot_started_before_its_station_raises_no_alarm():
    """The README's recipe starts the autopilot first: until a GCS is heard there is no GCS
    failsafe (ArduSub's rule), so no "FAILSAFE GCS lost" and no CRITICAL heartbeat; a station
    closing while the vehicle is disarmed is none either."""
    t = AutoTest(seed=21)
    t.heartbeats = False
    t.run(5.0)
    assert not t.ap.failsafes.active & mavlink.ROV_FS_GCS_LOST
    assert not any("GCS lost" in text for _, text in t.statustexts)
    assert t.last("HEARTBEAT").system_status == mavlink.MAV_STATE_STANDBY
    t.heartbeats = True
    t.run(1.5)
    t.stop_heartbeats()
    t.run(4.0)
    assert not any("GCS lost" in text for _, text in t.statustexts)
