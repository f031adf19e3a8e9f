"""Fault manoeuvres (``fault:KIND:...``) and the fault campaign: a fault of the SITL's table
flown from a steady hold, with whether it was detected, how far the vehicle went, and when it
was back."""

from __future__ import annotations

import io
import math

import pytest

from autopilot.evaluate import campaign as cp
from autopilot.evaluate import manoeuvres as mv
from rovcore import UserError


@pytest.mark.parametrize("name, says", [
    ("fault:nosuch:for=2", "unknown fault 'nosuch'"),
    ("fault:leak:for=2:when=3", "unknown argument 'when'"),
    ("fault:leak:value=x", "not KEY=NUMBER"),
    ("fault:vibration:value=2", "give for=SECONDS"),      # it lasts until cleared
    ("fault:motor_dead:index=9:for=2", "index"),           # the SITL's own range check
    ("fault:shock:value=500", "value"),
    ("fault:motor_dead:index=1:for=2:turn=400", "turn= must be"),
])
def test_a_bad_fault_manoeuvre_says_what_is_wrong(name, says):
    with pytest.raises(ValueError, match=says):
        mv.by_name(name)


def test_a_fault_manoeuvre_lasts_its_fault_and_the_time_after():
    m = mv.by_name("fault:acc_spike:value=6:for=2:at=5")
    assert (m.event, m.event_s, m.fault) == ("fault", 5.0, ("acc_spike", (("value", 6.0),), 2.0))
    assert m.seconds == 5.0 + 2.0 + mv.FAULT_AFTER_S
    assert mv.by_name("fault:kidnap:value=1:direction=90").seconds == 5.0 + mv.FAULT_AFTER_S
    assert mv.metrics_of(m.name) == mv.FAULT_METRICS


def test_a_leak_is_detected_at_once_and_surfaced_from():
    m = mv.with_seconds(mv.by_name("fault:leak:value=1:for=3:at=2"), 14.0)
    figures = mv.metrics(m, mv.fly("lq", m, 0.0))
    assert figures["detected"] == 1.0 and figures["detect_s"] < 0.1
    assert figures["surfaced"] == 1.0 and math.isfinite(figures["recovery_s"])
    assert figures["depth_excursion_m"] > 1.5  # it went up: 2 m to the surface
    assert figures["false_alarms"] == 0.0


def test_a_buoyancy_change_said_once_it_has_held_counts_as_detected():
    """The trim watch says a buoyancy change only after it has held for seconds: past the
    first 3 s, which once was all the row counted."""
    m = mv.by_name("fault:buoyancy:value=-10:for=10:at=5")
    figures = mv.metrics(m, mv.fly("lq", m, 0.0))
    assert figures["detected"] == 1.0 and 3.0 < figures["detect_s"] < 10.0, figures
    assert figures["false_alarms"] == 0.0


@pytest.mark.parametrize("ctl", ["lq", "dec"])
def test_a_dead_lateral_asked_to_turn_is_named(ctl):
    """Held still, a lateral is asked for nothing, and its death shows in no motion; with
    turn= the heading reference steps at the onset, the laterals are asked, and it is said."""
    m = mv.by_name("fault:motor_dead:index=1:for=10:at=5:turn=30")
    assert m.fault_step == (30.0, 0.0)
    run = mv.fly(ctl, m, 0.0)
    figures = mv.metrics(m, run)
    assert any(text.startswith("Thruster yf dead") for _, text in run["texts"]), run["texts"]
    assert figures["detected"] == 1.0 and figures["detect_s"] < 5.0, figures
    assert math.isfinite(figures["recovery_s"]) and figures["false_alarms"] == 0.0
    assert abs(run["yaw"][-1]) < 2.0  # measured from the new heading: it got there


def test_a_reversed_lateral_in_a_turn_is_flown_around_in_alt_hold():
    """A lateral wired backwards turns the turn's moment into a sideways push, which the
    accelerometer's y reads as roll. The estimator's sway model allows for the laterals'
    thrust: the tilt was reset 0.5 s in, the estimator failsafe left ALT_HOLD for MANUAL and
    the vehicle floated up 1.9 m. Now it stays, the thruster is named, and the LQ holds."""
    m = mv.by_name("fault:thruster_reversed:index=2:for=10:at=5:turn=30")
    run = mv.fly("lq", m, 0.25)
    texts = [text for _, text in run["texts"]]
    assert [x for x in texts if x.startswith(("FAILSAFE", "mode", "EKF: tilt"))] == [
        "mode ALT_HOLD LQ"], texts
    assert any(x.startswith("Thruster yr reversed") for x in texts), texts
    figures = mv.metrics(m, run)
    assert figures["depth_excursion_m"] < 0.2 and math.isfinite(figures["recovery_s"]), figures


def test_a_reversed_aft_vertical_in_a_dive_is_named_in_time_and_nothing_else_is_said():
    """Wired backwards, the aft vertical pitches the vehicle over in a dive step. Held the 1 s
    of the other verdicts, it was never named (80° of pitch); after it, the fit's tumble had a
    healthy main thruster called weak, and the trim watch's warm-up caught 60 N of a surge
    and called the trim 8 N heavier."""
    m = mv.by_name("fault:thruster_reversed:index=4:for=10:at=5:dive=0.5")
    run = mv.fly("lq", m, 0.25)
    said = [x for _, x in run["texts"] if not x.startswith("EKF: compass")]
    assert said == ["mode ALT_HOLD LQ", "Thruster zr reversed: check MOT5_DIRECTION",
                    "Flying around zr: all DOF kept", "Thruster zr pushes as modelled again",
                    "Flying on all thrusters again"], said
    figures = mv.metrics(m, run)
    assert figures["detect_s"] < 1.5 and figures["recovery_s"] < 10.0, figures


@pytest.mark.parametrize("fault", ["fault:thruster_reversed:index=4:for=10:at=5:dive=0.5",
                                   "fault:thruster_reversed:index=2:for=10:at=5:turn=30"])
def test_a_reversed_thruster_leaves_the_tilt_and_the_heading_right(fault):
    """On a plant 25 % off, a reversed aft vertical in a dive pitches the vehicle 60° over,
    and a reversed aft lateral in a turn pushes it sideways. The filter learned the
    accelerometer's y bias from what the model has wrong there (fast pitching, r u, sway),
    bias and roll went 0.12-0.18 m/s² and 0.8-0.9° off together, and the compass's tilt
    compensation made that 2.5-3° of heading, for the rest of the run: the estimate was
    never trusted again."""
    m = mv.by_name(fault)
    run = mv.fly("lq", m, 0.25, seed=1375409354, noise_seed=2245296161)
    calm = run["t"] > 16.0
    assert run["est_ok"][calm].all()


def test_an_accelerometer_burst_is_ridden_out_and_said():
    m = mv.by_name("fault:acc_spike:value=6:for=2:at=3")
    figures = mv.metrics(m, mv.fly("lq", m, 0.0))
    assert figures["detected"] == 1.0 and figures["surfaced"] == 0.0
    assert figures["recovery_s"] <= 5.0 and figures["depth_excursion_m"] < 0.2


def test_the_fault_campaign_loads_and_bounds_every_fault_run(tmp_path):
    campaign = cp.load("campaigns/faults.toml")
    assert all(m.startswith(mv.FAULT_PREFIX) for m in campaign.manoeuvres)
    assert cp.bounds_of(campaign, campaign.manoeuvres[0]) == {"recovery_s": 10.0,
                                                              "false_alarms": 0.0}
    bad = tmp_path / "bad.toml"
    bad.write_text('[campaign]\nname = "x"\nseed = 1\ncontrollers = ["lq"]\n'
                   'manoeuvres = ["fault:nosuch:for=1"]\nplants = 1\nperturb = 0.0\n')
    with pytest.raises(UserError, match="unknown fault 'nosuch'"):
        cp.load(bad)


def test_the_report_sums_each_fault_up_and_bounds_it_by_bounds_fault(tmp_path, monkeypatch):
    """Two runs of a leak, their figures chosen (the flight replaced): the report's fault
    table and its line of bounds."""
    from autopilot.evaluate import report
    from autopilot.evaluate.commands import evaluate

    leak = "fault:leak:value=1:for=5:at=5"
    toml = tmp_path / "leak.toml"
    toml.write_text('[campaign]\nname = "leak"\nseed = 1\ncontrollers = ["lq"]\n'
                    f'manoeuvres = ["{leak}"]\nplants = 2\nperturb = 0.0\n\n'
                    '[bounds.fault]\nrecovery_s = 10.0\n')
    figures = [dict(detected=1.0, detect_s=0.01, depth_excursion_m=1.9,
                    heading_excursion_deg=1.5, recovery_s=6.5, surfaced=1.0, false_alarms=0.0),
               dict(detected=0.0, detect_s=math.inf, depth_excursion_m=0.3,
                    heading_excursion_deg=4.0, recovery_s=math.inf, surfaced=0.0,
                    false_alarms=2.0)]

    def fly(spec, campaign, tlog=None):
        return dict(peak_code=200.0, **figures[spec.plant])

    monkeypatch.setattr(cp, "fly_manoeuvre", fly)
    evaluate(cp.load(toml), tmp_path / "out", workers=1, stream=io.StringIO())
    page_path, res = report.write_report(tmp_path / "out")
    assert res.bounds_of(leak) == {"recovery_s": 10.0}
    assert report.fault_summary(res, leak, "lq") == [
        "2", "1", "1", "0.01", "1.9", "4", "1", "1", "2"]
    page = page_path.read_text()
    assert "2 fault runs flown: 1 (50.0 %) within their bounds" in page
    assert "recovery_s ≤ 10" in page
