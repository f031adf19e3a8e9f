"""Live plots (pyqtgraph): depth, roll and pitch, yaw, motor codes and rates, each against its
reference where there is one, over a selectable time window.

Kept cheap enough for ≥ 30 fps at 50 Hz telemetry (``bench/gcs_load.py`` measures it):

- all five plots live in one :class:`pyqtgraph.GraphicsLayoutWidget`, so a frame is one paint;
- the x axis is time *relative to now* (−window … 0 s) and fixed, so the axes do not have to be
  re-laid out every frame as they would when scrolling absolute time;
- the y ranges are chosen by this module twice a second with some hysteresis, instead of
  pyqtgraph's auto-range on every frame; after a jump in time (a playback seek, when a paused
  playback draws just one frame) or a reset of the state they are fitted at once, with no
  hysteresis, so they are those of the data shown and not of what was shown before;
- curves are :class:`TraceItem`, a minimal streaming curve: one QPainterPath built by
  :func:`pyqtgraph.arrayToQPath` from views of the ring buffers, decimated to about two points
  per pixel column (min and max of each column, so spikes stay visible), and a bounding rect
  that is simply the view — none of :class:`pyqtgraph.PlotCurveItem`'s per-frame bounds and
  NaN bookkeeping, which at 15 curves × 33 fps cost more than the drawing;
- the axes, grids and legends do not change from frame to frame, so Qt caches each as a pixmap
  (``DeviceCoordinateCache``) instead of drawing their text again every frame;
- :meth:`PlotPanel.refresh` is called by the window's frame timer, never per message, and only
  for the tab on screen.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from gcs.ringbuffer import RingBuffer
from gcs.vehicle import VehicleState
from rovlink.protocol import MOTOR_NAMES

WINDOWS_S = (10, 30, 60, 120, 300)  #: selectable time windows, s
DEFAULT_WINDOW_S = 30
YRANGE_PERIOD_S = 0.5  #: how often the y ranges are reconsidered, s
JUMP_S = 1.0  #: a time that moves more than this between two frames has jumped (a seek), s
GAP_S = 1.0  #: a pause longer than this in a series breaks its line (no line across a gap), s
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e")
REF_COLOUR = "#00a0a0"

pg.setConfigOptions(antialias=False, background="w", foreground="#333333")


class TraceItem(pg.GraphicsObject):
    """A streaming curve: a path, a pen, and the view as its bounds (module docstring).

    Parameters
    ----------
    pen : QPen
        Drawn cosmetic (constant width on screen).
    """

    def __init__(self, pen) -> None:
        super().__init__()
        self.pen = pg.mkPen(pen)
        self.pen.setCosmetic(True)
        self.path = QtGui.QPainterPath()
        self.points = 0  #: points in the path now
        self.breaks = 0  #: where the path is broken now (gaps, wraps)
        self._bounds = QtCore.QRectF()

    def setData(self, x: np.ndarray, y: np.ndarray, connect="all") -> None:  # noqa: N802
        """Replace the curve with ``(x, y)``; ``connect`` as :func:`pyqtgraph.arrayToQPath`."""
        self.points = len(x)
        self.breaks = 0 if isinstance(connect, str) else int(len(connect) - 1
                                                              - np.count_nonzero(connect[:-1]))
        if self.points < 2:
            self.path = QtGui.QPainterPath()
        else:
            if isinstance(connect, str) and not np.isfinite(y).all():
                connect = "finite"  # break the line at gaps (NaN); the common case needs no scan
            self.path = pg.arrayToQPath(x, y, connect=connect)
        self.update()

    def viewRangeChanged(self) -> None:  # noqa: N802 - pyqtgraph's name
        self.prepareGeometryChange()
        self._bounds = QtCore.QRectF()

    def boundingRect(self) -> QtCore.QRectF:  # noqa: N802 - Qt's name
        if self._bounds.isNull():
            vb = self.getViewBox()
            self._bounds = vb.viewRect() if vb is not None else QtCore.QRectF()
        return self._bounds

    def paint(self, painter: QtGui.QPainter, *args) -> None:
        painter.setPen(self.pen)
        painter.drawPath(self.path)


@dataclass
class Curve:
    """One line of a plot: which buffer and channel, and how to draw it."""

    name: str
    buffer: RingBuffer
    channel: int
    item: TraceItem
    wraps_deg: bool = False  #: break the line where an angle wraps at ±180°


@dataclass
class Plot:
    """One plot and how its y range is chosen."""

    item: pg.PlotItem
    curves: list[Curve]
    fixed: tuple[float, float] | None = None  #: fixed y range, or None for automatic
    min_span: float = 1.0  #: smallest automatic y span, in the plot's unit


def _descendants(item: QtWidgets.QGraphicsItem) -> list[QtWidgets.QGraphicsItem]:
    out = []
    for child in item.childItems():
        out += [child, *_descendants(child)]
    return out


def decimate(x: np.ndarray, y: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """At most about ``max_points`` points: the min and max of each bucket, in time order.

    Parameters
    ----------
    x, y : ndarray
        Samples in time order.
    max_points : int
        Target number of points (two per bucket).
    """
    n = len(x)
    if n <= max_points or max_points < 4:
        return x, y
    bucket = int(math.ceil(n / (max_points // 2)))
    m = (n // bucket) * bucket
    ys = y[:m].reshape(-1, bucket)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a bucket of NaN (no data) stays NaN
        lo, hi = np.nanmin(ys, axis=1), np.nanmax(ys, axis=1)
    xs = x[:m].reshape(-1, bucket)
    x_out = np.empty(2 * len(lo) + n - m)
    y_out = np.empty_like(x_out)
    x_out[0 : 2 * len(lo) : 2], x_out[1 : 2 * len(lo) : 2] = xs[:, 0], xs[:, -1]
    y_out[0 : 2 * len(lo) : 2], y_out[1 : 2 * len(lo) : 2] = lo, hi
    x_out[2 * len(lo) :], y_out[2 * len(lo) :] = x[m:], y[m:]
    return x_out, y_out


class PlotPanel(QtWidgets.QWidget):
    """The live plots of one vehicle (module docstring).

    Parameters
    ----------
    state : VehicleState
    """

    def __init__(self, state: VehicleState, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.state = state
        self.window_s = float(DEFAULT_WINDOW_S)
        self.frames = 0  #: refreshes drawn (the benchmark reads it to report fps)
        self._next_yrange_s = 0.0
        self._drawn = (state.generation, -math.inf)  #: (state generation, now_s) last drawn
        top = QtWidgets.QHBoxLayout()
        top.addWidget(QtWidgets.QLabel("time window"))
        self.window_box = QtWidgets.QComboBox()
        for w in WINDOWS_S:
            self.window_box.addItem(f"{w} s" if w < 60 else f"{w // 60} min", w)
        self.window_box.setCurrentIndex(WINDOWS_S.index(DEFAULT_WINDOW_S))
        self.window_box.currentIndexChanged.connect(self._window_changed)
        top.addWidget(self.window_box)
        top.addStretch(1)
        self.view = pg.GraphicsLayoutWidget()
        self.view.ci.setSpacing(2)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addLayout(top)
        lay.addWidget(self.view, 1)
        s = state
        self.plots = [
            self._plot(0, "depth", "m", [("depth", s.depth_hist, 0, PALETTE[0], False),
                                         ("depth ref", s.ref_hist, 0, REF_COLOUR, False)],
                       min_span=0.5, invert=True),
            self._plot(1, "roll, pitch", "°", [("roll", s.att_hist, 0, PALETTE[0], False),
                                               ("pitch", s.att_hist, 1, PALETTE[1], False),
                                               ("pitch ref", s.ref_hist, 1, REF_COLOUR, False)],
                       min_span=10.0),
            self._plot(2, "yaw", "°", [("yaw", s.att_hist, 2, PALETTE[0], True),
                                       ("yaw ref", s.ref_hist, 2, REF_COLOUR, True)],
                       min_span=20.0),
            self._plot(3, "motor", "code", [(name, s.motor_hist, i, PALETTE[i], False)
                                            for i, name in enumerate(MOTOR_NAMES)],
                       fixed=(-25.0, 280.0)),
            self._plot(4, "rates", "°/s", [("p", s.att_hist, 3, PALETTE[0], False),
                                           ("q", s.att_hist, 4, PALETTE[1], False),
                                           ("r", s.att_hist, 5, PALETTE[2], False)],
                       min_span=10.0, bottom=True),
        ]

    def _plot(self, row: int, title: str, unit: str, curves, fixed=None, min_span=1.0,
              invert=False, bottom=False) -> Plot:
        item = self.view.addPlot(row=row, col=0)
        item.hideButtons()
        item.setMenuEnabled(False)
        item.disableAutoRange()
        item.showGrid(x=True, y=True, alpha=0.25)
        item.setLabel("left", title, units=None, **{"font-size": "8pt"})
        item.getAxis("left").setWidth(52)
        item.getAxis("left").enableAutoSIPrefix(False)  # metres stay metres: no "(x0.001)"
        item.setXRange(-self.window_s, 0, padding=0)
        item.setMouseEnabled(x=False, y=True)
        if not bottom:
            item.getAxis("bottom").setStyle(showValues=False)
            item.getAxis("bottom").setHeight(6)
        else:
            item.setLabel("bottom", "time, s (0 = now)")
        if invert:
            item.invertY(True)  # deeper is lower on the screen
        if fixed is not None:
            item.setYRange(*fixed, padding=0)
            item.getAxis("left").setTicks([[(0, "0"), (127, "127"), (255, "255")]])
            item.getAxis("left").setStyle(hideOverlappingLabels=False)
        out = []
        for name, buf, ch, colour, wraps in curves:
            pen = pg.mkPen(colour, width=1, style=QtCore.Qt.PenStyle.DashLine
                           if colour == REF_COLOUR else QtCore.Qt.PenStyle.SolidLine)
            c = TraceItem(pen)
            item.addItem(c)
            out.append(Curve(f"{title} {unit}: {name}", buf, ch, c, wraps))
        # The legend is one text item in a column of its own: a pyqtgraph LegendItem is two
        # scene items per curve, and every scene item costs on every frame.
        legend = pg.LabelItem("<br>".join(
            f"<span style='color:{colour}'>{'┅' if colour == REF_COLOUR else '━'} {name}</span>"
            for name, _, _, colour, _ in curves), size="7pt", justify="left")
        self.view.addItem(legend, row=row, col=1)
        cache = QtWidgets.QGraphicsItem.CacheMode.DeviceCoordinateCache
        for static in [legend, *_descendants(legend), item.getAxis("left"),
                       item.getAxis("bottom")]:
            static.setCacheMode(cache)
        item.getAxis("left").setLabel(f"{title} {unit}")
        return Plot(item, out, fixed, min_span)

    def _window_changed(self) -> None:
        self.window_s = float(self.window_box.currentData())
        for plot in self.plots:
            plot.item.setXRange(-self.window_s, 0, padding=0)
        self._next_yrange_s = 0.0

    def set_window(self, window_s: float) -> None:
        """Select the time window, s (one of :data:`WINDOWS_S`)."""
        self.window_box.setCurrentIndex(WINDOWS_S.index(int(window_s)))

    def refresh(self, now_s: float) -> None:
        """Redraw every curve for the window ending at ``now_s`` (session time, s)."""
        t_min = now_s - self.window_s
        width_px = max(100, int(self.view.width()))
        max_points = width_px  # min and max of every second pixel column
        wall = time.monotonic()
        generation, last_now = self._drawn
        # A reset state or a time that went back or leapt (more than a frame timer's stall):
        # what was drawn is of another moment, so fit the y ranges to this one now.
        jumped = (generation != self.state.generation or now_s < last_now
                  or now_s > last_now + JUMP_S)
        self._drawn = (self.state.generation, now_s)
        update_y = jumped or wall >= self._next_yrange_s
        if update_y:
            self._next_yrange_s = wall + YRANGE_PERIOD_S
        # decimation leaves about one point per pixel column: a gap must be wider than a few
        gap_s = max(GAP_S, 4.0 * self.window_s / max_points)
        for plot in self.plots:
            lo, hi = math.inf, -math.inf
            for c in plot.curves:
                t, y = c.buffer.since(t_min)
                yv = y[c.channel]
                x = t - now_s
                x, yv = decimate(x, yv, max_points)
                connect = "all"
                if len(x) > 1:  # a pause in the data (a lost link) and a wrap break the line
                    joined = np.diff(x) < gap_s
                    if c.wraps_deg:
                        joined &= np.abs(np.diff(yv)) < 180.0
                    if not joined.all():
                        connect = np.append(joined, True).astype(np.int32)
                c.item.setData(x, yv, connect=connect)
                if update_y and plot.fixed is None and len(yv):
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", RuntimeWarning)
                        lo = min(lo, float(np.nanmin(yv)))
                        hi = max(hi, float(np.nanmax(yv)))
            if update_y and plot.fixed is None and math.isfinite(lo) and math.isfinite(hi):
                self._set_yrange(plot, lo, hi, exact=jumped)
        self.frames += 1

    @staticmethod
    def _set_yrange(plot: Plot, lo: float, hi: float, exact: bool = False) -> None:
        """Widen or tighten ``plot``'s y range around data from ``lo`` to ``hi`` when it is
        outside the range or the range is much too loose (or always, with ``exact``)."""
        span = max(hi - lo, plot.min_span)
        mid = (hi + lo) / 2
        want = (mid - 0.6 * span, mid + 0.6 * span)
        (cur_lo, cur_hi) = plot.item.viewRange()[1]
        cur_span = cur_hi - cur_lo
        outside = lo < cur_lo or hi > cur_hi
        too_loose = cur_span > 2.5 * (want[1] - want[0])
        if outside or too_loose or exact:
            plot.item.setYRange(*want, padding=0)
