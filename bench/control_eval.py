"""How well each controller holds depth and heading: standard manoeuvres in lockstep SITL with
sensor noise and the estimator in the loop (the whole autopilot, over MAVLink in memory).

Manoeuvres (each for controller ``lq`` and ``dec``, and again with the plant's coefficients
perturbed by up to ±20 %, suffix ``_perturbed``):

- ``depth_step``    floating at the surface, depth reference 2 m;
- ``heading_step``  at 2 m, heading reference +90°;
- ``pitch_step``    at 2 m, pitch reference +10°;
- ``buoyancy``      holding 2 m, buoyancy +10 N at 5 s, back to −10 N at 25 s (the disturbance
                    ArduSub's autotest uses);
- ``current``       holding 2 m in a 0.2 m/s current (north, along the hull).

Each run starts still: a level calibration (2 s), 1 s more, then arm and go.

Printed per manoeuvre as ``<controller>.<manoeuvre>.<metric>=``:

- ``rise_s``        10 % → 90 % of a step (nan for the hold manoeuvres);
- ``overshoot_pct`` beyond the step, in % of the step (nan for the holds);
- ``settle_s``      last time outside the 2 % band of the step (holds: outside ±2 cm);
- ``rms``           steady-state RMS error (m for depth, deg for angles): last 10 s of a step,
                    the whole run after 2 s for a hold;
- ``iae``           integral of the absolute error over the run (m·s or deg·s);
- ``peak_code``     the motor code farthest from stop, reported as 127 + |code − 127|.

Goals for the LQ controller (issue #5), and the looser ones stated for the ±20 % perturbed plant
(the controller keeps the nominal model), checked in :data:`GOALS` and printed as
``lq.<manoeuvre>.goal=pass`` or ``=FAIL`` with the figure that missed:

==================  ==========================  ==================================
manoeuvre           nominal                     perturbed ±20 %
==================  ==========================  ==================================
depth_step          overshoot ≤ 5 %, settle ≤ 8 s   overshoot ≤ 8 %, settle ≤ 10 s
heading_step        overshoot ≤ 3 %, settle ≤ 8 s,  overshoot ≤ 5 %, settle ≤ 10 s,
                    hold RMS ≤ 1°                   hold RMS ≤ 1.5°
buoyancy, current   depth hold RMS ≤ 2 cm           depth hold RMS ≤ 3 cm
==================  ==========================  ==================================

(The heading "hold RMS" is the ``rms`` of the heading step: the last 10 s, against truth.)

Also ``lq_step_us=`` and ``dec_step_us=``: median cost of one controller step plus allocation.
A PNG of the responses goes to ``bench/out/control_eval.png``.

Run: ``.venv/bin/python bench/control_eval.py`` (about a minute).
"""

from __future__ import annotations

import math
import statistics
import sys
import timeit
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.lockstep import Lockstep
from control.decentralized import DecentralizedController
from control.lq import LQController
from control.types import Pilot, References
from rovlink.kinematics import euler_from_quat
from rovlink.params import ParamRegistry
from rovlink.protocol import mavlink
from rovlink.state import Estimate
from rovlink.vehicle import Vehicle

CTL_TYPES = {"lq": 1, "dec": 0}  #: CTL_TYPE of each controller; both fly ALT_HOLD
OUT = Path(__file__).with_name("out")


@dataclass
class Manoeuvre:
    name: str
    seconds: float
    start_depth: float
    signal: str  # "depth", "yaw" or "pitch"
    step: tuple[float, float] | None  # (from, to) for steps; None for a hold at 2 m
    current: tuple[float, float, float] = (0.0, 0.0, 0.0)


MANOEUVRES = [
    Manoeuvre("depth_step", 25.0, 0.1, "depth", (0.0, 2.0)),
    Manoeuvre("heading_step", 20.0, 2.0, "yaw", (0.0, 90.0)),
    Manoeuvre("pitch_step", 15.0, 2.0, "pitch", (0.0, 10.0)),
    Manoeuvre("buoyancy", 45.0, 2.0, "depth", None),
    Manoeuvre("current", 30.0, 2.0, "depth", None, current=(0.2, 0.0, 0.0)),
]


#: (manoeuvre, perturbed) → {metric: upper bound}: the goals in the module docstring.
GOALS = {
    ("depth_step", False): {"overshoot_pct": 5.0, "settle_s": 8.0},
    ("depth_step", True): {"overshoot_pct": 8.0, "settle_s": 10.0},
    ("heading_step", False): {"overshoot_pct": 3.0, "settle_s": 8.0, "rms": 1.0},
    ("heading_step", True): {"overshoot_pct": 5.0, "settle_s": 10.0, "rms": 1.5},
    ("buoyancy", False): {"rms": 0.02},
    ("buoyancy", True): {"rms": 0.03},
    ("current", False): {"rms": 0.02},
    ("current", True): {"rms": 0.03},
}


def verdict(name: str, perturbed: bool, figures: dict[str, float]) -> str | None:
    """"pass", or "FAIL" with what missed, for a manoeuvre with goals; None without goals."""
    goals = GOALS.get((name, perturbed))
    if goals is None:
        return None
    missed = [f"{k}={figures[k]:.3g}>{v:g}" for k, v in goals.items() if not figures[k] <= v]
    return "pass" if not missed else "FAIL(" + ",".join(missed) + ")"


def fly(controller: str, m: Manoeuvre, perturb: float) -> dict[str, np.ndarray]:
    """Run one manoeuvre; return time, the signal (truth), its reference and the peak codes."""
    loop = Lockstep(gcs_log=False, seed=3, perturb=perturb, current_ned=m.current,
                    start_pos_ned=(0.0, 0.0, m.start_depth))
    # Still and upright at the start: the level calibration an operator does before a dive
    # (QGC's "level horizon"), then the estimator settles on the surface or at depth.
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, CTL_TYPES[controller])
    refs = loop.ap.refi.refs
    refs.yaw = 0.0
    refs.depth = 2.0 if m.signal != "depth" or m.step is None else m.step[1]
    if m.signal == "yaw":
        refs.yaw = math.radians(m.step[1])
    if m.signal == "pitch":
        refs.pitch = math.radians(m.step[1])
    t, y, peak = [], [], []
    for k in range(round(m.seconds * 100)):
        if m.name == "buoyancy":
            if k == 500:
                loop.sim.plant.buoyancy_offset_N = 10.0
            elif k == 2500:
                loop.sim.plant.buoyancy_offset_N = -10.0
        loop.step()
        truth = loop.sim.truth()
        if m.signal == "depth":
            value = truth.pos_ned[2]
        else:
            _, pitch, yaw = euler_from_quat(truth.q)
            value = math.degrees(yaw if m.signal == "yaw" else pitch)
        t.append(loop.t)
        y.append(value)
        peak.append(max(abs(c - 127) for c in loop.ap.out.codes))
    return {"t": np.array(t) - t[0], "y": np.array(y), "peak": np.array(peak)}


def metrics(m: Manoeuvre, run: dict[str, np.ndarray]) -> dict[str, float]:
    t, y = run["t"], run["y"]
    out = {"peak_code": 127 + float(run["peak"].max())}
    if m.step is not None:
        y0, y1 = m.step if m.signal != "depth" else (y[0], m.step[1])
        span = y1 - y0
        frac = (y - y0) / span
        above10, above90 = np.nonzero(frac >= 0.1)[0], np.nonzero(frac >= 0.9)[0]
        out["rise_s"] = (t[above90[0]] - t[above10[0]]) if len(above90) else math.nan
        out["overshoot_pct"] = max(0.0, (frac.max() - 1.0) * 100.0)
        outside = np.nonzero(np.abs(y - y1) > 0.02 * abs(span))[0]
        out["settle_s"] = t[outside[-1]] if len(outside) else 0.0
        tail = t >= t[-1] - 10.0
        out["rms"] = float(np.sqrt(np.mean((y[tail] - y1) ** 2)))
        out["iae"] = float(np.trapezoid(np.abs(y - y1), t))
    else:
        err = y - 2.0
        out["rise_s"] = out["overshoot_pct"] = math.nan
        outside = np.nonzero(np.abs(err) > 0.02)[0]
        out["settle_s"] = t[outside[-1]] if len(outside) else 0.0
        after = t >= 2.0
        out["rms"] = float(np.sqrt(np.mean(err[after] ** 2)))
        out["iae"] = float(np.trapezoid(np.abs(err), t))
    return out


def step_cost_us() -> dict[str, float]:
    params, veh = ParamRegistry(), Vehicle.load()
    lq, dec = LQController(params, veh), DecentralizedController(params, veh)
    est = Estimate.of(0.01, 0.02, 0.3, 0.01, 0.02, 0.03, 1.5, 0.1)
    refs = References(depth=2.0, yaw=1.0)

    def median(fn):
        return statistics.median(timeit.repeat(fn, number=2000, repeat=7)) / 2000 * 1e6

    return {"lq_step_us": median(lambda: lq.step(est, refs, 0.01)),
            "dec_step_us": median(lambda: dec.step(est, refs, Pilot(), 0.01))}


def plot(runs: dict) -> Path | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("no matplotlib: skipping the picture", file=sys.stderr)
        return None
    fig, axes = plt.subplots(len(MANOEUVRES), 1, figsize=(9, 2.6 * len(MANOEUVRES)))
    for ax, m in zip(axes, MANOEUVRES, strict=True):
        for (controller, name, perturbed), run in runs.items():
            if name != m.name:
                continue
            style = "--" if perturbed else "-"
            ax.plot(run["t"], run["y"], style, label=f"{controller}{' ±20 %' if perturbed else ''}")
        ax.set_title(m.name)
        ax.set_ylabel({"depth": "depth m", "yaw": "yaw deg", "pitch": "pitch deg"}[m.signal])
        if m.signal == "depth":
            ax.invert_yaxis()
        ax.grid(True)
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t s")
    fig.tight_layout()
    OUT.mkdir(exist_ok=True)
    path = OUT / "control_eval.png"
    fig.savefig(path, dpi=80)
    return path


def main() -> None:
    runs = {}
    for perturbed in (False, True):
        for m in MANOEUVRES:
            for controller in ("lq", "dec"):
                run = fly(controller, m, 0.2 if perturbed else 0.0)
                runs[(controller, m.name, perturbed)] = run
                suffix = "_perturbed" if perturbed else ""
                figures = metrics(m, run)
                for key, value in figures.items():
                    print(f"{controller}.{m.name}{suffix}.{key}={value:.4g}", flush=True)
                goal = verdict(m.name, perturbed, figures) if controller == "lq" else None
                if goal:
                    print(f"{controller}.{m.name}{suffix}.goal={goal}", flush=True)
    for key, value in step_cost_us().items():
        print(f"{key}={value:.1f}")
    path = plot(runs)
    if path:
        print(f"picture={path}")


if __name__ == "__main__":
    main()
