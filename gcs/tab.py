"""One vehicle's tab: instruments, plots and controls around one :class:`VehicleState`.

Layout::

    +-----------------+----------+ [Video] [Plots] -----------+------------------------+
    | attitude (HUD)  | depth    |  Video: the bow camera     | ARM  DISARM            |
    |                 | gauge    |  with its HUD; Pilot view  | MANUAL  DEC  LQ        |
    +-----------------+----------+  (F11) · Plots: depth,     | [   EMERGENCY  F12  ]  |
    |  SONAR (top view)          |  attitude, motors, rates   | refs / motors / lamps  |
    +----------------------------+---------------------------+------------------------+
    | [Numbers & log] numbers grid                 | status log                         |
    | [Parameters]    the parameter editor                                              |
    | [Setup]         motor test | compass calibration | onboard logs (add_section)       |
    | [Simulation]    fault buttons, while the vehicle's SITL truth arrives (rov gcs         |
    |                 --sim-truth; gcs/widgets/simulation.py)                             |
    +-----------------------------------------------------------------------------------+

The middle of the top row is the big view: *Video* (``gcs/widgets/video.py``) and *Plots*
share it as two pages, so video that appears or stops never moves the instruments or the
controls.  Plots are on front until the vehicle's first video frame arrives, then Video (once;
the pilot's choice after that stays); the plots are not redrawn while Video is on front.

A tab is either *live* (its controls send through :class:`gcs.link.GcsLink` to its system id)
or *playback* (fed from a tlog; controls disabled).  The window calls :meth:`VehicleTab.frame`
at 30+ fps for the tab on screen, :meth:`VehicleTab.refresh` at 10 Hz and :meth:`VehicleTab.tick`
on every network poll.
"""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from gcs.link import GcsLink
from gcs.log_download import EndpointLogCommands
from gcs.vehicle import LINK_LOST_S, VehicleState
from gcs.widgets.controls import ControlPanel
from gcs.widgets.hud import AttitudeIndicator, DepthGauge
from gcs.widgets.logs import LogPanel
from gcs.widgets.numbers import NumbersPanel
from gcs.widgets.params import ParamEditor
from gcs.widgets.plots import PlotPanel
from gcs.widgets.setup import SetupPanel
from gcs.widgets.simulation import SimTruthLinks, SimulationPanel
from gcs.widgets.sonar import SonarView
from gcs.widgets.statuslog import StatusLog
from gcs.widgets.video import VideoPane


class VehicleCommands:
    """The controls' and the parameter editor's commands, bound to one vehicle of a link."""

    def __init__(self, link: GcsLink, sysid: int) -> None:
        self.link, self.sysid = link, sysid
        self.logs = EndpointLogCommands(link.endpoint, sysid)  #: the onboard-log requests

    def arm(self, on: bool) -> None:
        """Arm or disarm."""
        self.link.arm(self.sysid, on)

    def set_mode(self, mode: int) -> None:
        """Ask for a mode (ROV_CUSTOM_MODE)."""
        self.link.set_mode(self.sysid, mode)

    def emergency(self) -> None:
        """Surface now."""
        self.link.emergency(self.sysid)

    def terminate(self) -> None:
        """Stop the motors and disarm."""
        self.link.terminate(self.sysid)

    def calibrate_level(self) -> None:
        """Level calibration (disarmed, still, upright)."""
        self.link.calibrate_level(self.sysid)

    def set_relay(self, instance: int, on: bool) -> None:
        """Relay 0–2 (motors) or 3–4 (lamps)."""
        self.link.set_relay(self.sysid, instance, on)

    def motor_manual(self, thrust: list[float]) -> None:
        """Per-motor thrust fractions."""
        self.link.motor_manual(self.sysid, thrust)

    def dec_ref(self, *args: float | None) -> None:
        """ROV_DEC_REF (see :meth:`GcsLink.dec_ref`)."""
        self.link.dec_ref(self.sysid, *args)

    def lq_ref(self, *args: float) -> None:
        """ROV_LQ_REF (see :meth:`GcsLink.lq_ref`)."""
        self.link.lq_ref(self.sysid, *args)

    def motor_test(self, motor: int, code: int, duration_s: float) -> None:
        """Motor 1..5 at ``code`` for ``duration_s`` s (disarmed)."""
        self.link.motor_test(self.sysid, motor, code, duration_s)

    def motor_test_stop(self, motor: int) -> None:
        """Stop a motor test."""
        self.link.motor_test_stop(self.sysid, motor)

    def start_mag_cal(self, autosave: bool) -> None:
        """Start a compass calibration."""
        self.link.start_mag_cal(self.sysid, autosave)

    def accept_mag_cal(self) -> None:
        """Keep the compass calibration's fit."""
        self.link.accept_mag_cal(self.sysid)

    def cancel_mag_cal(self) -> None:
        """Cancel the compass calibration."""
        self.link.cancel_mag_cal(self.sysid)

    def param_request_list(self) -> None:
        """Ask for every parameter."""
        self.link.param_request_list(self.sysid)

    def param_read(self, name: str) -> None:
        """Ask for one parameter."""
        self.link.param_read(self.sysid, name)

    def param_set(self, name: str, value: float) -> float:
        """Check and set a parameter (raises ParamError when refused here)."""
        return self.link.param_set(self.sysid, name, value)


class VehicleTab(QtWidgets.QWidget):
    """Everything about one vehicle (module docstring).

    Parameters
    ----------
    state : VehicleState
    commands : VehicleCommands or None
        None makes a playback tab.
    sim : SimTruthLinks, optional
        The SITL truth channels: a live tab gets a Simulation page, shown while its vehicle's
        truth arrives.
    """

    def __init__(self, state: VehicleState, commands: VehicleCommands | None,
                 parent: QtWidgets.QWidget | None = None, *,
                 sim: SimTruthLinks | None = None) -> None:
        super().__init__(parent)
        self.state, self.commands = state, commands
        self.live = commands is not None
        self.hud = AttitudeIndicator()
        self.gauge = DepthGauge()
        self.sonar = SonarView()
        self.plots = PlotPanel(state)
        self.video = VideoPane(state, live=self.live)
        #: the big view: the video or the plots (module docstring)
        self.view = QtWidgets.QTabWidget()
        self.view.addTab(self.video, "Video")
        self.view.addTab(self.plots, "Plots")
        self.view.setCurrentWidget(self.plots)
        self.video.first_frame.connect(self._video_arrived)
        self._video_seen = False
        self.controls = ControlPanel(state, commands)
        self.numbers = NumbersPanel()
        self.log = StatusLog(state)
        self.params = ParamEditor(state, commands)
        self.setup = SetupPanel(state, commands)
        #: the vehicle's onboard logs (live tabs only: a playback has no vehicle to ask)
        self.logs = (LogPanel(commands.logs, state.sysid, commands.link.now)
                     if commands is not None else None)
        if self.logs is not None:
            self.setup.add_section(self.logs)
        # "waiting for vehicle 1…" / "NO LINK …" floats over the top of the tab, outside the
        # layout: a line that comes and goes must never move the controls under the pointer.
        self.waiting = QtWidgets.QLabel(self)
        self.waiting.setStyleSheet("color: #a60; font-weight: bold; background: #fff3e0;"
                                   "border: 1px solid #a60; padding: 1px 6px")
        self.waiting.hide()

        instruments = QtWidgets.QWidget()
        self.stale = False  #: nothing heard for LINK_LOST_S: the instruments are greyed
        self._stale_effect = QtWidgets.QGraphicsOpacityEffect(instruments)
        self._stale_effect.setOpacity(0.35)
        self._stale_effect.setEnabled(False)
        instruments.setGraphicsEffect(self._stale_effect)
        grid = QtWidgets.QGridLayout(instruments)
        grid.setContentsMargins(0, 0, 0, 0)
        grid.setSpacing(2)
        grid.addWidget(self.hud, 0, 0)
        grid.addWidget(self.gauge, 0, 1)
        grid.addWidget(self.sonar, 1, 0, 1, 2)
        grid.setRowStretch(0, 5)
        grid.setRowStretch(1, 4)
        grid.setColumnStretch(0, 3)
        grid.setColumnStretch(1, 1)

        # The controls scroll when the window is short (a 768-pixel laptop screen), instead of
        # forcing the window taller than the screen.
        controls = QtWidgets.QScrollArea()
        controls.setWidget(self.controls)
        controls.setWidgetResizable(True)
        controls.setFrameShape(QtWidgets.QFrame.Shape.NoFrame)
        controls.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        controls.setMinimumWidth(self.controls.sizeHint().width() + 16)
        top = QtWidgets.QSplitter(QtCore.Qt.Orientation.Horizontal)
        top.addWidget(instruments)
        top.addWidget(self.view)
        top.addWidget(controls)
        top.setStretchFactor(0, 3)
        top.setStretchFactor(1, 6)
        top.setStretchFactor(2, 3)
        top.setSizes([370, 560, 330])
        top.setChildrenCollapsible(False)

        overview = QtWidgets.QWidget()
        row = QtWidgets.QHBoxLayout(overview)
        row.setContentsMargins(2, 2, 2, 2)
        row.addWidget(self.numbers, 3)
        row.addWidget(self.log, 2)
        self.bottom = QtWidgets.QTabWidget()
        self.bottom.addTab(overview, "Numbers && status log")
        self.bottom.addTab(self.params, "Parameters")
        self.bottom.addTab(self.setup, "Setup")
        #: fault injection, for a simulated vehicle only (hidden until its SITL is heard)
        self.simulation = (SimulationPanel(sim, state.sysid)
                           if sim is not None and sim.links and self.live else None)
        if self.simulation is not None:
            self.bottom.addTab(self.simulation, "Simulation")  # (it scrolls inside)
            self.bottom.setTabVisible(self.bottom.indexOf(self.simulation), False)

        split = QtWidgets.QSplitter(QtCore.Qt.Orientation.Vertical)
        split.addWidget(top)
        split.addWidget(self.bottom)
        split.setStretchFactor(0, 3)
        split.setStretchFactor(1, 1)
        split.setSizes([500, 200])
        split.setChildrenCollapsible(False)
        self.split = split
        self.bottom.currentChanged.connect(self._bottom_changed)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.addWidget(split, 1)
        self._frame_key: tuple = ()
        self.refreshes = 0  #: times :meth:`refresh` ran (a test awaits telemetry shown by it)
        self.refresh(0.0)

    def _video_arrived(self) -> None:
        if not self._video_seen:  # once: after that the page is the pilot's choice
            self._video_seen = True
            self.view.setCurrentWidget(self.video)

    def _bottom_changed(self, index: int) -> None:
        # The parameter table wants room, the setup pages some; the numbers do not.
        room = {id(self.params): 0.55, id(self.setup): 0.45}
        total = sum(self.split.sizes())
        bottom = int(total * room.get(id(self.bottom.widget(index)), 0.28))
        self.split.setSizes([total - bottom, bottom])

    @property
    def sysid(self) -> int:
        """The vehicle's system id."""
        return self.state.sysid

    def title(self) -> str:
        """Tab title: vehicle, mode, arming."""
        s = self.state
        name = f"vehicle {s.sysid}" if self.live else f"▶ vehicle {s.sysid} (tlog)"
        if s.t_last_s is None:
            return f"{name} · waiting"
        armed = " · ARMED" if s.armed else ""
        return f"{name} · {s.mode_name}{armed}"

    def frame(self, now_s: float) -> None:
        """Redraw the instruments and plots (frame timer, 30+ fps, the tab on screen only)."""
        s = self.state
        self.video.frame(now_s)  # first: frames come whether or not telemetry does
        key = (now_s, s.link.received)
        if key == self._frame_key:
            return  # nothing new and time stood still (paused playback)
        self._frame_key = key
        refs = s.refs_in_use()
        caption = ("ARMED  " if s.armed else "") + (s.mode_name if s.mode is not None else "")
        self.hud.set_state(s.roll, s.pitch, s.yaw, refs.get("pitch"), refs.get("yaw"), caption)
        self.gauge.set_state(s.depth, s.depth_rate, refs.get("depth"))
        self.sonar.set_state(s.sonar, now_s, s.sonar_scan, s.sonar_pings)
        if self.view.currentWidget() is self.plots:  # hidden plots cost, and show nothing
            self.plots.refresh(now_s)

    def refresh(self, now_s: float) -> None:
        """Numbers, controls, log and parameters (10 Hz)."""
        self.refreshes += 1
        s = self.state
        self.numbers.refresh(s, now_s)
        self.controls.refresh()
        self.log.refresh()
        self.params.refresh()
        self.setup.refresh(now_s)
        if self.simulation is not None:
            self.simulation.refresh(now_s)
            present = self.simulation.links.present(self.sysid)
            index = self.bottom.indexOf(self.simulation)
            if self.bottom.isTabVisible(index) != present:
                self.bottom.setTabVisible(index, present)
        silent_s = s.silent_s(now_s)
        stale = s.t_last_s is not None and self.live and silent_s > LINK_LOST_S
        if s.t_last_s is None:
            text = f"waiting for vehicle {s.sysid}…"
        elif stale:
            text = f"NO LINK: nothing heard from vehicle {s.sysid} for {silent_s:.0f} s"
        else:
            text = ""
        if self.waiting.text() != text:
            self.waiting.setText(text)
            self.waiting.adjustSize()
            self.waiting.move(max(0, (self.width() - self.waiting.width()) // 2), 2)
            self.waiting.setVisible(bool(text))
            self.waiting.raise_()
        if stale != self.stale:  # what is shown is old: greyed, so no one flies by it
            self.stale = stale
            self._stale_effect.setEnabled(stale)
            self.numbers.setEnabled(not stale)

    def tick(self, now_s: float) -> None:
        """The fast part (every network poll): the motor sliders, the log download."""
        if self.live:
            self.controls.tick(now_s)
        if self.logs is not None:
            while self.state.log_messages:
                self.logs.apply(self.state.log_messages.popleft())
            self.logs.tick()
