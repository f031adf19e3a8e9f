"""The estimator failsafe (FS_EKF_ACTION) fires when the estimate cannot be trusted, says why,
and the estimator's own resets reach the pilot as STATUSTEXT."""

from __future__ import annotations

import re

import pytest
from rovtest.autotest import AutoTest

from autopilot.failsafe import EST_UNHEALTHY
from autopilot.modes import ALT_HOLD, MANUAL
from estimator.layout import LOCKOUT_S, TRUST_REGAIN_S


def _holding() -> AutoTest:
    """ALT_HOLD with the LQ, steady at 2 m."""
    t = AutoTest(seed=4)
    t.run(2.0)
    t.arm()
    assert t.hold_with(1) == 0
    t.dive_to(2.0)
    t.wait_depth(2.0, tol=0.05, hold_s=2.0, timeout_s=30.0)
    assert t.ap.refi.mode == ALT_HOLD
    return t


def _texts(t: AutoTest, since_s: float) -> list[str]:
    return [text for at, text in t.statustexts if at >= since_s]


@pytest.mark.parametrize("action", [3, 0], ids=["FS_EKF_ACTION 3", "FS_EKF_ACTION 0"])
def test_a_wrong_depth_estimate_fires_the_estimator_failsafe_with_its_reason(action):
    """The estimated depth forced 3 m off: within LOCKOUT_S the estimator resets it from the
    pressure and distrusts itself; the failsafe fires with that reason (ALT_HOLD is left for
    MANUAL) and clears TRUST_REGAIN_S later. With FS_EKF_ACTION 0 nothing fires, and the reset
    is still said."""
    t = _holding()
    assert t.set_param("FS_EKF_ACTION", action) == action
    t.run(0.5)
    start = t.t
    t.ap.stepper.ekf._d += 3.0
    # the reset undoes the 3 m, less what the depth moved meanwhile (a centimetre or so)
    said = t.wait(lambda: any(re.match(r"EKF: depth off pressure 0\.5 s: reset -(2\.9|3\.0)", s)
                              for s in _texts(t, start)), LOCKOUT_S + 0.3, "the reset said",
                  seen=lambda: _texts(t, start))
    assert said <= LOCKOUT_S + 0.2
    fired = [s for s in _texts(t, start) if s.startswith("FAILSAFE estimator unhealthy")]
    if action == 0:
        t.run(TRUST_REGAIN_S + 0.5)
        assert not [s for s in _texts(t, start) if "estimator unhealthy" in s]
        assert t.ap.refi.mode == ALT_HOLD
        return
    assert fired == ["FAILSAFE estimator unhealthy: depth reset"]
    assert t.ap.failsafes.active & EST_UNHEALTHY
    assert t.ap.refi.mode == MANUAL
    t.wait(lambda: "estimator unhealthy cleared" in _texts(t, start), TRUST_REGAIN_S + 0.3,
           "the failsafe's end", seen=lambda: _texts(t, start))
    assert not t.ap.failsafes.active & EST_UNHEALTHY
    assert abs(t.ap.est.depth_m - t.truth_depth()) < 0.05
