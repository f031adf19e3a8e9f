"""The alarm area: one band of fixed height across the top of the window that cannot be missed.

It keeps every alarm not yet acknowledged and every one whose condition still holds, of every
vehicle (an alarm of vehicle 2 must be seen while the operator looks at vehicle 1's tab), in
order: a leak first, then the active ones not yet acknowledged, newest first (of those raised
together, battery critical before battery low), then the active ones acknowledged, marked
"(acknowledged)", then the cleared ones, marked "(cleared)".  The band
shows the first, coloured by what it is (a leak white on red, an active alarm dark on orange, a
cleared one grey) with how many more there are; its border flashes and the station beeps once
per new alarm, until every active one is acknowledged.  "Alarms ▾" lists them all (choosing one
acknowledges it), "Acknowledge all" (Ctrl+K) takes every one.  An acknowledged alarm leaves the
band only when its condition ends: acknowledging a leak does not make the water go away.  Every
acknowledgement, by key, button or list, is announced (:attr:`AlarmBanner.acknowledged`) with
what was acknowledged and how, for the status log.

Its height never changes, with no alarm or with twenty, so nothing below it moves: a click meant
for a mode button lands on it.  A text longer than the band is wide ends in "…"; the whole of it
is in the band's tooltip and in the list.  It is a band rather than a modal dialog so
that the EMERGENCY button stays one click away.  See :mod:`gcs.alarms` for the rules.
"""

from __future__ import annotations

import html

from PySide6 import QtCore, QtGui, QtWidgets

from gcs.alarms import Alarm, AlarmBoard

ACK_KEY = "Ctrl+K"
FLASH_MS = 500
#: (background, text) of a line: a leak, another active alarm, a cleared one
COLOURS = {"leak": ("#d00000", "white"), "active": ("#ffb74d", "#3e1f00"),
           "cleared": ("#e6e6e6", "#666")}


#: Of alarms raised at the same moment (one message), these come first: the more urgent
URGENT_FIRST = {"battery_critical": 0}


def prominence(alarm: Alarm) -> tuple:
    """Sort key: a leak first, then what is active (not yet acknowledged first), newest
    first; of those raised together, the more urgent (battery critical before low)."""
    return (alarm.key != "leak", not alarm.active, alarm.acknowledged, -alarm.raised_s,
            URGENT_FIRST.get(alarm.key, 1))


def suffix(alarm: Alarm) -> str:
    """What a line adds after the alarm's text: its state, unless it is active and new."""
    return " (cleared)" if not alarm.active else " (acknowledged)" if alarm.acknowledged else ""


class AlarmBanner(QtWidgets.QFrame):
    """The alarm area (module docstring).  Call :meth:`refresh` whenever the board may have
    changed; it does nothing if the board's serial did not move."""

    #: (the alarms just acknowledged, how: "Ctrl+K", "the Acknowledge all button", ...)
    acknowledged = QtCore.Signal(list, str)

    def __init__(self, board: AlarmBoard, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.board = board
        self.setObjectName("alarmBanner")
        self.label = QtWidgets.QLabel()  #: the most prominent alarm, or "no alarms"
        self.label.setTextFormat(QtCore.Qt.TextFormat.RichText)
        self.label.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored,
                                 QtWidgets.QSizePolicy.Policy.Fixed)  # a long text never widens
        f = self.label.font()
        f.setPointSize(12)
        f.setBold(True)
        self.label.setFont(f)
        #: every alarm kept, in order (not laid out: "Alarms ▾" shows them as a menu)
        self.list = QtWidgets.QListWidget(self)
        self.list.hide()
        self.menu = QtWidgets.QMenu(self)
        self.menu.triggered.connect(lambda action: self._acknowledge_row(action.data()))
        self.list_button = QtWidgets.QToolButton()
        self.list_button.setText("Alarms ▾")
        self.list_button.setToolTip("Every alarm; choose one to acknowledge it")
        self.list_button.setMenu(self.menu)
        self.list_button.setPopupMode(QtWidgets.QToolButton.ToolButtonPopupMode.InstantPopup)
        self.ack_button = QtWidgets.QPushButton("Acknowledge")
        self.ack_button.setToolTip("Acknowledge the alarm shown (or the one chosen)")
        self.ack_button.clicked.connect(lambda: self.acknowledge_selected("the Acknowledge button"))
        self.ack_all_button = QtWidgets.QPushButton(f"Acknowledge all ({ACK_KEY})")
        self.ack_all_button.clicked.connect(lambda: self.acknowledge("the Acknowledge all button"))
        lay = QtWidgets.QHBoxLayout(self)
        lay.setContentsMargins(8, 2, 8, 2)
        lay.addWidget(self.label, 1)
        lay.addWidget(self.list_button)
        lay.addWidget(self.ack_button)
        lay.addWidget(self.ack_all_button)
        self._serial = -1
        self._shown: list[Alarm] = []
        self._top: tuple[str, str, str, str] | None = None  #: (plain text, more, bg, fg)
        self._bright = True
        self._flash = QtCore.QTimer(self)
        self._flash.setInterval(FLASH_MS)
        self._flash.timeout.connect(self._toggle)
        self.shortcut = QtGui.QShortcut(QtGui.QKeySequence(ACK_KEY), self,
                                        context=QtCore.Qt.ShortcutContext.ApplicationShortcut)
        self.shortcut.activated.connect(lambda: self.acknowledge(ACK_KEY))
        # A whole line of the label's bold font, descenders too, inside the flashing border
        # (the style sheet's, set by _show): the same height with 0 alarms or 20.
        self.label.setMinimumHeight(QtGui.QFontMetrics(self.label.font()).height() + 4)
        self._show([])
        self.setFixedHeight(self.sizeHint().height())

    def showing(self) -> list[Alarm]:
        """The alarms listed now, most prominent first."""
        return list(self._shown)

    def acknowledge(self, how: str = "Acknowledge all") -> None:
        """Acknowledge every alarm listed (``how``: by what, for the status log)."""
        done = self.board.acknowledge_all()
        self.refresh()
        if done:
            self.acknowledged.emit(done, how)

    def _acknowledge_row(self, row: int) -> None:
        self.list.setCurrentRow(row)
        self.acknowledge_selected("the Alarms list")

    def acknowledge_selected(self, how: str = "Acknowledge") -> None:
        """Acknowledge the chosen line (the first if none is chosen)."""
        waiting = [a for a in self._shown if not a.acknowledged]
        if not waiting:
            return
        row = max(0, self.list.currentRow())
        alarm = self._shown[min(row, len(self._shown) - 1)]
        if alarm.acknowledged:  # the band's line is an acknowledged one: the first that waits
            alarm = waiting[0]
        if self.board.acknowledge_one(alarm.vehicle, alarm.key):
            self.refresh()
            self.acknowledged.emit([alarm], how)

    def refresh(self) -> None:
        """Show the board's alarms (module docstring)."""
        if self.board.serial == self._serial:
            return
        self._serial = self.board.serial
        alarms = sorted(self.board.shown(), key=prominence)
        new = any(not a.acknowledged and all(a is not b for b in self._shown) for a in alarms)
        self._show(alarms)
        if new:
            QtWidgets.QApplication.beep()
            self._bright = True
            self._flash.start()

    def _show(self, alarms: list[Alarm]) -> None:
        self._shown = alarms
        self.list.clear()
        self.menu.clear()
        for row, a in enumerate(alarms):
            kind = "leak" if a.key == "leak" and a.active else "active" if a.active else "cleared"
            item = QtWidgets.QListWidgetItem(f"⚠ {a.vehicle.upper()}: {a.text}{suffix(a)}")
            bg, fg = COLOURS[kind]
            item.setBackground(QtGui.QColor(bg))
            item.setForeground(QtGui.QColor(fg))
            f = item.font()
            f.setBold(a.active)
            f.setItalic(not a.active)
            item.setFont(f)
            self.list.addItem(item)
            action = self.menu.addAction(item.text())
            action.setData(row)
            action.setEnabled(not a.acknowledged)
        if alarms:
            top = alarms[0]
            more = f" — and {len(alarms) - 1} more" if len(alarms) > 1 else ""
            kind = "leak" if top.key == "leak" and top.active else (
                "active" if top.active else "cleared")
            self._top = (f"⚠ {top.vehicle.upper()}: {top.text}{suffix(top)}", more,
                         *COLOURS[kind])
            self.label.setToolTip("\n".join(self.list.item(i).text()
                                             for i in range(self.list.count())))
        else:
            self._top = None
            self.label.setToolTip("")
            self._flash.stop()
        self._fit()
        waiting = any(not a.acknowledged for a in alarms)
        if not waiting:
            self._flash.stop()
            self._bright = True
        self.list_button.setEnabled(bool(alarms))
        self.ack_button.setEnabled(waiting)
        self.ack_all_button.setEnabled(waiting)
        self._style()

    def _fit(self) -> None:
        """The band's line, its alarm's text cut with "…" where the band is too narrow (the
        whole text is in the tooltip and the list): the band never grows."""
        if self._top is None:
            self.label.setText("<span style='color:#777; font-weight:normal'>no alarms</span>")
            return
        text, more, bg, fg = self._top
        metrics = QtGui.QFontMetrics(self.label.font())
        room = self.label.width() - metrics.horizontalAdvance(more + "  ") - 12
        shown = metrics.elidedText(text, QtCore.Qt.TextElideMode.ElideRight, max(room, 40))
        self.label.setText(f"<span style='background:{bg}; color:{fg}'>&nbsp;"
                           f"{html.escape(shown)}&nbsp;</span>{html.escape(more)}")

    def shown_text(self) -> str:
        """The band's line as plain text (tests read it)."""
        doc = QtGui.QTextDocument()
        doc.setHtml(self.label.text())
        return doc.toPlainText()

    def resizeEvent(self, event: QtGui.QResizeEvent) -> None:  # noqa: N802 - Qt's name
        super().resizeEvent(event)
        self._fit()

    def _toggle(self) -> None:
        self._bright = not self._bright
        self._style()

    def _style(self) -> None:
        # Only colours change, never a width: the band's geometry stays as it is.
        active = any(a.active for a in self._shown)
        border = ("#ff0000" if self._bright else "#600000") if active else "#bbbbbb"
        self.setStyleSheet(f"#alarmBanner {{ border: 3px solid {border}; }}")
