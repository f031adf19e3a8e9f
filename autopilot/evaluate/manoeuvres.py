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
depth_hold          holding 2 m for 30 s; measured over the last 20 s (after settling)
heading_hold        at 2 m, heading reference +90°, 40 s; measured over the last 20 s
gcs_loss_surface    holding 2 m, the GCS stops its heartbeat at 2 s: the failsafe surfaces
leak_surface        holding 2 m, the leak sensor goes wet at 2 s: the failsafe surfaces
thruster_dead       holding 2 m, motor 3 (zf, front vertical) dead from 2 s
fault:KIND:...      holding 2 m, one fault of the SITL's table injected (:func:`by_name`)
==================  =========================================================================

Metrics (:func:`metrics`), all floats:

- ``rise_s``            10 % → 90 % of a step, s (inf: not within the run; nan for others);
- ``overshoot_pct``     beyond the step, % of the step (nan for the others);
- ``settle_s``          last time outside the 2 % band of a step (holds: outside ±2 cm), s;
- ``rms``               steady-state RMS error (m for depth, deg for angles): last 10 s of a
                        step, the whole run after 2 s for a hold; for the two manoeuvres with a
                        measured window (``depth_hold``, ``heading_hold``) over that window;
- ``iae``               integral of the absolute error over the run, m·s or deg·s;
- ``time_to_surface_s`` failsafe manoeuvres: from the event to the first frame shallower than
                        :data:`SURFACE_DEPTH_M`, s (inf: not within the run);
- ``worst_pitch_deg``   failsafe manoeuvres: largest |pitch| after the event, deg;
- ``float_overshoot_m``, failsafe manoeuvres: how the vehicle comes to rest at its floating
  ``sink_back_m``,      depth (the truth plant's, :func:`rovcore.model.floating_depth`), from
  ``float_settle_s``    the first frame after the event shallower than the autopilot's
                        ``SURF_DEPTH`` (:func:`surfacing_metrics`): how far above the floating
                        depth it rose, m; how far it sank back below a depth it had already
                        reached (counted from no higher than the floating depth), m; and the
                        last time outside ±:data:`FLOAT_BAND_M` of the floating depth, s from
                        that crossing (all three inf: never crossed within the run);
- ``peak_code``         the motor code farthest from stop, as 127 + |code − 127|.

Thruster activity, for the manoeuvres with a measured window (:attr:`Manoeuvre.window_s`: the
last ``window_s`` s of the run, all of it if the run is shorter), from the codes the autopilot
commands each frame (``Autopilot.out.codes``) and the SITL's motor currents and bus voltage
(``Simulation.motor_amps``, ``motor_bus_volts``), as :mod:`logtools.activity` defines them, per
thruster ``<n>`` of T, yf, yr, zf, zr (motors 0 … 4):

- ``code_std_<n>``           population standard deviation of the codes, codes;
- ``code_step_mean_<n>``     mean |code[k] − code[k−1]| over the window's frames, codes/frame;
- ``reversals_per_min_<n>``  sign changes of code − 127 per minute of window; codes within the
                             vehicle's dead band (``deadband_codes``, 3: codes 124 … 130) carry
                             no sign and do not reset the last sign;
- ``energy_wh_per_min_<n>``  Σ motor current × bus voltage × dt over the window, Wh, per
                             minute of window;

and the summaries the goals use: ``code_std``, ``code_step_mean`` and ``reversals_per_min``,
the largest over the thrusters the manoeuvre works (:attr:`Manoeuvre.activity_thrusters`:
the verticals zf, zr in ``depth_hold``, the laterals yf, yr in ``heading_hold``), and
``energy_wh_per_min``, the total of all five.

A fault manoeuvre (``fault:acc_spike:value=6:for=2:at=5``: a fault of
:data:`rovlink.sim_faults.FAULTS` with its ``index``, ``value``, ``direction``, its duration
``for`` and its onset ``at``, s after arming; holding 2 m with the heading north, then
:data:`FAULT_AFTER_S` more; with ``turn`` (deg) and ``dive`` (m) the references step to that
heading and that much deeper at the onset, so that the thrusters are asked for something: a
thruster held still is asked for nothing, and its fault shows in no motion) gives:

- ``detected``            1 when the autopilot said something (a STATUSTEXT other than a
                          mode's announcement) from the onset to the run's end (a trim change
                          is said only once it has held for seconds, a link gap when the
                          frames come back; one fault a run, from a steady hold: what is said
                          is of it);
- ``detect_s``            from the onset to that text, s (inf: none);
- ``depth_excursion_m``   largest |true depth − its reference| from the onset on, m (with
                          ``dive``, the step itself included);
- ``heading_excursion_deg`` largest |true heading − its reference| from the onset on, deg
                          (with ``turn``, the step itself included);
- ``recovery_s``          from the fault's end until the true depth is within 0.1 m of the
                          reference and the estimate within 5 cm and 2° of the truth for 2 s, s
                          (inf: not within the run); where the autopilot surfaced the vehicle
                          (a leak, a silent board, a failed estimator) the time it took to get
                          shallower than :data:`SURFACE_DEPTH_M`;
- ``surfaced``            1 when the autopilot went to SURFACE, else 0;
- ``false_alarms``        texts the autopilot said between arming and the onset (of
                          ``fault:none``: in the whole run).

:func:`metrics_of` says which of them mean something for each manoeuvre (the others are nan);
a campaign counts a nan among those as a failed run.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.lockstep import Lockstep
from logtools import activity
from rovcore.kinematics import euler_floats
from rovcore.model import floating_depth
from rovcore.params import ParamRegistry
from rovcore.vehicle import Vehicle
from rovlink.protocol import MOTOR_NAMES, mavlink

CTL_TYPES = {"lq": 1, "dec": 0}  #: CTL_TYPE of each controller; both fly ALT_HOLD
HOLD_DEPTH_M = 2.0  #: the depth of every manoeuvre but the depth step's start, m
SURFACE_DEPTH_M = 0.25  #: shallower than this counts as surfaced, m (it floats near 0.1 m)
FLOAT_BAND_M = 0.02  #: within this of the floating depth counts as settled there, m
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
    window_s : float or None
        The measured window, the last ``window_s`` s of the run (all of it if shorter): the
        ``rms`` and the thruster activity are taken over it; None: no activity metrics, and
        ``rms`` over the manoeuvre kind's own window.
    activity_thrusters : tuple of int
        The motors (0..4) whose activity the summaries ``code_std``, ``code_step_mean`` and
        ``reversals_per_min`` take the largest of: the ones the manoeuvre works.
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
    window_s: float | None = None
    activity_thrusters: tuple[int, ...] = ()
    #: the fault of a fault manoeuvre: (name, Faults.inject's keyword arguments as pairs,
    #: duration s or None for the fault's own)
    fault: tuple[str, tuple[tuple[str, float], ...], float | None] | None = None
    #: a fault manoeuvre's new references at its onset: (heading deg from north, depth m
    #: deeper), so that the thrusters are asked for something (held still, a lateral is
    #: asked for nothing, and a fault of it can show in no motion)
    fault_step: tuple[float, float] = (0.0, 0.0)


MANOEUVRES = [
    Manoeuvre("depth_step", 25.0, 0.1, "depth", (0.0, 2.0)),
    Manoeuvre("heading_step", 20.0, 2.0, "yaw", (0.0, 90.0)),
    Manoeuvre("pitch_step", 15.0, 2.0, "pitch", (0.0, 10.0)),
    Manoeuvre("buoyancy", 45.0, 2.0, "depth", None),
    Manoeuvre("current", 30.0, 2.0, "depth", None, current=(0.2, 0.0, 0.0)),
    # The two holds of the quiet-thruster goals: settled after 10 s, then 20 s measured.
    Manoeuvre("depth_hold", 30.0, 2.0, "depth", None, window_s=20.0,
              activity_thrusters=(3, 4)),  # the verticals zf, zr
    Manoeuvre("heading_hold", 40.0, 2.0, "yaw", (0.0, 90.0), window_s=20.0,
              activity_thrusters=(1, 2)),  # the laterals yf, yr
]
#: The failsafe and fault manoeuvres (bench/control_eval.py flies only :data:`MANOEUVRES`).
FAULT_MANOEUVRES = [
    Manoeuvre("gcs_loss_surface", 25.0, 2.0, "depth", None, event="gcs_loss"),
    Manoeuvre("leak_surface", 25.0, 2.0, "depth", None, event="leak"),
    Manoeuvre("thruster_dead", 30.0, 2.0, "depth", None, event="motor_dead"),
]
#: Every manoeuvre by name (fault manoeuvres are made from theirs: :func:`by_name`).
BY_NAME = {m.name: m for m in MANOEUVRES + FAULT_MANOEUVRES}
FAULT_PREFIX = "fault:"
ONE_SHOT = ("kidnap",)  #: faults done at once, never "active" (sitl.faults)
FAULT_AFTER_S = 25.0  #: a fault manoeuvre flies this long after the fault's end, s
RECOVERY_DEPTH_M, RECOVERY_DEPTH_EST_M, RECOVERY_ANGLE_DEG, RECOVERY_STAY_S = 0.1, 0.05, 2.0, 2.0


def by_name(name: str) -> Manoeuvre:
    """The manoeuvre called ``name``: one of :data:`BY_NAME`, or a fault manoeuvre,
    ``fault:KIND[:index=I][:value=V][:direction=D][:for=S][:at=S]`` (KIND of
    :data:`rovlink.sim_faults.FAULTS`, or ``none`` for the same flight without a fault; ``for``
    defaults to the fault's own duration, ``at`` to 5 s).

    Raises
    ------
    ValueError
        An unknown manoeuvre or fault, or a bad argument, in one line.
    """
    if name in BY_NAME:
        return BY_NAME[name]
    if not name.startswith(FAULT_PREFIX):
        raise ValueError(f"unknown manoeuvre {name!r} (known: {', '.join(BY_NAME)}, "
                         f"and {FAULT_PREFIX}KIND:...)")
    return _fault_manoeuvre(name)


@functools.cache
def _fault_manoeuvre(name: str) -> Manoeuvre:
    from rovlink.sim_faults import FAULTS

    kind, *args = name[len(FAULT_PREFIX):].split(":")
    if kind != "none" and kind not in FAULTS:
        raise ValueError(f"{name}: unknown fault {kind!r} (faults: none, {', '.join(FAULTS)})")
    kwargs, duration, onset, turn, dive = [], None, 5.0, 0.0, 0.0
    for arg in args:
        key, _, text = arg.partition("=")
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"{name}: {arg!r} is not KEY=NUMBER") from None
        if key in ("index", "value", "direction"):
            kwargs.append((key, int(value) if key == "index" else value))
        elif key == "for":
            duration = value
        elif key == "at":
            onset = value
        elif key == "turn":
            turn = value
        elif key == "dive":
            dive = value
        else:
            raise ValueError(f"{name}: unknown argument {key!r} "
                             "(index, value, direction, for, at, turn, dive)")
    if kind != "none":
        from rovlink.sim_faults import FaultError, check

        try:
            spec, _, duration_used = check(kind, duration, **dict(kwargs))
        except FaultError as e:
            raise ValueError(f"{name}: {e}") from None
        lasts = 0.0 if kind in ONE_SHOT else (duration_used if math.isfinite(duration_used)
                                               else None)
        if lasts is None:
            raise ValueError(f"{name}: {kind} lasts until cleared: give for=SECONDS")
    else:
        lasts = duration or 0.0
    if not 1.0 <= onset <= 60.0:
        raise ValueError(f"{name}: at= must be 1..60 s")
    if not (-180.0 <= turn <= 180.0 and -1.0 <= dive <= 1.0):
        raise ValueError(f"{name}: turn= must be -180..180 deg and dive= -1..1 m")
    return Manoeuvre(name, onset + lasts + FAULT_AFTER_S, HOLD_DEPTH_M, "depth", None,
                     event="fault", event_s=onset, fault=(kind, tuple(kwargs), duration),
                     fault_step=(turn, dive))


def metrics_of(name: str) -> tuple[str, ...]:
    """The metrics that mean something for manoeuvre ``name`` (:data:`METRICS`, and
    :data:`FAULT_METRICS` for a fault manoeuvre)."""
    return FAULT_METRICS if name.startswith(FAULT_PREFIX) else METRICS[name]

_STEP = ("rise_s", "overshoot_pct", "settle_s", "rms", "iae", "peak_code")
_HOLD = ("settle_s", "rms", "iae", "peak_code")
#: How the vehicle comes to rest at the surface (:func:`surfacing_metrics`).
FLOATING = ("float_overshoot_m", "sink_back_m", "float_settle_s")
_SURFACE = ("time_to_surface_s", "worst_pitch_deg", "peak_code") + FLOATING
#: The activity summaries of a manoeuvre with a measured window (see the module docstring).
ACTIVITY_SUMMARY = ("code_std", "code_step_mean", "reversals_per_min", "energy_wh_per_min")
#: The activity of each thruster: ``<summary>_<thruster>`` for T, yf, yr, zf, zr.
PER_THRUSTER = tuple(f"{k}_{n}" for k in ACTIVITY_SUMMARY for n in MOTOR_NAMES)
_ACTIVITY = ACTIVITY_SUMMARY + PER_THRUSTER
#: manoeuvre → the metrics that mean something for it (the rest are nan).
METRICS = {
    "depth_step": _STEP, "heading_step": _STEP, "pitch_step": _STEP,
    "buoyancy": _HOLD, "current": _HOLD, "thruster_dead": _HOLD,
    "depth_hold": _HOLD + _ACTIVITY, "heading_hold": _STEP + _ACTIVITY,
    "gcs_loss_surface": _SURFACE, "leak_surface": _SURFACE,
}
#: A fault manoeuvre's metrics (module docstring).
FAULT_METRICS = ("detected", "detect_s", "depth_excursion_m", "heading_excursion_deg",
                 "recovery_s", "surfaced", "false_alarms")
#: Every metric, in the order of a results table (new ones at the end: a row log's columns
#: keep their order).
ALL_METRICS = ("rise_s", "overshoot_pct", "settle_s", "rms", "iae", "time_to_surface_s",
               "worst_pitch_deg", "peak_code") + _ACTIVITY + FLOATING + FAULT_METRICS

#: (manoeuvre, perturbed) → {metric: upper bound}: the goals for the LQ controller (the holds'
#: precision: the quiet-thruster work's) and the looser ones for a ±20 % perturbed plant (the
#: controller keeps the nominal model).
GOALS = {
    ("depth_step", False): {"overshoot_pct": 5.0, "settle_s": 8.0},
    ("depth_step", True): {"overshoot_pct": 8.0, "settle_s": 10.0},
    ("heading_step", False): {"overshoot_pct": 3.0, "settle_s": 8.0, "rms": 1.0},
    ("heading_step", True): {"overshoot_pct": 5.0, "settle_s": 10.0, "rms": 1.5},
    ("buoyancy", False): {"rms": 0.02},
    ("buoyancy", True): {"rms": 0.03},
    ("current", False): {"rms": 0.02},
    ("current", True): {"rms": 0.03},
    ("depth_hold", False): {"rms": 0.01},
    ("heading_hold", False): {"rms": 1.0},
}
#: Surfacing without bobbing, on the nominal and the perturbed plant: at most 5 cm above the
#: floating depth, at most 5 cm back down, settled within 8 s.
_FLOATING_GOALS = {"float_overshoot_m": 0.05, "sink_back_m": 0.05, "float_settle_s": 8.0}
GOALS.update({(name, perturbed): dict(_FLOATING_GOALS)
              for name in ("gcs_loss_surface", "leak_surface") for perturbed in (False, True)})

#: Today's figures: measured with this module's metrics on main (commit e43e9f0) before the
#: controllers were tuned for quiet thrusters, by ``bench/control_eval.py`` (nominal plant,
#: sensor noise, seed 3), each rounded up in its 4th significant digit (so that today's run
#: meets a bound of "no more than today"); the reference of the goals below.
#: (controller, manoeuvre) → {metric: value}; rms in m (depth_hold) or deg (heading_hold).
BASELINE = {
    ("lq", "depth_hold"): {"rms": 0.004115, "code_std": 18.63, "reversals_per_min": 177.0,
                           "energy_wh_per_min": 0.03742},
    ("lq", "heading_hold"): {"rms": 0.2355, "code_std": 3.353, "reversals_per_min": 231.0,
                             "energy_wh_per_min": 0.03823},
    ("dec", "depth_hold"): {"rms": 0.01945, "code_std": 6.623, "reversals_per_min": 60.0,
                            "energy_wh_per_min": 0.02168},
    ("dec", "heading_hold"): {"rms": 0.3581, "code_std": 3.937, "reversals_per_min": 1152.0,
                              "energy_wh_per_min": 0.02209},
}


def _activity_goals() -> dict[tuple[str, str], dict[str, float]]:
    """The quiet-thruster goals, nominal plant with sensor noise (``rms`` in m or deg)."""
    goals = {}
    for hold, precision in (("depth_hold", 0.01), ("heading_hold", 1.0)):
        lq, dec = BASELINE[("lq", hold)], BASELINE[("dec", hold)]
        # LQ: precise, quiet, and no more energy than today.
        goals[("lq", hold)] = {"rms": precision, "code_std": 5.0, "reversals_per_min": 6.0,
                               "energy_wh_per_min": lq["energy_wh_per_min"]}
        # Decentralized: its precision kept within 20 % of today's, its code spread halved.
        goals[("dec", hold)] = {"rms": 1.2 * dec["rms"], "code_std": 0.5 * dec["code_std"]}
    return goals


#: (controller, manoeuvre) → {metric: upper bound}: the quiet-thruster goals, each hold's
#: precision included (quiet thrusters bought with a sloppy hold are no goal met).
ACTIVITY_GOALS = _activity_goals()


def verdict(name: str, perturbed: bool, figures: dict[str, float]) -> str | None:
    """"pass", or "FAIL(...)" with what missed, for a manoeuvre with goals; None without."""
    return _check(GOALS.get((name, perturbed)), figures)


def activity_verdict(controller: str, name: str, figures: dict[str, float]) -> str | None:
    """:data:`ACTIVITY_GOALS` checked: "pass", "FAIL(...)" with what missed, or None for a
    controller and manoeuvre without them (figures of the nominal plant)."""
    return _check(ACTIVITY_GOALS.get((controller, name)), figures)


def _check(goals: dict[str, float] | None, figures: dict[str, float]) -> str | None:
    if goals is None:
        return None
    missed = [f"{k}={figures[k]:.3g}>{v:.4g}" for k, v in goals.items() if not figures[k] <= v]
    return "pass" if not missed else "FAIL(" + ",".join(missed) + ")"


def with_seconds(m: Manoeuvre, seconds: float | None, window_s: float | None = None
                 ) -> Manoeuvre:
    """``m`` shortened (or lengthened) to ``seconds`` s after arming; ``m`` itself for None.

    ``window_s`` also changes the measured window of a manoeuvre that has one (for short test
    flights); by default it stays, and a run shorter than it is measured whole.
    """
    if seconds is not None:
        m = dataclasses.replace(m, seconds=float(seconds))
    if window_s is not None and m.window_s is not None:
        m = dataclasses.replace(m, window_s=float(window_s))
    return m


@functools.cache
def _vehicle() -> Vehicle:
    """The nominal vehicle: its stop code and dead band define the reversals."""
    return Vehicle.load()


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
    dict of arrays, one value (row) per frame after arming
        ``t`` (s from arming), ``y`` (the signal, truth: m or deg), ``depth`` (m),
        ``pitch`` (deg), ``peak`` (largest |code − 127| of the five motors), ``codes``
        (the five codes the autopilot commanded, shape (n, 5)), ``amps`` (the SITL's five
        motor currents over the frame, A, shape (n, 5)), ``bus_v`` (the bus voltage they
        were drawn at, V), ``surf_depth`` (the autopilot's ``SURF_DEPTH``, m) and
        ``floating_depth`` (where the truth plant floats with its motors stopped, m).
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
    t, y, depth, pitch_deg, peak, codes, amps, bus_v = [], [], [], [], [], [], [], []
    surf_depth, yaw_deg, est_ok, surfacing, ref_depth = [], [], [], [], []
    fault_end = [None]  # when the fault was gone, s from arming
    t_armed = loop.t
    texts_before = len(loop.statustexts)
    sim, params = loop.sim, loop.ap.params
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
            elif m.event == "fault":
                kind, kwargs, duration = m.fault
                if kind != "none":
                    loop.sim.faults.inject(kind, duration_s=duration, **dict(kwargs))
                turn_deg, dive_m = m.fault_step
                now = loop.ap.refi.refs  # (a mode change makes new refs)
                now.yaw, now.depth = math.radians(turn_deg), HOLD_DEPTH_M + dive_m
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
        out = loop.ap.out.codes
        peak.append(max([abs(c - 127) for c in out]))
        codes.append(tuple(out))
        amps.append(sim.motor_amps)  # a new list every step: no copy needed
        bus_v.append(sim.motor_bus_volts)
        surf_depth.append(params["SURF_DEPTH"])
        if m.event == "fault":
            est = loop.ap.est
            roll_t, _, _ = euler_floats(truth.q)
            errs = (est.roll_rad - roll_t, est.pitch_rad - pitch,
                    (est.yaw_rad - yaw + math.pi) % (2 * math.pi) - math.pi)
            ref_yaw, ref_d = ((math.radians(m.fault_step[0]), HOLD_DEPTH_M + m.fault_step[1])
                              if k >= event_k else (0.0, HOLD_DEPTH_M))
            yaw_deg.append(math.degrees((yaw - ref_yaw + math.pi) % (2 * math.pi) - math.pi))
            ref_depth.append(ref_d)
            est_ok.append(abs(est.depth_m - d) <= RECOVERY_DEPTH_EST_M
                          and all(abs(math.degrees(e)) <= RECOVERY_ANGLE_DEG for e in errs))
            surfacing.append(loop.ap.refi.mode == mavlink.ROV_MODE_SURFACE)
            if (fault_end[0] is None and k >= event_k
                    and (m.fault[0] == "none" or m.fault[0] not in sim.faults.active)):
                fault_end[0] = loop.t - t_armed
    extra = {}
    if m.event == "fault":
        extra = {"yaw": np.array(yaw_deg), "ref_depth": np.array(ref_depth),
                 "est_ok": np.array(est_ok, bool),
                 "surfacing": np.array(surfacing, bool),
                 "fault_end_s": math.nan if fault_end[0] is None else fault_end[0],
                 "texts": [(ts - t_armed, text) for ts, text in loop.statustexts[texts_before:]]}
    return {**extra, "t": np.array(t) - t[0], "y": np.array(y), "depth": np.array(depth),
            "pitch": np.array(pitch_deg), "peak": np.array(peak),
            "codes": np.array(codes, dtype=float), "amps": np.array(amps, dtype=float),
            "bus_v": np.array(bus_v, dtype=float), "surf_depth": np.array(surf_depth),
            "floating_depth": np.full(len(t), floating_depth(sim.vehicle))}


def metrics(m: Manoeuvre, run: dict[str, np.ndarray]) -> dict[str, float]:
    """The metrics of one flown manoeuvre (see the module docstring), keyed by name.

    A step or hold gives ``peak_code``, ``rise_s``, ``overshoot_pct``, ``settle_s``, ``rms``,
    ``iae`` in that order (what ``bench/control_eval.py`` prints), then with a measured window
    the activity summaries and the per-thruster activity; a failsafe manoeuvre gives
    ``peak_code``, ``time_to_surface_s``, ``worst_pitch_deg`` and :data:`FLOATING`.
    """
    t, y = run["t"], run["y"]
    out = {"peak_code": 127 + float(run["peak"].max())}
    if m.event == "fault":
        return fault_metrics(m, run)
    if m.event in ("gcs_loss", "leak"):
        after = t >= t[0] + m.event_s - 1e-9
        up = np.nonzero(after & (run["depth"] < SURFACE_DEPTH_M))[0]
        out["time_to_surface_s"] = float(t[up[0]] - m.event_s) if len(up) else math.inf
        out["worst_pitch_deg"] = float(np.abs(run["pitch"][after]).max())
        out.update(surfacing_metrics(t[after], run["depth"][after], run["surf_depth"][after],
                                     run["floating_depth"][after]))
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
        err = y - y1
        steady = t >= t[-1] - 10.0
    else:
        err = y - HOLD_DEPTH_M
        out["rise_s"] = out["overshoot_pct"] = math.nan
        outside = np.nonzero(np.abs(err) > 0.02)[0]
        out["settle_s"] = t[outside[-1]] if len(outside) else 0.0
        steady = t >= 2.0
    if m.window_s is not None:  # the measured window replaces the kind's own
        steady = np.zeros(len(t), bool)
        steady[-_window_frames(m, len(t)):] = True
    out["rms"] = float(np.sqrt(np.mean(err[steady] ** 2)))
    out["iae"] = float(np.trapezoid(np.abs(err), t))
    out = {k: float(v) for k, v in out.items()}
    if m.window_s is not None:
        out.update(activity_metrics(m, run))
    return out


def fault_metrics(m: Manoeuvre, run: dict) -> dict[str, float]:
    """A fault manoeuvre's metrics (module docstring) from its trace."""
    t, depth, ref_depth = run["t"], run["depth"], run["ref_depth"]
    onset = m.event_s
    # a mode's announcement ("mode ALT_HOLD LQ" at arming) tells of no fault
    texts = [x for x in run["texts"] if not x[1].startswith("mode ")]
    if m.fault[0] == "none":
        before, said = texts, []
    else:
        before = [x for x in texts if x[0] < onset - 1e-9]
        said = [ts - onset for ts, _ in texts if ts >= onset - 1e-9]
    after = t >= onset - 1e-9
    out = {"detected": float(bool(said)), "detect_s": min(said) if said else math.inf,
           "depth_excursion_m": float(np.abs(depth[after] - ref_depth[after]).max()),
           "heading_excursion_deg": float(np.abs(run["yaw"][after]).max()),
           "surfaced": float(run["surfacing"][after].any()),
           "false_alarms": float(len(before))}
    end = run["fault_end_s"]
    recovery = math.inf
    if out["surfaced"]:
        up = np.nonzero(after & (depth < SURFACE_DEPTH_M))[0]
        recovery = float(t[up[0]] - onset) if len(up) else math.inf
    elif end == end:
        ok = (np.abs(depth - ref_depth) <= RECOVERY_DEPTH_M) & run["est_ok"] & (t >= end)
        stay = round(RECOVERY_STAY_S * LOOP_HZ)
        run_len = 0
        for i in np.nonzero(t >= end)[0]:
            run_len = run_len + 1 if ok[i] else 0
            if run_len >= stay:
                recovery = float(t[i - stay + 1] - end)
                break
    out["recovery_s"] = recovery
    return out


def surfacing_metrics(t_s, depth_m, surf_depth_m, floating_depth_m) -> dict[str, float]:
    """How a surfacing vehicle comes to rest at its floating depth (see the module docstring).

    Measured from the first frame shallower than ``surf_depth_m``, where the surfacing
    controller starts braking.

    Parameters
    ----------
    t_s, depth_m : array_like, shape (n,)
        Time, s, and the true depth of the CG, m, one value per frame.
    surf_depth_m, floating_depth_m : float or array_like, shape (n,)
        The autopilot's ``SURF_DEPTH`` and the truth plant's floating depth d_f, m (per frame,
        or one value for all).

    Returns
    -------
    dict
        ``float_overshoot_m``: max(0, d_f − min d), m; ``sink_back_m``: the largest
        d − max(d_f, the shallowest depth so far), m; ``float_settle_s``: the last time
        outside d_f ± :data:`FLOAT_BAND_M`, s after the crossing (0: never outside).  All inf
        when the depth never gets shallower than ``surf_depth_m``.
    """
    t, d = np.asarray(t_s, float), np.asarray(depth_m, float)
    surf = np.broadcast_to(np.asarray(surf_depth_m, float), d.shape)
    d_f = np.broadcast_to(np.asarray(floating_depth_m, float), d.shape)
    up = np.nonzero(d < surf)[0]
    if not len(up):
        return dict.fromkeys(FLOATING, math.inf)
    k = up[0]
    t, d, d_f = t[k:] - t[k], d[k:], d_f[k:]
    outside = np.nonzero(np.abs(d - d_f) > FLOAT_BAND_M)[0]
    reached = np.maximum(d_f, np.minimum.accumulate(d))  # no credit for rising above d_f
    return {"float_overshoot_m": max(0.0, float((d_f - d).max())),
            "sink_back_m": max(0.0, float((d - reached).max())),
            "float_settle_s": float(t[outside[-1]]) if len(outside) else 0.0}


def _window_frames(m: Manoeuvre, n: int) -> int:
    """How many of the run's last ``n`` frames the measured window holds (≥ 1)."""
    return max(1, min(n, round(m.window_s * LOOP_HZ)))


def activity_metrics(m: Manoeuvre, run: dict[str, np.ndarray]) -> dict[str, float]:
    """The thruster activity over ``m``'s measured window (see the module docstring): the
    summaries, then ``<metric>_<thruster>`` for each thruster."""
    k = _window_frames(m, len(run["t"]))
    dt = 1.0 / LOOP_HZ
    veh = _vehicle()
    energy = activity.energy_wh(run["amps"][-k:], run["bus_v"][-k:], dt)
    act = activity.activity(run["codes"][-k:], dt, veh.code_stop, veh.deadband_codes, energy)
    worked = list(m.activity_thrusters) or list(range(len(MOTOR_NAMES)))
    out = {"code_std": float(act.code_std[worked].max()),
           "code_step_mean": float(act.code_step_mean[worked].max()),
           "reversals_per_min": float(act.reversals_per_min[worked].max()),
           "energy_wh_per_min": float(act.energy_wh_per_min.sum())}
    out.update(act.named(MOTOR_NAMES))
    return out
