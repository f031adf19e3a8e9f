"""The ground station's main window: tabs per vehicle, the alarm banner, gamepad and playback.

Everything runs in the GUI thread on three timers; only the links' sockets are read by threads
of their own into queues, which the fast timer drains (:mod:`gcs.link`):

====================  ========  ==============================================================
timer                 period    work
====================  ========  ==============================================================
fast                  10 ms     drain the links' queues, route messages, send the 1 Hz
                                HEARTBEAT and retries, poll the gamepad and send MANUAL_CONTROL,
                                advance a playback, motor sliders, evaluate alarms
frame                 30 ms     redraw the instruments and plots of the tab on screen (33 fps),
                                its video when a new frame came (or only the video, in the
                                pilot view: gcs/widgets/video.py)
slow                  100 ms    numbers, controls, logs, parameters, tab titles, status line,
                                video sources (ask the cameras, open receivers: gcs/camera.py)
====================  ========  ==============================================================

At 50 Hz telemetry the network work is a few hundred messages a second, well under a
millisecond per poll, so polling in the GUI thread never freezes the window and keeps the
gamepad-to-vehicle latency at one poll period.  Alarms are evaluated after every message that
can change one and on every fast tick (:class:`gcs.alarms.AlarmFeed`, the same rules a
playback uses), so the banner is up within one poll of the message that raises it (well
inside the 0.5 s required).  Every tick first asks the link whether the station stood still
(:meth:`gcs.link.GcsLink.check_stall`).

The top bar shows each vehicle's link as it is now (:mod:`gcs.link_state`); the status bar the
pilot's input, which drives the live vehicle on screen (:mod:`gcs.pilot_input`); the bar under
the toolbar a tlog's playback (:mod:`gcs.playback_bar`), whose vehicles get tabs of their own.

Problems a user can cause or meet — an address that cannot be opened, nothing heard from a
vehicle, a bad gamepad map, an unreadable or damaged tlog — are shown in the notice bar under
the toolbar, never as a traceback.
"""

from __future__ import annotations

import html
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from PySide6 import QtCore, QtGui, QtWidgets

from gcs.alarms import Alarm, AlarmBoard, AlarmFeed
from gcs.link import DEFAULT_CONNECT, GCS_SYSID, GcsLink, open_links
from gcs.link_state import LinkStateLabel
from gcs.pilot_input import DEFAULT_FALLBACK, PilotInput
from gcs.playback import TlogPlayer, vehicle_name
from gcs.playback_bar import PlaybackBar
from gcs.recording import VideoRecorders, attach_playback_video
from gcs.statusfile import StatusLogFile
from gcs.tab import VehicleCommands, VehicleTab
from gcs.vehicle import VehicleState
from gcs.widgets.alarms import AlarmBanner
from gcs.widgets.controls import emergency_shortcut
from gcs.widgets.simulation import SimTruthLinks
from gcs.widgets.video import PilotView, VideoSources
from rovlink.links import Transport
from rovlink.protocol import mavlink
from rovlink.signing import enable_signing

FAST_MS, FRAME_MS, SLOW_MS = 10, 30, 100
NOTHING_HEARD_S = 5.0  #: say so when no vehicle was heard this long after start, s
DEFAULT_SIZE = (1280, 800)


@dataclass
class GcsOptions:
    """What ``rov gcs`` was asked to do (see :mod:`gcs.commands` for the command line)."""

    connect: list[str] = field(default_factory=lambda: [DEFAULT_CONNECT])
    vehicles: list[int] = field(default_factory=list)  #: tabs to open before they are heard
    sysid: int = GCS_SYSID
    #: write a tlog of the live link here, and each vehicle's video beside it
    #: (FILE.vehicleN.mp4: gcs/recording.py)
    tlog: str | None = None
    log: str | None = None  #: write the status lines the pilot sees here (gcs.statusfile)
    playback: str | None = None  #: open this tlog at start
    gamepad: bool = True
    gamepad_map: str | None = None
    size: tuple[int, int] = DEFAULT_SIZE  #: window size, px
    sim_truth: list[str] = field(default_factory=list)  #: SITL truth channels (Simulation page)
    #: video sources given by hand, system id → "udp:PORT" or "/dev/videoN" (gcs.camera)
    video: dict[int, str] = field(default_factory=dict)
    video_discovery: bool = True  #: ask the vehicles' cameras (component 100) for their stream
    #: what drives without a pad: "none", "keyboard" or "sticks" (gcs.pilot_input.FALLBACK_SOURCES)
    drive_with: str = DEFAULT_FALLBACK
    #: ``factory(source)`` → a video receiver; None: video.stream.VideoReceiver (tests: fakes)
    video_receiver: Callable[[str], object] | None = None
    #: MAVLink 2 signing key (32 bytes, :func:`rovlink.signing.load_signing_key`): sign what the
    #: station sends and hear only vehicles that sign with it; None: unsigned
    signing_key: bytes | None = None


class MainWindow(QtWidgets.QMainWindow):
    """The ground station (module docstring).

    Parameters
    ----------
    options : GcsOptions
    transports : list of Transport, optional
        Links to use instead of opening ``options.connect`` (tests pass in-memory ones).
    """

    def __init__(self, options: GcsOptions | None = None,
                 transports: list[Transport] | None = None) -> None:
        super().__init__()
        self.options = o = options or GcsOptions()
        self._notices: dict[str, tuple[str, str]] = {}
        self._build()
        self.status_file, log_problem = None, None
        if o.log:
            try:
                self.status_file = StatusLogFile(o.log)
            except OSError as e:
                log_problem = f"cannot write the status log {o.log}: {e.strerror or e}"
        problems: list[str] = []
        if transports is None:
            transports, problems = open_links(o.connect)
        self.link = GcsLink(transports, o.sysid, tlog=o.tlog)
        if o.signing_key is not None:
            enable_signing(self.link.endpoint, o.signing_key)
        self._log_link()
        #: the video recorders beside the tlog (None without --tlog)
        self.recorders = VideoRecorders(o.tlog, self.link.clock) if o.tlog else None
        self.videos = VideoSources(self.link.endpoint, o.video, o.video_discovery,
                                   o.video_receiver,
                                   self.recorders.attach if self.recorders else None)
        self.pilot = PilotView(self)  #: the video over the whole window (F11)
        if log_problem:
            self.notice("status-file", log_problem, "error")
        for p in problems:
            self.notice(f"link:{p}", p + " — use \"Add connection…\" or --connect", "error")
        self.sim = SimTruthLinks(o.sim_truth, o.sysid)
        for p in self.sim.problems:
            self.notice(f"sim:{p}", p, "error")
        self.alarms = AlarmBoard()
        self.banner.board = self.alarms
        self.banner.acknowledged.connect(self._acknowledged)
        # The board's clock (time.monotonic, as a playback's) at the link's session time t.
        mono0 = time.monotonic() - self.link.now()
        self.feed = AlarmFeed(self.alarms, lambda sysid: f"vehicle {sysid}",
                              lambda t: mono0 + t, on_raised=self._station_alarm)
        self.link.fleet.on_message = self.feed.after
        self.tabs: dict[tuple[str, int], VehicleTab] = {}
        for sysid in o.vehicles:
            self.link.fleet.add(sysid)
        self.pilot_input = PilotInput(self, self.link, self.pad_label, self.notice, o.gamepad,
                                      o.gamepad_map, o.drive_with)
        self._shortcuts = emergency_shortcut(self, self.emergency_current, self.emergency_all)
        quit_key = QtGui.QShortcut(QtGui.QKeySequence("Ctrl+Q"), self)  # not StandardKey.Quit:
        # empty on some platforms (offscreen)
        quit_key.setContext(QtCore.Qt.ShortcutContext.ApplicationShortcut)
        quit_key.activated.connect(self.close)  # Ctrl+Q: the window closes, Qt's loop ends
        self._shortcuts.append(quit_key)
        self.setWindowTitle(f"rov gcs — {self.link.names}")
        self.resize(*o.size)
        self._timers = []
        for ms, slot in ((FAST_MS, self._fast_tick), (FRAME_MS, self._frame_tick),
                         (SLOW_MS, self._slow_tick)):
            t = QtCore.QTimer(self)
            t.setTimerType(QtCore.Qt.TimerType.PreciseTimer)
            t.timeout.connect(slot)
            t.start(ms)
            self._timers.append(t)
        self._add_new_tabs()
        if o.playback:
            self.open_tlog(o.playback)
        self._slow_tick()

    # ---- building ------------------------------------------------------------------------

    def _build(self) -> None:
        bar = self.addToolBar("main")
        bar.setMovable(False)
        self.link_label = QtWidgets.QLabel()
        self.pad_label = QtWidgets.QLabel()
        self.link_state = LinkStateLabel()  #: each vehicle's link now
        bar.addWidget(self.link_label)
        bar.addSeparator()
        bar.addWidget(self.link_state)
        bar.addSeparator()
        bar.addWidget(self.pad_label)
        spacer = QtWidgets.QWidget()
        spacer.setSizePolicy(QtWidgets.QSizePolicy.Policy.Expanding,
                             QtWidgets.QSizePolicy.Policy.Preferred)
        bar.addWidget(spacer)
        add = bar.addAction("Add connection…")
        add.triggered.connect(self._add_connection_dialog)
        opened = bar.addAction("Open tlog…")
        opened.triggered.connect(self._open_tlog_dialog)
        shot = bar.addAction("Screenshot…")
        shot.triggered.connect(self._screenshot_dialog)
        self.playback = PlaybackBar(self.notice, self.clear_notice, self._playback_moved,
                                    self._playback_closed)
        self.addToolBarBreak()
        self.addToolBar(self.playback)

        central = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(central)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.setSpacing(2)
        self.banner = AlarmBanner(AlarmBoard())
        self.notice_bar = QtWidgets.QLabel()
        self.notice_bar.setWordWrap(True)
        self.notice_bar.setTextFormat(QtCore.Qt.TextFormat.RichText)
        self.notice_bar.hide()
        self.tab_widget = QtWidgets.QTabWidget()
        self.tab_widget.currentChanged.connect(self._tab_changed)
        self.empty = QtWidgets.QLabel("No vehicle yet.")
        self.empty.setAlignment(QtCore.Qt.AlignmentFlag.AlignCenter)
        self.empty.setStyleSheet("font-size: 16pt; color: #777")
        lay.addWidget(self.banner)
        lay.addWidget(self.notice_bar)
        lay.addWidget(self.tab_widget, 1)
        lay.addWidget(self.empty, 1)
        self.setCentralWidget(central)

    # ---- notices -------------------------------------------------------------------------

    def _log_link(self) -> None:
        """Wire the link's lines to the status file and the notice bar: every status-log
        line, bad frames and read errors, and each socket's receive buffer (module
        :mod:`gcs.link`: a short one is a notice, with the way to raise it)."""
        if self.status_file is not None:
            self.link.fleet.on_log(self.status_file.vehicle_line)
        self.link.on_problem = self.notice
        self._say_buffers(self.link.buffer_reports)

    def _say_buffers(self, reports: list[tuple[str, str, str | None]]) -> None:
        for name, fact, short in reports:
            if short:
                self.notice(f"rcvbuf:{name}", f"{name}: {short}")
            elif self.status_file is not None:
                self.status_file.station_line(self.link.now(), fact, "info", "info")

    def notice(self, key: str, text: str, level: str = "warning") -> None:
        """Show ``text`` in the notice bar under ``key`` (``level`` "warning" or "error")."""
        if self._notices.get(key) != (text, level):
            self._notices[key] = (text, level)
            self._show_notices()
            if self.status_file is not None:
                self.status_file.station_line(self.link.now() if hasattr(self, "link")
                                              else 0.0, text, level)

    def clear_notice(self, key: str) -> None:
        """Remove the notice ``key``."""
        if self._notices.pop(key, None) is not None:
            self._show_notices()

    def notices(self) -> list[str]:
        """The texts in the notice bar (for tests)."""
        return [t for t, _ in self._notices.values()]

    def _show_notices(self) -> None:
        if not self._notices:
            self.notice_bar.hide()
            return
        error = any(level == "error" for _, level in self._notices.values())
        self.notice_bar.setStyleSheet(
            "background: %s; padding: 4px; border: 1px solid #999;"
            % ("#ffd0d0" if error else "#fff3c0"))
        self.notice_bar.setText("<br>".join(
            ("<b>⛔ </b>" if level == "error" else "⚠ ") + html.escape(text)
            for text, level in self._notices.values()))
        self.notice_bar.show()

    # ---- tabs ----------------------------------------------------------------------------

    def _add_new_tabs(self) -> None:
        fleets = [("live", self.link.fleet)]
        if self.playback.player is not None:
            fleets.append(("tlog", self.playback.player.fleet))
        for source, fleet in fleets:
            while fleet.new:
                self.link.quiet()  # its first paint may stand the station still: no news
                sysid = fleet.new.pop(0)
                state = fleet.vehicles[sysid]
                commands = VehicleCommands(self.link, sysid) if source == "live" else None
                tab = VehicleTab(state, commands, sim=self.sim if source == "live" else None)
                self.tabs[(source, sysid)] = tab
                tab.video.pilot_button.clicked.connect(self.pilot.enter)
                if source == "tlog":  # the video recorded beside the tlog, at its position
                    player = self.playback.player
                    attach_playback_video(tab.video, player.path, sysid,
                                          lambda p=player: p.t0_s + p.position_s)
                index = self.tab_widget.addTab(tab, tab.title())
                if source == "tlog" and self.tab_widget.count() and not self._live_tabs():
                    self.tab_widget.setCurrentIndex(index)
        has_tabs = self.tab_widget.count() > 0
        self.tab_widget.setVisible(has_tabs)
        self.empty.setVisible(not has_tabs)

    def _live_tabs(self) -> list[VehicleTab]:
        return [t for (src, _), t in self.tabs.items() if src == "live"]

    def current_tab(self) -> VehicleTab | None:
        """The tab on screen."""
        w = self.tab_widget.currentWidget()
        return w if isinstance(w, VehicleTab) else None

    def tab(self, sysid: int, source: str = "live") -> VehicleTab | None:
        """The tab of ``sysid`` (``source`` "live" or "tlog")."""
        return self.tabs.get((source, sysid))

    def _tab_changed(self, index: int) -> None:
        tab = self.current_tab()
        target = tab.sysid if tab is not None and tab.live else None
        self.pilot_input.set_target(target)
        if tab is not None:
            tab.frame(self._now(tab))
            tab.refresh(self._now(tab))

    def _now(self, tab: VehicleTab) -> float:
        if not tab.live and self.playback.player is not None:
            return self.playback.player.position_s
        return self.link.now()

    # ---- timers --------------------------------------------------------------------------

    def _fast_tick(self) -> None:
        try:
            self.link.poll()  # (it asks whether the station stood still first)
        except Exception as e:  # a transport surprise must not stop the station
            self.notice("link:poll", f"link error: {type(e).__name__}: {e}", "error")
        now = self.link.now()
        self._add_new_tabs()
        driven = self.tabs.get(("live", self.pilot_input.target))  # its sliders may drive
        self.pilot_input.drive(now, driven is not None and driven.controls.sliders.driving)
        self.playback.advance()
        self.sim.poll()  # the SITLs' truth channels, once for every tab
        for tab in self._live_tabs():
            tab.tick(now)
        self._update_alarms(now)

    def _frame_tick(self) -> None:
        self.link.check_stall()  # before the video judges its stream by the clock
        tab = self.current_tab()
        if self.pilot.active:  # only the video is on screen: the rest waits underneath
            self.pilot.frame(self._now(tab) if tab is not None else self.link.now())
        elif tab is not None:
            tab.frame(self._now(tab))

    def _slow_tick(self) -> None:
        self.link.check_stall()
        now = self.link.now()
        tab = self.current_tab()
        if tab is not None:
            tab.refresh(self._now(tab))
        for i in range(self.tab_widget.count()):
            t = self.tab_widget.widget(i)
            if not isinstance(t, VehicleTab):
                continue
            alarms = self.alarms.active(self._vehicle_name(t))
            title = ("⚠ " if alarms else "") + t.title()
            if self.tab_widget.tabText(i) != title:
                self.tab_widget.setTabText(i, title)
            colour = QtGui.QColor("#c00000") if alarms else QtGui.QColor()
            self.tab_widget.tabBar().setTabTextColor(i, colour)
        self._status_line(now)
        self.playback.refresh()
        self.videos.poll(self.tabs.values(), now)

    def _status_line(self, now: float) -> None:
        fleet = self.link.fleet
        heard = [s for s in fleet.vehicles.values() if s.t_last_s is not None]
        text = f"link: {self.link.names} · {len(heard)} vehicle(s)"
        if self.link.endpoint.tlog is not None:
            text += f" · logging to {self.link.endpoint.tlog.path.name}"
        self.link_label.setText(text)
        self.link_state.show_states([self.link.fleet.vehicles[t.sysid] for t in self._live_tabs()
                                     if t.sysid in self.link.fleet.vehicles], now)
        if (not heard and now > NOTHING_HEARD_S and self.link.transports
                and self.playback.player is None):
            self.notice("nothing-heard", f"nothing heard on {self.link.names} for {now:.0f} s: "
                        "is the autopilot running and sending to this address "
                        "(rov autopilot sends to 127.0.0.1:14550 by default)?")
        elif heard:
            self.clear_notice("nothing-heard")
        self.pilot_input.show_status()

    # ---- alarms --------------------------------------------------------------------------

    def _vehicle_name(self, tab: VehicleTab) -> str:
        return f"vehicle {tab.sysid}" if tab.live else vehicle_name(tab.sysid)

    def _update_alarms(self, now: float) -> None:
        # A stall that began after this tick's poll (the process stopped mid-tick) is known
        # before any silence is judged.
        self.link.check_stall()
        # The station's own conditions; the vehicles' and the rules over them (the pilot-input
        # alarm only while this station drives the vehicle) are the feed's, as in a playback.
        pilot = self.pilot_input
        self.feed.extra = ({pilot.target: {"gamepad": "GAMEPAD UNPLUGGED: sending neutral sticks"}}
                           if pilot.pad_lost and pilot.target is not None else {})
        for state in self.link.fleet.vehicles.values():
            self.feed.check(state, now)
        # A playback's alarms are raised by its player as it feeds the records (a seek
        # rebuilds them for the moment sought: gcs/playback.py).
        self.banner.refresh()

    def _station_alarm(self, state: VehicleState, alarm: Alarm) -> None:
        """An alarm was raised for a live vehicle: one of the station's own (not in the
        vehicle's telemetry) goes into the tlog for a playback to tell."""
        if alarm.key == "gamepad":
            self.link.station_event(mavlink.ROV_STATION_ALARM, state.sysid, 0.0, alarm.text)

    def _state_of(self, vehicle: str) -> VehicleState | None:
        """The state an alarm's vehicle name belongs to (live or the playback's)."""
        for tab in self.tabs.values():
            if self._vehicle_name(tab) == vehicle:
                return tab.state
        return None

    def _acknowledged(self, alarms: list, how: str) -> None:
        """Every acknowledgement, by key, button or list, goes to the status log (and so to
        ``--log``) of the alarm's vehicle, saying what and how; a live one to the tlog too."""
        for alarm in alarms:
            state = self._state_of(alarm.vehicle)
            if state is None:
                continue
            live = state is self.link.fleet.vehicles.get(state.sysid)
            player = self.playback.player
            now = self.link.now() if live else (player.position_s if player else 0.0)
            text = f"acknowledged by {how}: {alarm.text}{' (cleared)' if not alarm.active else ''}"
            state.note(state.placed_now(now), text, mavlink.MAV_SEVERITY_INFO)
            if live:
                self.link.station_event(mavlink.ROV_STATION_ACK, state.sysid, 0.0, text)

    # ---- emergency -----------------------------------------------------------------------

    def emergency_current(self) -> None:
        """EMERGENCY for the vehicle on screen (every live vehicle if that is a playback)."""
        tab = self.current_tab()
        if tab is not None and tab.live:
            self.link.emergency(tab.sysid)
        else:
            self.emergency_all()

    def emergency_all(self) -> None:
        """EMERGENCY for every live vehicle."""
        for tab in self._live_tabs():
            self.link.emergency(tab.sysid)

    # ---- connections ---------------------------------------------------------------------

    def add_connection(self, address: str) -> str | None:
        """Listen on (or send to) one more address; return a problem or None."""
        transports, problems = open_links([address])
        if problems:
            self.notice(f"link:{address}", problems[0], "error")
            return problems[0]
        reported = len(self.link.buffer_reports)
        self.link.add_transport(transports[0])
        self._say_buffers(self.link.buffer_reports[reported:])
        self.clear_notice(f"link:{address}")
        for key in [k for k in self._notices if k.startswith("link:")]:
            self.clear_notice(key)
        self.setWindowTitle(f"rov gcs — {self.link.names}")
        return None

    def _add_connection_dialog(self) -> None:
        address, ok = QtWidgets.QInputDialog.getText(
            self, "Add connection", "Address (udpin:HOST:PORT, udpout:HOST:PORT, /dev/ttyUSB0:"
            "115200):", text="udpin:0.0.0.0:14551")
        if ok and address.strip():
            self.add_connection(address.strip())

    # ---- playback ------------------------------------------------------------------------

    def open_tlog(self, path: str | Path) -> None:
        """Start loading a tlog for playback (progress and problems show in the window)."""
        self.playback.open(TlogPlayer(path, self.options.sysid, alarms=self.alarms,
                                      on_log=self._playback_line))

    def _playback_line(self, state: VehicleState, line) -> None:
        """A playback's status-log line, the first time it is made: to ``--log`` too, named
        as the playback's vehicle, so that the dive's two accounts can be compared."""
        if self.status_file is not None:
            self.status_file.named_line(vehicle_name(state.sysid), line)

    def _playback_moved(self, seeked: bool) -> None:
        self._add_new_tabs()
        if seeked:
            # Show the moment sought at once, not at the next tick: the banner and the tab on
            # screen would otherwise still show where the playback was before the seek.
            self.banner.refresh()
            tab = self.current_tab()
            if tab is not None and not tab.live:
                tab.frame(self._now(tab))
                tab.refresh(self._now(tab))

    def _playback_closed(self) -> None:
        for key in [k for k in self.tabs if k[0] == "tlog"]:
            tab = self.tabs.pop(key)
            tab.video.close_receiver()  # the recording's file
            self.alarms.forget(self._vehicle_name(tab))
            self.tab_widget.removeTab(self.tab_widget.indexOf(tab))
            tab.deleteLater()
        self._add_new_tabs()

    def _open_tlog_dialog(self) -> None:
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self, "Open tlog", "",
                                                        "Telemetry logs (*.tlog);;All (*)")
        if path:
            self.open_tlog(path)

    # ---- screenshots ---------------------------------------------------------------------

    def save_screenshot(self, path: str | Path) -> str | None:
        """Write a PNG of the window to ``path``; return a problem or None."""
        for tab in self.tabs.values():  # draw what is current, not what the last frame showed
            if tab is self.current_tab():
                tab.frame(self._now(tab))
                tab.refresh(self._now(tab))
        image = self.grab()
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            return f"cannot write {path}: {e.strerror}"
        if not image.save(str(path), "PNG"):
            return f"cannot write {path}: Qt could not save the PNG (is the folder writable?)"
        return None

    def _screenshot_dialog(self) -> None:
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self, "Save screenshot", "gcs.png",
                                                        "PNG (*.png)")
        if path:
            problem = self.save_screenshot(path)
            if problem:
                self.notice("screenshot", problem, "error")

    # ---- closing -------------------------------------------------------------------------

    def shutdown(self) -> None:
        """Stop the timers and close the links, the tlog and the pad."""
        for t in self._timers:
            t.stop()
        self.playback.stop_loading()
        self.link.close()
        self.pilot_input.close()
        self.sim.close()
        self.videos.close()  # no more frames to record...
        if self.recorders is not None:
            self.recorders.close()  # ...then the files are finished
        for key in [k for k in self.tabs if k[0] == "tlog"]:
            self.tabs[key].video.close_receiver()
        if self.status_file is not None:
            self.status_file.close()

    def closeEvent(self, event: QtGui.QCloseEvent) -> None:  # noqa: N802 - Qt's name
        self.shutdown()
        super().closeEvent(event)


#: Qt warnings that say nothing to a user (the offscreen plugin's, for screenshots).
_QUIET = ("propagateSizeHints",)


def _qt_message(mode, context, message: str) -> None:
    if not any(q in message for q in _QUIET):
        print(message, file=sys.stderr)


def quiet_qt_messages() -> None:
    """Print Qt's messages to stderr, less the few that mean nothing to a user."""
    QtCore.qInstallMessageHandler(_qt_message)


def run_station(options: GcsOptions | None = None, screenshot: str | None = None,
                after_s: float = 2.0) -> int:
    """Open the station and run Qt's loop until the window is closed; return the exit code.

    Parameters
    ----------
    options : GcsOptions
    screenshot : path, optional
        Write a PNG of the window after ``after_s`` s, print its path and exit (1 if it could
        not be written).
    after_s : float
        Seconds before the screenshot.

    Notes
    -----
    This is what ``rov gcs`` runs; ``rov demo`` can call it in-process with the vehicles it
    started (``GcsOptions(vehicles=[1, 2])``).  Ctrl+C in the terminal (SIGINT), SIGTERM,
    Ctrl+Q and closing the window each end it, with the links closed.
    """
    quiet_qt_messages()
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(["rov gcs"])
    # Ctrl+C and SIGTERM each end the loop, so that the callers' clean-up (rov demo's children)
    # runs. The handler only keeps the signal: Python runs it between any two bytecodes of the
    # main thread, maybe inside the tlog's lock, and quit() closes the window there and then
    # (closeEvent → shutdown → the tlog's close waits on that lock for ever). The wake timer
    # quits from the loop, every 200 ms, which also lets Python look for signals while Qt's loop
    # holds the interpreter; a signal that comes before the loop runs (a busy machine takes
    # seconds to build the window) is kept until then.
    stop: list[int] = []

    def on_signal(sig, _frame) -> None:
        stop.append(sig)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        window = MainWindow(options)
    except BaseException:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        raise
    window.show()
    result = {"code": 0}

    def shoot() -> None:
        problem = window.save_screenshot(screenshot)
        if problem:
            print(f"rov gcs: {problem}", file=sys.stderr)
            result["code"] = 1
        else:
            print(screenshot)
        window.close()
        app.quit()

    if screenshot:
        QtCore.QTimer.singleShot(int(after_s * 1000), shoot)
    wake = QtCore.QTimer()
    wake.timeout.connect(lambda: app.quit() if stop else None)
    wake.start(200)
    try:
        code = 0 if stop else app.exec()
    finally:
        wake.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        window.shutdown()
    return result["code"] or int(code)

