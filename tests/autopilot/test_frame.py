"""The frame stepper: one set of rules for the node, ``rov reestimate`` and sysid."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from autopilot.frame import FIRST_DT_S, Change, FrameStepper, sent_codes
from autopilot.lockstep import Lockstep
from autopilot.offline.reestimate import reestimate
from rovcore.kinematics import euler_floats
from rovcore.model import Motors
from rovcore.params import ParamRegistry
from rovcore.vehicle import Vehicle
from rovlink.protocol import COMP_BOARD, MOTOR_STOP_CODE, mavlink
from rovlink.tlog import TlogReader

VEHICLE = Vehicle.load()
LEVEL_IMU = ((0, 0, -4096), (0, 0, 0), (300, 30, 950))  # MPU-6000 ±8 g counts, HMC5883L counts


def _analog(pressure=(200, 210), leak=10, battery=(800,) * 6):
    return SimpleNamespace(pressure=pressure, leak=leak, battery=battery)


# ---- the rules, one by one -------------------------------------------------------------------


def test_the_frame_interval_rule():
    fs = FrameStepper(ParamRegistry(), VEHICLE)
    assert fs.step(5.0, *LEVEL_IMU).dt_s == FIRST_DT_S  # the first frame
    assert fs.step(5.02, *LEVEL_IMU).dt_s == pytest.approx(0.02)
    assert fs.step(6.0, *LEVEL_IMU).dt_s == pytest.approx(0.02)  # a 0.98 s jump: not believed
    assert fs.step(5.5, *LEVEL_IMU).dt_s == pytest.approx(0.02)  # backwards: not believed
    assert fs.step(5.51, *LEVEL_IMU).dt_s == pytest.approx(0.01)


def test_before_the_first_analog_frame_nothing_is_read_and_the_motors_run_at_nominal_volts():
    fs = FrameStepper(ParamRegistry(), VEHICLE)
    fs.sent([200, 127, 127, 127, 127], relays=0b111)
    f = fs.step(1.0, *LEVEL_IMU)
    assert f.battery_v == () and math.isnan(f.battery_min_v) and not f.leak
    assert all(math.isnan(p) for p in f.pressure_pa)
    assert math.isnan(f.estimate.v_bus_v) and not f.healthy
    ref = Motors(VEHICLE)
    ref.update([200, 127, 127, 127, 127], VEHICLE.v_bus, FIRST_DT_S)
    assert fs.motors.volts == ref.volts


def test_analog_counts_become_si_and_drive_the_next_frames_motors():
    params = ParamRegistry()
    fs = FrameStepper(params, VEHICLE)
    f = fs.step(1.0, *LEVEL_IMU, analog=_analog(battery=(800, 790, 805, 800, 799, 801),
                                                leak=900))
    pack_v = params["ADC_VREF"] / 1023.0 * params["BATT_DIVIDER"]
    assert f.battery_v == tuple(c * pack_v for c in (800, 790, 805, 800, 799, 801))
    assert f.battery_min_v == 790 * pack_v and f.estimate.v_bus_v == 805 * pack_v
    assert f.leak  # 900 counts is 4.4 V, above LEAK_V_WET
    fs.sent([60, 127, 127, 127, 127], relays=0b111)
    fs.step(1.01, *LEVEL_IMU, analog=_analog())
    ref = Motors(VEHICLE)
    ref.update([MOTOR_STOP_CODE] * 5, VEHICLE.v_bus, FIRST_DT_S)
    ref.update([60, 127, 127, 127, 127], 805 * pack_v, 1.01 - 1.0)  # the bus of the frame before
    assert fs.motors.volts == ref.volts


def test_a_motor_whose_relay_is_off_gets_a_stop():
    assert sent_codes([200, 10, 20, 30, 40], relays=0b101) == [200, 127, 127, 30, 40]
    fs = FrameStepper(ParamRegistry(), VEHICLE)
    fs.sent([200, 10, 20, 30, 40], relays=0b000)
    fs.step_motors(1.0)
    assert fs.motors.volts == [0.0] * 5


def test_a_reversed_motor_is_modelled_in_the_vehicle_files_sense():
    """With MOT1_DIRECTION = -1 the wire carries the mirrored code; the motor model negates
    that driver voltage back, so the surge force is the one the unmirrored code gives (to
    within a code's rounding) and the effort, which goes with the current, is unchanged."""
    params = ParamRegistry()
    plain, reversed_ = FrameStepper(params, VEHICLE), FrameStepper(ParamRegistry(), VEHICLE)
    reversed_.params.set("MOT1_DIRECTION", -1)
    logical = [200, 127, 127, 127, 127]
    plain.sent(logical, relays=0b111)
    reversed_.sent(reversed_.directions.wire(logical), relays=0b111)
    assert reversed_.directions.wire(logical)[0] == 55
    for t in (1.0, 1.01, 1.02):
        plain.step_motors(t)
        reversed_.step_motors(t)
    assert reversed_.motors.volts[0] == pytest.approx(plain.motors.volts[0], rel=0.01)
    assert plain.motors.volts[0] > 2.0  # the motor did speed up (the 0.1 s lag)
    assert reversed_.motors.effort[0] == pytest.approx(plain.motors.effort[0], rel=0.03)


def test_a_change_is_made_between_frames_and_a_frames_calibrations_come_with_it():
    params = ParamRegistry()
    stepper = FrameStepper(params, VEHICLE)
    at_rest = ((0, 0, -8192), (0, 0, 0), (300, 30, 950))  # 1 g at the default 8192 LSB/g
    stepper.apply(Change("level", value=3))  # three samples at rest
    results = [stepper.step(0.01 * (k + 1), *at_rest).calibrations for k in range(5)]
    assert [len(r) for r in results] == [0, 0, 0, 1, 0]  # aligned first, then three samples
    assert results[3][0].kind == "level" and "EKF_ACC_BY" in results[3][0].values
    stepper.apply(Change("param", "EKF_MAG_NSE", 0.2))
    assert params["EKF_MAG_NSE"] == 0.2
    for bad in (Change("level", value=-1), Change("surface", value=math.nan),
                Change("param", "NO_SUCH", 1.0), Change("param", "EKF_MAG_NSE", 1e9),
                Change("spin", value=1)):
        with pytest.raises(ValueError):
            stepper.apply(bad)
    assert params["EKF_MAG_NSE"] == 0.2


def test_the_node_logs_a_frames_command_before_the_next_frame_whatever_one_read_brings(tmp_path):
    """Two board frames in one read (a node running late): the tlog still has the first
    frame's motor command (and so whatever the node logged while handling that frame, its
    change records too) before the second frame."""
    path = tmp_path / "late.tlog"
    loop = Lockstep(gcs_log=False, tlog=path)
    loop.run(0.5)
    loop.sim.step()
    loop.sim.step()  # both frames wait in the board link
    assert loop.ap.process_board() == 2
    loop.close()
    kinds = [m.get_type() for _, m in TlogReader(path, only={
        mavlink.MAVLINK_MSG_ID_RAW_IMU, mavlink.MAVLINK_MSG_ID_ROV_MOTOR_COMMAND})
        if m.get_type() != "RAW_IMU" or m.get_srcComponent() == COMP_BOARD]
    assert kinds[-4:] == ["RAW_IMU", "ROV_MOTOR_COMMAND"] * 2
    assert kinds == ["RAW_IMU", "ROV_MOTOR_COMMAND"] * (len(kinds) // 2)


# ---- the node and rov reestimate: the same numbers, bit for bit --------------------------------


def _fly(path, hide_analog_s: float = 0.0, gap_s: float = 0.0, bad_check_every: int = 0):
    """A lockstep dive logged to ``path``; returns the node's estimate of every frame.

    ``hide_analog_s``: the board sends no ROV_BOARD_ANALOG for that long (a late ADC);
    ``bad_check_every``: every so many frames the ANALOG's check is wrong (damage that passed
    the CRC-16 by chance)."""
    loop = Lockstep(gcs_log=False, tlog=path)
    if hide_analog_s or bad_check_every:
        ep = loop.sim.board.ep
        send_values = ep.send_values
        sent = [0]
        analog_id = mavlink.MAVLINK_MSG_ID_ROV_BOARD_ANALOG.to_bytes(3, "little")

        def damaged(packer, *values):
            # which message: its id, bytes 7-9 of a MAVLink 2 header (packing sends nothing)
            if packer(ep.mav, *values)[7:10] == analog_id:
                if loop.t < hide_analog_s:
                    return
                sent[0] += 1
                if bad_check_every and sent[0] % bad_check_every == 0:
                    values = (*values[:-1], values[-1] ^ 1)
            send_values(packer, *values)

        ep.send_values = damaged
    node: list = []

    def run(seconds):
        for _ in range(round(seconds * loop.sim.config.loop_hz)):
            frames = loop.ap.counters.frames
            loop.step()
            if loop.ap.counters.frames != frames:
                node.append(loop.ap.frame.estimate)

    run(1.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, ctl_type=1)
    loop.gcs.send(loop.gcs.mav.rov_lq_ref_encode(1, 1, math.nan, math.nan, 1.0, 0.0, 0.5, 0.3, 0))
    run(1.0)
    if gap_s:
        loop.sim.faults.inject("link_tx_drop", gap_s)
    run(1.5)
    loop.close()
    return node


@pytest.mark.parametrize("case", ["plain", "late_analog", "gap", "bad_check"])
def test_reestimate_reproduces_the_node_bit_for_bit(tmp_path, case):
    path = tmp_path / f"{case}.tlog"
    node = _fly(path, hide_analog_s=0.3 if case == "late_analog" else 0.0,
                gap_s=0.7 if case == "gap" else 0.0,
                bad_check_every=7 if case == "bad_check" else 0)
    if case == "late_analog":  # a RAW_IMU without its ANALOG closes no frame: none stepped
        assert node[0].t_s >= 0.3 and math.isfinite(node[0].depth_m)
    if case == "bad_check":  # one frame in 7 refused, by the node and by the replay alike
        assert len(node) == pytest.approx(3.5 * 100 * 6 / 7, abs=3)
    if case == "gap":
        t = np.array([e.t_s for e in node])
        assert np.diff(t).max() > 0.5  # the log does have the gap
    result = reestimate(path)
    s = result.series
    assert result.frames == len(node)
    columns = {"t": "t_s", "roll": "roll_rad", "pitch": "pitch_rad", "yaw": "yaw_rad",
               "depth": "depth_m", "depth_sd": "depth_sd_m"}
    for key, field in columns.items():
        np.testing.assert_array_equal(s[key], np.array([getattr(e, field) for e in node]),
                                      err_msg=key)
    np.testing.assert_array_equal(s["q"], np.array([e.quat_nb for e in node]))
    # And what the node logged (ROV_STATE, float32 on the wire) is the same estimate.
    states = TlogReader(path, only={mavlink.MAVLINK_MSG_ID_ROV_STATE})
    logged = [(m.time_usec, m.q) for _, m in states if m.source == mavlink.ROV_STATE_ESTIMATE]
    by_t = {round(t * 1e6): i for i, t in enumerate(s["t"])}
    assert len(logged) > 50
    for t_us, q in logged:
        i = by_t[t_us]
        np.testing.assert_array_equal(np.float32(q), np.float32(s["q"][i]))


def test_a_full_strafe_is_sway_not_roll():
    """The laterals' sway force, from the motor model, drives the estimator's sway model: a
    full strafe's acceleration is not read as roll. Without it the tilt was reset 0.5 s in,
    4° off, the estimator failsafe left ALT_HOLD, and the wrong roll turned the compass's
    heading by 17° (reset too)."""
    loop = Lockstep(gcs_log=False, seed=3, start_pos_ned=(0.0, 0.0, 2.0))
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, 1)
    loop.run(5.0)
    n_said = len(loop.statustexts)
    roll_err_deg, lateral_push = [], []
    for k in range(800):  # 2 s to starboard, 2 s to port, twice
        sway = 1000 if (k // 200) % 2 == 0 else -1000
        loop.gcs.send(loop.gcs.mav.manual_control_encode(1, 0, sway, 500, 0, 0))
        loop.step()
        lateral_push.append(min(abs(c - 127) for c in loop.ap.out.codes[1:3]))
        roll_true = euler_floats(loop.sim.last_truth.q)[0]
        roll_err_deg.append(math.degrees(loop.ap.est.roll_rad - roll_true))
    assert max(lateral_push) > 100  # both laterals push hard
    health = loop.ap.stepper.ekf.health
    assert health.tilt_resets == health.yaw_resets == 0
    assert loop.ap.refi.mode == mavlink.ROV_MODE_ALT_HOLD
    assert not [x for _, x in loop.statustexts[n_said:] if x.startswith("FAILSAFE")]
    assert max(map(abs, roll_err_deg)) < 1.0
