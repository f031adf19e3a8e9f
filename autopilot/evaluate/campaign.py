"""Campaign files: which controllers, manoeuvres, plants, noise seeds, currents and unmodelled
effects ``rov evaluate`` crosses and draws, and the bounds each run is checked against.

A campaign is a TOML file (``campaigns/smoke.toml``)::

    [campaign]
    name = "smoke"
    seed = 2026                   # draws every plant's seed, its effects and its noise seeds
    controllers = ["lq", "dec"]   # crossed
    manoeuvres = ["depth_step"]   # crossed; see autopilot.evaluate.manoeuvres
    plants = 2                    # crossed: perturbed plants
    perturb = 0.25                # each model coefficient within ±25 %
    noise_seeds = 1               # crossed: sensor-noise seeds per plant
    currents = [[0.0, 0.0, 0.0]]  # crossed: water velocity, NED, m/s
    seconds = 4.0                 # optional: every manoeuvre this long after arming, s

    [effects]                     # drawn once per plant, uniformly in [low, high]
    current_speed = [0.0, 0.3]    # m/s towards a drawn heading, added to the crossed current
    reverse_thrust_ratio = [0.6, 1.0]   # any numeric field of sitl.sim.SimConfig, by name;
    actuation_delay_frames = [0, 10]    # an integer field draws integers, both ends included

    [bounds.depth_step]           # upper bounds per metric; a run passes when all hold
    overshoot_pct = 8.0

    [sweep]                       # optional: autopilot parameters' values, crossed
    LQ_LAM1_D = [0.5, 1.0, 2.0]   # autopilot.evaluate.sweep; --sweep NAME=v1,v2 overrides

Runs are numbered 0 … n−1 over the cross product (the sweep's settings outermost, then
controller, …, current innermost);
:func:`run_spec` turns a campaign and a run id into everything the run needs, a pure function,
so any run can be re-flown from the file and its id alone.  Every plant draws from its own
stream of the campaign's seed, so both controllers and every manoeuvre meet the same plants.
The sensor noise has its own seeds, drawn per plant and noise index.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import re
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from autopilot.evaluate import manoeuvres as mv
from autopilot.evaluate import sweep as sw
from autopilot.lockstep import sim_config_fields
from rovcore import UserError
from rovcore.params import ParamError, ParamRegistry

#: Effects that are no SimConfig field, handled here.
CURRENT_SPEED = "current_speed"
#: Accepted values of the effects we know, (low, high) in their units; others: any finite.
EFFECT_LIMITS = {
    CURRENT_SPEED: (0.0, 2.0),  # m/s
    "reverse_thrust_ratio": (0.0, 1.0),  # reverse / forward thrust at the same code
    "actuation_delay_frames": (0, 100),  # board frames (10 ms)
    "pressure_lag_frames": (0, 100),  # board frames
    "tether_drag_coeff": (0.0, math.inf),
}
#: SimConfig fields a campaign sets itself, never as an effect.
NOT_EFFECTS = {"seed", "noise_seed", "perturb", "current_ned", "start_pos_ned", "start_euler",
               "world", "loop_hz", "plant_dt", "sonar", "sonar_head", "sensors",
               "sonar_config"}
MAX_CURRENT_M_S = 2.0  #: largest crossed current accepted, m/s
MAX_SECONDS = 600.0  #: longest manoeuvre accepted, s


class CampaignError(UserError):
    """A mistake in a campaign file, said as ``FILE:LINE: what``."""


@dataclass(frozen=True)
class Campaign:
    """A loaded, checked campaign (see the module docstring for the file)."""

    name: str
    seed: int
    controllers: tuple[str, ...]
    manoeuvres: tuple[str, ...]
    plants: int
    perturb: float
    noise_seeds: int = 1
    currents: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0),)
    seconds: float | None = None
    effects: dict[str, tuple[float, float]] = field(default_factory=dict)
    bounds: dict[str, dict[str, float]] = field(default_factory=dict)
    #: The parameters swept: (name, values) in order (:mod:`autopilot.evaluate.sweep`).
    sweep: sw.Sweep = ()
    path: str = ""  #: where it was read from (not part of its identity)

    @property
    def runs_per_setting(self) -> int:
        """How many runs the campaign's own cross product holds (one setting's)."""
        return (len(self.controllers) * len(self.manoeuvres) * self.plants * self.noise_seeds
                * len(self.currents))

    @property
    def n_settings(self) -> int:
        """How many settings the sweep has (1 without one)."""
        return sw.n_settings(self.sweep)

    @property
    def n_runs(self) -> int:
        """How many runs the cross product holds: settings × the campaign's own."""
        return self.n_settings * self.runs_per_setting

    def identity(self) -> dict:
        """What the campaign is, as plain JSON data: everything but where it was read from
        (and without a sweep, no ``sweep`` key: an unswept campaign keeps its hash)."""
        d = asdict(self)
        d.pop("path")
        if not self.sweep:
            d.pop("sweep")
        return d

    @property
    def hash(self) -> str:
        """16 hex digits of SHA-256 over :meth:`identity`: results belong to one campaign."""
        text = json.dumps(self.identity(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---- loading --------------------------------------------------------------------------------

def _line_of(text: str, table: str | None, key: str | None = None,
             needle: str | None = None) -> int:
    """The 1-based line of ``key`` in ``[table]`` (or of the header, or of ``needle`` after
    the key): tomllib gives values without lines, so find them in the text."""
    header = re.compile(r"^\s*\[\s*([^\]]+?)\s*\]")
    current, key_line = None, None
    for i, line in enumerate(text.splitlines(), 1):
        h = header.match(line)
        if h and not line.lstrip().startswith("[["):
            current = h.group(1).replace('"', "").replace("'", "").replace(" ", "")
            if current == table and key is None:
                return i
            if key_line is not None:
                break
            continue
        if current != table or key is None:
            continue
        if key_line is None and re.match(rf"^\s*[\"']?{re.escape(key)}[\"']?\s*=", line):
            key_line = i
            if needle is None or needle in line:
                return i
        elif key_line is not None:
            if re.match(r"^\s*[\w\"'-]+\s*=", line):
                break
            if needle in line:
                return i
    return key_line or 1


def load(path: str | Path) -> Campaign:
    """Read and check a campaign file.

    Raises
    ------
    CampaignError
        One line, ``FILE:LINE: what is wrong``, for a syntax error, an unknown table, key,
        controller, manoeuvre, effect or metric, or a value out of its range.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise UserError(f"cannot read campaign {path}: {e.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        where = re.search(r"line (\d+)", str(e))
        raise CampaignError(f"{path}:{where.group(1) if where else 1}: {e}") from None

    def fail(what: str, table: str | None, key: str | None = None, needle: str | None = None):
        raise CampaignError(f"{path}:{_line_of(text, table, key, needle)}: {what}")

    for table in data:
        if table not in ("campaign", "effects", "bounds", "sweep"):
            fail(f"unknown table [{table}] (known: campaign, effects, bounds, sweep)", table)
    c = data.get("campaign")
    if not isinstance(c, dict):
        raise CampaignError(f"{path}:1: no [campaign] table")
    known = {"name", "seed", "controllers", "manoeuvres", "plants", "perturb", "noise_seeds",
             "currents", "seconds"}
    for key in c:
        if key not in known:
            fail(f"unknown key {key!r} in [campaign] (known: {', '.join(sorted(known))})",
                 "campaign", key)
    for key in ("seed", "controllers", "manoeuvres", "plants", "perturb"):
        if key not in c:
            raise CampaignError(f"{path}:{_line_of(text, 'campaign')}: [campaign] needs {key}")

    def integer(key, low, high):
        v = c.get(key, 1)
        if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
            fail(f"{key} = {v!r}: must be an integer in {low}..{high}", "campaign", key)
        return v

    def names(key, choices, fault_names=False):
        v = c[key]
        if not isinstance(v, list) or not v or not all(isinstance(x, str) for x in v):
            fail(f"{key} must be a non-empty list of names", "campaign", key)
        for x in v:
            if fault_names and x.startswith(mv.FAULT_PREFIX):
                try:
                    mv.by_name(x)
                except ValueError as e:
                    fail(str(e), "campaign", key, f'"{x}"')
            elif x not in choices:
                fail(f"unknown {key[:-1]} {x!r} (known: {', '.join(choices)}"
                     + (f", {mv.FAULT_PREFIX}KIND:..." if fault_names else "") + ")",
                     "campaign", key, f'"{x}"')
        if len(set(v)) != len(v):
            fail(f"{key}: a name twice", "campaign", key)
        return tuple(v)

    controllers = names("controllers", list(mv.CTL_TYPES))
    manoeuvres = names("manoeuvres", list(mv.BY_NAME), fault_names=True)
    seed = integer("seed", 0, 2**63 - 1)
    plants = integer("plants", 1, 1_000_000)
    noise_seeds = integer("noise_seeds", 1, 1_000_000)
    perturb = c["perturb"]
    if isinstance(perturb, bool) or not isinstance(perturb, int | float) or not (
            0.0 <= perturb < 1.0):
        fail(f"perturb = {perturb!r}: must be in [0, 1) (0.25 = ±25 %)", "campaign", "perturb")
    currents = c.get("currents", [[0.0, 0.0, 0.0]])
    ok = isinstance(currents, list) and currents and all(
        isinstance(v, list) and len(v) == 3 and all(_finite(x) for x in v) for v in currents)
    if not ok:
        fail("currents must be a list of [north, east, down] in m/s", "campaign", "currents")
    for v in currents:
        if math.hypot(*v) > MAX_CURRENT_M_S:
            fail(f"current {v} faster than {MAX_CURRENT_M_S:g} m/s", "campaign", "currents")
    seconds = c.get("seconds")
    if seconds is not None and (not _finite(seconds) or not 0.0 < seconds <= MAX_SECONDS):
        fail(f"seconds = {seconds!r}: must be in (0, {MAX_SECONDS:g}] s", "campaign", "seconds")
    name = c.get("name", path.stem)
    if not isinstance(name, str):
        fail("name must be a string", "campaign", "name")

    effects = {}
    fields = sim_config_fields()
    defaults = _sim_defaults()
    for key, value in data.get("effects", {}).items():
        if key != CURRENT_SPEED and (key not in fields or key in NOT_EFFECTS
                                     or not _finite(defaults.get(key))):
            fail(f"unknown effect {key!r}: not a numeric field of sitl.sim.SimConfig "
                 f"(nor {CURRENT_SPEED})", "effects", key)
        low, high = (value, value) if _finite(value) else (
            value if isinstance(value, list) and len(value) == 2 else (None, None))
        if not (_finite(low) and _finite(high) and low <= high):
            fail(f"effect {key} = {value!r}: must be a number or [low, high]", "effects", key)
        integral = isinstance(defaults.get(key), int) and not isinstance(defaults.get(key), bool)
        if integral and not (float(low).is_integer() and float(high).is_integer()):
            fail(f"effect {key} = {value!r}: {key} takes integers", "effects", key)
        lo_ok, hi_ok = EFFECT_LIMITS.get(key, (-math.inf, math.inf))
        if low < lo_ok or high > hi_ok:
            fail(f"effect {key} = {value!r}: out of range [{lo_ok:g}, {hi_ok:g}]", "effects",
                 key)
        effects[key] = (int(low), int(high)) if integral else (float(low), float(high))

    bounds = {}
    for man, table in data.get("bounds", {}).items():
        where = f"bounds.{man}"
        key = man
        if man == FAULT_BOUNDS:
            man = f"{mv.FAULT_PREFIX}none"  # its metrics are every fault manoeuvre's
        if man not in mv.BY_NAME and not man.startswith(mv.FAULT_PREFIX):
            fail(f"bounds for unknown manoeuvre {man!r} (known: {', '.join(mv.BY_NAME)})",
                 where)
        if not isinstance(table, dict):
            fail(f"bounds.{man} must be a table of metric = upper bound", "bounds", man)
        for metric, bound in table.items():
            if metric not in mv.metrics_of(man):
                fail(f"unknown metric {metric!r} for {man} (known: "
                     f"{', '.join(mv.metrics_of(man))})", where, metric)
            if not _finite(bound):
                fail(f"bound {metric} = {bound!r}: must be a finite number", where, metric)
        bounds[key] = {k: float(v) for k, v in table.items()}

    sweep = []
    if not isinstance(data.get("sweep", {}), dict):
        fail("sweep must be a table [sweep] of NAME = [v1, v2, ...]", None, "sweep")
    for name, values in data.get("sweep", {}).items():
        values = values if isinstance(values, list) else [values]
        try:
            sweep.append((name, sw.check(name, values)))
        except ParamError as e:
            fail(f"[sweep] {e}", "sweep", name)

    return Campaign(name=name, seed=seed, controllers=controllers, manoeuvres=manoeuvres,
                    plants=plants, perturb=float(perturb), noise_seeds=noise_seeds,
                    currents=tuple(tuple(float(x) for x in v) for v in currents),
                    seconds=None if seconds is None else float(seconds),
                    effects=dict(sorted(effects.items())), bounds=bounds, sweep=tuple(sweep),
                    path=str(path))


def _finite(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _sim_defaults() -> dict:
    from autopilot.lockstep import sim_config_defaults

    return sim_config_defaults()


# ---- runs -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs, from :func:`run_spec`.

    Attributes
    ----------
    run_id : int
    controller, manoeuvre : str
    plant : int
        Index of the perturbed plant, 0 … plants−1.
    plant_seed : int
        The simulator's ``seed``: its perturbation.
    noise : int
        Index of the noise seed, 0 … noise_seeds−1.
    noise_seed : int
    current_ned : (float, float, float)
        Crossed current plus the drawn ``current_speed``, NED, m/s.
    effects : dict
        The drawn effects by name (``current_speed`` included, in m/s; its heading in
        ``current_heading_deg``).
    setting : int
        Index of the sweep's setting, 0 … n_settings−1 (0 without a sweep).
    params : dict
        The setting's parameter values by name, in their units ({} without a sweep).
    """

    run_id: int
    controller: str
    manoeuvre: str
    plant: int
    plant_seed: int
    noise: int
    noise_seed: int
    current_ned: tuple[float, float, float]
    effects: dict[str, float]
    setting: int = 0
    params: dict[str, float] = field(default_factory=dict)

    def param_registry(self) -> ParamRegistry | None:
        """The autopilot's parameters for this run: the defaults with :attr:`params` set
        (None without a sweep: the autopilot's own defaults)."""
        if not self.params:
            return None
        registry = ParamRegistry()
        for name, value in self.params.items():
            registry.set(name, value)
        return registry

    def sim_config(self, perturb: float) -> dict:
        """The keyword arguments for :func:`~autopilot.evaluate.manoeuvres.fly`."""
        kw = {k: v for k, v in self.effects.items()
              if k not in (CURRENT_SPEED, "current_heading_deg")}
        return dict(kw, noise_seed=self.noise_seed, seed=self.plant_seed, perturb=perturb,
                    current_ned=self.current_ned)


def _seed(*words: int) -> int:
    """A 32-bit seed drawn from a stream of the campaign's seed (numpy's SeedSequence)."""
    return int(np.random.SeedSequence(list(words)).generate_state(1)[0])


def run_spec(campaign: Campaign, run_id: int) -> RunSpec:
    """The run ``run_id`` of ``campaign``: a pure function of the two.

    Raises
    ------
    IndexError
        If ``run_id`` is not in 0 … n_runs−1.
    """
    if not 0 <= run_id < campaign.n_runs:
        raise IndexError(f"run {run_id} not in 0..{campaign.n_runs - 1}")
    i_setting, rest = divmod(run_id, campaign.runs_per_setting)
    rest, i_current = divmod(rest, len(campaign.currents))
    rest, noise = divmod(rest, campaign.noise_seeds)
    rest, plant = divmod(rest, campaign.plants)
    i_controller, i_manoeuvre = divmod(rest, len(campaign.manoeuvres))
    # Streams of the campaign's seed: (seed, plant, 0) the plant, 1 its effects, 2 its noise.
    rng = np.random.default_rng(np.random.SeedSequence([campaign.seed, plant, 1]))
    effects: dict[str, float] = {}
    for key, (low, high) in campaign.effects.items():  # sorted by name: a stable order
        if isinstance(low, int):
            effects[key] = int(rng.integers(low, high, endpoint=True))
        else:
            effects[key] = float(rng.uniform(low, high))
    current = list(campaign.currents[i_current])
    if CURRENT_SPEED in effects:
        heading = float(rng.uniform(0.0, 360.0))
        effects["current_heading_deg"] = heading
        current[0] += effects[CURRENT_SPEED] * math.cos(math.radians(heading))
        current[1] += effects[CURRENT_SPEED] * math.sin(math.radians(heading))
    return RunSpec(run_id=run_id, controller=campaign.controllers[i_controller],
                   manoeuvre=campaign.manoeuvres[i_manoeuvre], plant=plant,
                   plant_seed=_seed(campaign.seed, plant, 0), noise=noise,
                   noise_seed=_seed(campaign.seed, plant, 2, noise),
                   current_ned=(current[0], current[1], current[2]), effects=effects,
                   setting=i_setting, params=sw.setting(campaign.sweep, i_setting))


@functools.cache
def _nominal_vehicle():
    from rovcore.vehicle import Vehicle

    return Vehicle.load()


def fly_manoeuvre(spec: RunSpec, campaign: Campaign,
                  tlog: str | Path | None = None) -> dict[str, float]:
    """Fly one run and return its metrics: the flight of :func:`fly_run`, without its row.

    Parameters
    ----------
    spec : RunSpec
        The run (:func:`run_spec`).
    campaign : Campaign
        Its campaign (the manoeuvres' length, the plants' perturbation).
    tlog : path, optional
        Where to write the flight's tlog.

    Returns
    -------
    dict
        The manoeuvre's metrics by name, each in its unit
        (:func:`~autopilot.evaluate.manoeuvres.metrics`).  A flight may raise: :func:`fly_run`
        makes that an errored row (tests replace this function to make runs fail).
    """
    m = mv.with_seconds(mv.by_name(spec.manoeuvre), campaign.seconds)
    trace = mv.fly(spec.controller, m, tlog=tlog, params=spec.param_registry(),
                   **spec.sim_config(campaign.perturb))
    return mv.metrics(m, trace)


FAULT_BOUNDS = "fault"  #: [bounds.fault]: for every fault manoeuvre without bounds of its own


def bounds_of(campaign: Campaign, manoeuvre: str) -> dict[str, float]:
    """The bounds a run of ``manoeuvre`` is checked against: its own, or for a fault
    manoeuvre those of ``[bounds.fault]``."""
    own = campaign.bounds.get(manoeuvre)
    if own is None and manoeuvre.startswith(mv.FAULT_PREFIX):
        own = campaign.bounds.get(FAULT_BOUNDS)
    return own or {}


def fly_run(campaign: Campaign, run_id: int, tlog: str | Path | None = None) -> dict:
    """Fly run ``run_id`` and return its row; an exception or a nan metric gives a row with
    ``status`` "error" and the error, never a raise (so the campaign goes on).

    Returns
    -------
    dict
        ``run_id``, ``campaign_hash``, with a sweep its ``setting`` (index) and the setting's
        values (``param_<NAME>``), the run's axes and effects (``effect_<name>``), the
        factor each model coefficient of the plant is scaled by (``coef_<name>``, see
        :meth:`~rovcore.vehicle.Vehicle.perturbation_factors`), every
        metric of :data:`~autopilot.evaluate.manoeuvres.ALL_METRICS` (nan where it means
        nothing), ``status`` ("ok" or "error"), ``passed`` (every bound held), ``missed``
        (the bounds that did not, ``metric=value>bound``) and ``error``.
    """
    spec = run_spec(campaign, run_id)
    row = {"run_id": run_id, "campaign_hash": campaign.hash, "controller": spec.controller,
           "manoeuvre": spec.manoeuvre, "plant": spec.plant, "plant_seed": spec.plant_seed,
           "noise": spec.noise, "noise_seed": spec.noise_seed, "perturb": campaign.perturb,
           "current_n": spec.current_ned[0], "current_e": spec.current_ned[1],
           "current_d": spec.current_ned[2]}
    if campaign.sweep:
        row.update(setting=spec.setting, **{f"param_{k}": v for k, v in spec.params.items()})
    row.update({f"effect_{k}": float(v) for k, v in spec.effects.items()})
    row.update({f"coef_{k}": v for k, v in _nominal_vehicle().perturbation_factors(
        campaign.perturb, spec.plant_seed).items()})
    row.update({k: math.nan for k in mv.ALL_METRICS})
    try:
        figures = fly_manoeuvre(spec, campaign, tlog)
        nan = [k for k in mv.metrics_of(spec.manoeuvre) if math.isnan(figures[k])]
        if nan:
            raise FloatingPointError(f"nan {', '.join(nan)}")
    except Exception as e:  # noqa: BLE001 - any failure of a run is a result, not a crash
        return dict(row, status="error", passed=False, missed="",
                    error=f"{type(e).__name__}: {e}"[:500])
    row.update({k: float(v) for k, v in figures.items()})
    bounds = bounds_of(campaign, spec.manoeuvre)
    missed = [f"{k}={row[k]:.4g}>{b:g}" for k, b in bounds.items() if not row[k] <= b]
    return dict(row, status="ok", passed=not missed, missed=",".join(missed), error="")
