"""On-screen sticks: drive with the mouse when there is no gamepad, as QGroundControl's virtual
joystick does.

Two round sticks laid out as the pad's default map (:mod:`gcs.gamepad`): the **left** one is
heave (up: rise) and yaw, the **right** one surge (up: forward) and sway; a narrow third one is
pitch (up: nose up), which a pad has on its triggers.  Drag a knob with the left mouse button;
let go and it springs back to the centre (neutral).  "gain −" and "gain +" are the vehicle's
gain buttons (MANUAL_CONTROL buttons 12 and 11, the pad's d-pad down and up), held while the
mouse holds them.

The window reads :meth:`VirtualSticks.command` and :meth:`VirtualSticks.buttons` on the pad's
path (:meth:`gcs.pilot_input.PilotInput.drive`), so these send exactly what a pad would.
"""

from __future__ import annotations

import math

from PySide6 import QtCore, QtGui, QtWidgets

from gcs.gamepad import PilotCommand
from gcs.keyboard import GAIN_DOWN_BIT, GAIN_UP_BIT

STICK_PX = 120  #: the side of a round stick's square, px


class VirtualStick(QtWidgets.QWidget):
    """One draggable stick: :attr:`x` right +, :attr:`y` up +, each −1…1, within the unit
    circle (one axis only when ``vertical_only``).

    Parameters
    ----------
    name : str
        What it drives, drawn under the knob's ring and named in the tooltip.
    vertical_only : bool
        A one-axis stick (pitch): x stays 0.
    """

    moved = QtCore.Signal(float, float)  #: (x, y) after every change

    def __init__(self, name: str, vertical_only: bool = False,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.name, self.vertical_only = name, vertical_only
        self.x = self.y = 0.0
        self.dragging = False  #: the left button went down on the knob's field and is held
        self.setFixedSize(STICK_PX // 3 if vertical_only else STICK_PX, STICK_PX)
        self.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)  # a click must not take the keys
        self.setToolTip(f"{name}: drag the knob; let go and it springs back to the centre")

    def _radius_px(self) -> float:
        return (min(self.width(), self.height()) if not self.vertical_only
                else self.height()) / 2.0 - 8.0

    def position_at(self, pos: QtCore.QPointF) -> tuple[float, float]:
        """The stick position (x, y) for the mouse at ``pos`` (widget px), clipped to the
        circle (or to −1…1 for a one-axis stick)."""
        r = self._radius_px()
        x = (pos.x() - self.width() / 2.0) / r
        y = -(pos.y() - self.height() / 2.0) / r  # screen y grows downwards
        if self.vertical_only:
            return 0.0, max(-1.0, min(1.0, y))
        n = math.hypot(x, y)
        return (x / n, y / n) if n > 1.0 else (x, y)

    def set_position(self, x: float, y: float) -> None:
        """Move the knob to (x, y) and say so."""
        if (x, y) != (self.x, self.y):
            self.x, self.y = x, y
            self.moved.emit(x, y)
            self.update()

    def centre(self) -> None:
        """Spring back to neutral (and stop following the mouse until pressed again)."""
        self.dragging = False
        self.set_position(0.0, 0.0)

    def mousePressEvent(self, event: QtGui.QMouseEvent) -> None:  # noqa: N802 - Qt's name
        if event.button() == QtCore.Qt.MouseButton.LeftButton:
            self.dragging = True
            self.set_position(*self.position_at(event.position()))

    def mouseMoveEvent(self, event: QtGui.QMouseEvent) -> None:  # noqa: N802
        if self.dragging:  # Qt sends the moves to the widget pressed, even outside it
            self.set_position(*self.position_at(event.position()))

    def mouseReleaseEvent(self, event: QtGui.QMouseEvent) -> None:  # noqa: N802
        if event.button() == QtCore.Qt.MouseButton.LeftButton:
            self.dragging = False
            self.centre()

    def hideEvent(self, event: QtGui.QHideEvent) -> None:  # noqa: N802
        self.centre()  # a hidden stick cannot be let go of: never leave it deflected
        super().hideEvent(event)

    def paintEvent(self, event: QtGui.QPaintEvent) -> None:  # noqa: N802
        p = QtGui.QPainter(self)
        p.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing)
        w, h, r = self.width(), self.height(), self._radius_px()
        cx, cy = w / 2.0, h / 2.0
        p.setPen(QtGui.QPen(QtGui.QColor("#888"), 2))
        p.setBrush(QtGui.QColor("#e8eef4"))
        if self.vertical_only:
            p.drawRoundedRect(QtCore.QRectF(cx - 8, cy - r - 6, 16, 2 * r + 12), 8, 8)
        else:
            p.drawEllipse(QtCore.QPointF(cx, cy), r, r)
            p.drawLine(QtCore.QPointF(cx - r, cy), QtCore.QPointF(cx + r, cy))
        p.drawLine(QtCore.QPointF(cx, cy - r), QtCore.QPointF(cx, cy + r))
        p.setPen(QtGui.QColor("#555"))
        p.drawText(QtCore.QRectF(0, h - 16, w, 16), QtCore.Qt.AlignmentFlag.AlignCenter,
                   self.name)
        p.setPen(QtGui.QPen(QtGui.QColor("#0d47a1"), 2))
        p.setBrush(QtGui.QColor("#1565c0") if (self.x, self.y) != (0.0, 0.0)
                   else QtGui.QColor("#90a4ae"))
        p.drawEllipse(QtCore.QPointF(cx + self.x * r, cy - self.y * r), 12, 12)


class VirtualSticks(QtWidgets.QWidget):
    """The left stick (heave, yaw), the right stick (surge, sway), the pitch stick and the gain
    buttons, read as one pilot command (module docstring)."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.left = VirtualStick("heave · yaw")
        self.right = VirtualStick("surge · sway")
        self.pitch = VirtualStick("pitch", vertical_only=True)
        self.gain_down = QtWidgets.QPushButton("gain −")
        self.gain_up = QtWidgets.QPushButton("gain +")
        self._tapped = 0  #: gain bits pressed since the last :meth:`buttons`
        for button, bit in ((self.gain_down, GAIN_DOWN_BIT), (self.gain_up, GAIN_UP_BIT)):
            button.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)
            button.setToolTip("The vehicle's gain button (it steps JS_GAIN and reports it)")
            button.pressed.connect(lambda bit=bit: self._tap(bit))
        gains = QtWidgets.QVBoxLayout()
        gains.addStretch(1)
        gains.addWidget(self.gain_up)
        gains.addWidget(self.gain_down)
        gains.addStretch(1)
        lay = QtWidgets.QHBoxLayout(self)
        lay.setContentsMargins(4, 2, 4, 2)
        lay.addWidget(self.left)
        lay.addStretch(1)
        lay.addLayout(gains)
        lay.addStretch(1)
        lay.addWidget(self.pitch)
        lay.addWidget(self.right)

    def _tap(self, bit: int) -> None:
        self._tapped |= bit  # a click shorter than a poll still goes out once

    def command(self) -> PilotCommand:
        """The sticks as a pilot command, each axis −1…1 (heave + up, as MANUAL_CONTROL)."""
        return PilotCommand(surge=self.right.y, sway=self.right.x, heave=self.left.y,
                            yaw=self.left.x, pitch=self.pitch.y)

    def buttons(self) -> int:
        """The gain button bits held, and those clicked since the last call."""
        bits = self._tapped
        bits |= GAIN_UP_BIT if self.gain_up.isDown() else 0
        bits |= GAIN_DOWN_BIT if self.gain_down.isDown() else 0
        self._tapped = 0
        return bits

    def release_all(self) -> None:
        """Every stick to the centre (another input took over)."""
        for stick in (self.left, self.right, self.pitch):
            stick.centre()
        self._tapped = 0
