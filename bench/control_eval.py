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

The manoeuvres, their flying and their metrics live in :mod:`autopilot.evaluate.manoeuvres`,
which ``rov evaluate`` campaigns share.

Goals for the LQ controller (issue #5), and the looser ones stated for the ±20 % perturbed plant
(the controller keeps the nominal model), checked in
:data:`autopilot.evaluate.manoeuvres.GOALS` and printed as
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

import statistics
import sys
import timeit
from pathlib import Path

from autopilot.evaluate.manoeuvres import MANOEUVRES, fly, metrics, verdict
from control.decentralized import DecentralizedController
from control.lq import LQController
from control.types import Pilot, References
from rovlink.params import ParamRegistry
from rovlink.state import Estimate
from rovlink.vehicle import Vehicle

OUT = Path(__file__).with_name("out")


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
