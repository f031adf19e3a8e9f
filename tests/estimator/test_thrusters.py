"""Thruster health: a faulty thruster is named from the motion it fails to cause, and a healthy
one on a plant 25 % off the model, in a current, is not.

Each test flies the whole stack in lockstep: ALT_HOLD with the LQ through yaw and depth steps
and surge and sway speeds, which give every thruster something to do.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from autopilot.lockstep import Lockstep
from estimator.thrusters import DEAD, REVERSED, WEAK, ThrusterHealth
from rovlink.protocol import MOTOR_NAMES, mavlink, thruster_states

CYCLE = [(0.0, 2.0, 0.0, 0.0), (30.0, 2.0, 0.4, 0.0), (30.0, 2.5, 0.0, 0.2),
         (-20.0, 2.5, 0.6, 0.0), (-20.0, 1.8, 0.0, -0.2), (10.0, 2.2, 0.3, 0.0)]
STEP_S = 4.0
#: m: the dives start in the pool's south-west, so that two cycles in a current stay clear of
#: the walls (against a wall no thruster can be judged)
START_NED = (-9.0, -3.0, 2.0)


def _dive(**sim):
    loop = Lockstep(gcs_log=False, **{"seed": 4, "start_pos_ned": START_NED, **sim})
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, 1)
    return loop, ThrusterHealth(loop.ap.vehicle)


def _fly(loop, health, steps=CYCLE, stop=lambda: False) -> None:
    refs, stepper = loop.ap.refi.refs, loop.ap.stepper
    for yaw, depth, u, v in steps:
        refs.yaw, refs.depth, refs.u, refs.v = math.radians(yaw), depth, u, v
        for _ in range(round(STEP_S * 100)):
            loop.step()
            health.step(loop.sim.t_s, stepper.motors.volts, stepper.ekf.acc_m_s2, loop.ap.est)
            if stop():
                return


@pytest.mark.parametrize("fault, kwargs, index, verdict", [
    ("motor_dead", {}, 3, DEAD),                 # the fore vertical
    ("thruster_weak", {"value": 0.5}, 4, WEAK),  # the aft vertical at half thrust
    ("thruster_reversed", {}, 2, REVERSED),      # the aft lateral wired backwards
])
def test_a_faulty_thruster_is_named_within_three_seconds(fault, kwargs, index, verdict):
    loop, health = _dive()
    _fly(loop, health)
    assert health.verdicts == {}  # a healthy cycle first: nothing said
    loop.sim.faults.inject(fault, duration_s=None, index=index, **kwargs)
    t_fault = loop.sim.t_s
    _fly(loop, health, stop=lambda: bool(health.verdicts))
    assert list(health.verdicts) == [index], health.verdicts
    v = health.verdicts[index]
    assert (v.name, v.verdict) == (MOTOR_NAMES[index], verdict)
    assert v.t_s - t_fault < 3.0
    assert health.take_new() == [v] and health.take_new() == []


def test_a_healthy_vehicle_off_its_model_in_a_current_is_never_called_faulty():
    """Plant 2 of the bench: every coefficient within ±25 % of the model, each thruster's
    thrust coefficient too; a current of 0.22 m/s. Two cycles: no verdict, though every
    lateral and vertical was judged (the main thruster is asked for under 5 N here)."""
    loop, health = _dive(seed=2, perturb=0.25, current_ned=(0.2, -0.1, 0.0))
    judged = set()

    def note() -> bool:
        judged.update(int(i) for i in health.judged.nonzero()[0])
        return False

    _fly(loop, health, stop=note)
    _fly(loop, health, stop=note)
    assert health.verdicts == {}
    assert [x for _, x in loop.statustexts if x.startswith("Trim")] == []  # nor its trim
    assert judged == {1, 2, 3, 4}


def test_a_vehicle_the_current_pins_against_a_wall_is_never_called_faulty():
    """From the middle of the pool the current carries it to the east wall, where it grinds
    for 20 s: no effectiveness explains that motion, and no verdict is given."""
    loop, health = _dive(seed=1, perturb=0.25, current_ned=(0.2, 0.1, 0.0),
                         start_pos_ned=(0.0, 2.5, 2.0))
    _fly(loop, health)
    _fly(loop, health)
    assert loop.sim.plant.x[1] > 5.5  # it did reach the wall (6.25 m east, less the hull)
    assert health.verdicts == {} and loop.ap.thrusters.verdicts == {}


def test_the_autopilot_says_a_dead_thruster_once_and_judges_none_on_deck():
    """Wired in: the node judges its thrusters while armed and in the water, and says a verdict
    once (STATUSTEXT WARNING); disarmed nothing is judged."""
    loop = Lockstep(gcs_log=False, start_pos_ned=(0.0, 0.0, 2.0), seed=4)
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    assert not loop.ap.thrusters.judged.any()  # disarmed: nothing was judged
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, 1)
    refs = loop.ap.refi.refs

    def said():
        return [text for _, text in loop.statustexts if text.startswith("Thruster")]

    for yaw, depth in ((0.0, 2.0), (30.0, 2.5)):
        refs.yaw, refs.depth = math.radians(yaw), depth
        loop.run(STEP_S)
    assert said() == []
    loop.sim.faults.inject("motor_dead", duration_s=None, index=3)
    t_fault = loop.t
    for yaw, depth in ((-20.0, 2.0), (10.0, 2.4)):
        refs.yaw, refs.depth = math.radians(yaw), depth
        loop.run(STEP_S)
    assert said() == [f"Thruster zf dead: {max(0, round(100 * loop.ap.thrusters.verdicts[3].h))}"
                      "% of its thrust"]
    assert loop.ap.thrusters.verdicts[3].t_s - t_fault < 3.0
    # ...and ROV_STATUS carries it, for the station's alarm (until the next arming)
    decoded = _rov_status(loop)  # as the station reads it: the extension field included
    assert thruster_states(decoded.thrusters) == ("ok", "ok", "ok", "dead", "ok")
    from gcs.vehicle import VehicleState

    station = VehicleState(1)
    station.apply(decoded, 10.0)
    assert station.alarm_conditions(10.0)["thruster:zf"] == "THRUSTER zf DEAD"
    loop.ap.arm(False)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, 1)  # judged afresh
    assert thruster_states(_rov_status(loop).thrusters) == ("ok",) * 5


def _rov_status(loop):
    """The ROV_STATUS the station gets when it asks for one now (MAV_CMD_REQUEST_MESSAGE)."""
    loop.gcs_log, start = True, len(loop.received)
    loop.send_command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_ROV_STATUS)
    loop.step()
    loop.gcs_log = False
    return [m for m in loop.received[start:] if m.get_type() == "ROV_STATUS"][-1]


def test_motors_the_board_watchdog_cut_are_not_judged_dead():
    """A link gap trips the board's watchdog, which stops every motor: they are off, not
    faulty (judged, all four were dead within 5 s), and the model that the thruster check
    holds the motion against has them off too (driven on, it called both verticals dead 4 s
    after the link came back). Then the vehicle dives to its depth on all of them."""
    loop = Lockstep(gcs_log=False, start_pos_ned=(0.0, 0.0, 2.0), seed=4)
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, 1)
    loop.ap.refi.refs.depth = 2.0
    loop.run(30.0)
    loop.ap.refi.refs.yaw = math.radians(60.0)  # the laterals' demand grows while they are off
    loop.sim.faults.inject("link_rx_drop", duration_s=5.0)
    loop.run(5.0)
    assert any("watchdog tripped" in text for _, text in loop.statustexts)
    for _ in range(3000):  # 30 s: the link is back, and the vehicle dives again
        loop.step()
        if abs(loop.sim.last_truth.pos_ned[2] - 2.0) < 0.1:
            break
    assert abs(loop.sim.last_truth.pos_ned[2] - 2.0) < 0.1
    loop.run(10.0)
    assert loop.ap.thrusters.verdicts == {}


@pytest.mark.parametrize("fault, index, said, pitch_max_deg", [
    ("motor_dead", 3, "Flying around zf: pitch given up", 35.0),
    ("motor_dead", 4, "Flying around zr: pitch given up", 35.0),
    ("thruster_reversed", 4, "Flying around zr: all DOF kept", 3.0),
])
def test_the_lq_flies_on_around_a_faulty_vertical(fault, index, said, pitch_max_deg):
    """One vertical dead: the pitch is given up, the heave limited so the vehicle tips little,
    and the depth still follows a 0.5 m step (with the heave unlimited the vehicle tipped to
    87°); one wired backwards is driven the other way and flies level again."""
    loop = Lockstep(gcs_log=False, start_pos_ned=(0.0, 0.0, 2.0), seed=4)
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, 1)
    loop.run(5.0)
    loop.sim.faults.inject(fault, duration_s=None, index=index)
    loop.run(6.0)  # named, and flown around
    assert said in [text for _, text in loop.statustexts]
    refs = loop.ap.refi.refs
    refs.depth = 2.5
    pitch_deg = []
    for _ in range(1500):
        loop.step()
        pitch_deg.append(math.degrees(math.asin(-loop.sim.plant.truth().R_nb[6])))
    assert abs(loop.sim.plant.x[2] - 2.5) < 0.1  # the depth followed
    assert max(map(abs, pitch_deg)) < pitch_max_deg


def test_a_reversed_thruster_that_comes_right_is_taken_back():
    """A fault of the SITL's table that ends (a reversed zr for 10 s): driven the other way
    after its verdict, it pushes against the vehicle again once it is right, and is taken back
    within about a second, before the vehicle tumbles (its h kept at -0.9 while d took the
    growing miss, it was taken back after 1.7 s, with the vehicle pitched 46°); flown as
    modelled, the vehicle is level and at its depth again."""
    loop = Lockstep(gcs_log=False, start_pos_ned=(0.0, 0.0, 2.0), seed=4)
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, 1)
    loop.run(5.0)
    loop.sim.faults.inject("thruster_reversed", duration_s=10.0, index=4)
    loop.run(10.0)
    assert loop.ap.thrusters.states()[4] == REVERSED
    pitch_deg = []
    for _ in range(1500):
        loop.step()
        pitch_deg.append(math.degrees(math.asin(-loop.sim.plant.truth().R_nb[6])))
    assert max(map(abs, pitch_deg)) < 20.0
    said = [text for _, text in loop.statustexts if text.startswith(("Thruster", "Flying"))]
    assert said == ["Thruster zr reversed: check MOT5_DIRECTION", "Flying around zr: all DOF kept",
                    "Thruster zr pushes as modelled again", "Flying on all thrusters again"]
    assert loop.ap.thrusters.states() == ("ok",) * 5
    assert loop.ap.lq.allocator.effectiveness == (1.0,) * 5
    assert abs(loop.sim.plant.x[2] - 2.0) < 0.1
    assert abs(math.degrees(math.asin(-loop.sim.plant.truth().R_nb[6]))) < 2.0


@pytest.mark.parametrize("ctl", [1, 0])  # LQ, PID
@pytest.mark.parametrize("newtons, said", [(10.0, "Trim changed: 8 N lighter"),
                                           (-10.0, "Trim changed: 10 N heavier: flooding?")])
def test_a_change_of_buoyancy_is_said_with_its_size_and_way(newtons, said, ctl):
    """10 N of buoyancy gained or lost in a hold (a weight dropped, a hull flooding): the
    heave the thrusters give to hold the depth moves by it, and that is said within 6 s (its
    size from a mean that has not quite settled); the return 10 s later too."""
    loop = Lockstep(gcs_log=False, start_pos_ned=(0.0, 0.0, 2.0), seed=4)
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, ctl)
    loop.run(5.0)
    loop.sim.faults.inject("buoyancy", duration_s=10.0, value=newtons)
    t_fault = loop.t
    loop.run(25.0)
    trims = [(t - t_fault, x) for t, x in loop.statustexts if x.startswith("Trim")]
    assert len(trims) == 2 and trims[0][0] < 6.0 and trims[1][0] > 10.0, trims
    assert trims[0][1].split(":")[1].split()[2] == said.split(":")[1].split()[2]  # the way
    assert abs(float(trims[0][1].split()[2]) - abs(newtons)) <= 3.0  # about its size


#: bench/thruster_faults.py's cycle: the pilot's surge stick at full gain (up to 1.5 m/s, 15 N
#: of the main thruster) and sway speeds, in the pool without its objects
STICK_CYCLE = [(0.0, 2.0, 0.0, 0.0), (30.0, 2.0, 1.0, 0.0), (30.0, 2.5, 0.0, 0.2),
               (-20.0, 2.5, -0.8, 0.0), (-20.0, 1.8, 0.0, -0.2), (10.0, 2.2, 0.6, 0.0)]
OPEN_POOL = Path(__file__).parents[2] / "bench" / "open_pool.toml"


def _fly_stick(loop, health, mirrored=False, stop=lambda: False) -> None:
    refs, stepper, gcs = loop.ap.refi.refs, loop.ap.stepper, loop.gcs
    side = -1.0 if mirrored else 1.0
    for yaw, depth, stick, v in STICK_CYCLE:
        refs.yaw, refs.depth, refs.v = math.radians(side * yaw), depth, side * v
        for k in range(round(STEP_S * 100)):
            if k % 10 == 0:  # the pilot's stick at 10 Hz (z 500: neutral)
                gcs.send(gcs.mav.manual_control_encode(1, round(1000 * stick), 0, 500, 0,
                                                       0, 0, 0x01, 0))
            loop.step()
            health.step(loop.sim.t_s, stepper.motors.volts, stepper.ekf.acc_m_s2, loop.ap.est)
            if stop():
                return


@pytest.mark.parametrize("fault, index, verdict, plant", [
    ("motor_dead", 1, DEAD, None),             # the fore lateral: read as weak while its
                                               # partner's sideslip was the model's alone
    ("thruster_reversed", 0, REVERSED, None),  # the main thruster: the model's surge went on
                                               # forwards while the vehicle backed, and a
                                               # lateral was blamed
    ("motor_dead", 2, DEAD, None),   # the aft lateral: its demand reversed after the fault,
                                     # and a high-pass that remembered the thrust before it
                                     # read 0.2, "weak"
    ("thruster_weak", 0, WEAK, 2),   # the main thruster of a plant 25 % off, where it reads
                                     # 1.33: its baseline, slower, was still at 1.15, and
                                     # half of its thrust (0.77) was never called weak
])
def test_a_fault_in_a_cruise_is_named_for_what_it_is(fault, index, verdict, plant):
    sim = {} if plant is None else {"seed": plant, "perturb": 0.25}
    loop = Lockstep(gcs_log=False, start_pos_ned=(-9.0, -1.5, 2.0), world=str(OPEN_POOL),
                    **({"seed": 4} | sim))
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, 1)
    loop.ap.buttons.gain = 1.0
    health = ThrusterHealth(loop.ap.vehicle)
    _fly_stick(loop, health)
    assert health.verdicts == {}
    kwargs = {"value": 0.5} if fault == "thruster_weak" else {}
    loop.sim.faults.inject(fault, duration_s=None, index=index, **kwargs)
    _fly_stick(loop, health, mirrored=True, stop=lambda: bool(health.verdicts))
    assert [(v.name, v.verdict) for v in health.verdicts.values()] == [
        (MOTOR_NAMES[index], verdict)]


def _dive_with_depth_steps(fault_s):
    """zf dead for ``fault_s`` (None: for good) while the depth steps 0.5 m every 4 s, so
    that the verticals are asked to push; then 100 s of it. The autopilot's texts after the
    fault, and its thruster check."""
    loop = Lockstep(gcs_log=False, start_pos_ned=(0.0, 0.0, 2.0), seed=4)
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, 1)
    loop.run(8.0)
    t_fault = loop.t
    loop.sim.faults.inject("motor_dead", duration_s=fault_s, index=3)
    refs = loop.ap.refi.refs
    for k in range(25):
        refs.yaw, refs.depth = math.radians(20.0 * (-1) ** k), 2.0 + 0.5 * (k % 2)
        loop.run(STEP_S)
    return [x for t, x in loop.statustexts if t >= t_fault], loop.ap.thrusters


def test_a_dead_thruster_that_comes_back_is_tried_again_and_taken_back():
    """Flown around, a dead thruster gets nothing and can never be judged again; after
    DEAD_RETRY_S it is driven again on trial, and one that pushes is taken back."""
    said, health = _dive_with_depth_steps(6.0)
    assert said[:2] == ["Thruster zf dead: 0% of its thrust", "Flying around zf: pitch given up"]
    assert said[2:] == ["Thruster zf pushes as modelled again", "Flying on all thrusters again"]
    assert health.verdicts == {} and health.trials == 1


def test_a_thruster_still_dead_on_trial_is_flown_around_again_unsaid():
    """A trial that finds it still dead says nothing new, and the next waits twice as long."""
    said, health = _dive_with_depth_steps(None)
    assert said == ["Thruster zf dead: 0% of its thrust", "Flying around zf: pitch given up"]
    assert list(health.verdicts) == [3] and health.verdicts[3].verdict == DEAD
    assert health.trials == 2 and not health.trying  # at 30 s, then 60 s after the first
    assert health.flown_around() == health.verdicts
