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

The top bar shows each vehicle's link as it is now (:func:`link_state_text`): its round trip by
TIMESYNC and the messages lost, and — in amber — how old the newest data is once it arrived
more than :data:`LATE_DATA_S` late, or — in red — NO LINK.  Its width is fixed; what does not
fit ends in "…" (:func:`elide_pieces`), and its tooltip has every vehicle's whole line.

The pilot's input is the gamepad when one is connected, else the keyboard or the on-screen
sticks if the pilot chose one ("drive with" in the status bar), else none; all of them make the
same MANUAL_CONTROL (:meth:`MainWindow._drive`).  The status bar always says which (README,
"Driving without a gamepad").

Problems a user can cause or meet — an address that cannot be opened, nothing heard from a
vehicle, a bad gamepad map, an unreadable or damaged tlog — are shown in the notice bar under
the toolbar, never as a traceback.
"""

from __future__ import annotations

import html
import math
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from PySide6 import QtCore, QtGui, QtWidgets

from gcs.alarms import Alarm, AlarmBoard, AlarmFeed
from gcs.gamepad import NEUTRAL_FIELDS, Gamepad, ManualControlSender, load_map
from gcs.keyboard import KEY_HELP, KeyboardDriver
from gcs.link import DEFAULT_CONNECT, GCS_SYSID, GcsLink, open_links
from gcs.playback import SPEEDS, TlogPlayer, vehicle_name
from gcs.recording import VideoRecorders, attach_playback_video
from gcs.statusfile import StatusLogFile
from gcs.tab import VehicleCommands, VehicleTab
from gcs.vehicle import LINK_LOST_S, VehicleState
from gcs.widgets.alarms import AlarmBanner
from gcs.widgets.controls import emergency_shortcut
from gcs.widgets.simulation import SimTruthLinks
from gcs.widgets.sticks import VirtualSticks
from gcs.widgets.video import PilotView, VideoSources
from rovlink.links import Transport
from rovlink.protocol import mavlink
from rovlink.signing import enable_signing

FAST_MS, FRAME_MS, SLOW_MS = 10, 30, 100
#: Without a pad, the pilot drives with one of these (the "drive with" box); a pad that is
#: connected always drives instead.  The default is the keyboard: a new pilot without a pad
#: expects to drive.
FALLBACK_SOURCES = (("none", "pad only"), ("keyboard", "pad, else keyboard"),
                    ("sticks", "pad, else on-screen sticks"))
DEFAULT_FALLBACK = "keyboard"
NO_PILOT_INPUT = "no pilot input: connect a pad, or use keyboard/sticks"
NOTHING_HEARD_S = 5.0  #: say so when no vehicle was heard this long after start, s
#: A vehicle's link is "late" in the top bar (amber, with the data's age) once its newest data
#: arrived more than this after the vehicle's time of it, or its round trip is longer, s: well
#: above what a sound link and the station's own polling on a loaded machine add (tens to a
#: few hundred ms), far below the 10 s a pilot was left flying by without a word (Cockpit
#: #2618), and shorter than LINK_LOST_S, so a link is seen late before it is seen lost.
LATE_DATA_S = 1.0
#: The top bar's link state, fixed (a changing text never re-lays out the window): about two
#: vehicles' lines; what does not fit ends in "…", and the tooltip has every vehicle's line.
LINK_STATE_WIDTH_PX = 520
_NO_LINK_CSS = "background:#c00000; color:white"  #: a silent link, in the top bar
_LATE_CSS = "background:#ffb74d; color:#3e1f00; font-weight:bold"  #: a late one
_LINK_SEPARATOR = (" \u00a0│\u00a0 ", "")
_LINK_STATE_HELP = (
    "Each vehicle's link now: the round trip of a TIMESYNC request (once a second; — while "
    "the vehicle does not answer them), the messages lost by their sequence numbers over 5 s, "
    "and how old the newest data is once it arrived more than {late:g} s after the vehicle's "
    "time of it or the round trip is longer (amber), or NO LINK after {lost:g} s of silence "
    "(red).")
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
    #: what drives without a pad: "none", "keyboard" or "sticks" (FALLBACK_SOURCES)
    drive_with: str = DEFAULT_FALLBACK
    #: ``factory(source)`` → a video receiver; None: rovlink.video.VideoReceiver (tests: fakes)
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
        self.player: TlogPlayer | None = None
        self.playback_ready = False  #: the tlog is loaded and its problems (if any) shown
        self._play_wall = time.monotonic()
        self.pad: Gamepad | None = None
        self.sender = ManualControlSender()
        self.pad_target: int | None = None
        self.pad_lost = False  #: a pad was unplugged and none is back: neutral commands go out
        if o.gamepad:
            self._start_gamepad(o.gamepad_map)
        self.keyboard = KeyboardDriver(self, lambda: self.pilot_source() == "keyboard")
        index = self.source_box.findData(o.drive_with)
        self.source_box.setCurrentIndex(index if index >= 0 else 0)
        self._fallback_changed()
        self._last_source = self.pilot_source()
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
        self._load_timer = QtCore.QTimer(self)
        self._load_timer.timeout.connect(self._load_step)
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
        #: each vehicle's link now: round trip, loss, late data (link_state_text)
        self.link_state = QtWidgets.QLabel()
        self.link_state.setTextFormat(QtCore.Qt.TextFormat.RichText)
        self.link_state.setFixedWidth(LINK_STATE_WIDTH_PX)  # its text changes 10 times a second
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

        self.play_bar = QtWidgets.QToolBar("playback")
        self.play_bar.setMovable(False)
        self.addToolBarBreak()
        self.addToolBar(self.play_bar)
        self.play_button = QtWidgets.QPushButton("Pause")
        self.play_button.clicked.connect(self._play_clicked)
        self.seek_slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.seek_slider.setRange(0, 1000)
        self.seek_slider.setMinimumWidth(300)
        self.seek_slider.sliderMoved.connect(self._seek_moved)
        self.play_time = QtWidgets.QLabel("")
        self.play_time.setFixedWidth(170)  # a changing text must not re-lay out the window
        self.speed_box = QtWidgets.QComboBox()
        for s in SPEEDS:
            self.speed_box.addItem(f"{s:g}×", s)
        self.speed_box.setCurrentIndex(SPEEDS.index(1.0))
        self.speed_box.currentIndexChanged.connect(
            lambda: self.player and self.player.set_speed(self.speed_box.currentData()))
        close = QtWidgets.QPushButton("Close tlog")
        close.clicked.connect(self.close_tlog)
        self.play_file = QtWidgets.QLabel("")
        for w in (QtWidgets.QLabel(" tlog "), self.play_file, self.play_button, self.seek_slider,
                  self.play_time, QtWidgets.QLabel(" speed "), self.speed_box, close):
            self.play_bar.addWidget(w)
        self.play_bar.hide()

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
        self._build_pilot_input()

    def _build_pilot_input(self) -> None:
        """The pilot's input without a pad: the "drive with" box and the input label in the
        status bar, the on-screen sticks in a dock under the tabs (shown when chosen)."""
        self.source_box = QtWidgets.QComboBox()
        for key, text in FALLBACK_SOURCES:
            self.source_box.addItem(text, key)
        self.source_box.setToolTip(KEY_HELP)
        # No keyboard focus: the box would take letters to search its items, and the keys are
        # what the pilot has just chosen to drive with.
        self.source_box.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)
        self.source_box.currentIndexChanged.connect(self._fallback_changed)
        self.pilot_label = QtWidgets.QLabel(NO_PILOT_INPUT)
        self.pilot_label.setFixedWidth(460)  # a changing text must not re-lay out the window
        self.pilot_label.setToolTip(KEY_HELP + " What a silence does is the vehicle's "
                                    "FS_PILOT_INPUT, not this station's.")
        bar = self.statusBar()
        bar.setSizeGripEnabled(False)
        bar.addPermanentWidget(QtWidgets.QLabel("drive with:"))
        bar.addPermanentWidget(self.source_box)
        bar.addPermanentWidget(self.pilot_label)
        self.sticks = VirtualSticks()
        self.sticks_dock = QtWidgets.QDockWidget("On-screen sticks")
        self.sticks_dock.setObjectName("sticks")
        self.sticks_dock.setWidget(self.sticks)
        self.sticks_dock.setFeatures(QtWidgets.QDockWidget.DockWidgetFeature.NoDockWidgetFeatures)
        self.addDockWidget(QtCore.Qt.DockWidgetArea.BottomDockWidgetArea, self.sticks_dock)
        self.sticks_dock.hide()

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
        if self.player is not None:
            fleets.append(("tlog", self.player.fleet))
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
                    player = self.player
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
        if target != self.pad_target:
            self._release_pilot_input()  # keys and sticks held do not carry to another vehicle
            if self.pad_target is not None and (self.pad is not None and self.pad.connected
                                                or self.pad_lost
                                                or self.pilot_source() != "none"):
                # The pad moves to another vehicle: leave this one with neutral sticks.
                self.link.manual_control(self.pad_target, *NEUTRAL_FIELDS)
            self.pad_target = target
            self.sender = ManualControlSender()  # no press seen for one vehicle goes to another
        if tab is not None:
            tab.frame(self._now(tab))
            tab.refresh(self._now(tab))

    def _now(self, tab: VehicleTab) -> float:
        if not tab.live and self.player is not None:
            return self.player.position_s
        return self.link.now()

    # ---- timers --------------------------------------------------------------------------

    def _fast_tick(self) -> None:
        try:
            self.link.poll()  # (it asks whether the station stood still first)
        except Exception as e:  # a transport surprise must not stop the station
            self.notice("link:poll", f"link error: {type(e).__name__}: {e}", "error")
        now = self.link.now()
        self._add_new_tabs()
        self._drive(now)
        if self.player is not None and self.player.playing:
            wall = time.monotonic()
            self.player.advance(wall - self._play_wall)
            self._play_wall = wall
            self._add_new_tabs()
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
        self._playback_ui()
        self.videos.poll(self.tabs.values(), now)

    def _status_line(self, now: float) -> None:
        fleet = self.link.fleet
        heard = [s for s in fleet.vehicles.values() if s.t_last_s is not None]
        text = f"link: {self.link.names} · {len(heard)} vehicle(s)"
        if self.link.endpoint.tlog is not None:
            text += f" · logging to {self.link.endpoint.tlog.path.name}"
        self.link_label.setText(text)
        live = [self.link.fleet.vehicles[t.sysid] for t in self._live_tabs()
                if t.sysid in self.link.fleet.vehicles]
        lines = [link_state_pieces(s, now) for s in live]
        # red, then amber, then the rest (each in tab order): what is cut for width is never a
        # vehicle that has lost its link
        lines.sort(key=lambda line: (line[0][1] != _NO_LINK_CSS, line[0][1] != _LATE_CSS))
        pieces = [p for k, line in enumerate(lines) for p in ([_LINK_SEPARATOR] if k else [])
                  + line]
        label = self.link_state
        font = label.font()
        bold = QtGui.QFont(font)
        bold.setBold(True)
        # A few pixels short of the label: the widths of the pieces add up to within that of
        # the laid-out text.
        shown = elide_pieces(pieces, QtGui.QFontMetrics(font), QtGui.QFontMetrics(bold),
                             label.contentsRect().width() - 4)
        state_text = rich_text(shown)
        if label.text() != state_text:
            label.setText(state_text)
        # Every vehicle's whole line, those cut off too (their lines change unseen).
        tip = "\n".join([" ".join("".join(text for text, _ in line).split()) for line in lines]
                        + ["", _LINK_STATE_HELP.format(late=LATE_DATA_S, lost=LINK_LOST_S)])
        if label.toolTip() != tip:
            label.setToolTip(tip)
        if not heard and now > NOTHING_HEARD_S and self.link.transports and self.player is None:
            self.notice("nothing-heard", f"nothing heard on {self.link.names} for {now:.0f} s: "
                        "is the autopilot running and sending to this address "
                        "(rov autopilot sends to 127.0.0.1:14550 by default)?")
        elif heard:
            self.clear_notice("nothing-heard")
        self._pad_status()

    # ---- alarms --------------------------------------------------------------------------

    def _vehicle_name(self, tab: VehicleTab) -> str:
        return f"vehicle {tab.sysid}" if tab.live else vehicle_name(tab.sysid)

    def _update_alarms(self, now: float) -> None:
        # A stall that began after this tick's poll (the process stopped mid-tick) is known
        # before any silence is judged.
        self.link.check_stall()
        # The station's own conditions; the vehicles' and the rules over them (the pilot-input
        # alarm only while this station drives the vehicle) are the feed's, as in a playback.
        self.feed.extra = ({self.pad_target: {"gamepad": "GAMEPAD UNPLUGGED: sending neutral "
                                                         "sticks"}}
                           if self.pad_lost and self.pad_target is not None else {})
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
            now = self.link.now() if live else (self.player.position_s if self.player else 0.0)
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

    # ---- gamepad -------------------------------------------------------------------------

    def _start_gamepad(self, map_path: str | None) -> None:
        mapping, problem = load_map(map_path)
        if problem:
            self.notice("gamepad-map", problem)
        self.pad = Gamepad(mapping)
        if not self.pad.start():
            self.notice("gamepad", self.pad.error or "no gamepad support")

    def _drive(self, now: float) -> None:
        """Poll the pad, act on the station's buttons, send MANUAL_CONTROL (sticks and the
        other buttons, for the vehicle to act on) to the tab on screen."""
        pad, target = self.pad, self.pad_target
        reading = pad.poll() if pad is not None else None
        if reading is not None:
            for event in reading.events:
                for state in self.link.fleet.vehicles.values():
                    state.note(now, event, mavlink.MAV_SEVERITY_WARNING
                               if "unplugged" in event else mavlink.MAV_SEVERITY_INFO)
                # Unplugged with keyboard or sticks chosen: they take over, nothing is lost.
                self.pad_lost = "unplugged" in event and self._fallback() == "none"
                if "unplugged" in event:  # nothing the gone pad held goes out after it
                    self.sender = ManualControlSender()
            if target is not None:
                for action in reading.actions:
                    self._pad_action(target, action)
        source = self.pilot_source()
        if source != self._last_source:  # one source at a time: what the other held is let go
            self._last_source = source
            self._release_pilot_input()
        tab = self.tabs.get(("live", target)) if target is not None else None
        if target is None:
            return
        if reading is not None and reading.command is not None:
            fields, buttons = reading.command.manual_control(), reading.buttons
        elif source in ("keyboard", "sticks"):  # the same message a pad's sticks make
            device = self.keyboard.pilot if source == "keyboard" else self.sticks
            fields, buttons = device.command().manual_control(), device.buttons()
        elif self.pad_lost or (tab is not None and tab.controls.sliders.driving):
            # Unplugged: neutral, never the last position.  Sliders: the vehicle's pilot-input
            # failsafe counts only MANUAL_CONTROL, so keep it fed with neutral sticks.
            fields, buttons = NEUTRAL_FIELDS, 0
        else:
            return
        sent = self.sender.due(now, fields, buttons)
        if sent is not None:
            self.link.manual_control(target, *sent[:5], buttons=sent[5])

    def _fallback(self) -> str:
        """What the pilot chose to drive with when no pad is connected."""
        return self.source_box.currentData()

    def pilot_source(self) -> str:
        """The pilot's input now: "pad" (a connected pad always wins), else "keyboard" or
        "sticks" as chosen in the "drive with" box, or "none"."""
        if self.pad is not None and self.pad.connected:
            return "pad"
        return self._fallback()

    def _fallback_changed(self) -> None:
        fallback = self._fallback()
        self.sticks_dock.setVisible(fallback == "sticks")
        self.keyboard.listen(fallback == "keyboard")
        if fallback != "none":
            self.pad_lost = False  # the pilot picked another input: no more neutral for the pad
        self._release_pilot_input()  # now, not at the next poll: the new input may be in use
        self._last_source = self.pilot_source()
        self._pilot_status()

    def _release_pilot_input(self) -> None:
        self.keyboard.pilot.release_all()
        self.sticks.release_all()

    def _pad_action(self, sysid: int, action: str) -> None:
        """A button the map gives the station (every other one is the vehicle's)."""
        if action == "emergency":
            self.link.emergency(sysid)

    def _pad_status(self) -> None:
        pad = self.pad
        if pad is None:
            text = "gamepad: off"
        elif pad.error:
            text = "gamepad: not available"
        elif pad.connected:
            target = f"→ vehicle {self.pad_target}" if self.pad_target is not None else \
                "(no live vehicle on screen)"
            rest = "" if pad.at_rest_seen else " · centre the sticks, let go of the buttons"
            state = self.link.fleet.vehicles.get(self.pad_target)
            gain = state.named_values.get("PilotGain") if state is not None else None
            gain_text = f" · gain {gain * 100:.0f} %" if gain is not None else ""
            text = f"gamepad: {pad.name}{gain_text} {target}{rest}"
        elif self.pad_lost:
            text = "<b style='color:#c00'>gamepad UNPLUGGED: sending neutral</b>"
        else:
            text = "gamepad: none (plug one in)"
        if self.pad_label.text() != text:
            self.pad_label.setText(text)
        self._pilot_status()

    def _pilot_status(self) -> None:
        """The pilot's input source in the status bar, always (fixed width)."""
        source = self.pilot_source()
        state = self.link.fleet.vehicles.get(self.pad_target)
        armed = state is not None and bool(state.armed)
        if source == "none":
            text = NO_PILOT_INPUT
            # Plain words, not an alarm; amber once it matters (the vehicle is armed).
            style = "color: #a60; font-weight: bold" if armed else ""
        else:
            name = {"pad": f"gamepad {self.pad.name if self.pad else ''}".strip(),
                    "keyboard": "keyboard (keys: hover here)",
                    "sticks": "on-screen sticks"}[source]
            gain = state.named_values.get("PilotGain") if state is not None else None
            gain_text = f" · gain {gain * 100:.0f} %" if gain is not None else ""
            target = (f" → vehicle {self.pad_target}" if self.pad_target is not None
                      else " (no live vehicle on screen)")
            text, style = f"pilot input: {name}{gain_text}{target}", ""
        if self.pilot_label.text() != text:
            self.pilot_label.setText(text)
        if self.pilot_label.styleSheet() != style:
            self.pilot_label.setStyleSheet(style)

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
        self.close_tlog()
        self.playback_ready = False
        self.player = TlogPlayer(path, self.options.sysid, alarms=self.alarms,
                                 on_log=self._playback_line)
        self.play_file.setText(Path(path).name)
        self.play_bar.show()
        self._load_timer.start(0)

    def _playback_line(self, state: VehicleState, line) -> None:
        """A playback's status-log line, the first time it is made: to ``--log`` too, named
        as the playback's vehicle, so that the dive's two accounts can be compared."""
        if self.status_file is not None:
            self.status_file.named_line(vehicle_name(state.sysid), line)

    def _load_step(self) -> None:
        player = self.player
        if player is None:
            self._load_timer.stop()
            return
        if not player.load_some(20000):
            self.play_time.setText(f"loading… {player.records} records")
            return
        self._load_timer.stop()
        self.playback_ready = True
        if player.error:
            self.notice("tlog", player.error, "error")
            self.play_time.setText("cannot play")
            return
        if player.damage:
            self.notice("tlog", f"{player.path.name}: {player.damage_text()}; playing the "
                        f"{player.records} good records")
        else:
            self.clear_notice("tlog")
        player.seek(0.0)
        player.play()
        self._play_wall = time.monotonic()
        self._add_new_tabs()

    def close_tlog(self) -> None:
        """Stop playback and close its tabs."""
        self._load_timer.stop()
        if self.player is None:
            return
        for key in [k for k in self.tabs if k[0] == "tlog"]:
            tab = self.tabs.pop(key)
            tab.video.close_receiver()  # the recording's file
            self.alarms.forget(self._vehicle_name(tab))
            self.tab_widget.removeTab(self.tab_widget.indexOf(tab))
            tab.deleteLater()
        self.player = None
        self.clear_notice("tlog")
        self.play_bar.hide()
        self._add_new_tabs()

    def _play_clicked(self) -> None:
        if self.player is None or not self.player.loaded or self.player.error:
            return
        if self.player.playing:
            self.player.pause()
        else:
            self.player.play()
            self._play_wall = time.monotonic()

    def _seek_moved(self, value: int) -> None:
        if self.player is not None and self.player.loaded:
            self.player.seek(value / 1000.0 * self.player.duration_s)
            self._add_new_tabs()
            # Show the moment sought at once, not at the next tick: the banner and the tab on
            # screen would otherwise still show where the playback was before the seek.
            self.banner.refresh()
            tab = self.current_tab()
            if tab is not None and not tab.live:
                tab.frame(self._now(tab))
                tab.refresh(self._now(tab))
            self._playback_ui()

    def _playback_ui(self) -> None:
        p = self.player
        if p is None or not p.loaded or p.error:
            return
        self.play_button.setText("Pause" if p.playing else "Play")
        if not self.seek_slider.isSliderDown():
            self.seek_slider.blockSignals(True)
            frac = p.position_s / p.duration_s if p.duration_s > 0 else 0.0
            self.seek_slider.setValue(int(round(1000 * frac)))
            self.seek_slider.blockSignals(False)
        self.play_time.setText(f" {p.position_s:7.1f} / {p.duration_s:.1f} s ")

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
        self._load_timer.stop()
        self.link.close()
        self.keyboard.close()
        self.sim.close()
        self.videos.close()  # no more frames to record...
        if self.recorders is not None:
            self.recorders.close()  # ...then the files are finished
        for key in [k for k in self.tabs if k[0] == "tlog"]:
            self.tabs[key].video.close_receiver()
        if self.pad is not None:
            self.pad.close()
        if self.status_file is not None:
            self.status_file.close()

    def closeEvent(self, event: QtGui.QCloseEvent) -> None:  # noqa: N802 - Qt's name
        self.shutdown()
        super().closeEvent(event)


def link_state_pieces(state: VehicleState, now_s: float) -> list[tuple[str, str]]:
    """One vehicle's link now, for the top bar, as (plain text, CSS of its span or "") pieces:
    ``vehicle 1: rtt 12 ms · lost 0.3 %``; amber ``vehicle 1: LATE, data 2.4 s old · rtt …``
    once its newest data arrived more than LATE_DATA_S after the vehicle's time of it, or the
    round trip is longer; red ``NO LINK 4 s`` while it is silent.

    Parameters
    ----------
    state : VehicleState
    now_s : float
        Session time, s.

    Returns
    -------
    list of (str, str)
        Its pieces in order; the first one's CSS says the state (red, amber or "").
    """
    rtt = state.round_trip_s(now_s)
    rtt_text = (f"rtt {rtt * 1e3:.0f} ms" if math.isfinite(rtt) and rtt < 10.0
                else f"rtt {rtt:.0f} s" if math.isfinite(rtt) else "rtt —")
    loss = state.link.loss_pct(now_s)
    loss_text = f"lost {loss:.1f} %" if math.isfinite(loss) else "lost —"
    name = f"vehicle {state.sysid}"
    silent = state.silent_s(now_s)
    if state.t_last_s is None:
        return [(f"{name}: waiting", "")]
    if silent > LINK_LOST_S:
        return [(f"\u00a0{name}: NO LINK {silent:.0f} s\u00a0", _NO_LINK_CSS), (f" {rtt_text}", "")]
    late = max(state.data_lag_s(), rtt if math.isfinite(rtt) else 0.0)
    if late > LATE_DATA_S:
        age = max(late, state.data_age_s(now_s))
        return [(f"\u00a0{name}: LATE, data {age:.1f} s old\u00a0", _LATE_CSS),
                (f" {rtt_text} · {loss_text}", "")]
    return [(f"{name}: {rtt_text} · {loss_text}", "")]


def rich_text(pieces: list[tuple[str, str]]) -> str:
    """The pieces of :func:`link_state_pieces` as the label's rich text.

    Parameters
    ----------
    pieces : list of (str, str)
        (plain text, CSS of its span or "").

    Returns
    -------
    str
        Qt rich text: each piece escaped, those with a CSS in a span of it.
    """
    return "".join(f"<span style='{css}'>{html.escape(text)}</span>" if css
                   else html.escape(text) for text, css in pieces)


def link_state_text(state: VehicleState, now_s: float) -> str:
    """One vehicle's link now, for the top bar, as rich text.

    Parameters
    ----------
    state : VehicleState
    now_s : float
        Session time, s.

    Returns
    -------
    str
        :func:`rich_text` of :func:`link_state_pieces`.
    """
    return rich_text(link_state_pieces(state, now_s))


def elide_pieces(pieces: list[tuple[str, str]], metrics: QtGui.QFontMetrics,
                 bold: QtGui.QFontMetrics, width_px: int) -> list[tuple[str, str]]:
    """``pieces`` as they fit in ``width_px`` (px): all of them, or as many characters as fit
    followed by "…".

    Parameters
    ----------
    pieces : list of (str, str)
        (plain text, CSS of its span or ""), :func:`link_state_pieces`.
    metrics, bold : QFontMetrics
        Of the label's font, and of it in bold (a CSS with ``bold``).
    width_px : int
        The room, px.

    Returns
    -------
    list of (str, str)
        ``pieces`` unchanged if they fit, else the most of their first characters that fit,
        each in its piece's CSS, then a plain "…".
    """
    def width(ps: list[tuple[str, str]]) -> int:
        return sum((bold if "bold" in css else metrics).horizontalAdvance(text)
                   for text, css in ps)

    def head(n: int) -> list[tuple[str, str]]:  # the first n characters
        out = []
        for text, css in pieces:
            if n <= 0:
                break
            out.append((text[:n], css))
            n -= len(text)
        return out

    if width(pieces) <= width_px:
        return pieces
    room = width_px - metrics.horizontalAdvance("…")
    lo, hi = 0, sum(len(text) for text, _ in pieces)
    while lo < hi:  # the most characters that fit with the ellipsis
        mid = (lo + hi + 1) // 2
        if width(head(mid)) <= room:
            lo = mid
        else:
            hi = mid - 1
    return [*head(lo), ("…", "")]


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

