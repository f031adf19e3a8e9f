"""The station against the real vehicle: SITL + the onboard autopilot in lockstep, stepped in
real time, its GCS link on UDP — the same path as `rov demo`."""

from __future__ import annotations

import math
import time

import pytest

from rovlink.protocol import mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load


def test_shows_the_depth_of_a_real_vehicle(window, lockstep_vehicle, wait_for):
    v = lockstep_vehicle(window.port, start_pos_ned=(0.0, 0.0, 1.2))
    t0 = time.monotonic()  # the vehicle starts now (building the simulation is not counted)

    def shown() -> bool:
        tab = window.tab(1)
        if tab is None:
            return False
        window.tab_widget.setCurrentWidget(tab)
        text = tab.numbers.text("depth m").strip()
        return text not in ("—", "") and math.isfinite(v.ls.ap.est.depth_m)

    wait_for(shown, 3000)  # a bound for the test, not a speed goal (bench/gcs_load.py)
    print(f"depth shown {(time.monotonic() - t0) * 1000:.0f} ms after the vehicle started")
    tab = window.tab(1)
    # What is shown is the autopilot's estimate, to the 1 cm the label shows.
    wait_for(lambda: abs(float(tab.numbers.text("depth m")) - v.ls.ap.est.depth_m) < 0.03)
    # The gauge is drawn by the frame timer, the numbers by the 10 Hz refresh: on a busy
    # machine the gauge may not have had its first frame yet when the numbers show.
    wait_for(lambda: abs(tab.gauge.depth - v.ls.ap.est.depth_m) < 0.05)
    assert abs(tab.state.depth - 1.2) < 0.3, "the estimate is about where the vehicle is"


def test_controls_reach_the_autopilot(window, lockstep_vehicle, wait_for):
    v = lockstep_vehicle(window.port, start_pos_ned=(0.0, 0.0, 1.0))
    ap = v.ls.ap
    wait_for(lambda: window.tab(1) is not None and window.tab(1).state.mode is not None)
    c = window.tab(1).controls
    wait_for(lambda: ap.frame is not None and ap.frame.healthy, 3000)
    c.arm_button.click()
    wait_for(lambda: ap.armed)
    wait_for(lambda: window.tab(1).state.armed)
    c.controller_buttons[1].click()  # LQ flies ALT_HOLD: CTL_TYPE=1, shown as it is reported
    wait_for(lambda: ap.params["CTL_TYPE"] == 1)
    c.mode_buttons[mavlink.ROV_MODE_ALT_HOLD].click()
    wait_for(lambda: ap.refi.mode == mavlink.ROV_MODE_ALT_HOLD)
    wait_for(lambda: window.tab(1).state.mode_name == "ALT_HOLD LQ")
    wait_for(lambda: "LQ" in c.flying_label.text())
    c.controller_buttons[0].click()  # in flight: PID takes over where the vehicle is
    wait_for(lambda: window.tab(1).state.mode_name == "ALT_HOLD PID")
    c.controller_buttons[1].click()
    wait_for(lambda: window.tab(1).state.mode_name == "ALT_HOLD LQ")
    c.lq_form.depth.setValue(1.5)
    c.lq_form.send()
    wait_for(lambda: ap.refi.refs.depth == pytest.approx(1.5))
    wait_for(lambda: window.tab(1).state.refs_in_use().get("depth") == pytest.approx(1.5))
    c.relays.boxes[3].setChecked(True)
    wait_for(lambda: ap.lamps & 0b01)
    c.emergency_button.click()
    wait_for(lambda: ap.refi.mode == mavlink.ROV_MODE_SURFACE)
    wait_for(lambda: window.tab(1).state.mode == mavlink.ROV_MODE_SURFACE)
    c.disarm_button.click()
    wait_for(lambda: not ap.armed)
    wait_for(lambda: any(m.get_type() == "HEARTBEAT" and m.type == mavlink.MAV_TYPE_GCS
                         for m in v.received), 2500)  # the station's 1 Hz heartbeat


def test_an_injected_leak_raises_the_alarm(window, lockstep_vehicle, wait_for):
    """(Its 0.5 s goal is checked in simulated time in tests/sitl: wall-clock latency here
    would make the test as flaky as the machine is busy.)"""
    v = lockstep_vehicle(window.port)
    wait_for(lambda: window.tab(1) is not None and window.tab(1).state.t_last_s is not None)
    t0 = time.monotonic()
    v.ls.sim.faults.inject("leak", value=1.0)
    wait_for(lambda: any(a.key == "leak" for a in window.banner.showing()), 3000)
    print(f"leak alarm shown {(time.monotonic() - t0) * 1000:.0f} ms after the leak")
    assert "LEAK" in window.banner.label.text()
