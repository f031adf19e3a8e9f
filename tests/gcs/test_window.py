"""The window against a synthetic vehicle on UDP: what it shows, what every control sends
(captured on the vehicle's endpoint), alarms, parameters and bad input."""

from __future__ import annotations

import math
import re

import pytest
from PySide6 import QtCore, QtWidgets
from rovtest.tables import row_of

from rovlink.protocol import mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load


def number(tab, name: str) -> float:
    """A value of the numbers panel as a float (NaN while it shows "—")."""
    try:
        return float(tab.numbers.text(name))
    except ValueError:
        return math.nan


def commands(vehicle, command: int) -> list:
    return [m for m in vehicle.of_type("COMMAND_LONG") if m.command == command]


# ---- what it shows ---------------------------------------------------------------------------

def test_telemetry_shows_as_numbers_instruments_and_plots(window, vehicle, qtbot, wait_for):
    tab = window.tab(1)
    window.tab_widget.setCurrentWidget(tab)
    wait_for(lambda: tab.numbers.text("depth m").strip() == "1.25")
    assert tab.numbers.text("yaw °").strip() == f"{math.degrees(1.0):05.1f}"
    assert tab.numbers.text("zf code").strip() == "150"
    assert tab.numbers.text("pack 6 V").strip() == "23.80"
    assert tab.numbers.text("leak") == "dry"
    assert tab.numbers.text("ref depth m").strip() == "2.00"
    wait_for(lambda: tab.plots.frames > 5 and tab.gauge.depth == pytest.approx(1.25))
    assert tab.hud.yaw == pytest.approx(1.0)
    assert tab.plots.plots[0].curves[0].item.points > 1  # depth is being plotted
    assert "MANUAL" in window.tab_widget.tabText(window.tab_widget.indexOf(tab))
    wait_for(lambda: 2 in tab.sonar.beams)  # SONAR at ~4 Hz
    assert math.isinf(tab.sonar.beams[2].range_m)


def test_statustext_reaches_the_status_log(window, vehicle, qtbot, wait_for):
    vehicle.statustext("ref depth 12 clamped to 10")
    tab = window.tab(1)
    wait_for(lambda: "ref depth 12 clamped to 10" in tab.log.plain_text())
    assert "WARNING" in tab.log.plain_text()


def test_link_quality_is_shown(window, vehicle, qtbot, wait_for):
    tab = window.tab(1)
    wait_for(lambda: number(tab, "msgs/s") > 100, 3000)  # the fake streams ~300 a second
    vehicle.heartbeat()  # a fresh one: the fake's own 1 Hz comes late on a busy machine
    wait_for(lambda: number(tab, "heartbeat s") < 1.5)
    assert number(tab, "loss %") == 0.0


# ---- every control sends the right message --------------------------------------------------

def test_arm_disarm_and_modes(window, vehicle, qtbot, wait_for):
    c = window.tab(1).controls
    c.arm_button.click()
    wait_for(lambda: commands(vehicle, mavlink.MAV_CMD_COMPONENT_ARM_DISARM))
    arm = commands(vehicle, mavlink.MAV_CMD_COMPONENT_ARM_DISARM)[-1]
    assert (arm.target_system, arm.param1) == (1, 1.0)
    wait_for(lambda: window.tab(1).state.armed)
    c.disarm_button.click()
    wait_for(lambda: commands(vehicle, mavlink.MAV_CMD_COMPONENT_ARM_DISARM)[-1].param1
             == 0.0)
    for mode in (mavlink.ROV_MODE_ALT_HOLD, mavlink.ROV_MODE_STABILIZE,
                 mavlink.ROV_MODE_MANUAL):
        c.mode_buttons[mode].click()
        wait_for(lambda m=mode: any(x.param2 == m for x in commands(
            vehicle, mavlink.MAV_CMD_DO_SET_MODE)))
        sent = commands(vehicle, mavlink.MAV_CMD_DO_SET_MODE)[-1]
        assert int(sent.param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    wait_for(lambda: "mode MANUAL: accepted" in window.tab(1).log.plain_text())


def test_the_mode_buttons_are_exactly_the_dialects_modes(qtbot):
    """One button per ROV_CUSTOM_MODE entry, by its name, in the dialect's order, each asking
    for its own mode: a mode added to rov.xml (or taken from it) is one on the station too."""
    from gcs.vehicle import VehicleState
    from gcs.widgets.controls import ControlPanel
    from rovlink.protocol import MODE_NAMES

    asked: list[int] = []

    class Commands:  # records the modes asked for; every other command does nothing
        def set_mode(self, mode: int) -> None:
            asked.append(mode)

        def __getattr__(self, name: str):
            return lambda *args, **kwargs: None

    panel = ControlPanel(VehicleState(1), Commands())
    qtbot.addWidget(panel)
    shown = [(mode, b.text()) for mode, b in panel.mode_buttons.items()]
    entries = [(v, e.name.removeprefix("ROV_MODE_"))
               for v, e in mavlink.enums["ROV_CUSTOM_MODE"].items()
               if e.name.startswith("ROV_MODE_")]
    assert shown == entries == list(MODE_NAMES.items())
    for b in panel.mode_buttons.values():
        b.click()
    assert asked == [mode for mode, _ in entries]


def test_small_readings_read_as_the_pilot_expects(window, vehicle, qtbot, wait_for):
    """A heading of 359.96° reads 000.0 in the numbers (as on the tape), not 360.0; the depth axis
    stays in metres for a dive of a few dm (no "(x0.001)" SI prefix); Ctrl+Q closes."""
    import math

    vehicle.yaw, vehicle.depth = math.radians(359.96), 0.4
    tab = window.tab(1)
    wait_for(lambda: tab.numbers.text("yaw °").strip() == "000.0")
    wait_for(lambda: tab.plots.frames > 5)
    axis = tab.plots.plots[0].item.getAxis("left")
    axis.setRange(0.2, 0.6)
    assert "x0.001" not in axis.labelString() and "(m" not in axis.labelString()
    window.activateWindow()
    qtbot.keyClick(window, QtCore.Qt.Key.Key_Q, QtCore.Qt.KeyboardModifier.ControlModifier)
    wait_for(lambda: not window.isVisible())


def test_the_parameter_count_follows_the_filter(window, vehicle, qtbot, wait_for):
    editor = window.tab(1).params
    wait_for(lambda: editor.count_label.text().startswith(f"{len(vehicle.params)} of"))
    editor.filter.setText("DEC_")
    shown = sum(not editor.table.isRowHidden(r) for r in range(editor.table.rowCount()))
    assert 0 < shown < len(vehicle.params)
    assert editor.count_label.text().startswith(f"{shown} shown, ")
    editor.filter.setText("")
    assert "shown" not in editor.count_label.text()


def greyed(tab) -> bool:
    """Whether the tab shows a widget faded (the instruments, while the vehicle is silent)."""
    return any(e.isEnabled() for e in tab.findChildren(QtWidgets.QGraphicsOpacityEffect))


def test_a_silent_vehicle_is_greyed_and_announced_when_it_comes_back(window, vehicle, wait_for):
    """2.5 s of silence: "NO LINK" with the age, the instruments greyed, the numbers off; the
    next heartbeat is announced with the mode and arming it came back in; the plots do not
    draw a line across the gap."""
    tab = window.tab(1)
    window.resize(1280, 800)
    wait_for(lambda: tab.plots.frames > 5 and not tab.stale)
    c = tab.controls
    watched = [c.arm_button, c.disarm_button, c.emergency_button, *c.mode_buttons.values()]

    def places():
        QtCore.QCoreApplication.processEvents()
        return [w.mapTo(window, QtCore.QPoint(0, 0)) for w in watched]

    before = places()
    vehicle.timer.stop()
    wait_for(lambda: tab.stale, 4000)
    assert tab.waiting.text().startswith("NO LINK: nothing heard from vehicle 1 for ")
    assert tab.waiting.isVisible() and places() == before, "NO LINK moved the controls"
    # (and whether the line was shown before or not: it floats, outside the tab's layout)
    assert tab.layout().indexOf(tab.waiting) == -1
    assert not tab.numbers.isEnabled() and greyed(tab)
    t_quiet = tab.state.t_last_s
    wait_for(lambda: window.link.now() - t_quiet > 3.2, 5000)  # past LINK_BACK_S
    vehicle.timer.start(20)
    wait_for(lambda: not tab.stale, 4000)
    assert tab.numbers.isEnabled() and not greyed(tab)
    wait_for(lambda: re.search(r"vehicle 1 heard again after \d+ s: MANUAL, disarmed",
                               tab.log.plain_text()), 3000)
    depth = tab.plots.plots[0].curves[0].item
    wait_for(lambda: depth.breaks >= 1)


def test_emergency_button_and_f12_send_return_to_launch(window, vehicle, qtbot, wait_for):
    window.tab(1).controls.emergency_button.click()
    wait_for(lambda: commands(vehicle, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    vehicle.received.clear()
    window.activateWindow()
    qtbot.keyClick(window, QtCore.Qt.Key.Key_F12)
    wait_for(lambda: commands(vehicle, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    wait_for(lambda: window.tab(1).state.mode == mavlink.ROV_MODE_SURFACE)


def test_terminate_needs_a_second_click(window, vehicle, qtbot, wait_for):
    b = window.tab(1).controls.terminate_button
    b.click()
    qtbot.waitUntil(lambda: "again" in b.text())
    assert not commands(vehicle, mavlink.MAV_CMD_DO_FLIGHTTERMINATION)
    b.click()
    wait_for(lambda: commands(vehicle, mavlink.MAV_CMD_DO_FLIGHTTERMINATION))
    assert commands(vehicle, mavlink.MAV_CMD_DO_FLIGHTTERMINATION)[-1].param1 == 1.0


def test_calibrate_level_sends_the_level_horizon_calibration(window, vehicle, qtbot,
                                                             wait_for):
    window.tab(1).controls.level_button.click()
    wait_for(lambda: commands(vehicle, mavlink.MAV_CMD_PREFLIGHT_CALIBRATION))
    sent = commands(vehicle, mavlink.MAV_CMD_PREFLIGHT_CALIBRATION)[-1]
    assert (sent.param1, sent.param3, sent.param5) == (0.0, 0.0, 2.0)


def test_the_board_s_reported_outputs_are_shown(window, vehicle, qtbot, wait_for):
    label = window.tab(1).controls.relays.reported
    vehicle.board_outputs = (0b101, 0b01, 1)
    wait_for(lambda: label.text() == "board reports on: relay 1, relay 3, lamp 1")
    vehicle.board_outputs = (0, 0, 2)
    wait_for(lambda: "watchdog tripped" in label.text())


def test_lamps_and_relays(window, vehicle, qtbot, wait_for):
    relays = window.tab(1).controls.relays
    relays.boxes[3].setChecked(True)  # lamp 1 on
    relays.boxes[1].setChecked(False)  # motor relay 2 off
    wait_for(lambda: len(commands(vehicle, mavlink.MAV_CMD_DO_SET_RELAY)) == 2)
    sent = [(m.param1, m.param2) for m in commands(vehicle, mavlink.MAV_CMD_DO_SET_RELAY)]
    assert sent == [(3.0, 1.0), (1.0, 0.0)]


def test_reference_entry_for_both_controllers(window, vehicle, qtbot, wait_for):
    c = window.tab(1).controls
    f = c.dec_form
    f.depth.setValue(3.5)
    f.pitch.setValue(5.0)
    f.yaw_is_rate.setChecked(True)
    f.yaw.setValue(10.0)
    f.d_dot.setValue(0.2)
    f.send()
    wait_for(lambda: vehicle.of_type("ROV_DEC_REF"))
    m = vehicle.last("ROV_DEC_REF")
    assert m.target_system == 1 and m.depth == pytest.approx(3.5)
    assert m.pitch == pytest.approx(math.radians(5.0))
    assert m.flags == mavlink.ROV_DEC_REF_YAW_IS_RATE
    assert m.yaw_rate == pytest.approx(math.radians(10.0)) and m.d_dot == pytest.approx(0.2)
    g = c.lq_form
    g.depth.setValue(99.0)  # beyond REF_DEPTH_MAX: the box holds the limit
    g.yaw.setValue(-90.0)
    g.u.setValue(0.3)
    g.send()
    wait_for(lambda: vehicle.of_type("ROV_LQ_REF"))
    m = vehicle.last("ROV_LQ_REF")
    assert m.d == pytest.approx(10.0) and m.psi == pytest.approx(math.radians(-90.0))
    assert m.u == pytest.approx(0.3) and math.isnan(m.n)


def test_a_typed_reference_stays_until_sent_and_send_sends_what_is_shown(window, vehicle, qtbot,
                                                                          wait_for):
    """Typing "3" in Ref LQ's depth while the vehicle reports 2 m: telemetry never refills it,
    it is marked, Enter sends 3.0 and clears the mark; "2" typed then Send (no Enter) sends 2.0;
    a field with no number sends nothing and says so; Revert shows the vehicle's again."""
    from PySide6 import QtCore

    c = window.tab(1).controls
    f = c.lq_form
    c.pages.setCurrentWidget(f)
    wait_for(lambda: f.depth.value() == pytest.approx(2.0))  # untouched: follows the vehicle

    state = window.tab(1).state
    f.depth.selectAll()
    qtbot.keyClicks(f.depth, "3")
    for _ in range(3):  # three new reports of the vehicle's 2 m, each followed by a refresh
        last = state.dec_ref
        wait_for(lambda last=last: state.dec_ref is not last)
        f.refresh()
    assert f.depth.text().startswith("3") and f.edited and "fff3b0" in f.depth.styleSheet()
    qtbot.keyClick(f.depth, QtCore.Qt.Key.Key_Return)
    wait_for(lambda: vehicle.of_type("ROV_LQ_REF"))
    assert vehicle.last("ROV_LQ_REF").d == pytest.approx(3.0)
    assert not f.edited and f.depth.styleSheet() == ""

    f.depth.selectAll()
    qtbot.keyClicks(f.depth, "2")
    qtbot.mouseClick(f.send_button, QtCore.Qt.MouseButton.LeftButton)
    wait_for(lambda: vehicle.last("ROV_LQ_REF").d == pytest.approx(2.0))

    sent = len(vehicle.of_type("ROV_LQ_REF"))
    f.depth.selectAll()
    qtbot.keyClick(f.depth, QtCore.Qt.Key.Key_Backspace)  # no number at all
    assert f.depth.cleanText() == "" and f.edited
    qtbot.mouseClick(f.send_button, QtCore.Qt.MouseButton.LeftButton)
    wait_for(lambda: "references not sent: depth reads ''" in window.tab(1).log.plain_text())
    assert len(vehicle.of_type("ROV_LQ_REF")) == sent and f.isEnabled()
    f.revert()
    assert not f.edited and f.depth.value() == pytest.approx(2.0)


def test_reference_forms_start_from_the_vehicles_references(window, vehicle, qtbot, wait_for):
    f = window.tab(1).controls.dec_form
    wait_for(lambda: f.depth.value() == pytest.approx(2.0))
    assert f.yaw.value() == pytest.approx(math.degrees(1.2), abs=0.05)


def test_motor_sliders_drive_only_in_manual_while_armed(window, vehicle, qtbot, wait_for):
    sliders = window.tab(1).controls.sliders
    vehicle.armed = True
    vehicle.status()
    wait_for(lambda: sliders.enable.isEnabled())
    sliders.enable.setChecked(True)
    sliders.sliders[0].setValue(50)
    sliders.sliders[3].setValue(-25)
    wait_for(lambda: any(list(m.thrust) == pytest.approx([0.5, 0, 0, -0.25, 0])
                                for m in vehicle.of_type("ROV_MOTOR_MANUAL")))
    # The pilot-input failsafe counts MANUAL_CONTROL only: neutral sticks go out meanwhile.
    wait_for(lambda: vehicle.of_type("MANUAL_CONTROL"))
    mc = vehicle.last("MANUAL_CONTROL")
    assert (mc.x, mc.y, mc.z, mc.r) == (0, 0, 500, 0)
    vehicle.mode = mavlink.ROV_MODE_ALT_HOLD  # the vehicle leaves MANUAL: let go, zero
    vehicle.status()
    wait_for(lambda: not sliders.driving)
    assert sliders.thrust() == [0.0] * 5
    wait_for(lambda: list(vehicle.last("ROV_MOTOR_MANUAL").thrust) == [0.0] * 5)


# ---- parameters --------------------------------------------------------------------------------

def test_parameters_are_listed_with_range_and_unit(window, vehicle, qtbot, wait_for):
    editor = window.tab(1).params
    wait_for(lambda: vehicle.of_type("PARAM_REQUEST_LIST"))
    wait_for(lambda: editor.value_text("DEC_PR_KP") == "2")
    row = row_of(editor.table, "REF_DEPTH_MAX")
    assert editor.table.item(row, 2).text() == "m"
    assert "…" in editor.table.item(row, 3).text()


def test_parameter_read_selected_and_refresh_all(window, vehicle, wait_for):
    editor = window.tab(1).params
    wait_for(lambda: editor.value_text("DEC_PR_KP") == "2")
    editor.table.selectRow(row_of(editor.table, "BATT_LOW_VOLT"))
    editor.read_button.click()
    wait_for(lambda: vehicle.of_type("PARAM_REQUEST_READ"))
    assert vehicle.last("PARAM_REQUEST_READ").param_id.split("\x00")[0] == "BATT_LOW_VOLT"
    n = len(vehicle.of_type("PARAM_REQUEST_LIST"))
    editor.refresh_button.click()
    wait_for(lambda: len(vehicle.of_type("PARAM_REQUEST_LIST")) > n)


def test_parameter_set_in_range_is_sent_and_out_of_range_is_refused(window, vehicle, qtbot,
                                                                     wait_for):
    editor = window.tab(1).params
    wait_for(lambda: editor.value_text("DEC_PR_KP") == "2")
    assert editor.set_value("DEC_PR_KP", "3.5")
    wait_for(lambda: editor.value_text("DEC_PR_KP") == "3.5")
    assert vehicle.last("PARAM_SET").param_value == pytest.approx(3.5)
    n_sets = len(vehicle.of_type("PARAM_SET"))
    assert not editor.set_value("REF_DEPTH_MAX", "1e6")
    assert not editor.set_value("REF_DEPTH_MAX", "deep")
    assert "out of range" in editor.message.text() or "not a number" in editor.message.text()
    # A wrongly sent frame would come before this one (loopback keeps the order): then count.
    reads = len(vehicle.of_type("PARAM_REQUEST_READ"))
    window.link.param_read(1, "REF_DEPTH_MAX")
    wait_for(lambda: len(vehicle.of_type("PARAM_REQUEST_READ")) > reads)
    assert len(vehicle.of_type("PARAM_SET")) == n_sets
    assert editor.value_text("REF_DEPTH_MAX") == "10"


def test_param_file_load_and_save(window, vehicle, qtbot, tmp_path, wait_for):
    editor = window.tab(1).params
    wait_for(lambda: editor.value_text("DEC_PR_KP") == "2")
    path = tmp_path / "in.param"
    path.write_text("DEC_PR_KP 1.5\nREF_DEPTH_MAX 1e9\n")
    sent, problems = editor.load_file(str(path))
    assert sent == 1 and len(problems) == 1 and "REF_DEPTH_MAX" in problems[0]
    wait_for(lambda: editor.value_text("DEC_PR_KP") == "1.5")
    out = tmp_path / "out.param"
    assert editor.save_file(str(out)) is None
    assert "DEC_PR_KP        1.5" in out.read_text()
    assert editor.save_file(str(tmp_path / "no" / "such" / "dir" / "x.param")) is not None


def test_an_old_param_file_is_sent_by_todays_names_and_the_editor_says_so(window, vehicle,
                                                                         wait_for, tmp_path):
    editor = window.tab(1).params
    wait_for(lambda: editor.value_text("BATT_LOW_VOLT") == "21.8")
    path = tmp_path / "old.param"
    path.write_text("FS_BATT_LOW_V 22.5\n")
    sent, problems = editor.load_file(str(path))
    assert (sent, problems) == (1, [])
    wait_for(lambda: vehicle.of_type("PARAM_SET"))
    assert vehicle.last("PARAM_SET").param_id.split("\x00")[0] == "BATT_LOW_VOLT"
    assert "1 read from an older format" in editor.message.text()
    assert "FS_BATT_LOW_V 22.5 V read as BATT_LOW_VOLT 22.5 V" in editor.message.text()


# ---- alarms ------------------------------------------------------------------------------------

def test_a_leak_raises_the_banner_until_acknowledged(window, vehicle, wait_for):
    """(The 0.5 s from leak to alarm is tested in simulated time, tests/sitl; here the banner
    must come with the message, and stay.)"""
    wait_for(lambda: window.tab(1).state.t_last_s is not None)
    vehicle.leak = True
    vehicle.failsafes = mavlink.ROV_FS_LEAK
    vehicle.status()  # the autopilot sends ROV_STATUS at once on a failsafe change
    wait_for(lambda: any(a.key == "leak" for a in window.banner.showing()))
    assert "LEAK" in window.banner.label.text()
    vehicle.leak, vehicle.failsafes = False, 0
    vehicle.status()
    wait_for(lambda: "(cleared)" in window.banner.label.text())
    assert window.banner.showing(), "a cleared alarm stays until acknowledged"
    window.banner.ack_all_button.click()
    assert not window.banner.showing() and "no alarms" in window.banner.label.text()


def test_lost_link_low_battery_and_failsafe_alarms(window, vehicle, qtbot, wait_for):
    vehicle.packs_v[2] = 21.0
    vehicle.failsafes = mavlink.ROV_FS_GCS_LOST
    vehicle.status()
    wait_for(lambda: {"battery", f"failsafe:{mavlink.ROV_FS_GCS_LOST}"}
             <= {a.key for a in window.banner.showing()})
    window.banner.acknowledge()
    vehicle.timer.stop()  # the vehicle goes silent
    wait_for(lambda: any(a.key == "link" for a in window.banner.showing()), 3000)
    assert "LINK LOST" in window.banner.label.text()


# ---- bad input -----------------------------------------------------------------------------------

def test_an_address_that_cannot_be_opened_is_a_message_in_the_window(qtbot):
    from gcs.app import GcsOptions, MainWindow

    w = MainWindow(GcsOptions(connect=["udpin:203.0.113.7:14550", "udpin:nonsense"],
                              gamepad=False))
    qtbot.addWidget(w)
    w.show()
    notes = " ".join(w.notices())
    assert "cannot open udpin:203.0.113.7:14550" in notes
    assert "bad UDP address 'udpin:nonsense'" in notes
    assert w.notice_bar.isVisible()
    qtbot.wait(50)  # the timers run with no link at all, and nothing breaks
    assert w.add_connection("udpin:127.0.0.1:0x") is not None
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert w.add_connection(f"udpin:127.0.0.1:{port}") is None
    assert f"udpin:127.0.0.1:{port}" in w.link.names and not w.notices()
    w.shutdown()


def test_vehicles_option_opens_tabs_that_wait(qtbot):
    from gcs.app import GcsOptions, MainWindow

    w = MainWindow(GcsOptions(gamepad=False, connect=[], vehicles=[1, 3]))
    qtbot.addWidget(w)
    assert [w.tab_widget.tabText(i) for i in range(w.tab_widget.count())] == [
        "vehicle 1 · waiting", "vehicle 3 · waiting"]
    assert "waiting for vehicle 1" in w.tab(1).waiting.text()
    w.shutdown()


def test_nothing_heard_says_what_to_check(window, qtbot, monkeypatch, wait_for):
    import gcs.app

    monkeypatch.setattr(gcs.app, "NOTHING_HEARD_S", 0.2)
    wait_for(lambda: any("nothing heard" in n for n in window.notices()))


def test_two_vehicles_get_two_tabs_and_commands_go_to_the_right_one(window, vehicle, make_vehicle,
                                                                   wait_for):
    second = make_vehicle(window.port, sysid=2)
    wait_for(lambda: window.tab(2) is not None)
    window.tab(2).controls.arm_button.click()
    wait_for(lambda: commands(second, mavlink.MAV_CMD_COMPONENT_ARM_DISARM))
    assert commands(second, mavlink.MAV_CMD_COMPONENT_ARM_DISARM)[-1].target_system == 2
    wait_for(lambda: window.tab(2).state.armed)
    assert not window.tab(1).state.armed
    # Both hear everything on the shared port (as with QGroundControl); the target tells.
    assert all(m.target_system == 2 for m in commands(vehicle,
                                                       mavlink.MAV_CMD_COMPONENT_ARM_DISARM))


def test_ten_alarms_move_no_control_and_the_leak_comes_first(window, vehicle, wait_for):
    """At 1280×800: the arm, mode, EMERGENCY and Send buttons are where they were after ten
    alarms; the list is newest first with the leak on top and named in the band; one is
    acknowledged from the list by itself, then all of them."""
    window.resize(1280, 800)
    c = window.tab(1).controls
    wait_for(lambda: window.tab(1).state.t_last_s is not None)
    watched = [c.arm_button, c.emergency_button, c.lq_form.send_button,
               *c.mode_buttons.values()]

    def places():
        QtCore.QCoreApplication.processEvents()
        return [(w.mapTo(window, QtCore.QPoint(0, 0)), w.size()) for w in watched]

    before = places()
    board = window.alarms
    for k in range(9):
        board.update("vehicle 1", {f"test:{j}": f"test alarm {j}" for j in range(k + 1)},
                     100.0 + k)
    board.update("vehicle 1", {**{f"test:{j}": f"test alarm {j}" for j in range(9)},
                               "leak": "LEAK"}, 50.0)  # raised with an older stamp: still first
    window.banner.refresh()
    assert len(window.banner.showing()) == 10
    assert places() == before
    # the vehicle surfaces for a failsafe: the two-line hint above EMERGENCY moves nothing
    vehicle.mode, vehicle.mode_reason = mavlink.ROV_MODE_SURFACE, "FAILSAFE GCS lost at 12:03:04"
    vehicle.status()
    wait_for(lambda: "emergency ascent" in c.surface_label.text())
    assert places() == before
    shown = window.banner.showing()
    assert shown[0].key == "leak" and [a.key for a in shown[1:3]] == ["test:8", "test:7"]
    assert "LEAK" in window.banner.label.text() and "and 9 more" in window.banner.label.text()
    window.banner.menu.actions()[1].trigger()  # "Alarms ▾", the second line: acknowledged
    assert "test:8" not in {a.key for a in window.banner.showing()}
    assert len(window.banner.showing()) == 9 and places() == before
    window.banner.acknowledge()
    assert window.banner.showing() == [] and places() == before


def test_battery_critical_is_a_new_alarm_on_top_of_an_acknowledged_low(window, vehicle,
                                                                       wait_for, monkeypatch):
    """The band: BATTERY LOW acknowledged, then the vehicle's battery critical — a beep, and
    CRITICAL on top, waiting; and when both come in one message, CRITICAL is on top too."""
    beeps = []
    monkeypatch.setattr(QtWidgets.QApplication, "beep", lambda: beeps.append(1))
    vehicle.packs_v = [21.5] * 6
    vehicle.failsafes = mavlink.ROV_FS_BATT_LOW
    vehicle.status()
    wait_for(lambda: [a.key for a in window.banner.showing()] == ["battery"])
    assert len(beeps) == 1
    window.banner.acknowledge()
    vehicle.packs_v = [21.0] * 6
    vehicle.failsafes = mavlink.ROV_FS_BATT_LOW | mavlink.ROV_FS_BATT_CRIT
    vehicle.status()
    wait_for(lambda: [a.key for a in window.banner.showing()] == ["battery_critical", "battery"])
    assert len(beeps) == 2
    assert not window.banner.showing()[0].acknowledged
    assert "BATTERY CRITICAL" in window.banner.shown_text()

    window.alarms.forget("vehicle 1")  # both at once: the more urgent first
    window.alarms.update("vehicle 1", {"battery": "BATTERY LOW: x",
                                       "battery_critical": "BATTERY CRITICAL: x"}, 1.0)
    window.banner.refresh()
    assert [a.key for a in window.banner.showing()] == ["battery_critical", "battery"]


def test_an_acknowledged_leak_stays_in_the_band_until_it_ends(window, vehicle, wait_for):
    """Acknowledging stops the flashing, not the water: the leak stays in the band, marked
    acknowledged, until the vehicle reports it dry; then the band is empty."""
    vehicle.leak = True
    wait_for(lambda: any(a.key == "leak" for a in window.banner.showing()))
    window.banner.acknowledge()  # Ctrl+K
    [leak] = window.banner.showing()
    assert leak.acknowledged and leak.active
    assert "LEAK" in window.banner.label.text() and "(acknowledged)" in window.banner.label.text()
    assert not window.banner.ack_all_button.isEnabled()  # nothing is waiting for it
    vehicle.leak = False
    wait_for(lambda: window.banner.showing() == [])
    assert "no alarms" in window.banner.label.text()
