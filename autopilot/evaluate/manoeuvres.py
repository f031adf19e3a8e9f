"""Standard manoeuvres flown by the whole stack in lockstep, and the metrics of each run.

Each run starts still: a level calibration (2 s), 1 s more, then arm (ALT_HOLD, the
controller's CTL_TYPE) and go; time 0 of a trace is the first frame after arming.

==================  =========================================================================
manoeuvre           what happens
==================  =========================================================================
depth_step          floating at the surface, depth reference 2 m
heading_step        at 2 m, heading reference +90°
pitch_step          at 2 m, pitch reference +10°
buoyancy            holding 2 m, buoyancy +10 N at 5 s, −10 N at 25 s (ArduSub's autotest)
current             holding 2 m in a 0.2 m/s current (north, along the hull)
gcs_loss_surface    holding 2 m, the GCS stops its heartbeat at 2 s: the failsafe surfaces
leak_surface        holding 2 m, the leak sensor goes wet at 2 s: the failsafe surfaces
thruster_dead       holding 2 m, motor 3 (zf, front vertical) dead from 2 s
==================  =========================================================================

Metrics (:func:`metrics`), all floats:

- ``rise_s``            10 % → 90 % of a step, s (inf: not within the run; nan for others);
- ``overshoot_pct``     beyond the step, % of the step (nan for the others);
- ``settle_s``          last time outside the 2 % band of a step (holds: outside ±2 cm), s;
- ``rms``               steady-state RMS error (m for depth, deg for angles): last 10 s of a
                        step, the whole run after 2 s for a hold;
- ``iae``               integral of the absolute error over the run, m·s or deg·s;
- ``time_to_surface_s`` failsafe manoeuvres: from the event to the first frame shallower than
                        :data:`SURFACE_DEPTH_M`, s (inf: not within the run);
- ``worst_pitch_deg``   failsafe manoeuvres: largest |pitch| after the event, deg;
- ``peak_code``         the motor code farthest from stop, as 127 + |code − 127|.

:data:`METRICS` says which of them mean something for each manoeuvre (the others are nan);
a campaign counts a nan among those as a failed run.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.lockstep import Lockstep
from rovlink.kinematics import euler_floats
from rovlink.params import ParamRegistry
from rovlink.protocol import mavlink

CTL_TYPES = {"lq": 1, "dec": 0}  #: CTL_TYPE of each controller; both fly ALT_HOLD
HOLD_DEPTH_M = 2.0  #: the depth of every manoeuvre but the depth step's start, m
SURFACE_DEPTH_M = 0.25  #: shallower than this counts as surfaced, m (it floats near 0.1 m)
LOOP_HZ = 100  #: the board frame rate the frame counts below assume, Hz


@dataclass(frozen=True)
class Manoeuvre:
    """One standard manoeuvre.

    Attributes
    ----------
    name : str
    seconds : float
        Length after arming, s.
    start_depth : float
        Depth of the centre of mass at the start, m.
    signal : str
        What the step or hold is about: ``"depth"``, ``"yaw"`` or ``"pitch"``.
    step : (float, float) or None
        (from, to) of a step in m or deg; None for a hold at :data:`HOLD_DEPTH_M`.
    current : (float, float, float)
        Water velocity, NED, m/s.
    event : str or None
        What happens at ``event_s``: ``"gcs_loss"``, ``"leak"``, ``"motor_dead"``.
    event_s : float
        When, s after arming.
    motor_index : int
        The dead motor of ``"motor_dead"`` (0..4: T yf yr zf zr).
    """

    name: str
    seconds: float
    start_depth: float
    signal: str
    step: tuple[float, float] | None
    current: tuple[float, float, float] = (0.0, 0.0, 0.0)
    event: str | None = None
    event_s: float = 2.0
    motor_index: int = 3


MANOEUVRES = [
    Manoeuvre("depth_step", 25.0, 0.1, "depth", (0.0, 2.0)),
    Manoeuvre("heading_step", 20.0, 2.0, "yaw", (0.0, 90.0)),
    Manoeuvre("pitch_step", 15.0, 2.0, "pitch", (0.0, 10.0)),
    Manoeuvre("buoyancy", 45.0, 2.0, "depth", None),
    Manoeuvre("current", 30.0, 2.0, "depth", None, current=(0.2, 0.0, 0.0)),
]
#: The failsafe and fault manoeuvres (bench/control_eval.py flies only :data:`MANOEUVRES`).
FAULT_MANOEUVRES = [
    Manoeuvre("gcs_loss_surface", 25.0, 2.0, "depth", None, event="gcs_loss"),
    Manoeuvre("leak_surface", 25.0, 2.0, "depth", None, event="leak"),
    Manoeuvre("thruster_dead", 30.0, 2.0, "depth", None, event="motor_dead"),
]
#: Every manoeuvre by name.
BY_NAME = {m.name: m for m in MANOEUVRES + FAULT_MANOEUVRES}

_STEP = ("rise_s", "overshoot_pct", "settle_s", "rms", "iae", "peak_code")
_HOLD = ("settle_s", "rms", "iae", "peak_code")
_SURFACE = ("time_to_surface_s", "worst_pitch_deg", "peak_code")
#: manoeuvre → the metrics that mean something for it (the rest are nan).
METRICS = {
    "depth_step": _STEP, "heading_step": _STEP, "pitch_step": _STEP,
    "buoyancy": _HOLD, "current": _HOLD, "thruster_dead": _HOLD,
    "gcs_loss_surface": _SURFACE, "leak_surface": _SURFACE,
}
#: Every metric, in the order of a results table.
ALL_METRICS = ("rise_s", "overshoot_pct", "settle_s", "rms", "iae", "time_to_surface_s",
               "worst_pitch_deg", "peak_code")

#: (manoeuvre, perturbed) → {metric: upper bound}: the goals for the LQ controller (issue #5)
#: and the looser ones for a ±20 % perturbed plant (the controller keeps the nominal model).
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
    """"pass", or "FAIL(...)" with what missed, for a manoeuvre with goals; None without."""
    goals = GOALS.get((name, perturbed))
    if goals is None:
        return None
    missed = [f"{k}={figures[k]:.3g}>{v:g}" for k, v in goals.items() if not figures[k] <= v]
    return "pass" if not missed else "FAIL(" + ",".join(missed) + ")"


def with_seconds(m: Manoeuvre, seconds: float | None) -> Manoeuvre:
    """``m`` shortened (or lengthened) to ``seconds`` s after arming; ``m`` itself for None."""
    return m if seconds is None else dataclasses.replace(m, seconds=float(seconds))


def fly(controller: str, m: Manoeuvre, perturb: float, seed: int = 3,
        tlog: str | Path | None = None, params: ParamRegistry | None = None,
        **sim_config) -> dict[str, np.ndarray]:
    """Fly one manoeuvre with the whole stack in lockstep.

    Parameters
    ----------
    controller : str
        ``"lq"`` or ``"dec"``.
    m : Manoeuvre
    perturb : float
        The plant's coefficients off by up to ±perturb (0.2 = ±20 %).
    seed : int
        The simulator's seed (perturbation, and noise unless ``noise_seed`` is given).
    tlog : path, optional
        Write the run's tlog there (with ground truth).
    params : ParamRegistry, optional
        The autopilot's parameters (default: the registry's defaults); CTL_TYPE is set by
        ``controller``.
    **sim_config
        More :class:`sitl.sim.SimConfig` fields (effects, ``noise_seed``); ``current_ned``
        is added to the manoeuvre's own current.

    Returns
    -------
    dict of arrays, one value per frame after arming
        ``t`` (s from arming), ``y`` (the signal, truth: m or deg), ``depth`` (m),
        ``pitch`` (deg) and ``peak`` (largest |code − 127| of the five motors).
    """
    extra = sim_config.pop("current_ned", (0.0, 0.0, 0.0))
    current = tuple(float(a + b) for a, b in zip(m.current, extra, strict=True))
    loop = Lockstep(params=params, gcs_log=False, seed=seed, perturb=perturb, current_ned=current,
                    start_pos_ned=(0.0, 0.0, m.start_depth), tlog=tlog, **sim_config)
    try:
        return _fly(loop, controller, m)
    finally:
        loop.close()


def _fly(loop: Lockstep, controller: str, m: Manoeuvre) -> dict[str, np.ndarray]:
    # Still and upright at the start: the level calibration an operator does before a dive
    # (QGC's "level horizon"), then the estimator settles on the surface or at depth.
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, CTL_TYPES[controller])
    refs = loop.ap.refi.refs
    refs.yaw = 0.0
    refs.depth = HOLD_DEPTH_M if m.signal != "depth" or m.step is None else m.step[1]
    if m.signal == "yaw":
        refs.yaw = math.radians(m.step[1])
    if m.signal == "pitch":
        refs.pitch = math.radians(m.step[1])
    event_k = round(m.event_s * LOOP_HZ)
    t, y, depth, pitch_deg, peak = [], [], [], [], []
    for k in range(round(m.seconds * LOOP_HZ)):
        if m.name == "buoyancy":
            if k == 500:
                loop.sim.plant.buoyancy_offset_N = 10.0
            elif k == 2500:
                loop.sim.plant.buoyancy_offset_N = -10.0
        if k == event_k and m.event is not None:
            if m.event == "gcs_loss":
                loop.heartbeats = False
            elif m.event == "leak":
                loop.sim.faults.inject("leak", value=1.0)
            elif m.event == "motor_dead":
                loop.sim.faults.inject("motor_dead", index=m.motor_index)
            else:
                raise ValueError(f"unknown event {m.event!r}")
        loop.step()
        truth = loop.sim.last_truth  # = sim.truth(): nothing moved the plant since its step
        _, pitch, yaw = euler_floats(truth.q)
        d = truth.pos_ned[2]
        if m.signal == "depth":
            value = d
        else:
            value = math.degrees(yaw if m.signal == "yaw" else pitch)
        t.append(loop.t)
        y.append(value)
        depth.append(d)
        pitch_deg.append(math.degrees(pitch))
        peak.append(max([abs(c - 127) for c in loop.ap.out.codes]))
    return {"t": np.array(t) - t[0], "y": np.array(y), "depth": np.array(depth),
            "pitch": np.array(pitch_deg), "peak": np.array(peak)}


def metrics(m: Manoeuvre, run: dict[str, np.ndarray]) -> dict[str, float]:
    """The metrics of one flown manoeuvre (see the module docstring), keyed by name.

    A step or hold gives ``peak_code``, ``rise_s``, ``overshoot_pct``, ``settle_s``, ``rms``,
    ``iae`` in that order (what ``bench/control_eval.py`` prints); a failsafe manoeuvre gives
    ``peak_code``, ``time_to_surface_s`` and ``worst_pitch_deg``.
    """
    t, y = run["t"], run["y"]
    out = {"peak_code": 127 + float(run["peak"].max())}
    if m.event in ("gcs_loss", "leak"):
        after = t >= t[0] + m.event_s - 1e-9
        up = np.nonzero(after & (run["depth"] < SURFACE_DEPTH_M))[0]
        out["time_to_surface_s"] = float(t[up[0]] - m.event_s) if len(up) else math.inf
        out["worst_pitch_deg"] = float(np.abs(run["pitch"][after]).max())
        return out
    if m.step is not None:
        y0, y1 = m.step if m.signal != "depth" else (y[0], m.step[1])
        span = y1 - y0
        frac = (y - y0) / span
        above10, above90 = np.nonzero(frac >= 0.1)[0], np.nonzero(frac >= 0.9)[0]
        # Never at 90 %: inf, a result that misses any bound (nan would mean a broken run).
        out["rise_s"] = (t[above90[0]] - t[above10[0]]) if len(above90) else math.inf
        out["overshoot_pct"] = max(0.0, (frac.max() - 1.0) * 100.0)
        outside = np.nonzero(np.abs(y - y1) > 0.02 * abs(span))[0]
        out["settle_s"] = t[outside[-1]] if len(outside) else 0.0
        tail = t >= t[-1] - 10.0
        out["rms"] = float(np.sqrt(np.mean((y[tail] - y1) ** 2)))
        out["iae"] = float(np.trapezoid(np.abs(y - y1), t))
    else:
        err = y - HOLD_DEPTH_M
        out["rise_s"] = out["overshoot_pct"] = math.nan
        outside = np.nonzero(np.abs(err) > 0.02)[0]
        out["settle_s"] = t[outside[-1]] if len(outside) else 0.0
        after = t >= 2.0
        out["rms"] = float(np.sqrt(np.mean(err[after] ** 2)))
        out["iae"] = float(np.trapezoid(np.abs(err), t))
    return {k: float(v) for k, v in out.items()}
