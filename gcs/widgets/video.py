"""The bow camera's video with a HUD over it: one pane per vehicle tab, and the pilot view.

- :class:`VideoView` paints one decoded frame, scaled with its aspect kept, and over it the
  HUD (:func:`draw_hud`): heading tape, pitch ladder, mode and controller, armed, depth and
  depth rate, lamps, lowest battery, and a leak in red across the middle.  Without frames it
  says why, in one line: ``waiting for video on udp:5600`` (and the receiver's problem, if it
  has one), or ``NO VIDEO`` once the stream has stopped for :data:`NO_VIDEO_S`.  The stream is
  judged by when its frames reached the receiver (whose thread decodes on while the window is
  busy); after the station itself stood still (``VehicleState.station_stood_s``) with the
  stream live up to then, it is given NO_VIDEO_S to show what came meanwhile before it counts
  as stopped — a stall of the station is no fault of the camera's; a stream that had stopped
  before the station stood still is said stopped at once.
- :class:`VideoPane` is a tab's "Video" page: a view, the source, and the *Pilot view* button.
- :class:`VideoSources` (one per window) decides each live vehicle's source — ``rov gcs
  --video``, else what the vehicle's camera announced (:mod:`gcs.camera`) — and opens a
  :class:`video.receiver.VideoReceiver` for it.  The import is lazy, so the station
  starts without PyAV; the pane then says ``video unavailable: ... (pip install av)``.
- :class:`PilotView` (F11, or the button) lays the video and its HUD over the whole window
  below the alarm band; F11 or Esc returns.  It covers the tabs instead of hiding them, and the
  window keeps its size, so every control is where it was when the pilot comes back.

**Cost.**  The receiver decodes in its own thread; here a frame costs one ``QImage`` wrapped
around the decoder's array (no numpy copy or conversion), made RGB32 inside Qt, and one scaled
``drawImage`` (bilinear only while that is cheap: :data:`SMOOTH_MAX_AREA`).  A
view repaints when a new frame arrives, when its message changes, or — with no frames coming —
when the HUD's values change, at most every :data:`HUD_ONLY_PERIOD_S`; so painting never runs
faster than the video, and only the view on screen paints.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from gcs.camera import CameraFinder
from gcs.link import LAMPS
from gcs.vehicle import LINK_LOST_S, VehicleState
from gcs.widgets.hud import SYMBOL, _finite, draw_heading_tape
from rovlink.protocol import mavlink

#: The stream counts as stopped when its newest frame is older than this, s.  Half a second
#: is 7 frames at 15 frames/s (never a decoder's hiccup), and leaves room under the 1 s goal.
NO_VIDEO_S = 0.5
HUD_ONLY_PERIOD_S = 0.1  #: without new frames, the HUD repaints at most this often, s
#: Scale the picture smoothly (bilinear) only up to this many times its pixels: beyond, the
#: nearest pixel.  Measured offscreen at 320×240 → 987×740 (the pilot view): bilinear 7.4 ms
#: a frame, nearest 0.9 ms; at 2× (the tab's pane) bilinear costs about 2 ms.
SMOOTH_MAX_AREA = 4.0
LADDER_SPAN_DEG = 30.0  #: the pitch ladder shows ±this around the horizon
NO_VIDEO = "NO VIDEO"
PILOT_KEY = "F11"

TEXT = QtGui.QColor(240, 240, 240)
SHADOW = QtGui.QColor(0, 0, 0, 200)
ALERT = QtGui.QColor(255, 60, 40)
AMBER = QtGui.QColor(255, 180, 40)
LEAK_FILL = QtGui.QColor(208, 0, 0, 230)
TAPE_FILL = QtGui.QColor(0, 0, 0, 110)


# ---- what the HUD says ------------------------------------------------------------------

@dataclass(frozen=True)
class HudState:
    """What the HUD draws, from one :class:`VehicleState` (:func:`hud_state`); equal states
    draw the same picture, so a view repaints only when this changes.  Angles in rad."""

    roll: float
    pitch: float
    yaw: float
    yaw_ref: float | None
    mode: str  #: mode and controller, "ALT_HOLD LQ"
    armed: str  #: "ARMED", "disarmed" or ""
    depth: str  #: "1.25 m"
    depth_rate: str  #: "↓ 0.05 m/s"
    lamps: str  #: "lamps 1 2", "lamps off"
    battery: str  #: "batt 23.8 V"
    battery_low: bool
    leak: bool
    link: str  #: "NO LINK 3 s" when the vehicle is silent, else ""

    def texts(self) -> list[str]:
        """Every text the HUD writes (tests read them)."""
        out = [self.mode, self.armed, self.depth, self.depth_rate, self.lamps, self.battery,
               self.link]
        if self.leak:
            out.append("LEAK")
        return [t for t in out if t]


def _rounded(angle: float, step: float = math.radians(0.2)) -> float:
    # Steps finer than a pixel of the ladder would repaint for nothing.
    return round(angle / step) * step if _finite(angle) else math.nan


def hud_state(state: VehicleState, now_s: float) -> HudState:
    """The HUD's values for ``state`` at session time ``now_s`` (s)."""
    s = state
    if math.isfinite(s.depth):
        depth = f"{s.depth:.2f} m"
    else:
        depth = "depth —"
    if math.isfinite(s.depth_rate):
        arrow = "↓" if s.depth_rate > 0.02 else "↑" if s.depth_rate < -0.02 else "·"
        rate = f"{arrow} {abs(s.depth_rate):.2f} m/s"
    else:
        rate = ""
    relays, lamps, board = s.board_outputs
    if board == 0:
        lamp_text = "lamps ?"
    else:
        on = [str(i - LAMPS[0] + 1) for i in LAMPS if lamps >> (i - LAMPS[0]) & 1]
        lamp_text = "lamps " + (" ".join(on) if on else "off")
    v = s.battery_min_v
    low_v = s.battery_low_v()
    battery = f"batt {v:.1f} V" if math.isfinite(v) else "batt —"
    silent = s.silent_s(now_s) if s.t_last_s is not None else 0.0
    refs = s.refs_in_use()
    return HudState(
        _rounded(s.roll), _rounded(s.pitch), _rounded(s.yaw, math.radians(0.1)),
        refs.get("yaw"), s.mode_name if s.mode is not None else "mode ?",
        "" if s.armed is None else "ARMED" if s.armed else "disarmed", depth, rate, lamp_text,
        battery, math.isfinite(v) and low_v > 0 and v < low_v,
        bool(s.leak or s.failsafes & mavlink.ROV_FS_LEAK),
        f"NO LINK {silent:.0f} s" if silent > LINK_LOST_S else "")


@dataclass(frozen=True)
class VideoStatus:
    """What the pane says about its stream."""

    kind: str  #: "none" (no source), "waiting" (no frame yet), "live", "stopped"
    text: str  #: the line shown ("" while live)


# ---- drawing ----------------------------------------------------------------------------

def fit_rect(frame_w: int, frame_h: int, area: QtCore.QRectF) -> QtCore.QRectF:
    """The largest rectangle of the frame's aspect centred in ``area`` (letterboxed), px."""
    if frame_w <= 0 or frame_h <= 0 or area.width() <= 0 or area.height() <= 0:
        return QtCore.QRectF(area)
    scale = min(area.width() / frame_w, area.height() / frame_h)
    w, h = frame_w * scale, frame_h * scale
    return QtCore.QRectF(area.x() + (area.width() - w) / 2, area.y() + (area.height() - h) / 2,
                         w, h)


def _text(p: QtGui.QPainter, rect: QtCore.QRectF, flags, text: str,
          colour: QtGui.QColor = TEXT) -> None:
    """Text with a 1-px shadow, legible over any picture."""
    p.setPen(SHADOW)
    p.drawText(rect.translated(1, 1), flags, text)
    p.setPen(colour)
    p.drawText(rect, flags, text)


def draw_pitch_ladder(p: QtGui.QPainter, area: QtCore.QRectF, roll: float,
                      pitch: float) -> None:
    """A pitch ladder over the picture: lines every 10° of pitch (rad in), turned against the
    roll, no filled horizon so the video shows through; the vehicle's symbol in yellow."""
    cx, cy = area.center().x(), area.center().y()
    px_per_deg = area.height() / 2 / (LADDER_SPAN_DEG * 1.6)
    if _finite(roll, pitch):
        p.save()
        p.translate(cx, cy)
        p.rotate(-math.degrees(roll))  # the horizon turns against the vehicle's roll
        y0 = math.degrees(pitch) * px_per_deg  # nose up: the horizon moves down
        half_w = area.width() * 0.18
        p.setPen(QtGui.QPen(TEXT, 2))
        p.drawLine(QtCore.QPointF(-half_w * 1.6, y0), QtCore.QPointF(-half_w * 0.5, y0))
        p.drawLine(QtCore.QPointF(half_w * 0.5, y0), QtCore.QPointF(half_w * 1.6, y0))
        p.setPen(QtGui.QPen(TEXT, 1))
        first = int(math.floor((math.degrees(pitch) - LADDER_SPAN_DEG) / 10) * 10)
        for deg in range(first, first + int(2 * LADDER_SPAN_DEG) + 20, 10):
            if deg == 0 or not -90 <= deg <= 90:
                continue
            y = y0 - deg * px_per_deg
            if abs(y) > LADDER_SPAN_DEG * px_per_deg:
                continue
            half = half_w * (0.5 if deg % 20 == 0 else 0.3)
            p.drawLine(QtCore.QPointF(-half, y), QtCore.QPointF(-half * 0.35, y))
            p.drawLine(QtCore.QPointF(half * 0.35, y), QtCore.QPointF(half, y))
            p.drawText(QtCore.QPointF(half + 4, y + 4), f"{deg}")
        p.restore()
    pen = QtGui.QPen(SYMBOL, 3)
    pen.setCapStyle(QtCore.Qt.PenCapStyle.RoundCap)
    p.setPen(pen)
    s = min(area.width(), area.height()) * 0.08
    p.drawLine(QtCore.QPointF(cx - 2 * s, cy), QtCore.QPointF(cx - s, cy))
    p.drawLine(QtCore.QPointF(cx - s, cy), QtCore.QPointF(cx - s / 2, cy + s / 2))
    p.drawLine(QtCore.QPointF(cx + 2 * s, cy), QtCore.QPointF(cx + s, cy))
    p.drawLine(QtCore.QPointF(cx + s, cy), QtCore.QPointF(cx + s / 2, cy + s / 2))


class HudFonts:
    """The HUD's fonts, made once per view (making a QFont per paint costs)."""

    def __init__(self, base: QtGui.QFont) -> None:
        def font(points: float, bold: bool) -> QtGui.QFont:
            f = QtGui.QFont(base)
            f.setPointSizeF(points)
            f.setBold(bold)
            return f

        self.small, self.big = font(9, False), font(13, True)
        self.leak, self.headline = font(22, True), font(28, True)


def draw_hud(p: QtGui.QPainter, area: QtCore.QRectF, hud: HudState, fonts: HudFonts) -> None:
    """The HUD (module docstring) inside ``area``, px."""
    a = QtCore.QRectF(area)
    Align = QtCore.Qt.AlignmentFlag
    p.save()
    p.setClipRect(a)  # the tape's ticks and the ladder stay on the picture
    p.save()
    p.translate(a.x(), a.y())
    tape_h = 26.0
    p.setFont(fonts.small)
    draw_heading_tape(p, a.width(), tape_h, hud.yaw, hud.yaw_ref, TAPE_FILL)
    p.restore()
    inner = a.adjusted(8, tape_h + 4, -8, -6)
    draw_pitch_ladder(p, a, hud.roll, hud.pitch)
    line = 22.0
    left, right = Align.AlignLeft | Align.AlignTop, Align.AlignRight | Align.AlignTop
    p.setFont(fonts.big)
    _text(p, QtCore.QRectF(inner.x(), inner.y(), inner.width(), line), left, hud.mode)
    _text(p, QtCore.QRectF(inner.x(), inner.y(), inner.width(), line), right, hud.depth)
    p.setFont(fonts.small)
    _text(p, QtCore.QRectF(inner.x(), inner.y() + line, inner.width(), line), right,
          hud.depth_rate)
    if hud.armed:
        p.setFont(fonts.big if hud.armed == "ARMED" else fonts.small)
        _text(p, QtCore.QRectF(inner.x(), inner.y() + line, inner.width(), line), left,
              hud.armed, AMBER if hud.armed == "ARMED" else TEXT)
    if hud.link:
        p.setFont(fonts.big)
        _text(p, QtCore.QRectF(inner.x(), inner.y() + 2 * line, inner.width(), line), left,
              hud.link, ALERT)
    p.setFont(fonts.big)
    bottom = QtCore.QRectF(inner.x(), inner.bottom() - line, inner.width(), line)
    _text(p, bottom, Align.AlignLeft | Align.AlignBottom, hud.lamps)
    _text(p, bottom, Align.AlignRight | Align.AlignBottom, hud.battery,
          ALERT if hud.battery_low else TEXT)
    if hud.leak:  # prominent: a red band across the upper middle, not a corner word
        band = QtCore.QRectF(a.x() + a.width() * 0.2, a.y() + a.height() * 0.22,
                             a.width() * 0.6, 44)
        p.fillRect(band, LEAK_FILL)
        p.setFont(fonts.leak)
        p.setPen(QtGui.QColor("white"))
        p.drawText(band, Align.AlignCenter, "LEAK")
    p.restore()


# ---- the views --------------------------------------------------------------------------

class VideoView(QtWidgets.QWidget):
    """One picture of the video with its HUD (module docstring).  :meth:`show_state` gives it
    what to draw and repaints only when that changed."""

    def __init__(self, parent: QtWidgets.QWidget | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(parent)
        self.setAttribute(QtCore.Qt.WidgetAttribute.WA_OpaquePaintEvent)  # it fills every pixel
        self.setMinimumSize(160, 120)  # small: the splitter around it keeps its sizes
        self.setSizePolicy(QtWidgets.QSizePolicy.Policy.Expanding,
                           QtWidgets.QSizePolicy.Policy.Expanding)
        self.clock = clock
        self.image: QtGui.QImage | None = None
        self._rgb: np.ndarray | None = None  #: the array the image wraps: kept alive with it
        self.index: int | None = None  #: VideoFrame.index of the image
        self.hud: HudState | None = None
        self.status = VideoStatus("none", "")
        self.paints = 0  #: paint events so far (tests and the bench count them)
        self._asked_s = -math.inf  #: when the last repaint was asked for, s (clock)
        self._fonts = HudFonts(self.font())

    def show_state(self, frame, hud: HudState | None, status: VideoStatus) -> bool:
        """Draw ``frame`` (a VideoFrame or None), ``hud`` and ``status``; return whether a
        repaint was asked for."""
        new_frame = frame is not None and frame.index != self.index
        if new_frame:
            self._wrap(frame)
        now = self.clock()
        due = (new_frame or status != self.status
               or (hud != self.hud and now - self._asked_s >= HUD_ONLY_PERIOD_S))
        if not due:
            return False
        self.hud, self.status, self._asked_s = hud, status, now
        self.update()
        return True

    def clear(self) -> None:
        """Forget the picture (a new source)."""
        self.image, self._rgb, self.index = None, None, None
        self.update()

    def _wrap(self, frame) -> None:
        rgb = frame.rgb
        if not (rgb.dtype == np.uint8 and rgb.ndim == 3 and rgb.shape[2] == 3
                and rgb.flags.c_contiguous):
            rgb = np.ascontiguousarray(rgb[..., :3], dtype=np.uint8)  # odd frames only
        h, w = rgb.shape[:2]
        # Wrapped, not copied, from the decoder's buffer (self._rgb keeps it alive while the
        # wrap exists); then one conversion inside Qt to RGB32 (0.05 ms at 320×240), because a
        # scaled draw from RGB32 costs a quarter of one from RGB888.
        wrapped = QtGui.QImage(rgb.data, w, h, 3 * w, QtGui.QImage.Format.Format_RGB888)
        self._rgb, self.index = rgb, frame.index
        self.image = wrapped.convertToFormat(QtGui.QImage.Format.Format_RGB32)

    def paintEvent(self, event: QtGui.QPaintEvent) -> None:  # noqa: N802 - Qt's name
        self.paints += 1
        p = QtGui.QPainter(self)
        area = QtCore.QRectF(self.rect())
        p.fillRect(area, QtGui.QColor(8, 12, 16))
        Align = QtCore.Qt.AlignmentFlag
        hud_area = area
        if self.image is not None:
            target = fit_rect(self.image.width(), self.image.height(), area)
            grow = target.width() * target.height() / max(1, self.image.width()
                                                         * self.image.height())
            p.setRenderHint(QtGui.QPainter.RenderHint.SmoothPixmapTransform,
                            grow <= SMOOTH_MAX_AREA)
            p.drawImage(target, self.image)
            hud_area = target
            if self.status.kind == "stopped":  # the last picture, dimmed: it is old
                p.fillRect(target, QtGui.QColor(0, 0, 0, 150))
        p.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing)
        if self.hud is not None:
            draw_hud(p, hud_area, self.hud, self._fonts)
        st = self.status
        if st.kind == "stopped":
            p.setFont(self._fonts.headline)
            _text(p, area.adjusted(0, 0, 0, -40), Align.AlignCenter, NO_VIDEO, ALERT)
            p.setFont(self._fonts.small)
            _text(p, area.adjusted(10, 40, -10, 0), Align.AlignCenter, st.text)
        elif st.text:
            p.setFont(self._fonts.small)
            line = p.fontMetrics().elidedText(st.text, QtCore.Qt.TextElideMode.ElideRight,
                                              int(area.width()) - 20)
            _text(p, area.adjusted(10, 0, -10, 0), Align.AlignCenter, line)
        p.end()


class VideoPane(QtWidgets.QWidget):
    """A tab's Video page: the view over the vehicle's stream, what it is, the pilot view's
    button.  :class:`VideoSources` gives it a receiver (:meth:`attach`); the tab calls
    :meth:`frame` on every frame tick while it is on screen.

    Parameters
    ----------
    state : VehicleState
        For the HUD, and for the status-log line when the receiver reports a problem.
    live : bool
        False for a tlog playback's tab: its video, if any, is the recording beside the tlog
        (:mod:`gcs.recording`), and :attr:`clock` is the playback's.
    """

    first_frame = QtCore.Signal()  #: the first frame of a source has arrived

    def __init__(self, state: VehicleState, live: bool = True,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.state, self.live = state, live
        self.view = VideoView()
        self.mirror: VideoView | None = None  #: the pilot view's, while it shows this vehicle
        self.source: str | None = None
        self.receiver = None
        self.problem: str | None = None  #: why there is no receiver ("unavailable", a bad uri)
        self.clock: Callable[[], float] = time.time  #: the clock of VideoFrame.t_received_s
        self.status = VideoStatus("none", "")
        self._said_problem: tuple[str, int] | None = None
        self._got_first = False
        self.label = QtWidgets.QLabel()
        self.label.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored,
                                 QtWidgets.QSizePolicy.Policy.Fixed)  # a long text never widens
        self.label.setStyleSheet("color: #555")
        self.pilot_button = QtWidgets.QPushButton(f"Pilot view ({PILOT_KEY})")
        self.pilot_button.setToolTip("The video and its HUD over the whole window, with the "
                                     f"alarms; {PILOT_KEY} or Esc comes back")
        row = QtWidgets.QHBoxLayout()
        row.setContentsMargins(2, 0, 2, 0)
        row.addWidget(self.label, 1)
        row.addWidget(self.pilot_button)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(2)
        lay.addWidget(self.view, 1)
        lay.addLayout(row)
        self._say_source()

    def attach(self, source: str | None, receiver, problem: str | None = None) -> None:
        """Show ``receiver`` (reading ``source``), or nothing with ``problem`` (one line)."""
        self.source, self.receiver, self.problem = source, receiver, problem
        self._got_first = False
        self._said_problem = None
        self.view.clear()
        if self.mirror is not None:
            self.mirror.clear()
        self._say_source()
        self.status = self.current_status(None)
        if problem:
            self._note(problem)

    def _say_source(self) -> None:
        text = f"video: {self.source}" if self.source else "video: no source"
        if self.label.text() != text:
            self.label.setText(text)

    def _note(self, problem: str) -> None:
        # Once per problem in the status log; again after a playback's rewind cleared it.
        key = (problem, getattr(self.state, "generation", 0))
        if key != self._said_problem:
            self._said_problem = key
            self.state.note(self.state.t_last_s or 0.0, problem, mavlink.MAV_SEVERITY_WARNING)

    def current_status(self, frame, now_s: float | None = None) -> VideoStatus:
        """What to say about the stream, given the receiver's newest ``frame`` (or None) at
        session time ``now_s`` (s; None: no grace after a stall of the station)."""
        if self._stood_still_through(frame, now_s) and self.status.kind in ("live", "waiting"):
            return self.status  # the station just stood still: what came meanwhile is due
        if self.problem:
            self._note(self.problem)
        if self.receiver is None:
            if self.problem:
                return VideoStatus("none", self.problem)
            if not self.live:
                return VideoStatus("none", "no video in a tlog playback")
            return VideoStatus("none", "no video: no camera heard (rov gcs --video udp:PORT or "
                                       "/dev/videoN gives one)")
        problem = getattr(self.receiver, "problem", None)
        if problem:
            self._note(f"video {self.source}: {problem}")
        if frame is None:
            return VideoStatus("waiting", f"waiting for video on {self.source}"
                               + (f" — {problem}" if problem else ""))
        age_s = self.clock() - frame.t_received_s
        if age_s > NO_VIDEO_S:
            return VideoStatus("stopped", f"nothing from {self.source} for {age_s:.0f} s"
                               + (f" — {problem}" if problem else ""))
        return VideoStatus("live", "")

    def _stood_still_through(self, frame, now_s: float | None) -> bool:
        """Whether the station stood still up to less than NO_VIDEO_S before ``now_s``
        (session s) while this stream was live: its frames then came up to when it began
        (within half of NO_VIDEO_S, a few frames)."""
        state = self.state
        if now_s is None or now_s - state.station_stood_s > NO_VIDEO_S:
            return False
        if frame is None:
            return True
        received_s = now_s - (self.clock() - frame.t_received_s)  # on the session's clock
        return received_s >= state.station_stood_from_s - NO_VIDEO_S / 2

    def frame(self, now_s: float) -> None:
        """Take the receiver's newest frame and repaint the views on screen if anything
        changed (frame tick; ``now_s`` is session time, s, for the HUD)."""
        frame = self.receiver.latest() if self.receiver is not None else None
        if frame is not None and not self._got_first:
            self._got_first = True
            self.first_frame.emit()
        self.status = self.current_status(frame, now_s)
        views = [v for v in (self.view, self.mirror) if v is not None and v.isVisible()]
        if not views:
            return
        hud = hud_state(self.state, now_s)
        for v in views:
            v.show_state(frame, hud, self.status)

    def close_receiver(self) -> None:
        """Close the receiver (the window closes, or the source changes)."""
        if self.receiver is not None:
            try:
                self.receiver.close()
            except Exception:  # noqa: BLE001 - a decoder's trouble must not stop the station
                pass
            self.receiver = None


# ---- where the video comes from ---------------------------------------------------------

def default_receiver_factory(source: str):
    """:class:`video.receiver.VideoReceiver` for ``source``, imported only now: the
    station runs without PyAV, and says so in the pane (ImportError)."""
    from video.receiver import VideoReceiver

    return VideoReceiver(source)


class VideoSources:
    """Each live vehicle's video source (module docstring), one per window.

    Parameters
    ----------
    endpoint : rovlink.endpoint.Endpoint
        The station's MAVLink endpoint, for the camera requests.
    given : dict
        System id → source from ``rov gcs --video`` (:func:`gcs.camera.parse_video`).
    discover : bool
        Ask the vehicles' cameras where they stream (``--no-video-discovery`` turns it off).
    factory : callable, optional
        ``factory(source)`` → a receiver; :func:`default_receiver_factory` by default (tests
        pass a fake).
    on_open : callable, optional
        ``on_open(sysid, receiver)`` after each receiver opened (the recorder of ``rov gcs
        --tlog`` listens to it: :class:`gcs.recording.VideoRecorders`).
    """

    def __init__(self, endpoint, given: dict[int, str] | None = None, discover: bool = True,
                 factory: Callable[[str], object] | None = None,
                 on_open: Callable[[int, object], None] | None = None) -> None:
        self.finder = CameraFinder(endpoint)
        self.given = dict(given or {})
        self.discover = discover
        self.factory = factory or default_receiver_factory
        self.on_open = on_open
        self._chosen: dict[int, tuple[str | None, str | None]] = {}
        self._panes: dict[int, VideoPane] = {}

    def poll(self, tabs: Iterable, now_s: float) -> None:
        """Ask cameras, and (re)open a live tab's receiver when its source changes (slow
        tick).  ``tabs`` are :class:`gcs.tab.VehicleTab`."""
        live = [t for t in tabs if t.live]
        if self.discover:
            self.finder.poll([t.state for t in live], now_s)
        for tab in live:
            source, problem = self.given.get(tab.sysid), None
            if source is None and self.discover:
                source, problem = self.finder.discovered(tab.state)
            if self._chosen.get(tab.sysid) == (source, problem):
                continue
            self._chosen[tab.sysid] = (source, problem)
            pane = tab.video
            self._panes[tab.sysid] = pane
            pane.close_receiver()
            receiver = None
            if source is not None:
                receiver, problem = self._open(source)
                if receiver is not None and self.on_open is not None:
                    self.on_open(tab.sysid, receiver)
            pane.attach(source, receiver, problem)

    def _open(self, source: str) -> tuple[object | None, str | None]:
        try:
            return self.factory(source), None
        except ImportError as e:
            return None, f"video unavailable: {e} (pip install av)"
        except Exception as e:  # noqa: BLE001 - the interface says it never raises; if it does
            return None, f"video: cannot open {source}: {type(e).__name__}: {e}"

    def close(self) -> None:
        """Close every receiver."""
        for pane in self._panes.values():
            pane.close_receiver()


# ---- the pilot view ---------------------------------------------------------------------

class PilotView(QtWidgets.QWidget):
    """The video of the vehicle on screen over the whole window, under the alarm band
    (module docstring).  F11 or the pane's button enters, F11 or Esc leaves.

    It is laid over the window's central widget below the band rather than swapped in: the
    tabs stay as they are underneath (nothing re-lays them out), the toolbars and the status
    bar are hidden meanwhile and shown again on leaving, and the window keeps its size, so the
    controls come back exactly where they were.  The on-screen sticks, if chosen, stay: they are
    the pilot's input.

    Parameters
    ----------
    window : gcs.app.MainWindow
    """

    def __init__(self, window) -> None:
        central = window.centralWidget()
        super().__init__(central)
        self.window_ = window
        self.setAutoFillBackground(True)
        self.setFocusPolicy(QtCore.Qt.FocusPolicy.StrongFocus)  # keys are not left to a field
        self.view = VideoView()
        self.back_button = QtWidgets.QPushButton(f"Back ({PILOT_KEY} / Esc)")
        self.back_button.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)
        self.back_button.clicked.connect(self.leave)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(0)
        lay.addWidget(self.view, 1)
        row = QtWidgets.QHBoxLayout()
        row.addStretch(1)
        row.addWidget(self.back_button)
        lay.addLayout(row)
        self.active = False
        self.pane: VideoPane | None = None
        self._hidden: list[QtWidgets.QWidget] = []
        self._focus: QtWidgets.QWidget | None = None
        self.toggle_key = QtGui.QShortcut(QtGui.QKeySequence(PILOT_KEY), window)
        self.toggle_key.activated.connect(self.toggle)
        self.escape_key = QtGui.QShortcut(QtGui.QKeySequence("Esc"), window)
        self.escape_key.activated.connect(self.leave)
        self.escape_key.setEnabled(False)  # Esc is everyone else's while the view is closed
        central.installEventFilter(self)
        window.banner.installEventFilter(self)
        self.hide()

    def eventFilter(self, watched, event) -> bool:  # noqa: N802 - Qt's name
        if self.active and event.type() in (QtCore.QEvent.Type.Resize, QtCore.QEvent.Type.Move):
            self._place()
        return False

    def _place(self) -> None:
        central, banner = self.parentWidget(), self.window_.banner
        top = banner.geometry().bottom() + 3
        self.setGeometry(0, top, central.width(), max(0, central.height() - top))

    def toggle(self) -> None:
        """Enter or leave."""
        if self.active:
            self.leave()
        else:
            self.enter()

    def enter(self) -> None:
        """Show the video of the tab on screen over the window (nothing without a tab)."""
        tab = self.window_.current_tab()
        if self.active or tab is None:
            return
        w = self.window_
        self._focus = QtWidgets.QApplication.focusWidget()
        bars = [b for b in w.findChildren(QtWidgets.QToolBar) if b.isVisible()]
        self._hidden = [*bars, *([w.statusBar()] if w.statusBar().isVisible() else [])]
        for bar in self._hidden:
            bar.hide()
        self.active = True
        self.pane = tab.video
        self.pane.mirror = self.view
        self.view.clear()
        self._place()
        self.show()
        self.raise_()
        self.setFocus()
        self.escape_key.setEnabled(True)
        self.frame(w.link.now())

    def leave(self) -> None:
        """Back to the station as it was."""
        if not self.active:
            return
        self.active = False
        self.escape_key.setEnabled(False)
        if self.pane is not None:
            self.pane.mirror = None
            self.pane = None
        self.hide()
        for bar in self._hidden:
            bar.show()
        self._hidden = []
        if self._focus is not None:
            try:
                self._focus.setFocus()
            except RuntimeError:  # the widget is gone (its tab was closed)
                pass
            self._focus = None

    def frame(self, now_s: float) -> None:
        """Paint the video if it changed (the window's frame tick, while active)."""
        tab = self.window_.current_tab()
        if tab is None:  # its tab was closed (a tlog's): back to the station
            self.pane = None
            self.leave()
            return
        if tab.video is not self.pane:  # another tab came on screen underneath
            if self.pane is not None:
                try:
                    self.pane.mirror = None
                except RuntimeError:  # that tab's widgets are gone
                    pass
            self.pane = tab.video
            self.pane.mirror = self.view
            self.view.clear()
        self.pane.frame(now_s)
