"""The frame's real-time contract: the motor command first, then what the frame said and the
telemetry, then the parameter file; a mode that raises is ridden out on stop codes, then left
for SURFACE; a parameter changed before a frame is flown in it."""

from __future__ import annotations

import math

import pytest

from autopilot import persistence
from autopilot.lockstep import Lockstep
from autopilot.modes import ALT_HOLD, SURFACE
from autopilot.node import CONTROL_FAILURES_TO_SURFACE
from autopilot.persistence import save_changed_params
from rovlink.protocol import MOTOR_STOP_CODE, mavlink


@pytest.fixture
def holding():
    """The LQ holding 2 m in ALT_HOLD."""
    loop = Lockstep(gcs_log=False, start_pos_ned=(0.0, 0.0, 2.0), seed=4)
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(ALT_HOLD, 1)
    loop.run(2.0)
    yield loop
    loop.close()


def test_the_motor_command_goes_before_the_frames_texts_and_the_parameter_file(holding,
                                                                               tmp_path,
                                                                               monkeypatch):
    """A frame in which a failsafe starts (a leak) and a parameter changed: the board gets its
    motor command before the station hears the failsafe, and the file is written last."""
    loop, ap = holding, holding.ap
    ap.param_file = tmp_path / "rov.param"
    order = []
    board_send, gcs_send = ap.board.send_values, ap.gcs.send

    def to_board(*a):
        order.append("motor command")
        return board_send(*a)

    def to_gcs(m):
        if m.get_type() == "STATUSTEXT":
            order.append("statustext")
        return gcs_send(m)

    def write(params, path):
        order.append("param file")
        return save_changed_params(params, path)

    ap.board.send_values, ap.gcs.send = to_board, to_gcs
    monkeypatch.setattr(persistence, "save_changed_params", write)
    ap.params.set("REF_SPEED_MAX", 0.4)
    loop.sim.faults.inject("leak")
    for _ in range(50):
        order.clear()
        loop.step()
        if "statustext" in order:
            break
    assert order[0] == "motor command" and order[-1] == "param file", order
    assert order.index("statustext") > order.index("motor command")


def test_a_mode_that_raises_sends_stop_codes_says_so_and_surfaces(holding):
    """The LQ raising in every frame: each such frame sends stop codes, the node goes on, it
    is said once and counted; after CONTROL_FAILURES_TO_SURFACE frames the vehicle surfaces,
    flown by another controller. (An exception in a controller ended the node: only the
    board's watchdog stopped the motors, and the stations heard nothing more.)"""
    loop, ap = holding, holding.ap

    def broken(*a, **k):
        raise ZeroDivisionError("a bug")

    ap.lq.step = broken
    n0 = len(loop.statustexts)
    for _ in range(CONTROL_FAILURES_TO_SURFACE - 1):
        loop.step()
        assert ap.out.codes == [MOTOR_STOP_CODE] * 5 and ap.refi.mode == ALT_HOLD
    loop.step()
    assert ap.refi.mode == SURFACE
    assert ap.counters.control_errors == CONTROL_FAILURES_TO_SURFACE
    said = [text for _, text in loop.statustexts[n0:]]
    assert said[0] == "ALT_HOLD failed: ZeroDivisionError: a bug"
    assert said[1] == "mode SURFACE: ALT_HOLD failed" and len(said) == 2, said
    loop.run(1.0)
    assert ap.out.codes != [MOTOR_STOP_CODE] * 5  # the surfacing controller flies
    assert ap.counters.control_errors == CONTROL_FAILURES_TO_SURFACE


def test_a_param_set_in_flight_changes_the_controllers_at_the_next_frame(holding):
    """PARAM_SET from the station, and the very next frame flies on the new values: the LQ's
    gains designed anew, and the other controllers' configs rebuilt too."""
    loop, gcs, ap = holding, holding.gcs, holding.ap
    lam2, kp, rate = 0.5 * ap.params["LQ_LAM2_D"], 2.0 * ap.params["DEC_DEPTH_KP"], 0.2
    for name, value in (("LQ_LAM2_D", lam2), ("DEC_DEPTH_KP", kp), ("SURF_RATE", rate)):
        gcs.send(gcs.mav.param_set_encode(1, 1, name.encode(), value,
                                          mavlink.MAV_PARAM_TYPE_REAL32))
    gains_before = ap.lq.gains["D"]
    loop.step()
    assert ap.params["LQ_LAM2_D"] == pytest.approx(lam2)  # (sent as float32)
    assert ap.lq.config.lam2[0] == ap.params["LQ_LAM2_D"]
    assert ap.lq.gains["D"].kp == pytest.approx(math.sqrt(1.0 / lam2)) != gains_before.kp
    assert ap.dec.config.depth_kp == ap.params["DEC_DEPTH_KP"] == pytest.approx(kp)
    assert ap.surface.config.rate_m_s == ap.params["SURF_RATE"] == pytest.approx(rate)
    assert ap.refi.mode == ALT_HOLD and ap.out.codes != [MOTOR_STOP_CODE] * 5
