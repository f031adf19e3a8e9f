"""The reference interface (:mod:`autopilot.reference`): modes start where the vehicle is,
references are clamped to the REF_* limits, the sticks move the LQ references at the REF_*
rates, a trajectory generator is asked every stabilised frame, and the reports round-trip."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from autopilot.modes import ALT_HOLD, MANUAL, MODES, STABILIZE, SURFACE
from autopilot.reference import ReferenceInterface
from control.types import Pilot, References
from rovcore.params import ParamRegistry
from rovcore.state import Estimate
from rovlink.protocol import mavlink

DT = 0.01
MAV = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
LQ, PID = "LQ", "PID"  #: ALT_HOLD flown by each controller (CTL_TYPE 1, 0), for _in
HERE = Estimate.of(0.05, 0.2, 1.0, depth_m=3.25)  # rolled, pitched, heading 1 rad, at 3.25 m


def _params(**values) -> ParamRegistry:
    """The defaults, with the given values set (away from the defaults, so the test shows the
    parameter is read)."""
    p = ParamRegistry()
    for name, value in values.items():
        p.set(name, value)
    return p


def _lq(d=2.0, theta=0.0, psi=0.0, u=0.0, v=0.0):
    return MAV.rov_lq_ref_encode(1, 1, math.nan, math.nan, d, theta, psi, u, v)


def _dec(depth=2.0, pitch=0.0, yaw=0.0, pitch_rate=0.0, yaw_rate=0.0, n_dot=0.0, e_dot=0.0,
         d_dot=0.0, flags=0):
    return MAV.rov_dec_ref_encode(1, 1, flags, pitch, yaw, pitch_rate, yaw_rate, n_dot, e_dot,
                                  d_dot, depth)


def _in(mode: int | str, params: ParamRegistry | None = None, est: Estimate = HERE):
    """An interface in ``mode`` (LQ or PID: ALT_HOLD with that CTL_TYPE)."""
    params = params or ParamRegistry()
    if mode in (LQ, PID):
        params.set("CTL_TYPE", 1 if mode == LQ else 0)
        mode = ALT_HOLD
    refi = ReferenceInterface(params)
    refi.set_mode(mode, est)
    return refi


# ---- modes -----------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", [n for n, m in MODES.items() if m.holds])
def test_a_stabilised_mode_starts_from_the_current_depth_and_heading(mode):
    """Entering a stabilised mode holds the estimated depth and heading, level in pitch,
    with no speed or rate references left from before."""
    refi = ReferenceInterface(ParamRegistry())
    refi.refs = References(depth=7.0, pitch=0.3, yaw=-2.0, pitch_rate=0.1, yaw_rate=0.2,
                           u=0.5, v=-0.5, d_dot=0.2)
    refi.set_mode(mode, HERE)
    assert refi.mode == mode
    assert refi.refs == References(depth=3.25, pitch=0.0, yaw=1.0)


def test_a_stabilised_mode_entered_above_the_surface_holds_the_surface():
    """A depth estimate above the surface (negative) gives a depth reference of 0."""
    refi = _in(LQ, est=Estimate.of(yaw_rad=0.5, depth_m=-0.08))
    assert refi.refs.depth == 0.0 and refi.refs.yaw == 0.5


def test_without_a_finite_estimate_the_references_are_kept():
    """A NaN in the estimate must not reach the references: the mode changes, they stay."""
    refi = ReferenceInterface(ParamRegistry())
    refi.refs = References(depth=1.5, yaw=0.25)
    refi.set_mode(ALT_HOLD, Estimate.of(yaw_rad=1.0, depth_m=math.nan))
    assert refi.mode == ALT_HOLD and refi.refs == References(depth=1.5, yaw=0.25)
    refi.set_mode(STABILIZE, None)
    assert refi.mode == STABILIZE and refi.refs == References(depth=1.5, yaw=0.25)


@pytest.mark.parametrize(("mode", "ctl_type", "flying"), [
    (MANUAL, 1, mavlink.ROV_CONTROLLER_MANUAL), (SURFACE, 1, mavlink.ROV_CONTROLLER_SURFACE),
    (ALT_HOLD, 0, mavlink.ROV_CONTROLLER_PID), (ALT_HOLD, 1, mavlink.ROV_CONTROLLER_LQ),
    (STABILIZE, 0, mavlink.ROV_CONTROLLER_PID), (STABILIZE, 1, mavlink.ROV_CONTROLLER_PID)])
def test_the_controller_flying_each_mode(mode, ctl_type, flying):
    """CTL_TYPE chooses ALT_HOLD's controller; STABILIZE is PID's alone (LQ holds depth)."""
    refi = _in(mode, _params(CTL_TYPE=ctl_type))
    assert refi.controller == flying


def test_in_stabilize_the_sticks_pass_through_as_with_pid():
    """STABILIZE with CTL_TYPE=1 still leaves the references to the PID controller's sticks."""
    refi = _in(STABILIZE, _params(CTL_TYPE=1))
    refi.set_pilot(Pilot(heave=1.0, yaw=1.0), t_s=0.0)
    assert _frames(refi, 10) == References(depth=3.25, pitch=0.0, yaw=1.0)


@pytest.mark.parametrize("mode", [MANUAL, SURFACE])
def test_manual_and_surface_leave_the_references_alone(mode):
    refi = ReferenceInterface(ParamRegistry())
    refi.refs = References(depth=1.5, yaw=0.25)
    refi.set_mode(mode, HERE)
    assert refi.mode == mode and refi.refs == References(depth=1.5, yaw=0.25)


# ---- references from the surface: limits -----------------------------------------------------


def test_references_in_range_are_taken_as_they_are():
    """ROV_LQ_REF and ROV_DEC_REF within the limits: every field taken, nothing reported."""
    refi = _in(LQ)
    assert refi.set_lq_ref(_lq(d=4.5, theta=0.25, psi=-1.5, u=0.75, v=-0.5)) == []
    assert refi.refs == References(depth=4.5, pitch=0.25, yaw=-1.5, u=0.75, v=-0.5)
    flags = mavlink.ROV_DEC_REF_PITCH_IS_RATE | mavlink.ROV_DEC_REF_YAW_IS_RATE
    assert refi.set_dec_ref(_dec(depth=1.25, pitch=-0.25, yaw=2.5, pitch_rate=0.125,
                                 yaw_rate=-0.25, n_dot=0.5, e_dot=0.25, d_dot=-0.5,
                                 flags=flags)) == []
    assert refi.refs == References(depth=1.25, pitch=-0.25, yaw=2.5, pitch_rate=0.125,
                                   yaw_rate=-0.25, u=0.5, v=0.25, d_dot=-0.5)


def test_the_rate_references_count_only_with_their_flag():
    """Without ROV_DEC_REF_*_IS_RATE the rate fields are not references (None)."""
    refi = _in(PID)
    refi.set_dec_ref(_dec(pitch_rate=0.3, yaw_rate=0.3, flags=mavlink.ROV_DEC_REF_YAW_IS_RATE))
    assert refi.refs.pitch_rate is None and refi.refs.yaw_rate == pytest.approx(0.3)


def test_lq_references_out_of_range_are_clamped_to_the_ref_parameters_and_reported():
    """Depth within [0, REF_DEPTH_MAX], pitch within ±REF_PITCH_MAX, speeds within
    ±REF_SPEED_MAX; one note per clamped value, naming it."""
    refi = _in(LQ, _params(REF_DEPTH_MAX=20.0, REF_PITCH_MAX=30.0, REF_SPEED_MAX=0.8))
    notes = refi.set_lq_ref(_lq(d=250.0, theta=math.radians(80), psi=0.5, u=2.0, v=-2.0))
    r = refi.refs
    assert (r.depth, r.pitch, r.yaw, r.u, r.v) == (20.0, math.radians(30), 0.5, 0.8, -0.8)
    assert len(notes) == 4 and all("clamped" in n for n in notes)
    assert {n.split()[0] for n in notes} == {"depth", "pitch", "u", "v"}
    notes = refi.set_lq_ref(_lq(d=-3.0, theta=-math.radians(80)))
    assert (refi.refs.depth, refi.refs.pitch) == (0.0, -math.radians(30)) and len(notes) == 2


def test_dec_references_out_of_range_are_clamped_to_the_ref_parameters_and_reported():
    """As for LQ, and the rate references within ±REF_RATE_MAX, d_dot within ±REF_SPEED_MAX."""
    refi = _in(PID, _params(REF_DEPTH_MAX=20.0, REF_RATE_MAX=10.0, REF_SPEED_MAX=0.8))
    flags = mavlink.ROV_DEC_REF_PITCH_IS_RATE | mavlink.ROV_DEC_REF_YAW_IS_RATE
    notes = refi.set_dec_ref(_dec(depth=21.0, pitch_rate=1.0, yaw_rate=-1.0, n_dot=1.0,
                                  e_dot=-1.0, d_dot=1.0, flags=flags))
    r = refi.refs
    rate = math.radians(10)
    assert (r.depth, r.pitch_rate, r.yaw_rate, r.u, r.v, r.d_dot) == (20.0, rate, -rate, 0.8,
                                                                      -0.8, 0.8)
    assert {n.split()[0] for n in notes} == {"depth", "pitch_rate", "yaw_rate", "u", "v",
                                             "d_dot"}


def test_a_yaw_reference_is_wrapped_not_clamped():
    refi = _in(LQ)
    assert refi.set_lq_ref(_lq(psi=4.0)) == []
    assert refi.refs.yaw == pytest.approx(4.0 - 2 * math.pi)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_references_are_refused_and_reported(bad):
    """A NaN or infinite value becomes the neutral value (0; None for a rate) and a note;
    nothing non-finite is kept."""
    refi = _in(PID)
    flags = mavlink.ROV_DEC_REF_PITCH_IS_RATE
    notes = refi.set_dec_ref(_dec(depth=bad, pitch=bad, yaw=bad, pitch_rate=bad, n_dot=bad,
                                  flags=flags))
    r = refi.refs
    assert (r.depth, r.pitch, r.yaw, r.pitch_rate, r.u) == (0.0, 0.0, 0.0, None, 0.0)
    assert len(notes) == 5 and all("not finite" in n for n in notes)
    notes = _in(LQ).set_lq_ref(_lq(d=bad, theta=bad, psi=bad, u=bad, v=bad))
    assert len(notes) == 5 and all("not finite" in n for n in notes)


# ---- the sticks ------------------------------------------------------------------------------


def _frames(refi: ReferenceInterface, n: int, est: Estimate = HERE) -> References:
    for k in range(n):
        refs = refi.current(k * DT, est, DT)
    return refs


def test_in_lq_the_sticks_move_the_references_at_the_ref_rates():
    """Full heave for 0.5 s deepens the reference by REF_SPEED_MAX · 0.5 s; half yaw and
    pitch turn it by ½ · REF_RATE_MAX · 0.5 s; surge and sway ask REF_SPEED_MAX · stick."""
    params = _params(REF_SPEED_MAX=0.8, REF_RATE_MAX=20.0)
    refi = _in(LQ, params)
    refi.set_pilot(Pilot(surge=0.5, sway=-0.25, heave=1.0, pitch=0.5, yaw=-0.5), t_s=0.0)
    start = refi.refs.depth, refi.refs.pitch, refi.refs.yaw
    refs = replace(_frames(refi, 50))  # (a copy: the interface moves its own in place)
    turned = 0.5 * math.radians(20.0) * 0.5
    assert refs.depth - start[0] == pytest.approx(0.8 * 0.5, abs=1e-9)
    assert refs.pitch - start[1] == pytest.approx(turned, abs=1e-9)
    assert refs.yaw - start[2] == pytest.approx(-turned, abs=1e-9)
    assert (refs.u, refs.v) == (pytest.approx(0.4), pytest.approx(-0.2))
    refi.set_pilot(Pilot(), t_s=0.5)  # neutral: the angles and depth stay, the speeds stop
    assert _frames(refi, 20) == replace(refs, u=0.0, v=0.0)


def test_in_lq_the_sticks_stop_at_the_limits():
    """The stick-moved depth stays within [0, REF_DEPTH_MAX], the pitch within ±REF_PITCH_MAX
    and the yaw wraps through ±π."""
    params = _params(REF_DEPTH_MAX=4.0, REF_PITCH_MAX=10.0, REF_RATE_MAX=90.0)
    refi = _in(LQ, params, est=Estimate.of(yaw_rad=3.0, depth_m=3.9))
    refi.set_pilot(Pilot(heave=1.0, pitch=1.0, yaw=1.0), t_s=0.0)
    refs = _frames(refi, 100)
    assert refs.depth == 4.0 and refs.pitch == pytest.approx(math.radians(10.0))
    assert -math.pi < refs.yaw < 0.0  # 3.0 + π/2 wrapped
    assert refs.yaw == pytest.approx(3.0 + math.pi / 2 - 2 * math.pi)
    refi.set_pilot(Pilot(heave=-1.0), t_s=1.0)
    assert _frames(refi, 400).depth == 0.0


def test_in_dec_the_sticks_pass_through():
    """In PID the controller adds the sticks itself: the references do not move."""
    refi = _in(PID)
    before = replace(refi.refs)
    refi.set_pilot(Pilot(surge=1.0, sway=1.0, heave=1.0, pitch=1.0, yaw=1.0), t_s=0.0)
    assert _frames(refi, 50) == before
    assert refi.pilot == Pilot(1.0, 1.0, 1.0, 1.0, 1.0)


def test_the_sticks_are_clamped_and_a_nan_stick_is_neutral():
    refi = ReferenceInterface(ParamRegistry())
    refi.set_pilot(Pilot(surge=3.0, sway=-3.0, heave=math.nan, pitch=0.5, yaw=math.inf), 2.0)
    assert refi.pilot == Pilot(1.0, -1.0, 0.0, 0.5, 0.0) and refi.pilot_t_s == 2.0


# ---- the trajectory generator -----------------------------------------------------------------


class _Recorder:
    """A generator that asks for a fixed change and records what it was given."""

    def __init__(self, **change) -> None:
        self.change, self.calls = change, []

    def __call__(self, t_s, est, refs):
        self.calls.append((t_s, est, replace(refs)))
        return replace(refs, **self.change)


@pytest.mark.parametrize("mode", [LQ, PID])
def test_a_generator_is_asked_every_frame_of_a_stabilised_mode(mode):
    """Once a frame, with the frame's time and estimate; what it returns is the reference."""
    refi = _in(mode)
    gen = _Recorder(depth=6.0, yaw=-0.5)
    refi.set_generator(gen)
    refs = _frames(refi, 10)
    assert [c[0] for c in gen.calls] == [k * DT for k in range(10)]
    assert all(c[1] is HERE for c in gen.calls)
    assert (refs.depth, refs.yaw) == (6.0, -0.5) and refi.refs == refs
    refi.set_generator(None)
    _frames(refi, 5)
    assert len(gen.calls) == 10


@pytest.mark.parametrize("mode", [MANUAL, SURFACE])
def test_no_generator_outside_the_stabilised_modes(mode):
    refi = _in(mode)
    gen = _Recorder(depth=6.0)
    refi.set_generator(gen)
    _frames(refi, 10)
    assert gen.calls == [] and refi.refs.depth != 6.0


def test_in_lq_the_generator_is_asked_after_the_sticks():
    """It is given the references the sticks already moved this frame."""
    refi = _in(LQ, _params(REF_SPEED_MAX=1.0))
    gen = _Recorder()
    refi.set_generator(gen)
    refi.set_pilot(Pilot(heave=1.0), t_s=0.0)
    _frames(refi, 1)
    assert gen.calls[0][2].depth == pytest.approx(3.25 + 1.0 * DT)


def test_what_a_generator_returns_is_clamped():
    """A generator's references meet the same limits as the operator's; a NaN is refused."""
    refi = _in(LQ, _params(REF_DEPTH_MAX=20.0, REF_PITCH_MAX=30.0))
    refi.set_generator(_Recorder(depth=500.0, pitch=1.2, yaw=math.nan, u=9.0))
    refs = _frames(refi, 3)
    assert (refs.depth, refs.pitch, refs.yaw) == (20.0, math.radians(30.0), 0.0)
    assert refs.u == ParamRegistry()["REF_SPEED_MAX"]


# ---- reports to the surface ------------------------------------------------------------------


def _over_the_wire(msg):
    """``msg`` packed by one MAVLink instance and parsed by another, as a GCS gets it."""
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    rx = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    (out,) = rx.parse_buffer(msg.pack(tx))
    return out


def test_the_dec_ref_report_round_trips():
    """ROV_DEC_REF from the references, taken back by another interface, gives the same
    references (values exact in float32), rate flags included."""
    refs = References(depth=2.5, pitch=-0.25, yaw=1.5, pitch_rate=0.125, yaw_rate=None,
                      u=0.5, v=-0.25, d_dot=0.375)
    refi = _in(PID)
    refi.refs = refs
    msg = _over_the_wire(refi.dec_ref_message(MAV, 1))
    assert isinstance(msg, mavlink.MAVLink_rov_dec_ref_message)
    assert msg.target_system == 1 and msg.flags == mavlink.ROV_DEC_REF_PITCH_IS_RATE
    assert (msg.depth, msg.pitch, msg.yaw, msg.pitch_rate, msg.yaw_rate) == (2.5, -0.25, 1.5,
                                                                              0.125, 0.0)
    assert (msg.n_dot, msg.e_dot, msg.d_dot) == (0.5, -0.25, 0.375)
    back = _in(PID)
    assert back.set_dec_ref(msg) == [] and back.refs == refs


def test_the_lq_ref_report_round_trips():
    """ROV_LQ_REF from the references (n, e not estimated: NaN), taken back, gives the same."""
    refs = References(depth=4.0, pitch=0.5, yaw=-2.75, u=1.25, v=0.5)
    refi = _in(LQ)
    refi.refs = refs
    msg = _over_the_wire(refi.lq_ref_message(MAV, 1))
    assert isinstance(msg, mavlink.MAVLink_rov_lq_ref_message)
    assert math.isnan(msg.n) and math.isnan(msg.e)
    assert (msg.d, msg.theta, msg.psi, msg.u, msg.v) == (4.0, 0.5, -2.75, 1.25, 0.5)
    back = _in(LQ)
    assert back.set_lq_ref(msg) == [] and back.refs == refs
