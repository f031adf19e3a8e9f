"""How well each controller holds depth and heading: standard manoeuvres in lockstep SITL with
sensor noise and the estimator in the loop (the whole autopilot, over MAVLink in memory).

Manoeuvres (each for controller ``lq`` and ``dec``, and again with the plant's coefficients
perturbed by up to ±20 %, suffix ``_perturbed``):

- ``depth_step``    floating at the surface, depth reference 2 m;
- ``heading_step``  at 2 m, heading reference +90°;
- ``pitch_step``    at 2 m, pitch reference +10°;
- ``buoyancy``      holding 2 m, buoyancy +10 N at 5 s, back to −10 N at 25 s (the disturbance
                    ArduSub's autotest uses);
- ``current``       holding 2 m in a 0.2 m/s current (north, along the hull);
- ``depth_hold``    holding 2 m for 30 s, measured over the last 20 s;
- ``heading_hold``  at 2 m, heading reference +90°, 40 s, measured over the last 20 s;
- ``gcs_loss_surface``, ``leak_surface``  holding 2 m, the GCS goes quiet (the leak sensor
                    goes wet) at 2 s: the failsafe surfaces (SURFACE flies the same whichever
                    controller held the depth before).

Each run starts still: a level calibration (2 s), 1 s more, then arm and go.

Printed per manoeuvre as ``<controller>.<manoeuvre>.<metric>=``:

- ``rise_s``        10 % → 90 % of a step (nan for the hold manoeuvres);
- ``overshoot_pct`` beyond the step, in % of the step (nan for the holds);
- ``settle_s``      last time outside the 2 % band of the step (holds: outside ±2 cm);
- ``rms``           steady-state RMS error (m for depth, deg for angles): last 10 s of a step,
                    the whole run after 2 s for a hold, the measured window for the two
                    ``*_hold`` manoeuvres;
- ``iae``           integral of the absolute error over the run (m·s or deg·s);
- ``peak_code``     the motor code farthest from stop, reported as 127 + |code − 127|;
- for the two surfacing manoeuvres instead of the step and hold figures:
  ``time_to_surface_s`` (from the event to the first frame shallower than 0.25 m),
  ``worst_pitch_deg``, and how the vehicle comes to rest at its floating depth, from the first
  crossing of ``SURF_DEPTH``: ``float_overshoot_m`` (above it), ``sink_back_m`` (back down
  below a depth already reached) and ``float_settle_s`` (last time outside ±2 cm of it);

and for ``depth_hold`` and ``heading_hold`` the thrusters' activity over the measured window
(defined in :mod:`autopilot.evaluate.manoeuvres` and :mod:`logtools.activity`), per thruster
``<n>`` of T, yf, yr, zf, zr: ``code_std_<n>`` (codes), ``code_step_mean_<n>`` (mean |Δcode|
per frame), ``reversals_per_min_<n>`` (direction changes beyond the ±3-code dead band per
minute), ``energy_wh_per_min_<n>`` (Σ the SITL's motor current × bus voltage × dt, Wh per
minute); and the summaries ``code_std``, ``code_step_mean``, ``reversals_per_min`` (the
largest of the thrusters the manoeuvre works: zf, zr in depth_hold, yf, yr in heading_hold)
and ``energy_wh_per_min`` (all five).

The manoeuvres, their flying and their metrics live in :mod:`autopilot.evaluate.manoeuvres`,
which ``rov evaluate`` campaigns share.

Goals for the LQ controller, and the looser ones stated for the ±20 % perturbed plant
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
depth_hold          RMS ≤ 1 cm                      –
heading_hold        RMS ≤ 1°                        –
gcs_loss_surface,   ≤ 5 cm above the floating       the same
leak_surface        depth, ≤ 5 cm back down,
                    settled (±2 cm) in 8 s
==================  ==========================  ==================================

(The heading "hold RMS" is the ``rms`` of the heading step: the last 10 s, against truth.  The
surfacing goals are SURFACE's, so they are printed after either controller's hold.)

The quiet-thruster goals, nominal plant with sensor noise, both controllers, checked in
:data:`autopilot.evaluate.manoeuvres.ACTIVITY_GOALS` against today's figures
(:data:`~autopilot.evaluate.manoeuvres.BASELINE`, measured before the tuning) and printed as
``<controller>.depth_hold.activity_goal=`` and ``<controller>.heading_hold.activity_goal=``:

- LQ: RMS ≤ 1 cm (depth_hold) and ≤ 1° (heading_hold), ``code_std`` ≤ 5 codes,
  ``reversals_per_min`` ≤ 6, ``energy_wh_per_min`` no more than today;
- decentralized: RMS within 120 % of today's, ``code_std`` at most half today's.

Also ``lq_step_us=`` and ``dec_step_us=``: median cost of one controller step plus allocation.
A PNG of the responses goes to ``bench/out/control_eval.png``.

Run: ``.venv/bin/python bench/control_eval.py`` (about three minutes).  For the tuner, instead
of the evaluation:

- ``--delay-margin``: per controller, the largest extra actuation delay (SimConfig's
  ``actuation_delay_frames``, 10 ms a frame, 0 … :data:`DELAY_MAX_FRAMES`) at which the
  nominal plant still meets :data:`DELAY_LIMITS` (depth_step overshoot ≤ 8 %, depth_hold RMS
  ≤ 3 cm), printed as ``<controller>.delay_margin_ms=``, with one line per delay flown;
  searched coarse (every :data:`DELAY_COARSE_FRAMES` frames) then fine below the first miss;
- ``--tradeoff``: per controller, the depth_hold and heading_hold for each value of the
  parameter :data:`TRADEOFF` names (the current default always among them) and once with all
  of :data:`DEFAULTS_BEFORE`, one line per setting, and precision (RMS) against ``code_std``
  and against energy in ``bench/out/control_tradeoff.png``;
- ``--before`` (with either, or alone for the evaluation): every flight with
  :data:`DEFAULTS_BEFORE`, the settings before the quiet-thruster work.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import timeit
from pathlib import Path

from autopilot.evaluate import sweep
from autopilot.evaluate.manoeuvres import (
    BY_NAME,
    MANOEUVRES,
    activity_verdict,
    fly,
    metrics,
    verdict,
)
from control.decentralized import DecentralizedController
from control.lq import LQController
from control.types import Pilot, References
from rovcore.params import ParamRegistry
from rovcore.state import Estimate
from rovcore.vehicle import Vehicle

OUT = Path(__file__).with_name("out")
CONTROLLERS = ("lq", "dec")
#: The failsafe manoeuvres flown besides :data:`MANOEUVRES`: SURFACE, after each hold.
SURFACING = (BY_NAME["gcs_loss_surface"], BY_NAME["leak_surface"])
FLOWN = (*MANOEUVRES, *SURFACING)

# ---- --tradeoff: the tuner's table ---------------------------------------------------------
#: controller → (the parameter swept, the values flown, in its unit): the LQ's depth weight
#: λ2 and the decentralized loops' output filter, the others at today's defaults.
TRADEOFF = {"lq": ("LQ_LAM2_D", [0.01, 0.03, 0.05, 0.1, 0.3, 1.0]),
            "dec": ("DEC_OUT_TAU", [0.0, 0.05, 0.1, 0.15, 0.2, 0.3])}
#: Every default the quiet-thruster work changed, as it was before (rovcore/parameters.toml
#: then).  ``--before`` flies with them; the trade-off marks them with a cross.  Not a
#: parameter, so not undone: codes within the dead band are now sent as the stop itself.
DEFAULTS_BEFORE = {"EKF_VERT_NSE": 0.1, "LQ_LAM2_D": 0.03, "DEC_OUT_TAU": 0.0, "LQ_REV_HYST": 0}
BEFORE = False  #: ``--before``: every flight with :data:`DEFAULTS_BEFORE`


def registry(**values: float) -> ParamRegistry:
    """A fresh registry (a flight sets CTL_TYPE in it) with the ``--before`` settings when asked
    for, then ``values``."""
    params = ParamRegistry()
    for name, value in ({**DEFAULTS_BEFORE, **values} if BEFORE else values).items():
        params.set(name, value)
    return params
TRADEOFF_HOLDS = ("depth_hold", "heading_hold")  #: flown for each setting

# ---- --delay-margin ------------------------------------------------------------------------
#: manoeuvre → (metric, upper bound): a delay passes while every one holds (nominal plant).
DELAY_LIMITS = {"depth_step": ("overshoot_pct", 8.0), "depth_hold": ("rms", 0.03)}
DELAY_MAX_FRAMES = 30  #: the longest extra delay tried, board frames
DELAY_COARSE_FRAMES = 5  #: the coarse search's step, board frames
FRAME_MS = 10.0  #: one board frame at 100 Hz, ms


def step_cost_us() -> dict[str, float]:
    params, veh = ParamRegistry(), Vehicle.load()
    lq = LQController.from_params(params, veh)
    dec = DecentralizedController.from_params(params, veh)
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
    fig, axes = plt.subplots(len(FLOWN), 1, figsize=(9, 2.6 * len(FLOWN)))
    for ax, m in zip(axes, FLOWN, strict=True):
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


def evaluate() -> None:
    """The manoeuvres, their metrics and goals, the step costs and the picture."""
    runs = {}
    for perturbed in (False, True):
        for m in FLOWN:
            for controller in CONTROLLERS:
                run = fly(controller, m, 0.2 if perturbed else 0.0, params=registry())
                runs[(controller, m.name, perturbed)] = run
                suffix = "_perturbed" if perturbed else ""
                figures = metrics(m, run)
                for key, value in figures.items():
                    print(f"{controller}.{m.name}{suffix}.{key}={value:.4g}", flush=True)
                judged = controller == "lq" or m in SURFACING
                goal = verdict(m.name, perturbed, figures) if judged else None
                if goal:
                    print(f"{controller}.{m.name}{suffix}.goal={goal}", flush=True)
                quiet = None if perturbed else activity_verdict(controller, m.name, figures)
                if quiet:
                    print(f"{controller}.{m.name}.activity_goal={quiet}", flush=True)
    for key, value in step_cost_us().items():
        print(f"{key}={value:.1f}")
    path = plot(runs)
    if path:
        print(f"picture={path}")


def delay_passes(controller: str, frames: int) -> tuple[bool, str]:
    """Fly :data:`DELAY_LIMITS`' manoeuvres with ``frames`` of extra actuation delay: whether
    every limit held, and what missed (the first miss ends the check)."""
    for name, (metric, bound) in DELAY_LIMITS.items():
        m = BY_NAME[name]
        value = metrics(m, fly(controller, m, 0.0, params=registry(),
                               actuation_delay_frames=frames))[metric]
        if not value <= bound:
            return False, f"{name}.{metric}={value:.3g}>{bound:g}"
    return True, ""


def delay_margin(controller: str) -> None:
    """Search the largest extra delay that passes (see the module docstring) and print it."""
    tried: dict[int, bool] = {}

    def passes(frames: int) -> bool:
        ok, missed = delay_passes(controller, frames)
        tried[frames] = ok
        said = "pass" if ok else f"FAIL({missed})"
        print(f"{controller}.delay_{frames * FRAME_MS:g}ms={said}", flush=True)
        return ok

    # Coarse, then every frame between the last coarse pass and the first coarse miss: the
    # margin is the frame before the first miss (a later pass beyond it is no margin).
    coarse = list(range(0, DELAY_MAX_FRAMES + 1, DELAY_COARSE_FRAMES))
    if coarse[-1] != DELAY_MAX_FRAMES:
        coarse.append(DELAY_MAX_FRAMES)
    first_miss = next((f for f in coarse if not passes(f)), None)
    if first_miss is None:
        print(f"{controller}.delay_margin_ms={DELAY_MAX_FRAMES * FRAME_MS:g}")
        print(f"{controller}.delay_margin_note=no miss up to {DELAY_MAX_FRAMES} frames")
        return
    last_pass = max((f for f, ok in tried.items() if ok and f < first_miss), default=None)
    if last_pass is None:
        print(f"{controller}.delay_margin_ms=nan")
        print(f"{controller}.delay_margin_note=misses without extra delay")
        return
    for f in range(last_pass + 1, first_miss):
        if not passes(f):
            first_miss = f
            break
    print(f"{controller}.delay_margin_ms={(first_miss - 1) * FRAME_MS:g}")


def tradeoff() -> None:
    """Fly the holds for each setting of :data:`TRADEOFF` and once with :data:`DEFAULTS_BEFORE`;
    print and draw them."""
    results = {}  # controller → ([(value, {hold: figures})], {hold: figures} before)

    def holds(controller: str, **values: float) -> dict:
        return {hold: metrics(BY_NAME[hold], fly(controller, BY_NAME[hold], 0.0,
                                                 params=registry(**values)))
                for hold in TRADEOFF_HOLDS}

    def line(controller: str, what: str, figures: dict) -> None:
        print(f"{controller}.tradeoff.{what} " + " ".join(
            f"{hold}.rms_{'m' if BY_NAME[hold].signal == 'depth' else 'deg'}="
            f"{f['rms']:.4g} {hold}.code_std={f['code_std']:.4g} "
            f"{hold}.reversals_per_min={f['reversals_per_min']:.4g} "
            f"{hold}.energy_wh_per_min={f['energy_wh_per_min']:.4g}"
            for hold, f in figures.items()), flush=True)

    for controller, (name, values) in TRADEOFF.items():
        now = ParamRegistry()[name]
        # Checked against the registry's ranges; today's default is always flown.
        points = []
        for value in sorted(sweep.check(name, sorted({*values, now}))):
            points.append((value, holds(controller, **{name: value})))
            line(controller, f"{name}={value:g}" + (" marks=default_now" if value == now
                                                     else ""), points[-1][1])
        before = holds(controller, **DEFAULTS_BEFORE)
        line(controller, "before_issue", before)
        results[controller] = (points, before)
    path = plot_tradeoff(results)
    if path:
        print(f"tradeoff_picture={path}")


def plot_tradeoff(results: dict) -> Path | None:
    """Precision against code_std and against energy, a row per hold, a line per controller;
    today's default ringed, the setting before the issue marked with a cross."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("no matplotlib: skipping the picture", file=sys.stderr)
        return None
    fig, axes = plt.subplots(len(TRADEOFF_HOLDS), 2, figsize=(11, 4 * len(TRADEOFF_HOLDS)),
                             squeeze=False)
    for row, hold in zip(axes, TRADEOFF_HOLDS, strict=True):
        unit = "m" if BY_NAME[hold].signal == "depth" else "deg"
        for ax, (x_key, x_label) in zip(row, (("code_std", "code std of the worked thrusters, "
                                               "codes"),
                                              ("energy_wh_per_min", "thruster energy, Wh/min")),
                                        strict=True):
            for i, (controller, (points, before)) in enumerate(results.items()):
                name = TRADEOFF[controller][0]
                now = ParamRegistry()[name]
                xs = [f[hold][x_key] for _, f in points]
                ys = [f[hold]["rms"] for _, f in points]
                color = f"C{i}"
                ax.plot(xs, ys, "o-", color=color, label=f"{controller}: {name}")
                for (value, _), x, y in zip(points, xs, ys, strict=True):
                    ax.annotate(f"{value:g}", (x, y), fontsize=7, xytext=(3, 3),
                                textcoords="offset points")
                    if value == now:
                        ax.plot(x, y, "o", ms=13, mfc="none", mec=color)
                ax.plot(before[hold][x_key], before[hold]["rms"], "x", ms=11, color=color,
                        mew=2)
            ax.set_xlabel(x_label)
            ax.set_ylabel(f"{hold} rms, {unit}")
            ax.grid(True)
        row[0].legend(loc="best", fontsize=8, title="ringed: default now; x: all settings before",
                      title_fontsize=7)
    fig.tight_layout()
    OUT.mkdir(exist_ok=True)
    path = OUT / "control_tradeoff.png"
    fig.savefig(path, dpi=80)
    return path


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--delay-margin", action="store_true",
                   help="only the largest extra actuation delay each controller passes with")
    p.add_argument("--tradeoff", action="store_true",
                   help="only the precision / activity trade-off of TRADEOFF's settings")
    p.add_argument("--before", action="store_true",
                   help="fly with the defaults from before the quiet-thruster work")
    args = p.parse_args(argv)
    global BEFORE
    BEFORE = args.before
    if args.delay_margin:
        for controller in CONTROLLERS:
            delay_margin(controller)
    if args.tradeoff:
        tradeoff()
    if not (args.delay_margin or args.tradeoff):
        evaluate()


if __name__ == "__main__":
    main()
