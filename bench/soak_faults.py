"""A long dive under faults: does the vehicle come back from every one, for hours, with nothing
lost and no memory growing?

The whole stack in lockstep (:class:`autopilot.lockstep.Lockstep`, with the tlog the onboard
autopilot writes): a level calibration, then ALT_HOLD at 2 m with the LQ (``--controller dec``
for the decentralized one), turning to a new heading every fault.  Every :data:`EVERY_S` one
fault of the SITL's whole table (:data:`rovlink.sim_faults.FAULTS`) is drawn, with its channel
and a strength from :data:`STRENGTHS`, injected for 2–20 s (a shock for its own length, a
kidnap once) and cleared.  Then the pilot's part: a fault that surfaced the vehicle (a leak,
a silent board, a failed estimator...) leaves it in SURFACE; once the fault is gone the pilot
sets ALT_HOLD again and it dives back.

**The battery is swapped at every fault**, to full: the soak is about faults, and a drained
pack would surface the vehicle for good (the BATT_CRT_VOLT failsafe), ending the soak.  A pack
that loses volts is one of the table's faults (``battery_drop``).

A fault is **recovered** when, within :data:`RECOVER_S` of its end (of the dive back, after a
surfacing), the true depth is within :data:`DEPTH_BACK_M` of the reference and the estimate
within 5 cm and 2° of the truth, both for :data:`STAY_S`.

Prints ``key=value`` lines, one per fault (``fault k: ...``) and then:

- ``faults``, ``recovered``, ``surfaced`` (how many surfaced and dived again);
- ``rss_growth_mb_per_h``: resident memory growth after :data:`WARMUP_S` of warm-up, MB per
  simulated hour (goal: < 1);
- ``frames_sent``, ``frames_stepped``: board frames the SITL sent and the node stepped (equal);
- ``tlog_board_frames``, ``tlog_commands``, ``commands_sent``, ``tlog_damage``: the tlog has
  every frame and every motor command, undamaged;
- ``soak_faults=pass`` when every fault was recovered from, memory stayed flat, every frame
  was stepped and the tlog holds everything; else ``soak_faults=fail``.

Run: ``.venv/bin/python bench/soak_faults.py`` (2 simulated hours: minutes here), ``--hours``
for another length.  The tlog is written to a temporary folder and removed.
"""

from __future__ import annotations

import argparse
import math
import random
import tempfile
import time
from pathlib import Path

from autopilot.lockstep import Lockstep
from rovcore.kinematics import euler_floats
from rovlink.protocol import COMP_BOARD, mavlink
from rovlink.sim_faults import FAULTS
from rovlink.tlog import TlogReader
from sitl import board as sitl_board

HOLD_DEPTH_M = 2.0
EVERY_S = 180.0  #: a fault every this many simulated s
RECOVER_S = 60.0  #: the longest a recovery may take, s
DEPTH_BACK_M = 0.1
DEPTH_OK_M = 0.05
ANGLE_OK_DEG = 2.0
STAY_S = 2.0
WARMUP_S = 600.0  #: simulated s before memory is counted
LOOP_HZ = 100
#: The strength of each fault with a value: drawn uniformly in this range, in its unit
#: (the table's range holds values beyond any pool: these are what a pool gives).
STRENGTHS = {
    "leak": (1.0, 1.0), "mag_burst": (-400.0, 400.0), "acc_spike": (3.0, 12.0),
    "acc_saturation": (6.0, 12.0), "vibration": (0.5, 8.0), "shock": (10.0, 40.0),
    "pressure_glitch": (5.0, 50.0), "thruster_weak": (0.2, 0.8), "battery_drop": (1.0, 6.0),
    "buoyancy": (-20.0, 20.0), "current": (0.05, 0.3), "kidnap": (1.0, 5.0),
}


def _rss_mb() -> float:
    """This process's resident memory now, MB."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * 4096 / 1e6


def _draw(rng: random.Random) -> tuple[str, dict, float | None]:
    """One fault of the table: (name, keyword arguments of Faults.inject, duration s)."""
    name = rng.choice(sorted(FAULTS))
    spec = FAULTS[name]
    kwargs: dict = {}
    if spec.indices:
        kwargs["index"] = rng.randrange(len(spec.indices))
    if "value" in spec.args:
        kwargs["value"] = rng.uniform(*STRENGTHS[name])
    if "direction" in spec.args:
        kwargs["direction"] = rng.uniform(0.0, 360.0)
    duration = None if name in ("shock", "kidnap") else rng.uniform(2.0, 20.0)
    return name, kwargs, duration


def soak(hours: float, controller: str, seed: int) -> int:
    """Fly the soak (module docstring); print its figures; return 0 when it passed."""
    rng = random.Random(seed)
    folder = tempfile.TemporaryDirectory(prefix="rov-soak-")
    tlog = Path(folder.name) / "soak.tlog"
    loop = Lockstep(gcs_log=False, seed=seed, start_pos_ned=(0.0, 0.0, HOLD_DEPTH_M),
                    tlog=tlog)
    sim, ap = loop.sim, loop.ap
    counts = {"frames": 0, "commands": 0}
    board_send = sim.board.ep.send_values

    def counting_board(packer, *values):
        counts["frames"] += packer is sitl_board._PACK_RAW_IMU
        return board_send(packer, *values)

    sim.board.ep.send_values = counting_board
    node_send = ap.board.send_values

    def counting_node(packer, *values):
        counts["commands"] += 1
        return node_send(packer, *values)

    ap.board.send_values = counting_node
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, 1 if controller == "lq" else 0)
    ap.refi.refs.yaw, ap.refi.refs.depth = 0.0, HOLD_DEPTH_M  # (a mode change makes new refs)
    started = time.perf_counter()
    rss_warm = None
    t_warm = math.nan
    faults = recovered = surfaced = 0
    end_s = loop.t + hours * 3600.0
    while loop.t + EVERY_S <= end_s + 1e-9:
        loop.run(EVERY_S - RECOVER_S - 30.0)  # steady between faults
        if rss_warm is None and loop.t >= WARMUP_S:
            rss_warm, t_warm = _rss_mb(), loop.t
        sim.battery.charge = 1.0  # swapped (module docstring)
        name, kwargs, duration = _draw(rng)
        ap.refi.refs.yaw = math.radians(rng.uniform(-180.0, 180.0))
        sim.faults.inject(name, duration_s=duration, **kwargs)
        faults += 1
        t_fault = loop.t
        went_up = False
        # until the fault is over (a kidnap is over at once)
        while name in sim.faults.active and loop.t - t_fault < 30.0:
            loop.step()
        if name in sim.faults.active:
            sim.faults.clear(name)
        back_from = loop.t
        ok_since = math.nan
        recovery = math.inf
        while loop.t - back_from < RECOVER_S + 5.0:
            if ap.refi.mode != mavlink.ROV_MODE_ALT_HOLD or not ap.armed:
                went_up = True  # it surfaced: the pilot takes it down again
                if not ap.armed:
                    ap.arm(True)
                ap.set_mode(mavlink.ROV_MODE_ALT_HOLD)
                ap.refi.refs.depth = HOLD_DEPTH_M
                back_from, ok_since = loop.t, math.nan
            loop.step()
            truth, est = sim.last_truth, ap.est
            roll, pitch, yaw = (math.degrees(a) for a in euler_floats(truth.q))
            errs = (math.degrees(est.roll_rad) - roll, math.degrees(est.pitch_rad) - pitch,
                    (math.degrees(est.yaw_rad) - yaw + 180.0) % 360.0 - 180.0)
            ok = (abs(truth.pos_ned[2] - HOLD_DEPTH_M) <= DEPTH_BACK_M
                  and abs(est.depth_m - truth.pos_ned[2]) <= DEPTH_OK_M
                  and all(abs(e) <= ANGLE_OK_DEG for e in errs))
            if not ok:
                ok_since = math.nan
            elif ok_since != ok_since:
                ok_since = loop.t
            elif loop.t - ok_since >= STAY_S:
                recovery = ok_since - back_from
                break
        recovered += recovery <= RECOVER_S
        surfaced += went_up
        args = " ".join(f"{k}={v:.3g}" for k, v in kwargs.items())
        print(f"fault {faults}: {name} {args}"
              + (f" {duration:.1f}s" if duration is not None else "")
              + f" at {t_fault / 60:.1f} min: recovery_s={recovery:.1f}"
              + (" surfaced_and_dived_again=1" if went_up else ""), flush=True)
    loop.run(max(0.0, end_s - loop.t))
    rss_end = _rss_mb()
    growth = ((rss_end - rss_warm) / ((loop.t - t_warm) / 3600.0)
              if rss_warm is not None and loop.t > t_warm else math.nan)
    stepped = ap.counters.frames
    loop.tlog.close()
    reader = TlogReader(tlog, only={mavlink.MAVLINK_MSG_ID_RAW_IMU,
                                    mavlink.MAVLINK_MSG_ID_ROV_MOTOR_COMMAND})
    board_frames = commands = 0
    for _, m in reader:
        if m.get_type() == "RAW_IMU":
            board_frames += m.get_srcComponent() == COMP_BOARD
        else:
            commands += 1
    damage = len(reader.damage)
    folder.cleanup()
    print(f"hours={hours:g} controller={controller} seed={seed}")
    print(f"faults={faults}")
    print(f"recovered={recovered}")
    print(f"surfaced={surfaced}")
    print(f"rss_warm_mb={rss_warm:.1f}" if rss_warm is not None else "rss_warm_mb=nan")
    print(f"rss_end_mb={rss_end:.1f}")
    print(f"rss_growth_mb_per_h={growth:.2f}")
    print(f"frames_sent={counts['frames']}")
    print(f"frames_stepped={stepped}")
    print(f"tlog_board_frames={board_frames}")
    print(f"commands_sent={counts['commands']}")
    print(f"tlog_commands={commands}")
    print(f"tlog_damage={damage}")
    ok = (faults > 0 and recovered == faults and growth < 1.0
          and counts["frames"] == stepped == board_frames
          and commands == counts["commands"] and damage == 0)
    print(f"soak_faults={'pass' if ok else 'fail'}")
    print(f"wall_s={time.perf_counter() - started:.0f}")
    return 0 if ok else 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=2.0, help="simulated hours (default 2)")
    ap.add_argument("--controller", choices=("lq", "dec"), default="lq")
    ap.add_argument("--seed", type=int, default=None, help="default: a fresh one, printed")
    args = ap.parse_args(argv)
    if not 0.1 <= args.hours <= 100:
        ap.error("--hours must be between 0.1 and 100")
    seed = args.seed if args.seed is not None else random.SystemRandom().randrange(2**31)
    return soak(args.hours, args.controller, seed)


if __name__ == "__main__":
    raise SystemExit(main())
