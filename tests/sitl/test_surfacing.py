"""Surfacing without bobbing: the whole vehicle in lockstep, the estimator in the loop and
sensor noise on, judged on the simulator's truth.

Each case holds a depth in ALT_HOLD (LQ), pitched or level, gets the emergency command (the
GCS's EMERGENCY button: SURFACE) and is watched until :data:`WATCH_S` after it first crosses
``SURF_DEPTH``; the tests read that one flight, a criterion each:

- the rise to ``SURF_DEPTH`` is as fast as with the old law, which never braked: a fork of
  the vehicle flown by that law (``SURF_RATE`` all the way) is the reference;
- from that crossing, at most 5 cm above the floating depth, at most 5 cm back down (both as
  ``autopilot.evaluate.manoeuvres.surfacing_metrics`` defines them, which campaigns report);
- within ±2 cm of the floating depth 8 s after the crossing at the latest, the motors stopped,
  and still so at the end.

The same holds with a depth estimate that reads deep, where the vehicle is held against its
float line until it lets go (``SURF_STOP_S``): an air pressure ``EKF_P_ATM`` 200 Pa low (a
day's drift: the estimate 2 cm deep), and the one a pressure calibration on deck gives (13 cm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from rovtest.autotest import AutoTest

from autopilot.evaluate.manoeuvres import FLOAT_BAND_M, surfacing_metrics
from rovcore.model import floating_depth
from rovcore.params import ParamRegistry
from rovcore.vehicle import Vehicle
from rovlink.protocol import mavlink
from sitl.sensors import SensorConfig

LQ = 1  # CTL_TYPE
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
OVERSHOOT_M = SINK_BACK_M = 0.05  #: the surfacing bounds, m
SETTLE_S = 8.0  #: the surfacing bound, s after the crossing of SURF_DEPTH
WATCH_S = 12.0  #: watched after the crossing: the settle bound and 4 s to see it stays settled
RISE_SLACK = 1.03  #: "as fast as before": at most 3 % slower to SURF_DEPTH
#: A pool deep enough for the 8 m start (the packaged one is 4 m deep).
DEEP_POOL = "[pool]\ndepth = 12.0\nnorth = [-12.5, 12.5]\neast = [-6.25, 6.25]\n"
P_ATM_PA = SensorConfig().p_atm  #: the simulated day's air pressure, Pa
_VEH, _PARAMS = Vehicle.load(), ParamRegistry()
RHO_G = _VEH.rho * _VEH.g  #: Pa per m of water
#: EKF_P_ATM's error after a pressure calibration on deck, Pa: each port reads the air, less
#: the water the calibration takes over it (floating, CG at d_f): about −1290 Pa, 13 cm.
DECK_PA = -RHO_G * (floating_depth(_VEH) + (_PARAMS["PRESS0_Z"] + _PARAMS["PRESS1_Z"]) / 2)


@dataclass(frozen=True)
class Case:
    depth_m: float
    pitch_deg: float = 0.0
    perturb: float = 0.0
    seed: int = 3
    p_atm_error_pa: float = 0.0  #: EKF_P_ATM less the true air pressure, Pa

    def __str__(self) -> str:
        plant = f"plant{self.seed}-{self.perturb * 100:g}pct" if self.perturb else "nominal"
        error = ("" if not self.p_atm_error_pa else "-deck-calibrated"
                 if self.p_atm_error_pa == DECK_PA else f"-p_atm{self.p_atm_error_pa:+g}Pa")
        return f"{plant}-{self.depth_m:g}m-pitch{self.pitch_deg:+g}{error}"

    @property
    def reads_deep_m(self) -> float:
        """How much deeper than the truth the depth estimate reads, m."""
        return -self.p_atm_error_pa / RHO_G


CASES = [
    Case(1.0), Case(3.0), Case(8.0), Case(3.0, pitch_deg=20.0),
    # Plants 1 and 4 are ones the old controller let rise more than 5 cm above d_f.
    Case(3.0, perturb=0.2, seed=1), Case(1.0, perturb=0.2, seed=4),
    Case(8.0, pitch_deg=-20.0, perturb=0.2, seed=2),
    # The estimate 2 cm and 13 cm deep: without letting go, the motors never stopped.
    Case(1.0, p_atm_error_pa=-200.0), Case(3.0, perturb=0.2, seed=1, p_atm_error_pa=-200.0),
    Case(3.0, p_atm_error_pa=DECK_PA), Case(1.0, perturb=0.2, seed=2, p_atm_error_pa=DECK_PA),
]


@dataclass
class Flight:
    """One emergency ascent: the truth from SURFACE on, and what it is judged against."""

    case: Case
    t_s: np.ndarray  #: from entering SURFACE, s
    depth_m: np.ndarray  #: true CG depth, m
    stopped: np.ndarray  #: every motor code the board applies is the stop code
    start_depth_m: float  #: at entering SURFACE, m
    crossed_s: float  #: first frame shallower than SURF_DEPTH, s
    unbraked_crossed_s: float  #: the same for the fork flown without braking, s
    d_f: float  #: the truth plant's floating depth, m
    params: dict  #: the autopilot's SURF_* parameters

    def after_crossing(self) -> np.ndarray:
        return self.t_s >= self.crossed_s

    def figures(self) -> dict[str, float]:
        return surfacing_metrics(self.t_s, self.depth_m, self.params["SURF_DEPTH"], self.d_f)

    def said(self) -> str:
        d = self.depth_m[self.after_crossing()]
        return (f"{self.case}: from {self.start_depth_m:.2f} m, SURF_DEPTH "
                f"{self.params['SURF_DEPTH']:g} m crossed at {self.crossed_s:.2f} s; floating "
                f"depth {self.d_f:.3f} m; then between {d.min():.3f} and {d.max():.3f} m")


@pytest.fixture(scope="module")
def deep_pool(tmp_path_factory):
    path = tmp_path_factory.mktemp("world") / "deep.toml"
    path.write_text(DEEP_POOL)
    return path


@pytest.fixture(scope="module", params=CASES, ids=str)
def flight(request, deep_pool) -> Flight:
    """Fly the case once for every test of the module."""
    c: Case = request.param
    world = deep_pool if c.depth_m > 3.0 else None
    ap_params = ParamRegistry()
    ap_params.set("EKF_P_ATM", P_ATM_PA + c.p_atm_error_pa)
    t = AutoTest(ap_params, seed=c.seed, perturb=c.perturb,
                 start_pos_ned=(0.0, 0.0, c.depth_m), world=world)
    t.run(2.0)
    t.arm()
    assert t.hold_with(LQ) == ACCEPTED
    t.lq_ref(c.depth_m + c.reads_deep_m, pitch_deg=c.pitch_deg)  # the truth at depth_m
    t.wait(lambda: abs(t.truth_euler_deg()[1] - c.pitch_deg) < 1.0, 10.0,
           f"pitch {c.pitch_deg:+g}° in ALT_HOLD", seen=lambda: f"{t.truth_euler_deg()[1]:.1f}°")
    t.wait_depth(c.depth_m, tol=0.05, hold_s=1.0, timeout_s=15.0)
    params = {k: t.ap.params[k] for k in ("SURF_DEPTH", "SURF_RATE", "SURF_RATE_K")}
    start_depth, t0 = t.truth_depth(), t.t
    climb_s = 2.0 * start_depth / params["SURF_RATE"] + 10.0
    unbraked = t.fork()  # the same vehicle, noise and all, rising by the old law, never braking
    unbraked.ap.surface.rate_reference = lambda depth_m: (-params["SURF_RATE"], 0.0)
    unbraked.send_command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    unbraked_s = unbraked.wait(lambda: unbraked.truth_depth() < params["SURF_DEPTH"], climb_s,
                               "the unbraked fork shallower than SURF_DEPTH")
    t.send_command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)  # the GCS's EMERGENCY button
    log: list[tuple[float, float, bool]] = []

    step = t.step

    def logged_step() -> None:
        step()
        log.append((t.t - t0, t.truth_depth(), t.sim.board.out.codes == [127] * 5))

    t.step = logged_step  # every frame from here on is logged, waits included
    t.wait(lambda: t.ap.refi.mode == mavlink.ROV_MODE_SURFACE, 1.0, "SURFACE")
    t.wait(lambda: t.truth_depth() < params["SURF_DEPTH"], climb_s,
           f"shallower than SURF_DEPTH {params['SURF_DEPTH']:g} m",
           seen=lambda: f"{t.truth_depth():.2f} m")
    crossed = t.t - t0
    t.wait(lambda: t.t - t0 >= crossed + WATCH_S, WATCH_S + 1.0, "the watch to end")
    assert t.ap.refi.mode == mavlink.ROV_MODE_SURFACE and t.ap.armed
    ts, depth, stopped = (np.array(v) for v in zip(*log, strict=True))
    return Flight(c, ts, depth, stopped, start_depth, crossed, unbraked_s,
                  floating_depth(t.sim.vehicle), params)


def test_it_rises_to_surf_depth_as_fast_as_without_braking(flight):
    """Braking must not cost the ascent: SURF_DEPTH is reached within a few percent of the time
    the unbraked law takes on the same plant."""
    bound = RISE_SLACK * flight.unbraked_crossed_s
    assert flight.crossed_s <= bound, (
        f"expected SURF_DEPTH within {bound:.2f} s ({RISE_SLACK:g} × the unbraked "
        f"{flight.unbraked_crossed_s:.2f} s); took {flight.crossed_s:.2f} s. {flight.said()}")


def test_it_does_not_rise_more_than_5_cm_above_the_floating_depth(flight):
    over = flight.figures()["float_overshoot_m"]
    assert over <= OVERSHOOT_M, (
        f"expected at most {OVERSHOOT_M * 100:g} cm above the floating depth; rose "
        f"{over * 100:.1f} cm above it. {flight.said()}")


def test_it_does_not_sink_back_more_than_5_cm(flight):
    sink = flight.figures()["sink_back_m"]
    assert sink <= SINK_BACK_M, (
        f"expected at most {SINK_BACK_M * 100:g} cm back down below a depth reached (or the "
        f"floating depth); sank back {sink * 100:.1f} cm. {flight.said()}")


def test_it_settles_at_the_floating_depth_with_the_motors_stopped_within_8_s(flight):
    settle = flight.figures()["float_settle_s"]
    still = " (still outside at the end of the watch)" if settle >= WATCH_S - 0.05 else ""
    assert settle <= SETTLE_S, (
        f"expected within ±{FLOAT_BAND_M * 100:g} cm of the floating depth {SETTLE_S:g} s "
        f"after crossing SURF_DEPTH at the latest; last outside {settle:.1f} s after{still}. "
        f"{flight.said()}")
    late = flight.t_s >= flight.crossed_s + SETTLE_S
    running = np.nonzero(~flight.stopped[late])[0]
    assert not len(running), (
        f"expected every motor stopped from {SETTLE_S:g} s after the crossing on; one ran at "
        f"{flight.t_s[late][running[0]] - flight.crossed_s:.2f} s after. {flight.said()}")
    assert np.abs(flight.depth_m[late] - flight.d_f).max() <= FLOAT_BAND_M  # floating there


def test_the_floating_depth_is_where_the_truth_plant_comes_to_rest(flight):
    """The depth the criteria are judged against: with the motors stopped for the last 2 s,
    the truth plant is within 5 mm of it at the end of the watch."""
    assert flight.stopped[-200:].all(), flight.said()
    assert abs(flight.depth_m[-1] - flight.d_f) <= 0.005, (
        f"expected to rest at {flight.d_f:.3f} m; at {flight.depth_m[-1]:.3f} m at the end. "
        f"{flight.said()}")


def test_a_pressure_calibration_afloat_makes_the_estimated_depth_the_true_one():
    """Calibrated floating at the surface (MAV_CMD_PREFLIGHT_CALIBRATION, param3 = 1), the
    estimate puts the centre of gravity at the floating depth, where the truth has it, so that
    SURFACE's floating depth is the vehicle's: not at 0 m, 0.1 m too shallow."""
    d_f = floating_depth(_VEH)
    t = AutoTest(seed=3, start_pos_ned=(0.0, 0.0, d_f + 0.03))
    t.run(8.0)  # buoyant, it floats up and comes to rest at the surface
    assert t.truth_depth() == pytest.approx(d_f, abs=0.01), "afloat before the calibration"
    assert t.command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 1, 0, 0) == \
        mavlink.MAV_RESULT_ACCEPTED
    # ArduSub users calibrate on deck: the station must say afloat, whole (50 characters).
    t.wait(lambda: any(s.startswith("calibrating") for _, s in t.statustexts), 1.0,
           "a 'calibrating' STATUSTEXT")
    said = next(s for _, s in t.statustexts if s.startswith("calibrating"))
    assert said == "calibrating: hold still, floating at the surface", (
        f"expected the station told to calibrate floating; it read {said!r}")
    t.wait(lambda: any(s.startswith("calibrated") for _, s in t.statustexts), 5.0,
           "a 'calibrated' STATUSTEXT")
    t.run(2.0)
    assert t.ap.est.depth_m == pytest.approx(t.truth_depth(), abs=0.02), \
        f"estimated {t.ap.est.depth_m:.3f} m, true {t.truth_depth():.3f} m"
