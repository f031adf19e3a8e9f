"""The attitude indicator (an aircraft-style HUD) and the depth gauge, drawn with QPainter.

Both take values in SI (rad, m) and draw in degrees and metres.  They only repaint when
:meth:`set_state` is given something new, so they cost nothing while the vehicle is quiet.
"""

from __future__ import annotations

import math

from PySide6 import QtCore, QtGui, QtWidgets

SKY = QtGui.QColor(56, 132, 196)
GROUND = QtGui.QColor(122, 86, 48)
SYMBOL = QtGui.QColor(255, 214, 0)
REF = QtGui.QColor(0, 230, 230)
WATER_TOP = QtGui.QColor(90, 170, 220)
WATER_DEEP = QtGui.QColor(10, 40, 90)
VISIBLE_PITCH_DEG = 35.0  #: half the pitch span visible across the indicator's radius


def _finite(*values: float) -> bool:
    return all(v is not None and math.isfinite(v) for v in values)


def heading_deg(yaw: float) -> float:
    """A yaw (rad) as the heading the station shows, in [0, 360) to a tenth of a degree:
    359.96° is 0.0 (never 360.0), -90° is 270.0."""
    return round(math.degrees(yaw) % 360.0, 1) % 360.0


def heading_text(yaw: float | None) -> str:
    """A yaw (rad) written as every heading in the station is: ``000.0`` to ``359.9`` (the
    tape, the HUD over the video, the numbers), or "—" when unknown."""
    if yaw is None or not math.isfinite(yaw):
        return "—"
    return f"{heading_deg(yaw):05.1f}"


class AttitudeIndicator(QtWidgets.QWidget):
    """Horizon with roll scale and pitch ladder, a heading tape, and the references in cyan."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.setMinimumSize(200, 200)
        self.setAttribute(QtCore.Qt.WidgetAttribute.WA_OpaquePaintEvent)  # it fills every pixel
        self.setSizePolicy(QtWidgets.QSizePolicy.Policy.Expanding,
                           QtWidgets.QSizePolicy.Policy.Expanding)
        self.roll = self.pitch = self.yaw = math.nan  #: rad
        self.pitch_ref: float | None = None  #: rad
        self.yaw_ref: float | None = None  #: rad
        self.caption = ""  #: mode and arming, drawn at the bottom
        self._font = QtGui.QFont(self.font())
        self._font.setPointSizeF(8.5)

    def set_state(self, roll: float, pitch: float, yaw: float, pitch_ref: float | None = None,
                  yaw_ref: float | None = None, caption: str = "") -> None:
        """Show roll, pitch, yaw and the references (rad); repaint only if something changed."""
        new = (roll, pitch, yaw, pitch_ref, yaw_ref, caption)
        if new != (self.roll, self.pitch, self.yaw, self.pitch_ref, self.yaw_ref, self.caption):
            self.roll, self.pitch, self.yaw, self.pitch_ref, self.yaw_ref, self.caption = new
            self.update()

    def sizeHint(self) -> QtCore.QSize:  # noqa: N802 - Qt's name
        return QtCore.QSize(260, 280)

    def paintEvent(self, event: QtGui.QPaintEvent) -> None:  # noqa: N802 - Qt's name
        p = QtGui.QPainter(self)
        p.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing)
        p.setFont(self._font)
        w, h = self.width(), self.height()
        p.fillRect(self.rect(), QtGui.QColor(24, 24, 28))
        tape_h = 32
        radius = max(40.0, min(w, h - tape_h - 18) / 2 - 4)
        cx, cy = w / 2, tape_h + 4 + radius
        ok = _finite(self.roll, self.pitch)
        self._horizon(p, cx, cy, radius, ok)
        self._roll_scale(p, cx, cy, radius, ok)
        self._symbol(p, cx, cy, radius)
        self._heading_tape(p, w, tape_h)
        p.setPen(QtGui.QColor(230, 230, 230))
        if ok:
            roll, pitch = math.degrees(self.roll), math.degrees(self.pitch)
            text = f"roll {roll:+5.1f}°   pitch {pitch:+5.1f}°"
        else:
            text = "NO ATTITUDE DATA"
        p.drawText(QtCore.QRectF(0, h - 16, w, 16), QtCore.Qt.AlignmentFlag.AlignCenter, text)
        if self.caption:  # in the corner below the disc, clear of the roll scale
            p.drawText(QtCore.QRectF(4, h - 34, w - 8, 16), QtCore.Qt.AlignmentFlag.AlignLeft,
                       self.caption)
        p.end()

    def _horizon(self, p: QtGui.QPainter, cx: float, cy: float, r: float, ok: bool) -> None:
        p.save()
        p.translate(cx, cy)
        disc = QtCore.QRectF(-r, -r, 2 * r, 2 * r)
        p.setPen(QtCore.Qt.PenStyle.NoPen)
        if not ok:
            p.setBrush(QtGui.QColor(70, 70, 70))
            p.drawEllipse(disc)
            p.restore()
            return
        px_per_deg = r / VISIBLE_PITCH_DEG
        p.rotate(-math.degrees(self.roll))  # the horizon turns against the vehicle's roll
        y0 = math.degrees(self.pitch) * px_per_deg  # nose up: the horizon moves down
        # Sky disc, then the ground as the chord below the horizon line y = y0 (Qt's y is
        # down, its angles counter-clockwise): cheaper than clipping rectangles to a circle.
        p.setBrush(SKY)
        p.drawEllipse(disc)
        alpha = math.degrees(math.asin(max(-1.0, min(1.0, -y0 / r))))
        p.setBrush(GROUND)
        p.drawChord(disc, int((180.0 - alpha) * 16), int((180.0 + 2 * alpha) * 16))
        half_chord = math.sqrt(max(0.0, r * r - y0 * y0))
        p.setPen(QtGui.QPen(QtGui.QColor("white"), 2))
        p.drawLine(QtCore.QPointF(-half_chord, y0), QtCore.QPointF(half_chord, y0))
        p.setPen(QtGui.QPen(QtGui.QColor("white"), 1))
        for deg in range(-80, 90, 10):
            y = y0 - deg * px_per_deg
            half = r * (0.28 if deg % 20 == 0 else 0.14)
            if deg == 0 or abs(y) > 0.8 * r:  # the ladder only inside the disc
                continue
            p.drawLine(QtCore.QPointF(-half, y), QtCore.QPointF(half, y))
            if deg % 20 == 0:
                p.drawText(QtCore.QPointF(half + 4, y + 4), f"{deg}")
        if self.pitch_ref is not None and math.isfinite(self.pitch_ref):
            y = y0 - math.degrees(self.pitch_ref) * px_per_deg
            if abs(y) < 0.8 * r:
                p.setPen(QtGui.QPen(REF, 3))
                p.drawLine(QtCore.QPointF(-r * 0.45, y), QtCore.QPointF(-r * 0.32, y))
                p.drawLine(QtCore.QPointF(r * 0.32, y), QtCore.QPointF(r * 0.45, y))
        p.restore()
        p.setPen(QtGui.QPen(QtGui.QColor(200, 200, 200), 2))
        p.setBrush(QtCore.Qt.BrushStyle.NoBrush)
        p.drawEllipse(QtCore.QPointF(cx, cy), r, r)

    def _roll_scale(self, p: QtGui.QPainter, cx: float, cy: float, r: float, ok: bool) -> None:
        p.save()
        p.translate(cx, cy)
        p.setPen(QtGui.QPen(QtGui.QColor("white"), 2))
        for deg in (-60, -45, -30, -20, -10, 0, 10, 20, 30, 45, 60):
            a = math.radians(deg - 90)
            inner = r * (0.86 if deg % 30 == 0 else 0.91)
            p.drawLine(QtCore.QPointF(inner * math.cos(a), inner * math.sin(a)),
                       QtCore.QPointF(r * math.cos(a), r * math.sin(a)))
        if ok:
            p.rotate(-math.degrees(self.roll))
            tri = QtGui.QPolygonF([QtCore.QPointF(0, -r * 0.85), QtCore.QPointF(-7, -r * 0.74),
                                   QtCore.QPointF(7, -r * 0.74)])
            p.setBrush(SYMBOL)
            p.setPen(QtCore.Qt.PenStyle.NoPen)
            p.drawPolygon(tri)
        p.restore()

    def _symbol(self, p: QtGui.QPainter, cx: float, cy: float, r: float) -> None:
        pen = QtGui.QPen(SYMBOL, 4)
        pen.setCapStyle(QtCore.Qt.PenCapStyle.RoundCap)
        p.setPen(pen)
        s = r * 0.38
        p.drawLine(QtCore.QPointF(cx - s, cy), QtCore.QPointF(cx - s * 0.35, cy))
        p.drawLine(QtCore.QPointF(cx - s * 0.35, cy), QtCore.QPointF(cx - s * 0.2, cy + s * 0.18))
        p.drawLine(QtCore.QPointF(cx + s * 0.35, cy), QtCore.QPointF(cx + s, cy))
        p.drawLine(QtCore.QPointF(cx + s * 0.35, cy), QtCore.QPointF(cx + s * 0.2, cy + s * 0.18))
        p.drawPoint(QtCore.QPointF(cx, cy))

    def _heading_tape(self, p: QtGui.QPainter, w: float, tape_h: float) -> None:
        draw_heading_tape(p, w, tape_h, self.yaw, self.yaw_ref)


def draw_heading_tape(p: QtGui.QPainter, w: float, tape_h: float, yaw: float,
                      yaw_ref: float | None, background: QtGui.QColor | None = None) -> None:
    """A heading tape across the top ``tape_h`` px of a ``w`` px wide painter: ±60° around
    ``yaw`` (rad, 0 north), the reference ``yaw_ref`` (rad) as a cyan tick.  Shared by the
    attitude indicator and the HUD over the video (there with a translucent ``background``)."""
    p.fillRect(QtCore.QRectF(0, 0, w, tape_h), background or QtGui.QColor(40, 40, 46))
    if not _finite(yaw):
        p.setPen(QtGui.QColor(180, 180, 180))
        p.drawText(QtCore.QRectF(0, 0, w, tape_h), QtCore.Qt.AlignmentFlag.AlignCenter,
                   "heading —")
        return
    yaw_deg = math.degrees(yaw) % 360
    px_per_deg = w / 120.0  # ±60° visible
    p.setPen(QtGui.QPen(QtGui.QColor("white"), 1))
    first = int(math.floor((yaw_deg - 60) / 10) * 10)
    box = QtCore.QRectF(w / 2 - 26, 1, 52, 16)
    for deg in range(first, first + 130, 10):
        x = w / 2 + (deg - yaw_deg) * px_per_deg
        p.drawLine(QtCore.QPointF(x, tape_h - 8), QtCore.QPointF(x, tape_h))
        d = deg % 360
        if d % 30 == 0 and abs(x - w / 2) > 40:  # leave the middle to the heading box
            label = {0: "N", 90: "E", 180: "S", 270: "W"}.get(d, f"{d}")
            p.drawText(QtCore.QRectF(x - 20, 2, 40, 14), QtCore.Qt.AlignmentFlag.AlignCenter,
                       label)
    if yaw_ref is not None and math.isfinite(yaw_ref):
        off = (math.degrees(yaw_ref) - yaw_deg + 180) % 360 - 180
        x = w / 2 + max(-60.0, min(60.0, off)) * px_per_deg
        p.setPen(QtGui.QPen(REF, 3))
        p.drawLine(QtCore.QPointF(x, tape_h - 12), QtCore.QPointF(x, tape_h))
    p.setPen(QtGui.QPen(SYMBOL, 2))
    p.drawLine(QtCore.QPointF(w / 2, box.bottom()), QtCore.QPointF(w / 2, tape_h))
    p.fillRect(box, QtGui.QColor(0, 0, 0))
    p.drawRect(box)
    p.drawText(box, QtCore.Qt.AlignmentFlag.AlignCenter, f"{heading_text(yaw)}°")


class DepthGauge(QtWidgets.QWidget):
    """A vertical depth tape: water from the surface down, the depth pointer, the reference in
    cyan and the depth rate."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.setMinimumSize(90, 200)
        self.setAttribute(QtCore.Qt.WidgetAttribute.WA_OpaquePaintEvent)
        self.depth = self.rate = math.nan  #: m, m/s (down)
        self.ref: float | None = None  #: m
        self.span_m = 4.0  #: depth shown at the bottom of the tape, m (grows to fit)
        self._font = QtGui.QFont(self.font())
        self._font.setPointSizeF(8.5)

    def set_state(self, depth: float, rate: float, ref: float | None) -> None:
        """Show depth (m), depth rate (m/s, + down) and the depth reference (m)."""
        if (depth, rate, ref) != (self.depth, self.rate, self.ref):
            self.depth, self.rate, self.ref = depth, rate, ref
            deepest = max(v for v in (depth, ref or 0.0, 0.0) if math.isfinite(v))
            while deepest > self.span_m * 0.9 and self.span_m < 1000:
                self.span_m *= 2  # grow in steps so the scale does not creep
            self.update()

    def sizeHint(self) -> QtCore.QSize:  # noqa: N802 - Qt's name
        return QtCore.QSize(110, 280)

    def paintEvent(self, event: QtGui.QPaintEvent) -> None:  # noqa: N802 - Qt's name
        p = QtGui.QPainter(self)
        p.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing)
        p.setFont(self._font)
        w, h = self.width(), self.height()
        p.fillRect(self.rect(), QtGui.QColor(24, 24, 28))
        top, bottom = 26.0, h - 34.0
        x0, x1 = 34.0, w - 30.0
        grad = QtGui.QLinearGradient(0, top, 0, bottom)
        grad.setColorAt(0, WATER_TOP)
        grad.setColorAt(1, WATER_DEEP)
        p.fillRect(QtCore.QRectF(x0, top, x1 - x0, bottom - top), grad)
        px_per_m = (bottom - top) / self.span_m
        step = 0.5 if self.span_m <= 4 else 1.0 if self.span_m <= 10 else 5.0
        p.setPen(QtGui.QColor(230, 230, 230))
        n = int(self.span_m / step)
        for i in range(n + 1):
            d = i * step
            y = top + d * px_per_m
            p.drawLine(QtCore.QPointF(x0 - 5, y), QtCore.QPointF(x0, y))
            p.drawText(QtCore.QRectF(0, y - 7, x0 - 6, 14),
                       QtCore.Qt.AlignmentFlag.AlignRight | QtCore.Qt.AlignmentFlag.AlignVCenter,
                       f"{d:g}")
        p.drawText(QtCore.QRectF(0, 4, w, 16), QtCore.Qt.AlignmentFlag.AlignCenter, "depth m")
        if self.ref is not None and math.isfinite(self.ref):
            y = top + min(self.span_m, max(0.0, self.ref)) * px_per_m
            p.setPen(QtGui.QPen(REF, 3))
            p.drawLine(QtCore.QPointF(x0, y), QtCore.QPointF(x1, y))
        if math.isfinite(self.depth):
            y = top + min(self.span_m, max(0.0, self.depth)) * px_per_m
            tri = QtGui.QPolygonF([QtCore.QPointF(x1, y), QtCore.QPointF(x1 + 14, y - 8),
                                   QtCore.QPointF(x1 + 14, y + 8)])
            p.setPen(QtCore.Qt.PenStyle.NoPen)
            p.setBrush(SYMBOL)
            p.drawPolygon(tri)
            p.setPen(QtGui.QPen(SYMBOL, 2))
            p.drawLine(QtCore.QPointF(x0, y), QtCore.QPointF(x1, y))
            text = f"{self.depth:.2f} m"
            if math.isfinite(self.rate):
                arrow = "↓" if self.rate > 0.02 else "↑" if self.rate < -0.02 else "·"
                text += f"\n{arrow} {abs(self.rate):.2f} m/s"
        else:
            text = "no depth"
        p.setPen(QtGui.QColor("white"))
        p.drawText(QtCore.QRectF(0, bottom + 2, w, 32), QtCore.Qt.AlignmentFlag.AlignCenter, text)
        p.end()
