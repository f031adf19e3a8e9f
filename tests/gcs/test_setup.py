"""The Setup tab against the real vehicle (SITL + autopilot in lockstep, its GCS link on UDP):
a motor test that needs its confirmation ticked, and a compass calibration from start to
accept.  Every wait is on a condition (``wait_for``); nothing sleeps."""

from __future__ import annotations

import math

import pytest
from rovtest.turns import HandTurns

from rovlink.protocol import mavlink
from sitl.sensors import SensorConfig

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

STOPPED = [127] * 5
ZF = 3  #: the vertical fore thruster's index
TRUE_HARD_IRON = (14.0, -9.0, 11.0)  #: the simulated compass's, µT


def ready_tab(window, v, wait_for):
    """The vehicle's tab on its Setup page, once the vehicle is healthy, disarmed and has
    heard this station's heartbeat (which a motor test needs)."""
    ap = v.ls.ap
    wait_for(lambda: window.tab(1) is not None and window.tab(1).state.armed is False, 3000)
    wait_for(lambda: ap.frame is not None and ap.frame.healthy and not ap.failsafes.active
             and ap.my_gcs_heard_s, 5000)
    tab = window.tab(1)
    window.tab_widget.setCurrentWidget(tab)
    tab.bottom.setCurrentWidget(tab.setup)
    return tab


def board_out(v) -> tuple[list[int], int]:
    """What the simulated board drives now: its codes and relays."""
    out = v.ls.sim.board.out
    return list(out.codes), out.relays


def motor_tests_sent(v) -> list:
    return [m for m in v.of_type("COMMAND_LONG") if m.command == mavlink.MAV_CMD_DO_MOTOR_TEST]


def test_a_motor_test_from_the_setup_tab_needs_its_confirmation(window, lockstep_vehicle,
                                                                 wait_for):
    """Start stays disabled (and sends nothing) until the box is ticked; then zf runs at code
    160 for 1 s on the board and stops; the page shows what the vehicle said; the box is
    unticked by the start, so the next test is confirmed anew."""
    v = lockstep_vehicle(window.port)
    m = ready_tab(window, v, wait_for).setup.motor_test
    m.motor.setCurrentIndex(ZF)
    m.code.setValue(160)
    m.duration.setValue(1.0)
    assert not m.start_button.isEnabled()
    m.start()  # what a click would do: nothing, unconfirmed
    m.confirm.setChecked(True)
    assert m.start_button.isEnabled()
    m.start_button.click()
    assert not m.confirm.isChecked() and not m.start_button.isEnabled()
    wait_for(lambda: board_out(v) == ([127, 127, 127, 160, 127], 0b100))
    wait_for(lambda: "motor test: zf at code 160 for 1 s" in m.status.text())
    wait_for(lambda: board_out(v) == (STOPPED, 0), 3000)
    wait_for(lambda: "motor test done" in m.status.text())
    assert len(motor_tests_sent(v)) == 1  # the unconfirmed start sent nothing


def test_stop_on_the_setup_tab_stops_a_motor_test(window, lockstep_vehicle, wait_for):
    """A 10 s test backwards on T, stopped by the button well before its time (the wait is
    2 s): the board is back at 127 and the page says the GCS stopped it."""
    v = lockstep_vehicle(window.port)
    m = ready_tab(window, v, wait_for).setup.motor_test
    m.motor.setCurrentIndex(0)
    m.code.setValue(90)  # backwards
    m.duration.setValue(10.0)
    m.confirm.setChecked(True)
    m.start_button.click()
    wait_for(lambda: board_out(v)[0][0] == 90)
    m.stop_button.click()
    wait_for(lambda: board_out(v)[0] == STOPPED and not v.ls.ap.motor_test.running)
    wait_for(lambda: "motor test stopped: by the GCS" in m.status.text())


def test_an_armed_vehicle_gets_no_motor_test_from_the_setup_tab(window, lockstep_vehicle,
                                                                 wait_for):
    """Arming unticks the confirmation and keeps Start disabled, ticked or not."""
    v = lockstep_vehicle(window.port)
    tab = ready_tab(window, v, wait_for)
    m = tab.setup.motor_test
    m.confirm.setChecked(True)
    tab.controls.arm_button.click()
    wait_for(lambda: tab.state.armed)
    wait_for(lambda: not m.confirm.isChecked() and not m.start_button.isEnabled())
    m.confirm.setChecked(True)
    assert not m.start_button.isEnabled()
    assert "armed" in m.status.text()
    assert not motor_tests_sent(v)


def test_a_compass_calibration_from_the_setup_tab(window, lockstep_vehicle, wait_for):
    """Start, turn the vehicle by hand (simulated as fast as it goes) while the bar fills,
    see the fit — within 0.5 µT of the simulated compass's hard iron — then Accept: the
    vehicle's EKF_MAG_HX/HY/HZ take it and the page says saved."""
    v = lockstep_vehicle(window.port, sensors=SensorConfig(hard_iron=TRUE_HARD_IRON),
                         start_pos_ned=(0.0, 0.0, 1.0))
    c = ready_tab(window, v, wait_for).setup.compass
    ap = v.ls.ap
    assert not c.accept_button.isEnabled()
    c.start_button.click()
    wait_for(lambda: ap.mag_cal.collecting)
    script, pos, start = HandTurns(), v.ls.sim.truth().pos_ned, v.ls.t
    shown = []

    def turn(t_s: float) -> None:
        script.apply(v.ls.sim, t_s - start, pos)
        if not shown or shown[-1] != c.progress.value():
            shown.append(c.progress.value())

    v.run_ahead(script.duration_s, turn)
    wait_for(lambda: c.accept_button.isEnabled(), 3000)
    assert len(set(shown)) >= 3 and shown == sorted(shown), shown  # the bar filled up
    assert c.progress.value() == 100 and "success" in c.phase.text()
    fitted = window.tab(1).state.mag_cal_hard_iron_uT()
    assert max(abs(f - h) for f, h in zip(fitted, TRUE_HARD_IRON, strict=True)) < 0.5
    assert f"{fitted[0]:.2f}" in c.result.text() and "not saved" in c.result.text()
    c.accept_button.click()
    names = ("EKF_MAG_HX", "EKF_MAG_HY", "EKF_MAG_HZ")
    wait_for(lambda: tuple(ap.params[n] for n in names) == pytest.approx(fitted, abs=1e-3))
    wait_for(lambda: "saved" in c.result.text() and "not saved" not in c.result.text(), 3000)
    wait_for(lambda: not c.accept_button.isEnabled())
    assert math.isclose(window.tab(1).state.params.values.get("EKF_MAG_HX", math.nan),
                        ap.params["EKF_MAG_HX"], abs_tol=1e-4)  # the station heard the set


def test_the_setup_page_is_off_in_a_playback_tab(qtbot):
    """A tlog tab shows the page but sends nothing; one more section goes in at the end."""
    from PySide6 import QtWidgets

    from gcs.tab import VehicleTab
    from gcs.vehicle import VehicleState

    tab = VehicleTab(VehicleState(1), None)
    qtbot.addWidget(tab)
    assert not tab.setup.motor_test.isEnabled() and not tab.setup.compass.isEnabled()
    extra = tab.setup.add_section(QtWidgets.QLabel("more"))
    assert tab.setup.sections[-1] is extra
    tab.refresh(1.0)  # a section without refresh() is left alone
