"""Thruster faults: are they found, named, and never imagined?

Each trial flies the whole stack in lockstep (:class:`autopilot.lockstep.Lockstep`): a level
calibration, then ALT_HOLD with the LQ through a cycle of manoeuvres (:data:`CYCLE`: yaw and
depth steps, surge and sway speeds) that gives every thruster something to do, the pilot at
full gain (:data:`PILOT_GAIN`: at ArduSub's starting half, the main thruster is never asked for
more than 3.7 N, and is never judged). After one
cycle a thruster fault of the SITL's table is injected (dead, at half thrust, wired backwards)
and the cycle flown again; :class:`estimator.thrusters.ThrusterHealth` watches every frame.

Figures (``key=value`` lines):

- ``detect_s`` per trial: from when the faulty thruster's demand first exceeds
  ``DEMAND_N`` after the fault (the clock of the issue) to its verdict; ``inf`` if none.
  ``thruster_fault_detect_s`` is the largest. Goal ≤ 3 s.
- ``misnamed``: a verdict on another thruster, or of the wrong kind, first.
- ``thruster_false_alarms``: verdicts in the fault-free trials (plants perturbed by ±25 %,
  with a current and a buoyancy change). Goal 0.

Prints ``thruster_faults_goal=pass`` when every fault is found and named within 3 s and no
fault-free trial raises a verdict.

Run: ``.venv/bin/python bench/thruster_faults.py`` (minutes); ``--quick`` for a few trials.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from autopilot.lockstep import Lockstep
from estimator.thrusters import DEAD, DEMAND_N, REVERSED, WEAK, ThrusterHealth
from rovlink.protocol import MOTOR_NAMES, mavlink

#: (yaw deg, depth, surge stick (-1..1), sway m/s): references and the pilot's surge stick,
#: each held STEP_S
CYCLE = [(0.0, 2.0, 0.0, 0.0), (30.0, 2.0, 1.0, 0.0), (30.0, 2.5, 0.0, 0.2),
         (-20.0, 2.5, -0.8, 0.0), (-20.0, 1.8, 0.0, -0.2), (10.0, 2.2, 0.6, 0.0)]
STEP_S = 4.0
SURGE_STICK = 1000  #: MANUAL_CONTROL x for a surge stick of 1
#: the pilot's gain (ArduSub's JS_GAIN, 0.5 at start): at full gain a full surge stick asks for
#: 1.5 m/s, 15 N of the main thruster; at half, 3.7 N, under DEMAND_N, and it is never judged
PILOT_GAIN = 1.0
LOOP_HZ = 100
FAULTS = (("motor_dead", {}, DEAD), ("thruster_weak", {"value": 0.5}, WEAK),
          ("thruster_reversed", {}, REVERSED))
PERTURB = 0.25
#: m: where each dive starts, in the pool's south (it is 25 m × 12.5 m): a cycle and its mirror
#: image (``_fly_cycle``) and the current of the clean trials carry it up to 15 m north and 4 m
#: across, clear of the walls (against a wall no thruster can be judged: no h explains the
#: motion), in the pool without its objects (OPEN_POOL)
START_NED = (-9.0, -1.5, 2.0)
OPEN_POOL = Path(__file__).with_name("open_pool.toml")
CLEAN_CURRENT_NED = (0.2, 0.0, 0.0)  #: m/s: the current of half the clean trials


def _dive(plant_seed: int | None, **sim):
    kw = dict(gcs_log=False, seed=4, start_pos_ned=START_NED, world=str(OPEN_POOL), **sim)
    if plant_seed is not None:
        kw.update(seed=plant_seed, perturb=PERTURB)
    loop = Lockstep(**kw)
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, 1)
    loop.ap.buttons.gain = PILOT_GAIN
    return loop, ThrusterHealth(loop.ap.vehicle)


def _fly_cycle(loop, health, until=None, mirrored=False) -> None:
    """One :data:`CYCLE`; ``mirrored``: its turns and sway the other way, which brings the
    vehicle back across the pool (at full gain one cycle carries it about 4 m east)."""
    refs, stepper = loop.ap.refi.refs, loop.ap.stepper
    C = loop.ap.vehicle.thruster_C
    gcs = loop.gcs
    side = -1.0 if mirrored else 1.0
    for yaw, depth, u, v in CYCLE:
        refs.yaw, refs.depth, refs.v = math.radians(side * yaw), depth, side * v
        for k in range(round(STEP_S * LOOP_HZ)):
            if k % 10 == 0:  # the pilot's surge stick, 10 Hz (ArduSub's scaling, z 500 neutral)
                gcs.send(gcs.mav.manual_control_encode(1, round(SURGE_STICK * u), 0, 500, 0,
                                                       0, 0, 0x01, 0))
            loop.step()
            health.step(loop.sim.t_s, stepper.motors.volts, stepper.ekf.acc_m_s2, loop.ap.est)
            if until is not None and until(loop, C):
                return


def fault_trial(index: int, fault: str, kwargs: dict, kind: str, plant_seed: int | None):
    """One fault on one thruster: (detect_s, first verdict or None)."""
    loop, health = _dive(plant_seed)
    _fly_cycle(loop, health)
    early = dict(health.verdicts)  # a verdict before the fault is a false alarm
    loop.sim.faults.inject(fault, duration_s=None, index=index, **kwargs)
    t_fault = loop.sim.t_s
    demand = [math.nan]

    named = [math.nan]  # when the faulty thruster was first named

    def watch(loop, C):
        t = loop.sim.t_s
        if demand[0] != demand[0]:
            u = loop.ap.stepper.motors.volts[index]
            if C[index] * u * u > DEMAND_N:
                demand[0] = t
        if named[0] != named[0] and index in health.verdicts:
            named[0] = t
        # the verdict may grow worse (dead, then reversed) for a while after it is first given
        return named[0] == named[0] and t - named[0] > 1.5

    _fly_cycle(loop, health, until=watch, mirrored=True)
    new = [v for i, v in health.verdicts.items() if i not in early]
    wrong = [v for v in new if v.index != index]
    final = health.verdicts.get(index)
    first = wrong[0] if wrong and (named[0] != named[0] or wrong[0].t_s < named[0]) else final
    # the clock starts when its demand first exceeds DEMAND_N; one named before that (a
    # reversed one can be: its partner's demand tells) is named at 0 s of it
    start = demand[0] if demand[0] == demand[0] else t_fault
    detect = max(0.0, named[0] - max(start, t_fault)) if first is final and final is not None \
        and final.verdict == kind else math.inf
    return detect, first, early


def clean_trial(plant_seed: int | None, **sim):
    """A fault-free dive of two cycles: the verdicts it raised."""
    loop, health = _dive(plant_seed, **sim)
    _fly_cycle(loop, health)
    _fly_cycle(loop, health, mirrored=True)
    return list(health.verdicts.values())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the nominal plant, dead only")
    ap.add_argument("--plants", type=int, default=2, help="perturbed plants besides nominal")
    args = ap.parse_args(argv)
    started = time.perf_counter()
    plants = [None] if args.quick else [None] + list(range(1, args.plants + 1))
    faults = FAULTS[:1] if args.quick else FAULTS
    worst, misnamed, missed, trials, false_alarms = 0.0, 0, 0, 0, 0
    for plant in plants:
        for fault, kwargs, kind in faults:
            for index, name in enumerate(MOTOR_NAMES):
                detect, first, early = fault_trial(index, fault, kwargs, kind, plant)
                trials += 1
                false_alarms += len(early)
                got = f"{first.name} {first.verdict} h={first.h:.2f}" if first else "nothing"
                if first is not None and (first.index != index or first.verdict != kind):
                    misnamed += 1
                elif detect == math.inf:
                    missed += 1
                worst = max(worst, detect)
                print(f"trial plant={plant} {fault} {name}: detect_s={detect:.2f} "
                      f"verdict={got!r} early_false={len(early)}", flush=True)
    clean = [(p, {}) for p in plants] + [
        (p, {"current_ned": CLEAN_CURRENT_NED}) for p in plants]
    for plant, sim in clean:
        verdicts = clean_trial(plant, **sim)
        false_alarms += len(verdicts)
        print(f"clean plant={plant} {sim or ''}: verdicts="
              f"{[(v.name, v.verdict, round(v.h, 2)) for v in verdicts]}", flush=True)
    print(f"trials={trials} missed={missed} misnamed={misnamed}")
    print(f"thruster_fault_detect_s={worst:.2f}")
    print(f"thruster_false_alarms={false_alarms}")
    ok = worst <= 3.0 and misnamed == 0 and missed == 0 and false_alarms == 0
    print(f"thruster_faults_goal={'pass' if ok else 'fail'}")
    print(f"wall_s={time.perf_counter() - started:.0f}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
