"""The Simulation page: faults into a SITL's truth channel, and the SITL's answers shown.

The SITL here is the real one (:class:`sitl.sim.Simulation` with its :class:`TruthChannel` on a
``udpin`` port, as ``rov sitl`` serves it), stepped from a Qt timer; the vehicle the tab is for
is a FakeVehicle on the station's telemetry link.
"""

import pytest

from rovlink.endpoint import Endpoint
from rovlink.links import UdpTransport
from rovlink.protocol import COMP_BOARD

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load


class TruthServer:
    """A SITL's truth channel on a free local port, stepped in (roughly) real time."""

    def __init__(self, harness) -> None:
        from PySide6 import QtCore

        from sitl.runner import TRUTH_PEER_TIMEOUT_S, TruthChannel

        self.h = harness(sonar=False)
        server = UdpTransport("127.0.0.1", 0, listen=True, peer_timeout_s=TRUTH_PEER_TIMEOUT_S)
        self.address = f"udpin:127.0.0.1:{server.local_address[1]}"
        self.truth = TruthChannel(Endpoint(server, 1, COMP_BOARD), every=2)
        self.timer = QtCore.QTimer()
        self.timer.timeout.connect(self.step)
        self.timer.start(10)

    def step(self) -> None:
        for _ in range(2):
            self.h.sim.step()
            self.truth.serve(self.h.sim)

    def close(self) -> None:
        self.timer.stop()
        self.truth.endpoint.close()


@pytest.fixture
def sim_window(qtbot, make_vehicle, harness):
    """``sim_window(start_sitl=True)``: (window with --sim-truth, the SITL or None, address)."""
    from gcs.app import GcsOptions, MainWindow

    made = []

    def make(start_sitl: bool = True):
        listener = UdpTransport("127.0.0.1", 0, listen=True)
        server = TruthServer(harness) if start_sitl else None
        address = server.address if server else "udpin:127.0.0.1:9"
        w = MainWindow(GcsOptions(gamepad=False, sim_truth=[address]), transports=[listener])
        qtbot.addWidget(w)
        w.show()
        make_vehicle(listener.local_address[1])
        qtbot.waitUntil(lambda: w.tab(1) is not None, timeout=3000)
        made.append((w, server))
        return w, server

    yield make
    for w, server in made:
        w.shutdown()
        if server:
            server.close()


def sim_page_shown(tab) -> bool:
    return tab.bottom.isTabVisible(tab.bottom.indexOf(tab.simulation))


def test_clicking_leak_sends_the_fault_and_shows_the_sitls_answer(sim_window, qtbot):
    w, sitl = sim_window()
    tab = w.tab(1)
    qtbot.waitUntil(lambda: sim_page_shown(tab), timeout=3000)
    tab.bottom.setCurrentWidget(tab.simulation)


    def shows_the_true_depth():
        text = tab.simulation.truth.text()  # "true depth 0.30 m"
        return text and abs(float(text.split()[2]) - sitl.h.sim.truth().pos_ned[2]) < 0.05

    qtbot.waitUntil(shows_the_true_depth, timeout=3000)
    qtbot.mouseClick(tab.simulation.buttons["leak"], qtbot_left())
    qtbot.waitUntil(lambda: "leak" in sitl.h.sim.faults.active, timeout=3000)
    qtbot.waitUntil(lambda: tab.simulation.answers.text().startswith("✓ injected leak"),
                    timeout=3000)

    tab.simulation.current_speed.setValue(0.5)
    tab.simulation.current_towards.setValue(90.0)
    qtbot.mouseClick(tab.simulation.buttons["current"], qtbot_left())
    qtbot.waitUntil(lambda: sitl.h.sim.plant.current_ned[1] > 0.49, timeout=3000)
    assert abs(sitl.h.sim.plant.current_ned[0]) < 1e-9
    qtbot.waitUntil(lambda: tab.simulation.answer_lines()[0]
                    == "✓ injected current: 0.5 m/s to 90 deg", timeout=3000)

    tab.simulation.motor.setCurrentIndex(3)
    qtbot.mouseClick(tab.simulation.buttons["motor_dead"], qtbot_left())
    qtbot.waitUntil(lambda: "motor_dead" in sitl.h.sim.faults.active, timeout=3000)
    assert sitl.h.sim.faults.get("motor_dead").index == 3

    # every other fault of the table, from the list: a weak aft lateral at 30 %
    panel = tab.simulation
    panel.other_fault.setCurrentIndex(panel.other_fault.findData("thruster_weak"))
    assert panel.other_value.value() == 0.5  # the table's default, in its unit
    panel.other_index.setCurrentIndex(2)
    panel.other_value.setValue(0.3)
    qtbot.mouseClick(panel.buttons["other"], qtbot_left())
    qtbot.waitUntil(lambda: "thruster_weak" in sitl.h.sim.faults.active, timeout=3000)
    weak = sitl.h.sim.faults.get("thruster_weak")
    assert (weak.index, weak.value) == (2, pytest.approx(0.3))
    # a name longer than ROV_SIM_FAULT's 16 characters still arrives whole
    panel.other_fault.setCurrentIndex(panel.other_fault.findData("thruster_reversed"))
    assert not panel.other_value.isVisibleTo(panel)  # it takes no value
    qtbot.mouseClick(panel.buttons["other"], qtbot_left())
    qtbot.waitUntil(lambda: "thruster_reversed" in sitl.h.sim.faults.active, timeout=3000)

    qtbot.mouseClick(tab.simulation.buttons["clear"], qtbot_left())
    qtbot.waitUntil(lambda: not sitl.h.sim.faults.active, timeout=3000)
    qtbot.waitUntil(lambda: tab.simulation.answer_lines()[0] == "✓ cleared all faults",
                    timeout=3000)
    assert sitl.h.sim.plant.current_ned == (0.0, 0.0, 0.0)


def test_the_page_takes_no_focus_from_the_station(qtbot, make_vehicle, harness):
    """The station keeps the keyboard focus when a vehicle's Simulation page is built: an input
    of the page made visible before it had a parent was a window of its own for a moment, and
    took the focus away for good (the pilot could type nowhere)."""
    from PySide6 import QtCore, QtWidgets

    from gcs.app import GcsOptions, MainWindow

    listener = UdpTransport("127.0.0.1", 0, listen=True)
    server = TruthServer(harness)
    w = MainWindow(GcsOptions(gamepad=False, sim_truth=[server.address]), transports=[listener])
    qtbot.addWidget(w)
    try:
        w.show()
        w.activateWindow()
        qtbot.waitUntil(lambda: QtWidgets.QApplication.activeWindow() is w, timeout=3000)
        make_vehicle(listener.local_address[1])  # its tab, and its Simulation page, are built
        qtbot.waitUntil(lambda: w.tab(1) is not None, timeout=3000)
        assert w.tab(1).simulation is not None
        # what the page's building left to do: shows, hides, a stray window's deletion
        QtCore.QCoreApplication.sendPostedEvents(None, QtCore.QEvent.Type.DeferredDelete)
        QtWidgets.QApplication.processEvents()
        assert QtWidgets.QApplication.activeWindow() is w, "the station lost the focus"
    finally:
        w.shutdown()
        server.close()


def test_a_refusal_is_shown_as_a_warning(sim_window, qtbot):
    w, sitl = sim_window()
    tab = w.tab(1)
    qtbot.waitUntil(lambda: sim_page_shown(tab), timeout=3000)
    w.sim.vehicles[1].link.send_fault("motor_dead", index=9)  # the panel never sends this
    qtbot.waitUntil(lambda: tab.simulation.answer_lines()[:1]
                    == ["⚠ motor_dead: bad index 9, use 0..4"], timeout=3000)
    assert not sitl.h.sim.faults.active


def test_no_page_without_a_truth_channel(window, vehicle):
    assert window.tab(1).simulation is None
    assert "Simulation" not in [window.tab(1).bottom.tabText(i)
                                for i in range(window.tab(1).bottom.count())]


def test_the_page_stays_hidden_until_the_sitl_is_heard(sim_window, qtbot, harness):
    w, _ = sim_window(start_sitl=False)
    tab = w.tab(1)
    link = w.sim.links[0]
    qtbot.waitUntil(lambda: link.endpoint.sent >= 2, timeout=4000)  # hellos, unanswered
    refreshed = tab.refreshes
    qtbot.waitUntil(lambda: tab.refreshes > refreshed, timeout=3000)  # and looked at since
    assert tab.simulation is not None and not sim_page_shown(tab)


def qtbot_left():
    from PySide6 import QtCore

    return QtCore.Qt.MouseButton.LeftButton


def test_a_bad_truth_address_is_a_notice_not_a_crash(qtbot):
    from gcs.app import GcsOptions, MainWindow

    w = MainWindow(GcsOptions(gamepad=False, sim_truth=["carrier-pigeon"]), transports=[])
    qtbot.addWidget(w)
    try:
        assert any(n.startswith("simulation truth channel: unknown link address")
                   for n in w.notices())
        assert w.sim.links == []
    finally:
        w.shutdown()


def test_the_simulation_page_does_not_make_the_window_taller_than_1280x800(sim_window, qtbot):
    """The page holds many controls; it scrolls rather than push the status bar (with the
    pilot's input source) below the bottom of a 1280x800 screen."""
    w, _sitl = sim_window()
    tab = w.tab(1)
    qtbot.waitUntil(lambda: sim_page_shown(tab), timeout=3000)
    tab.bottom.setCurrentWidget(tab.simulation)
    assert w.minimumSizeHint().height() <= 800
    w.resize(1280, 800)
    qtbot.waitUntil(lambda: w.height() == 800)
    bar = w.statusBar()
    assert bar.isVisible() and bar.mapTo(w, bar.rect().bottomLeft()).y() < 800


def test_the_sitls_own_lag_report_is_shown_as_its_warning(sim_window, qtbot):
    """Unasked, the SITL says on its truth channel that it fell behind real time (its real-time
    runner, stalled on a clock of the test's own): the page shows the line, newest first, as a
    warning under "SITL said"."""
    from sitl.runner import RealtimeRunner

    w, sitl = sim_window()
    tab = w.tab(1)
    qtbot.waitUntil(lambda: sim_page_shown(tab), timeout=3000)
    wall = {"t": 0.0}
    stall_after = sitl.h.sim.steps + 1  # the runner's first step: then 0.5 s unscheduled

    def sleep(seconds: float) -> None:
        wall["t"] += seconds + (0.5 if sitl.h.sim.steps == stall_after else 0.0)

    runner = RealtimeRunner(sitl.h.sim, sitl.truth, clock=lambda: wall["t"], sleep=sleep)
    sitl.timer.stop()  # the runner steps this SITL now
    runner.run(0.05)
    assert runner.lag_reports == 1
    qtbot.waitUntil(lambda: tab.simulation.answer_lines()[:1]
                    == ["⚠ SITL 0.5 s late (1x): machine too busy"], timeout=3000)
