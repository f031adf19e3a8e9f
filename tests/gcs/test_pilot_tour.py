"""A pilot's tour: one first dive, told as a story, with keys and clicks only.

The vehicle is the real one — SITL + the onboard autopilot in lockstep, its GCS link on UDP
(:class:`LockstepVehicle`), with its SITL's truth channel given to the station as ``rov gcs
--sim-truth`` does — and the pilot touches the station only as a person can: a mouse click
lands where the pointer is (:meth:`Pilot.click` checks that the widget is really there, on
screen, not covered), keys go to whatever has the keyboard focus (:meth:`Pilot.type`), menus
are worked by keys.  No ``setValue``, no ``form.send()``, no ``button.click()``.

The story fails on any of these problems:

- a typed reference overwritten by telemetry (a few telemetry refreshes pass between typing and
  sending; what the vehicle receives must be exactly what was typed);
- a CRITICAL alarm at arming without a pad, a false "GCS lost" at start (the band must be
  empty after arming, and no alarm but the leak may ever appear);
- controls moving when an alarm appears (ARM, the modes, Send and EMERGENCY keep their places);
- stale instruments (the depth shown follows the vehicle's);
- a key that does not reach its field, a click that lands on something else.

Every wait is on a condition with a generous deadline; nothing sleeps.
"""

from __future__ import annotations

import math
import time

import pytest
from PySide6 import QtCore, QtWidgets

from rovcore.kinematics import euler_from_quat
from rovlink.links import UdpTransport
from rovlink.protocol import mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

Key = QtCore.Qt.Key
LEFT = QtCore.Qt.MouseButton.LeftButton
START_DEPTH_M = 1.0  #: where the vehicle is put in the water, m (NED down)
DIVE_TO_M = "1.6"  #: the depth the pilot types, as typed
HEADING_DEG = "30"  #: the heading the pilot types, deg


class Pilot:
    """The person at the station: sees the window, clicks and types, nothing else.

    Parameters
    ----------
    window : gcs.app.MainWindow
    vehicle : LockstepVehicle
    qtbot, wait_for : the pytest-qt bot and the conftest's ``wait_for``
    """

    def __init__(self, window, vehicle, qtbot, wait_for) -> None:
        self.window, self.v, self.qtbot, self.wait_for = window, vehicle, qtbot, wait_for
        self.ap = vehicle.ls.ap  #: the autopilot, to check what the vehicle did

    @property
    def tab(self):
        return self.window.tab(1)

    @property
    def controls(self):
        return self.tab.controls

    # ---- hands ---------------------------------------------------------------------------

    def click(self, widget: QtWidgets.QWidget, pos: QtCore.QPoint | None = None) -> None:
        """Click ``widget`` (at ``pos`` in it, else its centre) where it is on screen: the
        click goes to whatever the window has at that spot, which must be the widget."""
        QtWidgets.QApplication.processEvents()  # the layout as the pilot sees it
        assert widget.isVisible(), f"{widget!r} is not on screen"
        assert widget.isEnabled(), f"{widget!r} is disabled"
        local = pos if pos is not None else widget.rect().center()
        spot = widget.mapTo(self.window, local)
        target = self.window.childAt(spot)
        assert target is widget or widget.isAncestorOf(target), (
            f"a click meant for {widget!r} would land on {target!r}")
        self.qtbot.mouseClick(target, LEFT, pos=target.mapFrom(self.window, spot))

    def open_page(self, pages: QtWidgets.QTabWidget, page: QtWidgets.QWidget) -> None:
        """Click the tab of ``page`` in ``pages``."""
        index = pages.indexOf(page)
        bar = pages.tabBar()
        self.click(bar, bar.tabRect(index).center())
        self.wait_for(lambda: pages.currentWidget() is page)

    def focused(self) -> QtWidgets.QWidget:
        return QtWidgets.QApplication.focusWidget()

    def type(self, box: QtWidgets.QAbstractSpinBox, text: str) -> None:
        """Click in the field, select what it holds (Ctrl+A) and type ``text`` — into
        whatever has the keyboard focus, which must be this field."""
        self.click(box.lineEdit())
        self.wait_for(lambda: self.focused() is box, 3000)  # (the spin box holds its edit's focus)
        self.qtbot.keyClick(self.focused(), Key.Key_A, QtCore.Qt.KeyboardModifier.ControlModifier)
        self.qtbot.keyClicks(self.focused(), text)
        assert box.cleanText() == text, f"typed {text!r}, the field shows {box.cleanText()!r}"

    def press(self, key: int, modifier=QtCore.Qt.KeyboardModifier.NoModifier) -> None:
        """Press and let go of ``key`` where the keyboard focus is."""
        self.qtbot.keyClick(self.focused() or self.window, key, modifier)

    # ---- eyes ----------------------------------------------------------------------------

    def alarms(self) -> list:
        """The alarms in the band, most prominent first."""
        return self.window.banner.showing()

    def shown_depth_m(self) -> float:
        text = self.tab.numbers.text("depth m").strip()
        return float(text) if text not in ("", "—") else math.nan

    def true_depth_m(self) -> float:
        return self.v.ls.sim.truth().pos_ned[2]

    def true_heading_deg(self) -> float:
        return math.degrees(euler_from_quat(self.v.ls.sim.truth().q)[2])

    def instruments_follow(self) -> None:
        """The depth shown (numbers and gauge) catches up with the vehicle's estimate — awaited,
        since both move while the vehicle does; stale instruments never catch up — and the tab
        is not greyed as silent."""
        self.wait_for(lambda: abs(self.shown_depth_m() - self.ap.est.depth_m) < 0.05
                      and abs(self.tab.gauge.depth - self.ap.est.depth_m) < 0.05, 3000)
        assert not self.tab.stale

    def places(self) -> list:
        """Where ARM, DISARM, the modes, both Sends and EMERGENCY are in the window, and how
        big they are."""
        c = self.controls
        watched = [c.arm_button, c.disarm_button, c.emergency_button, c.lq_form.send_button,
                   c.dec_form.send_button, *c.mode_buttons.values()]
        QtCore.QCoreApplication.processEvents()
        return [(w.mapTo(self.window, QtCore.QPoint(0, 0)), w.size()) for w in watched]

    def watch_telemetry_refill(self, n: int = 3) -> float:
        """Look on while ``n`` new reference reports arrive from the vehicle and the tab shows
        each one (its 10 Hz refresh: where telemetry would refill a field); return the wall
        seconds that took — more than 0.3 s, awaited, not slept."""
        s, tab, t0 = self.tab.state, self.tab, time.monotonic()
        for _ in range(n):
            last, refreshes = (s.dec_ref, s.lq_ref), tab.refreshes
            self.wait_for(lambda last=last: (s.dec_ref, s.lq_ref) != last, 3000)
            self.wait_for(lambda r=tab.refreshes: tab.refreshes > r, 3000)
            assert tab.refreshes > refreshes
        return time.monotonic() - t0


# ---- the story's steps -------------------------------------------------------------------------


def the_station_comes_up(p: Pilot) -> None:
    """The pilot starts the station beside a vehicle in the water: its tab appears, the
    instruments follow the vehicle, the Simulation page shows, and nothing is in the alarm
    band (no "GCS lost", no CRITICAL at start)."""
    p.wait_for(lambda: p.tab is not None and p.tab.state.mode is not None, 5000)
    p.wait_for(lambda: p.ap.frame is not None and p.ap.frame.healthy, 5000)
    p.instruments_follow()
    p.wait_for(lambda: p.tab.bottom.isTabVisible(p.tab.bottom.indexOf(p.tab.simulation)), 5000)
    assert p.alarms() == [], [a.text for a in p.alarms()]


def arm(p: Pilot) -> None:
    """The pilot clicks ARM (no gamepad connected): the vehicle arms, the button shows it, and
    the band stays empty — arming without a pad is no CRITICAL alarm."""
    p.click(p.controls.arm_button)
    p.wait_for(lambda: p.ap.armed and p.tab.state.armed, 5000)
    p.wait_for(lambda: "c00000" in p.controls.arm_button.styleSheet())
    received = p.tab.state.link.received
    p.wait_for(lambda: p.tab.state.link.received > received + 100)  # a while armed
    assert p.alarms() == [], [a.text for a in p.alarms()]
    # (The vehicle itself says "FAILSAFE pilot input lost": armed in MANUAL with nothing
    # driving.  That is its FS_PILOT_INPUT's business, a state the status bar shows, no alarm.)
    assert "ALARM" not in p.tab.log.plain_text()
    assert p.window.pilot_input.pilot_label.text().startswith("no pilot input")


def hold_depth_with_the_lq(p: Pilot) -> None:
    """The pilot clicks "LQ" (ALT_HOLD by the LQ controller), then ALT_HOLD: the vehicle
    holds its depth with the LQ, and the controls say so."""
    c = p.controls
    p.click(c.controller_buttons[1])
    p.wait_for(lambda: p.ap.params["CTL_TYPE"] == 1, 3000)
    p.click(c.mode_buttons[mavlink.ROV_MODE_ALT_HOLD])
    p.wait_for(lambda: p.ap.refi.mode == mavlink.ROV_MODE_ALT_HOLD, 3000)
    p.wait_for(lambda: p.tab.state.mode_name == "ALT_HOLD LQ", 3000)
    p.wait_for(lambda: "LQ" in c.flying_label.text(), 3000)


def dive_to(p: Pilot, typed: str) -> None:
    """The pilot opens "Ref LQ", types a depth, watches telemetry come in for a moment (it must
    not overwrite the typing), and presses Enter: the vehicle receives exactly the typed
    depth, the depth shown follows the vehicle, and the vehicle goes down towards it."""
    c = p.controls
    form = c.lq_form
    p.open_page(c.pages, form)
    p.wait_for(lambda: abs(form.depth.value() - p.ap.refi.refs.depth) < 0.01, 3000)
    p.type(form.depth, typed)
    waited_s = p.watch_telemetry_refill()
    assert waited_s > 0.3
    assert form.depth.cleanText() == typed, "telemetry overwrote the typed depth"
    sent = len(p.v.of_type("ROV_LQ_REF"))
    start_m = p.true_depth_m()
    p.press(Key.Key_Return)
    p.wait_for(lambda: len(p.v.of_type("ROV_LQ_REF")) > sent, 3000)
    got = p.v.of_type("ROV_LQ_REF")[sent:]
    assert [m.d for m in got] == [pytest.approx(float(typed), abs=1e-6)], "one, as typed"
    p.wait_for(lambda: p.ap.refi.refs.depth == pytest.approx(float(typed)), 3000)
    p.wait_for(lambda: p.tab.state.refs_in_use().get("depth") == pytest.approx(float(typed)))
    goal = float(typed)
    p.wait_for(lambda: abs(p.true_depth_m() - goal) < abs(start_m - goal) - 0.2, 15000)
    p.instruments_follow()


def switch_to_pid(p: Pilot) -> None:
    """The pilot clicks "PID": the decentralized controller takes over ALT_HOLD in flight."""
    p.click(p.controls.controller_buttons[0])
    p.wait_for(lambda: p.ap.params["CTL_TYPE"] == 0, 3000)
    p.wait_for(lambda: p.tab.state.mode_name == "ALT_HOLD PID", 3000)
    p.wait_for(lambda: "PID" in p.controls.flying_label.text(), 3000)


def turn_to(p: Pilot, typed: str) -> None:
    """The pilot opens "Ref DEC", types a heading, tabs to the next field, lets telemetry come
    in, and clicks Send: the vehicle receives exactly that heading (and keeps its depth) and
    turns towards it."""
    c = p.controls
    form = c.dec_form
    p.open_page(c.pages, form)
    p.type(form.yaw, typed)
    # On to the next field: now only the form's "edited" mark keeps the heading (a field with
    # the cursor in it is never refilled either; dive_to keeps the cursor in its field).
    p.press(Key.Key_Tab)
    p.wait_for(lambda: p.focused() is not form.yaw)
    assert p.watch_telemetry_refill() > 0.3
    # (left, the field writes it out in full: "30.0")
    assert float(form.yaw.cleanText()) == float(typed), "telemetry overwrote the typed heading"
    sent = len(p.v.of_type("ROV_DEC_REF"))
    p.click(form.send_button)
    p.wait_for(lambda: len(p.v.of_type("ROV_DEC_REF")) > sent, 3000)
    got = p.v.of_type("ROV_DEC_REF")[sent:]
    assert len(got) == 1 and got[0].yaw == pytest.approx(math.radians(float(typed)), abs=1e-6)
    assert not got[0].flags & mavlink.ROV_DEC_REF_YAW_IS_RATE
    assert got[0].depth == pytest.approx(p.ap.refi.refs.depth, abs=0.01), "depth kept"
    goal = float(typed)
    p.wait_for(lambda: abs(p.true_heading_deg() - goal) < 10.0, 15000)


def drive_forward_by_keyboard(p: Pilot) -> None:
    """The pilot clicks MANUAL, chooses "pad, else keyboard" in the status bar's "drive with"
    box (a click opens it, Down and Enter choose), and holds W: the vehicle moves forward."""
    w = p.window
    p.click(p.controls.mode_buttons[mavlink.ROV_MODE_MANUAL])
    p.wait_for(lambda: p.ap.refi.mode == mavlink.ROV_MODE_MANUAL, 3000)
    box = w.pilot_input.source_box
    p.click(box)
    p.wait_for(lambda: box.view().isVisible(), 3000)
    p.qtbot.keyClick(box.view(), Key.Key_Down)
    p.qtbot.keyClick(box.view(), Key.Key_Return)
    p.wait_for(lambda: w.pilot_input.source() == "keyboard", 3000)
    p.wait_for(lambda: not box.view().isVisible())
    w.activateWindow()
    p.wait_for(lambda: QtWidgets.QApplication.activeWindow() is w)
    # The focus is on the last button clicked: no text field keeps the keys from driving.
    assert not isinstance(p.focused(), (QtWidgets.QLineEdit, QtWidgets.QAbstractSpinBox))
    p.wait_for(lambda: p.tab.state.failsafes & mavlink.ROV_FS_PILOT_LOST == 0, 5000)
    heading = euler_from_quat(p.v.ls.sim.truth().q)[2]
    start = p.v.ls.sim.truth().pos_ned

    def forward_m() -> float:
        now = p.v.ls.sim.truth().pos_ned
        return (now[0] - start[0]) * math.cos(heading) + (now[1] - start[1]) * math.sin(heading)

    def seen() -> str:  # what the pilot could have looked at, had the vehicle not moved
        sent = p.v.of_type("MANUAL_CONTROL")
        return (f"surge {p.v.ls.sim.truth().nu[0]:.3f} m/s, {forward_m():.3f} m ahead; "
                f"mode {p.ap.refi.mode}, failsafes {p.ap.failsafes.active:#x}, armed "
                f"{p.ap.armed}; keys held {sorted(w.pilot_input.keyboard.pilot.held)}, listening "
                f"{w.pilot_input.keyboard.listening}, source {w.pilot_input.source()}, "
                f"focus {p.focused()!r}, "
                f"active window {QtWidgets.QApplication.activeWindow()!r}; last "
                f"MANUAL_CONTROL x {sent[-1].x if sent else None} of {len(sent)}")

    def moving() -> bool:
        return p.v.ls.sim.truth().nu[0] > 0.05 and forward_m() > 0.05

    # The pilot holds W until the vehicle goes forward.  Should the station let go of it
    # (another window took the keys: the offscreen platform may hand the closed "drive with"
    # popup a late activation, and a held key is let go when the window loses the keys, by
    # design), the pilot presses it again, as a person would.
    presses = 0
    while not moving():
        assert presses < 5, f"W pressed {presses} times, the vehicle did not go forward: {seen()}"
        p.qtbot.keyPress(p.focused() or w, Key.Key_W)
        presses += 1
        # (a generous bound: the vehicle is stepped in real time, and a loaded machine slows it)
        p.wait_for(lambda: moving() or not w.pilot_input.keyboard.pilot.held, 20000)
    p.qtbot.keyRelease(p.focused() or w, Key.Key_W)
    p.wait_for(lambda: p.v.of_type("MANUAL_CONTROL")[-1].x == 0, 3000)


def switch_the_lamp_on(p: Pilot) -> None:
    """The pilot opens "Lamps/relays" and clicks "lamp 1": the board's lamp comes on, and the
    page shows what the board reports."""
    relays = p.controls.relays
    p.open_page(p.controls.pages, relays)
    lamps_before = p.v.ls.sim.board.out.lamps
    p.click(relays.boxes[3])
    p.wait_for(lambda: p.v.ls.sim.board.out.lamps & 0b01 and not lamps_before & 0b01, 3000)
    p.wait_for(lambda: "lamp 1" in relays.reported.text(), 3000)


def inject_a_leak(p: Pilot) -> list:
    """The pilot opens the Simulation page and clicks "Leak": the SITL says it injected it,
    the LEAK alarm is the first in the band, and no control has moved.  Returns the places of
    the controls from before the alarm."""
    sim = p.tab.simulation
    before = p.places()
    p.open_page(p.tab.bottom, sim)
    assert p.places() == before, "opening the Simulation page moved the controls"
    p.click(sim.buttons["leak"])
    p.wait_for(lambda: "leak" in p.v.ls.sim.faults.active, 3000)
    p.wait_for(lambda: sim.answer_lines()[:1] == ["✓ injected leak"], 3000)
    p.wait_for(lambda: p.alarms() and p.alarms()[0].key == "leak", 3000)
    assert "LEAK" in p.window.banner.label.text()
    assert "d00000" in p.window.banner.label.text(), "a leak is white on red"
    assert p.places() == before, "the alarm moved the controls"
    return before


def acknowledge_by_keys(p: Pilot) -> None:
    """The pilot presses Ctrl+K: every alarm is acknowledged; the leak, still wet, stays in the
    band marked "(acknowledged)" and nothing waits for a key any more."""
    p.press(Key.Key_K, QtCore.Qt.KeyboardModifier.ControlModifier)
    p.wait_for(lambda: all(a.acknowledged for a in p.alarms()), 3000)
    assert [a.key for a in p.alarms()] == ["leak"]
    assert "LEAK" in p.window.banner.label.text()
    assert "(acknowledged)" in p.window.banner.label.text()
    assert not p.window.banner.ack_all_button.isEnabled()


def the_vehicle_surfaces(p: Pilot, places: list) -> None:
    """The leak failsafe takes the vehicle to SURFACE: the controls say SURFACE and why, the
    tab title says it, the vehicle rises, and still nothing has moved."""
    p.wait_for(lambda: p.ap.refi.mode == mavlink.ROV_MODE_SURFACE, 5000)
    p.wait_for(lambda: p.tab.state.mode == mavlink.ROV_MODE_SURFACE, 3000)
    assert p.tab.state.mode_reason == p.ap.mode_reason == "FAILSAFE LEAK"
    p.wait_for(lambda: "SURFACE (FAILSAFE LEAK)" in p.controls.surface_label.text(), 3000)
    p.wait_for(lambda: "SURFACE" in p.window.tab_widget.tabText(0), 3000)
    start_m = p.true_depth_m()
    p.wait_for(lambda: p.true_depth_m() < start_m - 0.3, 15000)
    p.instruments_follow()
    assert p.places() == places


def disarm(p: Pilot) -> None:
    """The pilot clicks DISARM: the vehicle disarms and the button shows it."""
    p.click(p.controls.disarm_button)
    p.wait_for(lambda: not p.ap.armed and p.tab.state.armed is False, 3000)
    p.wait_for(lambda: "2e7d32" in p.controls.disarm_button.styleSheet(), 3000)


# ---- the story -----------------------------------------------------------------------------------


@pytest.fixture
def pilot(qtbot, lockstep_vehicle, wait_for):
    """A :class:`Pilot` at a station (1280×800, no gamepad) beside the real vehicle at
    :data:`START_DEPTH_M`, with the vehicle's truth channel given to the station as ``rov gcs
    --sim-truth`` does."""
    from gcs.app import GcsOptions, MainWindow

    listener = UdpTransport("127.0.0.1", 0, listen=True)
    v = lockstep_vehicle(listener.local_address[1], truth=True,
                         start_pos_ned=(0.0, 0.0, START_DEPTH_M))
    # (this pilot starts with "pad only" and chooses the keyboard on the way: drive_forward_...)
    w = MainWindow(GcsOptions(gamepad=False, sim_truth=[v.truth_address], drive_with="none"),
                   transports=[listener])
    qtbot.addWidget(w)
    w.show()
    w.activateWindow()
    yield Pilot(w, v, qtbot, wait_for)
    w.shutdown()


def test_a_pilots_first_dive(pilot):
    """Arm, hold depth with the LQ, dive by typing a depth, fly on with the PID and turn by
    typing a heading, drive forward by keyboard in MANUAL, switch a lamp on, meet a leak
    (injected from the Simulation page), acknowledge it by keys, see the vehicle surface by its
    failsafe, disarm."""
    the_station_comes_up(pilot)
    arm(pilot)
    hold_depth_with_the_lq(pilot)
    dive_to(pilot, DIVE_TO_M)
    switch_to_pid(pilot)
    turn_to(pilot, HEADING_DEG)
    drive_forward_by_keyboard(pilot)
    switch_the_lamp_on(pilot)
    places = inject_a_leak(pilot)
    acknowledge_by_keys(pilot)
    the_vehicle_surfaces(pilot, places)
    disarm(pilot)
    # Nothing but the leak was ever raised: no GCS lost, no CRITICAL, no pilot input lost.
    raised = [line for line in pilot.tab.log.plain_text().splitlines() if "ALARM" in line]
    assert len(raised) == 1 and "LEAK" in raised[0], raised
