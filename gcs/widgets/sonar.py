"""The SONAR view: what the beams around the vehicle see, seen from above, bow up.

The vehicle's SONAR (``sitl/sonar.py``, and DISTANCE_SENSOR in MAVLink) has eight horizontal
beams 45° apart (orientations YAW_0 … YAW_315) and one looking down (PITCH_270).  Each
horizontal beam is drawn as a sector out to its range, coloured from red (close) to green (far);
a beam that sees nothing within range is drawn faint to the edge.  The beams are only 6° wide,
so the sectors are drawn wider (±20°) for legibility; the numbers are the measured ranges.  The
down beam's range (height above the floor) is written at the bottom.  Ranges older than
:data:`STALE_S` are greyed.

A scanning head (``rov sitl --sonar scanning``; DISTANCE_SENSOR with orientation CUSTOM, its
bearing read from the quaternion: :func:`gcs.sonar_beams.beam_bearing_deg`) is drawn as it
sweeps: each bearing's latest range is a short arc of the beam's width at its range, in the
same colours, for :data:`SCAN_KEEP_S` (a turn takes several seconds, so its hits stay up while
the head goes round).  The bearings are the body's, so a hit seen before the vehicle turned
stays where it was seen, as on a Ping360's own display.  Both heads' ranges can be shown at
once.

Labels never lie on the vehicle symbol or on each other (:meth:`SonarView.label_layout`): the
ring labels sit between two beams and a ring too close to the vehicle goes unlabelled; a beam's
range is written beyond its arc, but never closer to the centre than the vehicle's half
length plus a margin, nor so close that two neighbouring labels 45° apart touch.
"""

from __future__ import annotations

import math

from PySide6 import QtCore, QtGui, QtWidgets

from gcs.sonar_beams import SONAR_BEAMS, SONAR_DOWN, SonarBeam

STALE_S = 2.0  #: ranges older than this are shown grey, s
SCAN_KEEP_S = 15.0  #: a scanning head's ranges are drawn this long, s (two turns of 7.3 s)
SCAN_ARC_MIN_DEG = 2.0  #: a scanning head's range is drawn at least this wide, deg
SECTOR_HALF_DEG = 20.0  #: drawn half-width of a beam, deg (the real beam is ±3°)
SCALES_M = (2.5, 5.0, 10.0, 20.0)  #: display ranges to pick from by clicking
VEHICLE_LENGTH_M = 1.85  #: drawn to scale when the scale allows
LABEL_GAP_PX = 4.0  #: the least room between a label and the vehicle or another label, px
RING_LABEL_DEG = 22.5  #: ring labels are written along this bearing, between two beams


def _colour(range_m: float) -> QtGui.QColor:
    """Red within 1 m, yellow at 3 m, green beyond 6 m."""
    f = max(0.0, min(1.0, (range_m - 1.0) / 5.0))
    return QtGui.QColor.fromHsvF(0.33 * f, 0.85, 0.95, 0.75)


class SonarView(QtWidgets.QWidget):
    """Polar SONAR display (module docstring).  Click to change the range scale."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.setMinimumSize(160, 160)
        self.setAttribute(QtCore.Qt.WidgetAttribute.WA_OpaquePaintEvent)
        self.beams: dict[int, SonarBeam] = {}
        self.scan: dict[int, SonarBeam] = {}
        self.now_s = 0.0
        self.scale_m = 10.0
        self._stamp: tuple = ()
        self._font = QtGui.QFont(self.font())
        self._font.setPointSizeF(8)
        self.setToolTip("SONAR ranges seen from above, bow up; click to change the scale")

    def set_state(self, beams: dict[int, SonarBeam], now_s: float,
                  scan: dict[int, SonarBeam] | None = None, scan_pings: int = 0) -> None:
        """Show ``beams`` (orientation → latest range) and a scanning head's ``scan``
        (bearing key → latest range; ``scan_pings`` counts its ranges received, so that a new
        one is seen) as of ``now_s`` (s)."""
        stamp = tuple((o, b.t_s, b.t_s < now_s - STALE_S) for o, b in sorted(beams.items()))
        if scan:  # once a second too, so that old hits go
            stamp += (scan_pings, int(now_s))
        if stamp != self._stamp:
            self._stamp = stamp
            self.beams, self.now_s = dict(beams), now_s
            self.scan = dict(scan) if scan else {}
            self.update()

    def mousePressEvent(self, event: QtGui.QMouseEvent) -> None:  # noqa: N802 - Qt's name
        i = SCALES_M.index(self.scale_m) if self.scale_m in SCALES_M else 0
        self.scale_m = SCALES_M[(i + 1) % len(SCALES_M)]
        self.update()

    def sizeHint(self) -> QtCore.QSize:  # noqa: N802 - Qt's name
        return QtCore.QSize(240, 240)

    def paintEvent(self, event: QtGui.QPaintEvent) -> None:  # noqa: N802 - Qt's name
        p = QtGui.QPainter(self)
        p.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing)
        p.setFont(self._font)
        w, h = self.width(), self.height()
        p.fillRect(self.rect(), QtGui.QColor(12, 22, 30))
        cx, cy, r_px, px_per_m = self._geometry()
        # Range rings, every quarter of the scale.
        p.setPen(QtGui.QPen(QtGui.QColor(60, 110, 120), 1))
        for k in range(1, 5):
            rr = r_px * k / 4
            p.drawEllipse(QtCore.QPointF(cx, cy), rr, rr)
        for orientation, yaw_deg in SONAR_BEAMS.items():
            beam = self.beams.get(orientation)
            self._sector(p, cx, cy, r_px, px_per_m, yaw_deg, beam)
        for point, hit in self.scan_points():
            reach = math.hypot(point.x() - cx, point.y() - cy)
            rect = QtCore.QRectF(cx - reach, cy - reach, 2 * reach, 2 * reach)
            width = max(hit.width_deg, SCAN_ARC_MIN_DEG)
            p.setPen(QtGui.QPen(_colour(hit.range_m), 3))
            p.drawArc(rect, int((90.0 - hit.bearing_deg - width / 2) * 16), int(width * 16))
        # The vehicle: a torpedo outline, bow up, to scale if the scale allows.
        p.setPen(QtGui.QPen(QtGui.QColor("white"), 1.5))
        p.setBrush(QtGui.QColor(250, 200, 0))
        body = self.vehicle_rect()
        p.drawRoundedRect(body, body.width() / 2, body.width() / 2)
        for rect, text, kind in self.label_layout():
            p.setPen(QtGui.QColor("white") if kind == "beam" else QtGui.QColor(90, 150, 160))
            p.drawText(rect, QtCore.Qt.AlignmentFlag.AlignCenter, text)
        down = self.beams.get(SONAR_DOWN)
        if down is None:
            text = "SONAR: no data" if not (self.beams or self.scan) else "down: —"
        elif math.isinf(down.range_m):
            text = f"down: nothing within {down.max_m:g} m"
        else:
            text = f"floor {down.range_m:.2f} m below"
        if down is not None and down.t_s < self.now_s - STALE_S:
            text += " (old)"
        p.setPen(QtGui.QColor(220, 220, 220))
        p.drawText(QtCore.QRectF(0, h - 20, w, 18), QtCore.Qt.AlignmentFlag.AlignCenter,
                   f"{text}   [scale {self.scale_m:g} m]")
        p.end()

    def _sector(self, p: QtGui.QPainter, cx: float, cy: float, r_px: float, px_per_m: float,
                yaw_deg: float, beam: SonarBeam | None) -> None:
        if beam is None:
            return
        stale = beam.t_s < self.now_s - STALE_S
        nothing = math.isinf(beam.range_m)
        reach = r_px if nothing else min(r_px, beam.range_m * px_per_m)
        if stale:
            colour = QtGui.QColor(120, 120, 120, 90)
        elif nothing:
            colour = QtGui.QColor(60, 160, 90, 45)
        else:
            colour = _colour(beam.range_m)
        # Qt's angles are counter-clockwise from 3 o'clock; bow up, yaw clockwise.
        start = 90.0 - yaw_deg - SECTOR_HALF_DEG
        rect = QtCore.QRectF(cx - reach, cy - reach, 2 * reach, 2 * reach)
        path = QtGui.QPainterPath(QtCore.QPointF(cx, cy))
        path.arcTo(rect, start, 2 * SECTOR_HALF_DEG)
        path.closeSubpath()
        p.setPen(QtCore.Qt.PenStyle.NoPen)
        p.setBrush(colour)
        p.drawPath(path)
        if not nothing:
            p.setPen(QtGui.QPen(colour.lighter(150), 3))
            p.drawArc(rect, int(start * 16), int(2 * SECTOR_HALF_DEG * 16))

    # ---- geometry (also for tests) ---------------------------------------------------------

    def _geometry(self) -> tuple[float, float, float, float]:
        """Centre x, y, radius of the display (px) and px per metre."""
        w, h = self.width(), self.height()
        r_px = max(30.0, min(w, h - 28) / 2 - 6)
        return w / 2, 6 + r_px, r_px, r_px / self.scale_m

    def scan_points(self) -> list[tuple[QtCore.QPointF, SonarBeam]]:
        """Where each of the scanning head's ranges is drawn (px: the middle of its arc),
        for those younger than :data:`SCAN_KEEP_S` that saw something within the scale."""
        cx, cy, r_px, px_per_m = self._geometry()
        out = []
        for hit in self.scan.values():
            if hit.t_s < self.now_s - SCAN_KEEP_S or not hit.range_m * px_per_m <= r_px:
                continue
            a, reach = math.radians(hit.bearing_deg), hit.range_m * px_per_m
            out.append((QtCore.QPointF(cx + reach * math.sin(a), cy - reach * math.cos(a)), hit))
        return out

    def vehicle_rect(self) -> QtCore.QRectF:
        """Where the vehicle symbol is drawn, px (to scale, at least 14 px long)."""
        cx, cy, _, px_per_m = self._geometry()
        length = max(14.0, VEHICLE_LENGTH_M * px_per_m)
        return QtCore.QRectF(cx - length * 0.1, cy - length / 2, length * 0.2, length)

    def label_layout(self) -> list[tuple[QtCore.QRectF, str, str]]:
        """Every label as (rectangle px, text, "ring" or "beam"), placed so that none lies on
        the vehicle or on another (module docstring)."""
        cx, cy, r_px, px_per_m = self._geometry()
        fm = QtGui.QFontMetricsF(self._font)
        text_h = fm.height()
        # Keep a label's centre at least this far from the centre: past the vehicle's bow or
        # stern (the symbol is long and thin), with half a label and a gap to spare.
        clear_px = self.vehicle_rect().height() / 2 + text_h / 2 + LABEL_GAP_PX

        def box(radius: float, bearing_deg: float, text: str) -> QtCore.QRectF:
            a = math.radians(bearing_deg)
            w = fm.horizontalAdvance(text) + 2
            x, y = cx + radius * math.sin(a), cy - radius * math.cos(a)
            return QtCore.QRectF(x - w / 2, y - text_h / 2, w, text_h)

        out = []
        widest = fm.horizontalAdvance("00.0") + 2
        # Two labels at the same radius 45° apart are 2 r sin 22.5° apart: keep that wider
        # than a label, so near ranges of neighbouring beams do not touch either.
        apart_px = (widest + LABEL_GAP_PX) / (2 * math.sin(math.radians(22.5)))
        for orientation, yaw_deg in SONAR_BEAMS.items():
            beam = self.beams.get(orientation)
            if beam is None or math.isinf(beam.range_m):
                continue
            reach = min(r_px, beam.range_m * px_per_m)
            radius = max(min(r_px - 8, reach + 12), clear_px, apart_px)
            text = f"{beam.range_m:.1f}"
            out.append((box(radius, yaw_deg, text), text, "beam"))
        # The rings' labels give way: to the vehicle (a ring inside its reach goes unlabelled)
        # and to the ranges measured, which matter more.
        for k in range(1, 5):
            rr, text = r_px * k / 4, f"{self.scale_m * k / 4:g}"
            rect = box(rr, RING_LABEL_DEG, text)
            spaced = rect.adjusted(-LABEL_GAP_PX, -LABEL_GAP_PX, LABEL_GAP_PX, LABEL_GAP_PX)
            if rr >= clear_px and not any(spaced.intersects(r) for r, _, _ in out):
                out.append((rect, text, "ring"))
        return out
