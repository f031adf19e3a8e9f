"""Emergency surfacing (control/surface.py): the rate reference, braking, when the motors stop.

The closed-loop criteria (overshoot, sink-back, settling, rise time) are flown in lockstep with
the estimator in the loop in ``tests/sitl/test_surfacing.py``.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from control.config import SurfaceConfig
from control.lq import ExactLinearization
from control.surface import MIN_BRAKE_M, SurfaceController
from control.types import References
from rovcore import model
from rovcore.params import ParamRegistry
from rovcore.state import Estimate
from rovcore.vehicle import Vehicle

VEH = Vehicle.load()
D_F = model.floating_depth(VEH)
STOP = [VEH.code_stop] * 5


DEFAULTS = SurfaceConfig.from_params(ParamRegistry())


def surfacing(**changes) -> SurfaceController:
    """A surfacing controller on the defaults with ``changes`` (SurfaceConfig's fields)."""
    return SurfaceController(replace(DEFAULTS, **changes), VEH)


def at(depth_m: float, rate_m_s: float = 0.0, pitch_deg: float = 0.0) -> Estimate:
    return Estimate(depth_m=depth_m, depth_rate_m_s=rate_m_s, pitch_rad=math.radians(pitch_deg))


def test_the_floating_depth_is_the_models():
    assert surfacing().floating_depth_m == D_F
    assert 0.05 < D_F < VEH.diameter / 2  # the top of the hull just out of the water


def test_the_rate_reference_is_full_speed_up_to_surf_depth_then_falls_to_zero_at_d_f():
    """A property over settings drawn from the registry's ranges: deeper than SURF_DEPTH the
    full SURF_RATE up; from there a straight line, continuous, to zero at d_f; above d_f it
    turns down."""
    rng = np.random.default_rng(25)
    for _ in range(50):
        rate, surf = rng.uniform(0.05, 1.0), rng.uniform(0.0, 2.0)
        s = surfacing(rate_m_s=rate, brake_depth_m=surf)
        top = D_F + max(surf - D_F, MIN_BRAKE_M)  # where braking starts
        for d in rng.uniform(top, 10.0, 5):
            assert s.rate_reference(d) == (-rate, 0.0)
        assert s.rate_reference(top - 1e-9)[0] == pytest.approx(-rate, rel=1e-6)
        assert s.rate_reference(D_F)[0] == 0.0
        depths = np.linspace(D_F - 0.05, top, 40)
        refs = np.array([s.rate_reference(d)[0] for d in depths])
        assert np.all(np.diff(refs) < 0), "shallower must mean slower up"
        assert np.all(np.abs(refs[depths >= D_F]) <= rate + 1e-12)
        assert refs[0] > 0  # above the floating depth: back down
        slope = s.rate_reference(0.5 * (D_F + top))[1]
        np.testing.assert_allclose(np.diff(refs) / np.diff(depths), slope, rtol=1e-9)


def test_rising_deep_it_pushes_up_and_levels():
    out = surfacing().step(at(3.0, 0.0, pitch_deg=-10), 0.01)
    assert out.tau[2] < 0  # upward (z is down)
    assert out.tau[3] > 0  # nose-up moment against the nose-down pitch
    assert out.tau[0] == 0 and out.tau[1] == 0  # no translation


def test_it_brakes_rising_fast_near_the_floating_depth_instead_of_stopping():
    s = surfacing()
    for d in (0.25, 0.15, D_F + 0.005):
        out = s.step(at(d, -0.3), 0.01)
        assert out.codes != STOP and not s.at_surface, f"stopped at {d:.3f} m, rising 0.3 m/s"
        assert out.tau[2] > 0, f"no braking (downward) force at {d:.3f} m: Z = {out.tau[2]:.1f} N"


def test_the_motors_stop_only_near_the_floating_depth_and_nearly_still():
    s = surfacing()
    dz = s.config.stop_dz_m
    still = -s.rate_reference(D_F + dz)[0]  # what the ramp asks SURF_STOP_DZ from d_f
    assert s.step(at(D_F + 2 * dz, 0.0), 0.01).codes != STOP  # still, but not there yet
    assert s.step(at(D_F, -2 * still), 0.01).codes != STOP  # there, but moving
    assert s.step(at(D_F + 0.5 * dz, 0.5 * still), 0.01).codes == STOP and s.at_surface


def test_stopped_it_stays_stopped_until_it_sinks_below_surf_depth():
    s = surfacing()
    s.step(at(D_F), 0.01)
    assert s.at_surface
    for d in (0.05, 0.2, s.config.brake_depth_m):  # bobbing, a wave: floats, motors off
        assert s.step(at(d, 0.1), 0.01).codes == STOP, f"motors on at {d} m"
    out = s.step(at(s.config.brake_depth_m + 0.05), 0.01)
    assert out.codes != STOP and out.tau[2] < 0 and not s.at_surface  # pushed under: up again
    s.step(at(D_F), 0.01)
    s.reset()  # entering the mode: rising again, whatever it did before
    assert not s.at_surface and s.step(at(1.0), 0.01).codes != STOP


def test_holding_the_floating_depth_needs_no_thrust():
    """The exact linearization with the hull's submerged fraction: at d_f, at rest, level, the
    weight and the buoyancy left balance, so the heave force asked for zero acceleration is
    zero; with the full-submergence buoyancy it would push 2 N down."""
    linearization = ExactLinearization(VEH)
    est, refs = at(D_F), References(depth=D_F)
    buoyancy = VEH.B * model.submerged_fraction(VEH, D_F)
    assert linearization.tau_for(est, refs, [0.0, 0.0, 0.0], buoyancy)[2] == pytest.approx(
        0.0, abs=1e-9)
    assert linearization.tau_for(est, refs, [0.0, 0.0, 0.0])[2] == pytest.approx(VEH.B - VEH.W)


def test_a_non_finite_estimate_stops_the_motors():
    out = surfacing().step(at(math.nan), 0.01)
    assert out.codes == STOP and out.fault


def test_no_surf_depth_in_its_range_switches_the_motors_on_and_off_frame_by_frame():
    """With SURF_DEPTH anywhere in its range, shallower than d_f included, an estimate held
    still switches the motors on or off once at most: stopped, it stays stopped wherever the
    braking starts (SURF_DEPTH, or MIN_BRAKE_M below d_f), not where SURF_DEPTH alone says."""
    spec = ParamRegistry().defs["SURF_DEPTH"]
    low, high = spec.min, spec.max
    for surf in np.linspace(low, high, 41):
        for d in np.linspace(D_F - 0.03, D_F + 0.03, 13):
            s = surfacing(brake_depth_m=surf)
            stopped = [s.step(at(d), 0.01).codes == STOP for _ in range(50)]
            switches = int(np.count_nonzero(np.diff(stopped)))
            assert switches <= 1, (
                f"SURF_DEPTH {surf:.2f} m, held still at {d:.3f} m (d_f {D_F:.3f} m): expected "
                f"the motors to switch once at most in 50 frames; switched {switches} times")


@pytest.mark.parametrize("reads_deep_m", [0.016, 0.13], ids=["2cm-bias", "deck-calibrated"])
def test_held_still_short_of_the_floating_depth_it_lets_go_smoothly_and_stops(reads_deep_m):
    """An estimate that reads deep: the hull rests against its float line while the estimate
    says d_f + 1.6 cm (a 2 cm bias, where the thrust and the hull's lift balance) or d_f + 13
    cm (calibrated on deck).  Nearly still for SURF_STOP_S, the heave force goes smoothly to
    zero over one heave period, then every motor stops, and stays stopped."""
    s = surfacing()
    dt, wait_s = 0.01, s.config.stop_s
    est = at(D_F + reads_deep_m)
    heave = []
    for _ in range(round((wait_s + s.release_s) / dt) + 5):
        out = s.step(est, dt)
        if s.at_surface:
            break
        heave.append(out.tau[2])
    heave = np.array(heave)
    full = round(wait_s / dt) - 1  # frames before it lets go
    assert out.codes == STOP and s.at_surface, (
        f"held still at d_f + {reads_deep_m * 100:g} cm for {len(heave) * dt:.2f} s: expected "
        f"the motors stopped after {wait_s + s.release_s:.2f} s; still running, Z "
        f"{heave[-1]:.1f} N")
    assert np.all(heave[:full] == heave[0]) and heave[0] < -1.0, "the full push up at first"
    assert np.all(np.diff(heave[full:]) >= 0) and abs(heave[-1]) < 0.01 * abs(heave[0]), (
        f"expected the push to fall smoothly to nothing; from {heave[full]:.1f} N to "
        f"{heave[-1]:.1f} N")
    assert np.abs(np.diff(heave)).max() < 0.01 * abs(heave[0]), "no step in the heave force"
    assert all(s.step(est, dt).codes == STOP for _ in range(500)), "started again"


def test_it_does_not_let_go_while_rising_or_deeper_than_the_braking_start():
    """Entering the mode from rest in the braking zone and rising as asked, rising faster than
    nearly still, or held still deeper than the braking start (a vehicle too heavy to rise must
    push on): it pushes on."""
    s = surfacing()
    dt, wait_s = 0.01, s.config.stop_s
    frames = round(3 * (wait_s + s.release_s) / dt)
    cases = {"from rest, then as asked": (0.25, lambda t: 0.0 if t < 0.2 else
                                          s.rate_reference(0.25)[0]),
             "rising at twice nearly still": (0.2, lambda t: -2 * s.still_m_s),
             "held deeper than the braking start": (s.brake_start_m + 0.01, lambda t: 0.0)}
    for what, (d, rate) in cases.items():
        s.reset()
        for i in range(frames):
            out = s.step(at(d, rate(i * dt)), dt)
            assert out.codes != STOP and s.releasing_s is None, (
                f"{what}, at {d:.2f} m: expected it to push on; let go after {i * dt:.2f} s")


def test_pushed_under_while_letting_go_it_rises_again():
    s = surfacing()
    dt = 0.01
    for _ in range(round((s.config.stop_s + 0.5 * s.release_s) / dt)):
        out = s.step(at(D_F + 0.13), dt)
    assert s.releasing_s is not None and out.codes != STOP  # halfway through letting go
    deep = s.step(at(s.brake_start_m + 0.01), dt)
    assert s.releasing_s is None and s.still_s == 0.0 and deep.tau[2] < out.tau[2] < 0
