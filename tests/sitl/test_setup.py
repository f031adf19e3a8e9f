"""Setting a vehicle up from a ground station, as stories in lockstep: thruster directions
(MOTn_DIRECTION), the motor test (MAV_CMD_DO_MOTOR_TEST) and the compass calibration
(MAV_CMD_DO_START_MAG_CAL and its MAG_CAL_PROGRESS / MAG_CAL_REPORT).

Every wait is in simulated time with a tolerance and a timeout (``tests/rovtest/autotest.py``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from rovtest.autotest import AutoTest, Timeout
from rovtest.turns import HandTurns, turn_by_hand

from autopilot.motor_test import MAX_RUN_S
from control.allocation import reversed_code
from control.types import Pilot
from rovcore.params import ParamRegistry
from rovcore.vehicle import Vehicle
from rovlink.protocol import MOTOR_RELAY, mavlink, pwm_of_code
from sitl.sensors import SensorConfig

ACCEPTED, DENIED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
UNSUPPORTED, FAILED = mavlink.MAV_RESULT_UNSUPPORTED, mavlink.MAV_RESULT_FAILED
REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
MOTOR_TEST = mavlink.MAV_CMD_DO_MOTOR_TEST
PERCENT, PWM = mavlink.MOTOR_TEST_THROTTLE_PERCENT, mavlink.MOTOR_TEST_THROTTLE_PWM
START_CAL, ACCEPT_CAL = mavlink.MAV_CMD_DO_START_MAG_CAL, mavlink.MAV_CMD_DO_ACCEPT_MAG_CAL
CANCEL_CAL = mavlink.MAV_CMD_DO_CANCEL_MAG_CAL
STOPPED = [127] * 5
VEHICLE = Vehicle.load()
ZF = VEHICLE.thruster_index("zf")
#: The mode that holds a depth: ALT_HOLD once the modes have ArduSub's numbers, STABILIZE_LQ
#: before; the story is the same in either.
HOLD = getattr(mavlink, "ROV_MODE_ALT_HOLD", None)
HOLD = HOLD if HOLD is not None else mavlink.ROV_MODE_STABILIZE_LQ


def wired_backwards(index: int) -> Vehicle:
    """The truth model with thruster ``index`` pushing the other way for a positive code (its
    leads or its propeller swapped): what the SITL then simulates."""
    dirs = np.array(VEHICLE.thruster_dir)
    dirs[index] *= -1.0
    return dataclasses.replace(VEHICLE, thruster_dir=dirs, source="zf wired backwards")


# ---- thruster directions ----------------------------------------------------------------------


def test_a_thruster_wired_backwards_holds_depth_once_its_direction_is_reversed():
    """The fore vertical thruster is wired backwards in the simulated vehicle and
    MOT4_DIRECTION = -1 says so: the vehicle dives and holds 2 m, and every ROV_MOTOR_COMMAND
    carries that motor's code mirrored about 127 (what the controller asked, reversed), as
    SERVO_OUTPUT_RAW reports it."""
    params = ParamRegistry()
    params.set("MOT4_DIRECTION", -1)
    t = AutoTest(params, seed=2, truth_vehicle=wired_backwards(ZF))
    t.run(2.0)
    t.arm()
    assert t.set_mode(HOLD) == ACCEPTED
    t.dive_to(2.0, timeout_s=30)
    t.wait_depth(2.0, tol=0.05, hold_s=5, timeout_s=30)
    for _ in range(50):
        sent = list(t.ap.codes_sent)
        t.step()  # the board applies what was sent in the frame before
        assert t.sim.board.out.codes == sent
        asked, sent = t.ap.out.codes, t.ap.codes_sent
        assert sent[ZF] == reversed_code(VEHICLE, asked[ZF]) and sent[:ZF] == asked[:ZF]
        assert sent[ZF] != asked[ZF] or asked[ZF] == 127
    t.wait(lambda: (m := t.last("SERVO_OUTPUT_RAW")) is not None
           and m.time_usec == t.ap.t_us & 0xFFFFFFFF, 1.0, "a SERVO_OUTPUT_RAW of this frame")
    pwm = t.last("SERVO_OUTPUT_RAW").servo4_raw
    assert pwm == round(1500 + 400 * (t.ap.codes_sent[ZF] - 127) / 128)


def test_a_thruster_wired_backwards_without_its_direction_cannot_hold_depth():
    """The same vehicle with MOT4_DIRECTION left at 1: the fore vertical pushes the wrong way,
    the vehicle pitches far over and never reaches 2 m (so the story above can fail)."""
    t = AutoTest(seed=2, truth_vehicle=wired_backwards(ZF))
    t.run(2.0)
    t.arm()
    assert t.set_mode(HOLD) == ACCEPTED
    pitch_deg: list[float] = []
    step = t.step

    def logged_step() -> None:
        step()
        pitch_deg.append(t.truth_euler_deg()[1])

    t.step = logged_step
    with pytest.raises(Timeout):
        t.dive_to(2.0, timeout_s=15)
    # it tumbles (between ±90° here), so judge the whole attempt, not its last frame
    assert max(abs(p) for p in pitch_deg) > 20.0


# ---- the motor test ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ready_once():
    """A disarmed vehicle, its estimator healthy, no failsafe, a GCS beating: never stepped
    afterwards; tests get a fork of it (``ready``)."""
    t = AutoTest(seed=7)
    t.wait(lambda: t.ap.frame.healthy and not t.ap.failsafes.active, 5.0, "healthy, no failsafe")
    t.run(0.5)
    t.clear()
    t.statustexts.clear()
    return t


@pytest.fixture
def ready(ready_once):
    return ready_once.fork()


def board_out(t: AutoTest) -> tuple[list[int], int]:
    """What the board drives now: its codes and relays."""
    return list(t.sim.board.out.codes), t.sim.board.out.relays


def test_a_motor_test_spins_one_motor_at_its_code_for_its_time_then_stops(ready):
    """zf at code 160 (sent as its exact PWM) for 3 s: the board drives zf alone, on its own
    relay, for 3 s of board time, every other motor at 127; STATUSTEXTs say so and say done;
    SERVO_OUTPUT_RAW shows the code; then everything is off again."""
    t = ready
    assert t.command(MOTOR_TEST, ZF + 1, PWM, pwm_of_code(160), 3, 0, 0) == ACCEPTED
    testing = [127] * 5
    testing[ZF] = 160
    t.wait(lambda: board_out(t) == (testing, 1 << MOTOR_RELAY[ZF]), 0.1, "zf alone at 160",
           seen=lambda: board_out(t))
    frames = 0
    while board_out(t) == (testing, 1 << MOTOR_RELAY[ZF]):
        frames += 1
        t.step()
        assert t.t < 10, "the test never ended"
    assert abs(frames - 3.0 * t.sim.config.loop_hz) <= 2, f"ran {frames} frames, not 3 s"
    assert board_out(t) == (STOPPED, 0)
    texts = [text for _, text in t.statustexts]
    assert "motor test: zf at code 160 for 3 s" in texts and "motor test done" in texts
    servo = [m for m in t.received if m.get_type() == "SERVO_OUTPUT_RAW"]
    assert any(m.servo4_raw == round(pwm_of_code(160)) and m.servo1_raw == 1500 for m in servo)
    assert not t.ap.armed


def test_a_second_station_runs_a_motor_test_and_its_ack_is_addressed_to_it(ready):
    """A station that is not SYSID_MYGCS (a laptop beside the pilot's, system 201) beats and
    asks for a motor test: it runs, on that station's heartbeats. Only SYSID_MYGCS's were
    recorded, so it was refused "no heartbeat from GCS 201"; and every COMMAND_ACK went to
    system 0, so neither station knew whose command was answered."""
    t = ready
    laptop = mavlink.MAVLink(None, srcSystem=201, srcComponent=190)
    t.gcs.transport.write(laptop.heartbeat_encode(mavlink.MAV_TYPE_GCS,
                                                  mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                                  mavlink.MAV_STATE_ACTIVE).pack(laptop))
    t.step()
    t.clear()
    t.gcs.transport.write(laptop.command_long_encode(1, 1, MOTOR_TEST, 0, ZF + 1, PWM,
                                                     pwm_of_code(160), 1, 0, 0, 0).pack(laptop))
    t.wait(lambda: t.last("COMMAND_ACK") is not None, 0.1, "an ACK")
    ack = t.last("COMMAND_ACK")
    assert (ack.result, ack.target_system, ack.target_component) == (ACCEPTED, 201, 190)
    t.wait(lambda: board_out(t)[0][ZF] == 160, 0.1, "zf at 160")
    assert t.command(mavlink.MAV_CMD_DO_SET_RELAY, 3, 1) == ACCEPTED  # the pilot's station
    assert t.last("COMMAND_ACK").target_system == t.gcs.mav.srcSystem


def test_termination_disarms_as_a_disarm_does_and_ends_the_input_hold(ready):
    """MAV_CMD_DO_FLIGHTTERMINATION stops the motors and disarms through the one disarm path:
    it set ``armed`` itself, and an input hold set before stayed for the next dive."""
    t = ready
    t.arm()
    t.ap.buttons.hold, t.ap.buttons.hold_engaged = Pilot(surge=0.5), True
    assert t.command(mavlink.MAV_CMD_DO_FLIGHTTERMINATION, 1) == ACCEPTED
    assert not t.ap.armed
    assert (t.ap.buttons.hold, t.ap.buttons.hold_engaged) == (Pilot(), False)
    assert "TERMINATED: motors stopped, disarmed" in [text for _, text in t.statustexts]


def test_percent_throttle_and_a_sequence_of_motors(ready):
    """MAVProxy's ``motortest 2 0 30 2 2``: 30 % is code 165 (127 + 0.3 × 128), for 2 s on yf,
    then 2 s on yr, on their relay; -50 % is code 64 (127 - 0.5 × 127, rounded)."""
    t = ready
    assert t.command(MOTOR_TEST, 2, PERCENT, 30, 2, 2, 0) == ACCEPTED
    seen = []
    while not any(text == "motor test done" for _, text in t.statustexts):
        codes, relays = board_out(t)
        if codes != STOPPED and (not seen or seen[-1] != (codes, relays)):
            seen.append((codes, relays))
        t.step()
        assert t.t < 10, "the sequence never ended"
    relay = 1 << MOTOR_RELAY[1]
    assert seen == [([127, 165, 127, 127, 127], relay), ([127, 127, 165, 127, 127], relay)]
    assert t.command(MOTOR_TEST, 1, PERCENT, -50, 1, 0, 0) == ACCEPTED
    t.wait(lambda: board_out(t)[0][0] == 64, 0.1, "T at code 64")


def test_a_motor_test_goes_through_the_motor_direction(ready):
    """With MOT1_DIRECTION = -1 the test's code 160 goes out mirrored (94), and the STATUSTEXT
    says both: the operator asks for "forward" whichever way the thruster is wired."""
    t = ready
    t.ap.set_param("MOT1_DIRECTION", -1)
    assert t.command(MOTOR_TEST, 1, PWM, pwm_of_code(160), 1, 0, 0) == ACCEPTED
    t.wait(lambda: board_out(t)[0] == [94, 127, 127, 127, 127], 0.1, "T at 94 on the wire")
    assert ("motor test: T at code 160 for 1 s (reversed: 94)"
            in [text for _, text in t.statustexts])


def _stop_by_gcs(t):
    assert t.command(MOTOR_TEST, 1, PERCENT, 0, 3, 0, 0) == ACCEPTED  # throttle 0


def _stop_by_pwm_zero(t):
    assert t.command(MOTOR_TEST, 1, PWM, 0, 0, 0, 0) == ACCEPTED


def _stop_by_silence(t):
    t.stop_heartbeats()


def _stop_by_silence_without_failsafe(t):
    t.ap.set_param("FS_GCS_ENABLE", 0)  # the failsafe is off: the test still needs its GCS
    t.stop_heartbeats()


def _stop_by_arming(t):
    t.arm()


def _stop_by_leak(t):
    t.sim.faults.inject("leak")


def _stop_by_termination(t):
    assert t.command(mavlink.MAV_CMD_DO_FLIGHTTERMINATION, 1) == ACCEPTED


def _stop_by_a_refused_command(t):
    assert t.command(MOTOR_TEST, 9, PWM, 1600, 3, 0, 0) == DENIED


@pytest.mark.parametrize("stop, why, within_s", [
    (_stop_by_gcs, "by the GCS", 0.05),
    (_stop_by_pwm_zero, "by the GCS", 0.05),
    # FS_GCS_TIMEOUT after the last beat; disarmed, that is no failsafe (ArduSub's rule)
    (_stop_by_silence, "GCS 255 went silent", 3.1),
    (_stop_by_silence_without_failsafe, "GCS 255 went silent", 3.1),
    (_stop_by_arming, "arming", 0.05),
    (_stop_by_leak, "FAILSAFE LEAK", 0.1),
    (_stop_by_termination, "terminated", 0.05),
    (_stop_by_a_refused_command, "a refused motor-test command", 0.05),
], ids=["throttle0", "pwm0", "gcs-silent", "gcs-silent-no-failsafe", "arming", "failsafe",
        "termination", "refused"])
def test_a_motor_test_stops_at_once_when_its_confirmation_goes(ready, stop, why, within_s):
    """The test runs only as long as it stays confirmed (autopilot/motor_test.py): a
    throttle-0 command, the GCS falling silent, arming, a failsafe, termination or a refused
    motor-test command stop it at once — zf's code back to 127 — and a STATUSTEXT says why."""
    t = ready
    assert t.command(MOTOR_TEST, ZF + 1, PWM, 1700, MAX_RUN_S, 0, 0) == ACCEPTED
    t.wait(lambda: board_out(t)[0][ZF] != 127, 0.1, "zf running")
    start = t.t
    stop(t)
    t.wait(lambda: board_out(t)[0][ZF] == 127 and not t.ap.motor_test.running, within_s + 0.05,
           f"zf stopped ({why})", seen=lambda: board_out(t))
    assert t.t - start < MAX_RUN_S / 2  # stopped, not run out
    assert f"motor test stopped: {why}" in [text for _, text in t.statustexts]


@pytest.mark.parametrize("params, result, reason", [
    ((0, PWM, 1600, 3, 0, 0), DENIED, "no motor 0"),
    ((6, PWM, 1600, 3, 0, 0), DENIED, "no motor 6"),
    ((1.5, PWM, 1600, 3, 0, 0), DENIED, "no motor 1.5"),
    ((1, mavlink.MOTOR_TEST_THROTTLE_PILOT, 50, 3, 0, 0), UNSUPPORTED, "PILOT"),
    ((1, mavlink.MOTOR_TEST_COMPASS_CAL, 50, 3, 0, 0), UNSUPPORTED, "COMPASS_CAL"),
    ((1, 7, 50, 3, 0, 0), DENIED, "no throttle type 7"),
    ((1, PWM, 2500, 3, 0, 0), DENIED, "PWM 2500"),
    ((1, PWM, 900, 3, 0, 0), DENIED, "PWM 900"),
    ((1, PERCENT, 150, 3, 0, 0), DENIED, "150 %"),
    ((1, PERCENT, math.nan, 3, 0, 0), DENIED, "not finite"),
    ((1, PWM, 1600, 0, 0, 0), DENIED, "timeout 0 s"),
    ((1, PWM, 1600, 11, 0, 0), DENIED, "timeout 11 s"),
    ((1, PWM, 1600, math.inf, 0, 0), DENIED, "not finite"),
    ((1, PWM, 1600, 3, math.nan, 0), DENIED, "not finite"),
    ((4, PWM, 1600, 3, 3, 0), DENIED, "past motor 5"),
    ((1, PWM, 1600, 3, 0, 5), DENIED, "no test order 5"),
], ids=lambda v: None if isinstance(v, tuple | int) else str(v))
def test_a_bad_motor_test_is_refused_counted_said_and_moves_no_motor(ready, params, result,
                                                                      reason):
    t = ready
    refused = t.ap.counters.commands_refused
    assert t.command(MOTOR_TEST, *params) == result
    for _ in range(50):
        t.step()
        assert board_out(t) == (STOPPED, 0)
    assert t.ap.counters.commands_refused == refused + 1
    assert any(reason in text for _, text in t.statustexts), t.statustexts


def test_a_motor_test_is_refused_armed_failing_or_unheard_and_moves_no_motor(ready):
    """Armed (MANUAL, neutral sticks), a failsafe active, or from a station whose heartbeat the
    vehicle has never heard: refused with the reason, counted, and no code leaves 127."""
    t = ready
    refused = t.ap.counters.commands_refused
    stranger = mavlink.MAVLink(None, srcSystem=200, srcComponent=190)  # sends no HEARTBEAT
    t.gcs.transport.write(stranger.command_long_encode(1, 1, MOTOR_TEST, 0, 1, PWM, 1700, 3,
                                                       0, 0, 0).pack(stranger))
    t.wait(lambda: t.last("COMMAND_ACK") is not None, 0.1, "an ACK")
    assert t.last("COMMAND_ACK").result == DENIED
    t.sim.faults.inject("leak")
    t.wait(lambda: t.ap.failsafes.active, 0.5, "the leak failsafe")
    assert t.command(MOTOR_TEST, 1, PWM, 1700, 3, 0, 0) == DENIED
    t.sim.faults.clear()
    t.wait(lambda: not t.ap.failsafes.active, 1.0, "the leak cleared")
    t.arm()
    assert t.command(MOTOR_TEST, 1, PWM, 1700, 3, 0, 0) == DENIED
    for _ in range(50):
        t.step()
        assert t.sim.board.out.codes == STOPPED
    texts = [text for _, text in t.statustexts]
    assert "motor test: no heartbeat from GCS 200" in texts
    assert "motor test refused: FAILSAFE LEAK" in texts and "motor test: disarm first" in texts
    assert t.ap.counters.commands_refused == refused + 3


# ---- the compass calibration ------------------------------------------------------------------

#: The simulated compass's hard iron, far from the estimator's defaults (4, -3, 6) µT: the
#: vehicle as it comes, uncalibrated.
TRUE_HARD_IRON = (14.0, -9.0, 11.0)
#: How close the fitted hard iron must be, per axis, µT (measured: 0.11 µT at worst; the compass
#: has 0.2 µT of noise and 0.09 µT counts).
HARD_IRON_TOL_UT = 0.5


def uncalibrated(**config) -> AutoTest:
    """A disarmed vehicle whose compass has :data:`TRUE_HARD_IRON`, estimator healthy."""
    t = AutoTest(seed=8, sensors=SensorConfig(hard_iron=TRUE_HARD_IRON),
                 start_pos_ned=(0.0, 0.0, 1.0), **config)
    t.wait(lambda: t.ap.frame.healthy and not t.ap.failsafes.active, 5.0, "healthy")
    return t


def hard_iron(t: AutoTest) -> tuple[float, ...]:
    return tuple(t.ap.params[n] for n in ("EKF_MAG_HX", "EKF_MAG_HY", "EKF_MAG_HZ"))


def of_type(t: AutoTest, kind: str) -> list:
    return [m for m in t.received if m.get_type() == kind]


def test_compass_calibration_by_command_fits_the_hard_iron_and_keeps_it_on_accept(tmp_path):
    """MAVProxy's ``magcal start`` without autosave, the vehicle turned by hand: progress
    climbs to 100 %, MAG_CAL_REPORT says SUCCESS with ArduPilot's offsets (-h, mG) within
    0.5 µT of the truth and the fit's RMS; nothing changes until MAV_CMD_DO_ACCEPT_MAG_CAL,
    which sets EKF_MAG_HX/HY/HZ as a PARAM_SET would and keeps them in the param file."""
    t = uncalibrated()
    path = tmp_path / "vehicle.param"
    t.ap.param_file = path
    before = hard_iron(t)
    assert t.command(START_CAL, 0, 0, 0, 0, 0) == ACCEPTED
    assert t.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == REJECTED  # collecting
    turn_by_hand(t)
    progress = [m.completion_pct for m in of_type(t, "MAG_CAL_PROGRESS")]
    assert progress and progress == sorted(progress) and progress[0] < 50
    t.wait(lambda: of_type(t, "MAG_CAL_REPORT"), 1.0, "a MAG_CAL_REPORT")
    report = of_type(t, "MAG_CAL_REPORT")[-1]
    assert (report.cal_status, report.autosaved) == (mavlink.MAG_CAL_SUCCESS, 0)
    fitted = tuple(-v / 10.0 for v in (report.ofs_x, report.ofs_y, report.ofs_z))
    error = max(abs(f - h) for f, h in zip(fitted, TRUE_HARD_IRON, strict=True))
    print(f"fitted hard iron {fitted} uT, truth {TRUE_HARD_IRON}: worst axis {error:.3f} uT")
    assert error < HARD_IRON_TOL_UT
    assert 0.0 < report.fitness < 10 * t.ap.params["MAGCAL_FIT_MAX"]  # mG
    assert (report.diag_x, report.offdiag_x, report.scale_factor) == (1.0, 0.0, 1.0)
    assert hard_iron(t) == before, "nothing is set before the accept"
    t.run(2.5)  # waiting for an accept, the report repeats once a second
    assert len(of_type(t, "MAG_CAL_REPORT")) >= 3
    assert t.command(ACCEPT_CAL, 0) == ACCEPTED
    assert hard_iron(t) == pytest.approx(fitted, abs=1e-4)
    assert any(m.get_type() == "PARAM_VALUE" and m.param_id == "EKF_MAG_HX" for m in t.received)
    t.wait(lambda: of_type(t, "MAG_CAL_REPORT")[-1].autosaved == 1, 1.5, "a report: saved")
    t.wait(lambda: path.exists() and "EKF_MAG_HZ" in path.read_text(), 2.0, "the param file")
    kept = ParamRegistry()
    assert kept.load(path) == [] and kept["EKF_MAG_HX"] == pytest.approx(fitted[0], abs=1e-6)
    assert t.command(ACCEPT_CAL, 0) == ACCEPTED  # MAVProxy accepts every report it sees
    t.arm()


def test_compass_calibration_autosaves_when_asked(tmp_path):
    """param3 = 1 (MAVProxy's default): the fit goes into the parameters by itself and the
    report says autosaved."""
    t = uncalibrated()
    assert t.command(START_CAL, 0, 0, 1, 0, 0) == ACCEPTED
    turn_by_hand(t)
    t.wait(lambda: of_type(t, "MAG_CAL_REPORT"), 1.0, "a MAG_CAL_REPORT")
    report = of_type(t, "MAG_CAL_REPORT")[-1]
    assert (report.cal_status, report.autosaved) == (mavlink.MAG_CAL_SUCCESS, 1)
    assert hard_iron(t) == pytest.approx(TRUE_HARD_IRON, abs=HARD_IRON_TOL_UT)


def test_a_compass_fit_too_rough_fails_and_with_retry_starts_again():
    """MAGCAL_FIT_MAX below the compass's noise: the report says FAILED_RESIDUALS_HIGH, an
    accept fails and nothing is set; started with retry, collecting begins again (attempt 2)."""
    t = uncalibrated()
    t.ap.set_param("MAGCAL_FIT_MAX", 0.1)
    before = hard_iron(t)
    assert t.command(START_CAL, 0, 0, 0, 0, 0) == ACCEPTED
    turn_by_hand(t)
    t.wait(lambda: of_type(t, "MAG_CAL_REPORT"), 1.0, "a MAG_CAL_REPORT")
    assert of_type(t, "MAG_CAL_REPORT")[-1].cal_status == mavlink.MAG_CAL_FAILED_RESIDUALS_HIGH
    assert t.command(ACCEPT_CAL, 0) == FAILED
    assert hard_iron(t) == before
    assert t.command(START_CAL, 1, 1, 0, 0, 0) == ACCEPTED  # compass 0 by its bit, retry
    turn_by_hand(t)
    t.wait(lambda: (m := t.last("MAG_CAL_PROGRESS")) is not None and m.attempt == 2, 1.0,
           "a second attempt", seen=lambda: t.last("MAG_CAL_PROGRESS"))
    assert t.ap.mag_cal.collecting and hard_iron(t) == before
    assert t.command(CANCEL_CAL, 0) == ACCEPTED
    assert not t.ap.mag_cal.collecting
    t.statustexts.clear()
    t.run(1.0)
    assert t.last("MAG_CAL_PROGRESS").attempt == 2 and not t.statustexts  # nothing more


def test_compass_calibration_is_refused_armed_and_with_bad_parameters(ready):
    t = ready
    refused = t.ap.counters.commands_refused
    assert t.command(START_CAL, 2, 0, 0, 0, 0) == DENIED  # a second compass: none here
    assert t.command(START_CAL, 0, 0, 0, -1, 0) == DENIED  # a negative delay
    assert t.command(START_CAL, 0, 0, 0, 0, math.nan) == DENIED
    assert t.command(ACCEPT_CAL, 0) == FAILED  # nothing to accept
    t.arm()
    assert t.command(START_CAL, 0, 0, 0, 0, 0) == DENIED
    t.run(1.0)
    assert t.ap.counters.commands_refused == refused + 5
    assert not of_type(t, "MAG_CAL_PROGRESS") and not t.ap.mag_cal.collecting
    texts = [text for _, text in t.statustexts]
    assert "compass cal: disarm first" in texts
    assert "compass cal: no compass in mask 2; use 0 or 1" in texts
    assert t.command(MOTOR_TEST, 1, PWM, 1700, 3, 0, 0) == DENIED  # armed: still no test


def test_a_motor_test_waits_for_a_compass_calibration(ready):
    """The operator is turning the vehicle and the motors' currents would bend the field:
    no motor test while the compass calibration collects."""
    t = ready
    assert t.command(START_CAL, 0, 0, 0, 0, 0) == ACCEPTED
    assert t.command(MOTOR_TEST, 1, PWM, 1700, 3, 0, 0) == REJECTED
    assert t.command(CANCEL_CAL, 0) == ACCEPTED
    assert t.command(MOTOR_TEST, 1, PWM, 1700, 3, 0, 0) == ACCEPTED


def test_hand_turns_cover_both_pitch_bands_through_a_full_turn():
    """The test's own hand: nose down then nose up, each through more than 360°."""
    script = HandTurns()
    pitches = [math.degrees(script.attitude(k / 10)[0])
               for k in range(int(script.duration_s * 10))]
    assert min(pitches) == pytest.approx(-20, abs=0.5)
    assert max(pitches) == pytest.approx(20, abs=0.5)
    assert script.yaw_rate_deg_s * script.turn_s > 360
