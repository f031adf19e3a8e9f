"""The estimator under every fault that reaches it: does it recover, and does it know when not?

Each trial flies the whole stack in lockstep (:class:`autopilot.lockstep.Lockstep`): a level
calibration, then ALT_HOLD at 2 m with the LQ (``--controller dec`` for the decentralized
one), heading north. After :data:`STEADY_S` of steady hold one fault of the SITL's table is
injected at one strength for one duration, then cleared; the run goes on for
:data:`AFTER_S`. Every frame compares the estimate with the simulator's truth.

Figures, per trial and over all (``key=value`` lines):

- ``recovery_s``: from the fault's end until the estimated depth and roll, pitch and yaw are
  within :data:`DEPTH_OK_M` and :data:`ANGLE_OK_DEG` of the truth and stay there for
  :data:`STAY_S` (inf: not within the run). Goal: ``recovery_s_max`` ≤ 5 s.
- ``diverged``: the error against the truth stayed beyond 4σ of the filter's own covariance
  for more than 1 s (depth, roll, pitch or yaw), or the depth error exceeded 0.5 m, at any time
  from the fault's start on.
- ``fired``: the estimator failsafe (FS_EKF_ACTION) fired from the fault's start on.
  ``silent_divergences`` counts trials that diverged without it. Goal: 0.
- ``acc_burst_depth_excursion_m``: in the trial of a 2 s accelerometer burst of 6 m/s²
  (``acc_spike``), the largest |true depth − reference| from the burst's start to 5 s after
  its end. Goal: ≤ 0.2 m.

Prints ``faults_goal=pass`` when all three goals hold, else ``faults_goal=fail``.

Run: ``.venv/bin/python bench/faults.py`` (a minute or two), ``--quick`` for three trials.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass

from autopilot.failsafe import EST_UNHEALTHY
from autopilot.lockstep import Lockstep
from rovcore.kinematics import euler_floats
from rovlink.protocol import mavlink

HOLD_DEPTH_M = 2.0
STEADY_S = 8.0  #: s of steady hold before the fault
AFTER_S = 12.0  #: s after the fault's end
DEPTH_OK_M = 0.05
ANGLE_OK_DEG = 2.0
STAY_S = 2.0
DIVERGED_SIGMA = 4.0
DIVERGED_FOR_S = 1.0
DIVERGED_DEPTH_M = 0.5
LOOP_HZ = 100

#: (fault, keyword arguments of Faults.inject, durations in s): every fault that reaches the
#: estimator, at strengths from barely there to beyond the sensor.
TRIALS = [("none", {}, 3.0)] + [
    ("acc_spike", {"value": v}, d) for v in (3.0, 6.0, 12.0) for d in (1.0, 3.0)
] + [
    ("acc_saturation", {"value": v}, d) for v in (6.0, 12.0) for d in (1.0, 3.0)
] + [
    ("vibration", {"value": v}, d) for v in (0.5, 2.0, 8.0) for d in (2.0, 5.0)
] + [
    ("shock", {"value": v, "direction": a}, None) for v in (10.0, 40.0) for a in (0.0, 90.0)
] + [
    ("mag_burst", {"value": v}, d) for v in (5.0, 50.0, 400.0) for d in (1.0, 3.0)
] + [
    ("pressure_glitch", {"index": i, "value": v}, 3.0) for i in (0, 1) for v in (5.0, 50.0)
] + [
    ("pressure_stuck", {"index": i}, 3.0) for i in (0, 1)
] + [
    ("pressure_open", {"index": i}, 3.0) for i in (0, 1)
]
ACC_BURST = ("acc_spike", {"value": 6.0}, 2.0)  #: the trial of acc_burst_depth_excursion_m
QUICK = [("none", {}, 3.0), ACC_BURST, ("vibration", {"value": 2.0}, 2.0),
         ("pressure_stuck", {"index": 0}, 3.0)]


@dataclass
class Trial:
    """One trial's figures."""

    name: str
    recovery_s: float
    diverged: bool
    fired: bool
    depth_err_max_m: float  #: largest |estimated − true depth| from the fault's start, m
    angle_err_max_deg: float  #: largest roll, pitch or yaw error from the fault's start, deg
    depth_excursion_m: float  #: largest |true depth − reference| from the fault's start, m
    diverged_on: str = ""  #: what diverged first: "depth 0.031 m > 4 x 0.006" and the like


def _wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def fly(fault: str, kwargs: dict, duration_s: float | None, controller: str = "lq",
        seed: int = 4) -> Trial:
    """Fly one trial (module docstring) and return its figures."""
    loop = Lockstep(gcs_log=False, seed=seed, start_pos_ned=(0.0, 0.0, HOLD_DEPTH_M))
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, 1 if controller == "lq" else 0)
    refs = loop.ap.refi.refs
    refs.yaw, refs.depth = 0.0, HOLD_DEPTH_M
    loop.run(STEADY_S)
    sim, ap = loop.sim, loop.ap
    if fault != "none":  # "none": the same flight without a fault, the criteria's baseline
        sim.faults.inject(fault, duration_s=duration_s, **kwargs)
    t_fault = sim.t_s
    fired = False
    t_end = math.nan  # when the fault was gone
    ok_since = math.nan
    recovery = math.inf
    beyond_since = math.nan
    diverged = False
    diverged_on = ""
    beyond_what = ""
    depth_err_max = angle_err_max = excursion = 0.0
    for _ in range(round((AFTER_S + (duration_s or 1.0) + 1.0) * LOOP_HZ)):
        loop.step()
        t = sim.t_s
        if t_end != t_end and fault not in sim.faults.active:
            t_end = t
        est, truth = ap.est, sim.truth()
        roll, pitch, yaw = (math.degrees(a) for a in euler_floats(truth.q))
        errs = (est.depth_m - truth.pos_ned[2], math.degrees(est.roll_rad) - roll,
                math.degrees(est.pitch_rad) - pitch, _wrap_deg(math.degrees(est.yaw_rad) - yaw))
        sds = (est.depth_sd_m, math.degrees(est.roll_sd_rad), math.degrees(est.pitch_sd_rad),
               math.degrees(est.yaw_sd_rad))
        fired = fired or bool(ap.failsafes.active & EST_UNHEALTHY)
        depth_err = abs(errs[0]) if errs[0] == errs[0] else math.inf
        depth_err_max = max(depth_err_max, depth_err)
        angle_err_max = max(angle_err_max, *(abs(e) for e in errs[1:]))
        excursion = max(excursion, abs(truth.pos_ned[2] - HOLD_DEPTH_M))
        beyond = [f"{n} {abs(e):.3g} > {DIVERGED_SIGMA:g} x {s:.2g} at {t - t_fault:.1f} s"
                  for n, e, s in zip(("depth", "roll", "pitch", "yaw"), errs, sds, strict=True)
                  if not abs(e) <= DIVERGED_SIGMA * s]
        if beyond:
            if beyond_since != beyond_since:
                beyond_since, beyond_what = t, beyond[0]
            if t - beyond_since > DIVERGED_FOR_S and not diverged:
                diverged, diverged_on = True, beyond_what
        else:
            beyond_since = math.nan
        if depth_err > DIVERGED_DEPTH_M and not diverged:
            diverged, diverged_on = True, f"depth {depth_err:.2f} m at {t - t_fault:.1f} s"
        if t_end == t_end and recovery == math.inf:
            ok = depth_err <= DEPTH_OK_M and all(abs(e) <= ANGLE_OK_DEG for e in errs[1:])
            if not ok:
                ok_since = math.nan
            elif ok_since != ok_since:
                ok_since = t
            elif t - ok_since >= STAY_S:
                recovery = max(0.0, ok_since - t_end)
    label = fault + "".join(f" {k}={v:g}" for k, v in kwargs.items()) + (
        f" {duration_s:g}s" if duration_s is not None else "")
    return Trial(label, recovery, diverged, fired, depth_err_max, angle_err_max, excursion,
                 diverged_on)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", choices=("lq", "dec"), default="lq")
    ap.add_argument("--seed", type=int, default=4)
    ap.add_argument("--quick", action="store_true", help="four trials only")
    ap.add_argument("--only", metavar="FAULT", action="append",
                    help="only the trials of this fault (repeatable); the goal then covers "
                         "them only")
    args = ap.parse_args(argv)
    started = time.perf_counter()
    trials = QUICK if args.quick else TRIALS + [ACC_BURST]
    if args.only:
        unknown = sorted(set(args.only) - {f for f, _, _ in TRIALS})
        if unknown:
            ap.error(f"no trials of {', '.join(unknown)}; the faults here: "
                     + ", ".join(dict.fromkeys(f for f, _, _ in TRIALS)))
        trials = [t for t in trials if t[0] in args.only]
    results = []
    burst = math.nan
    for fault, kwargs, duration in trials:
        r = fly(fault, kwargs, duration, args.controller, args.seed)
        results.append(r)
        if (fault, kwargs, duration) == ACC_BURST:
            burst = r.depth_excursion_m
        print(f"trial {r.name}: recovery_s={r.recovery_s:.2f} diverged={int(r.diverged)} "
              f"fired={int(r.fired)} depth_err_max_m={r.depth_err_max_m:.3f} "
              f"angle_err_max_deg={r.angle_err_max_deg:.2f} "
              f"depth_excursion_m={r.depth_excursion_m:.3f}"
              + (f" ({r.diverged_on})" if r.diverged else ""), flush=True)
    recovery_max = max(r.recovery_s for r in results)
    silent = sum(r.diverged and not r.fired for r in results)
    print(f"trials={len(results)} controller={args.controller} seed={args.seed}")
    print(f"recovery_s_max={recovery_max:.2f}")
    print(f"acc_burst_depth_excursion_m={burst:.3f}")
    print(f"divergences={sum(r.diverged for r in results)}")
    print(f"silent_divergences={silent}")
    print(f"failsafes_fired={sum(r.fired for r in results)}")
    ok = recovery_max <= 5.0 and not burst > 0.2 and silent == 0
    print(f"faults_goal={'pass' if ok else 'fail'}")
    print(f"wall_s={time.perf_counter() - started:.0f}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
