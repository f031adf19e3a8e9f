"""The parameter editor: list, read and set a vehicle's parameters; load and save .param files.

Each row shows the value the vehicle reported, its unit and range (from
``rovcore/parameters.toml``) and its one-line description.  Double-click a value to edit it.
A value out of range (or not a number) is refused here, with the reason under the table, and
is never sent; a value sent shows yellow until the vehicle answers, and the answer is what the
row then shows (a refusal by the vehicle is also written to the status log).

"Load .param…" checks every line of the file the same way, sends the good ones and lists the
refused ones; "Save .param…" writes what the vehicle reported, in the ``NAME VALUE`` format
MAVProxy and QGroundControl read.
"""

from __future__ import annotations

from typing import Protocol

from PySide6 import QtCore, QtGui, QtWidgets

from gcs.vehicle import VehicleState
from rovcore.params import ParamError

PENDING = QtGui.QColor(255, 240, 150)
COLUMNS = ("name", "value", "unit", "range", "description")


class ParamCommands(Protocol):
    """What the editor can ask of one vehicle."""

    def param_request_list(self) -> None: ...
    def param_read(self, name: str) -> None: ...
    def param_set(self, name: str, value: float) -> float: ...


class ParamEditor(QtWidgets.QWidget):
    """The editor of one vehicle's parameters (module docstring).

    Parameters
    ----------
    state : VehicleState
    commands : ParamCommands or None
        None for a playback tab (read-only).
    """

    def __init__(self, state: VehicleState, commands: ParamCommands | None,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.state, self.commands = state, commands
        self.table = QtWidgets.QTableWidget(0, len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.verticalHeader().setVisible(False)
        self.table.verticalHeader().setDefaultSectionSize(20)
        self.table.horizontalHeader().setStretchLastSection(True)
        self.table.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectionBehavior.SelectRows)
        self.table.itemChanged.connect(self._edited)
        self.filter = QtWidgets.QLineEdit()
        self.filter.setPlaceholderText("filter by name or description")
        self.filter.textChanged.connect(self._apply_filter)
        self.count_label = QtWidgets.QLabel("no parameters yet")
        self.message = QtWidgets.QLabel("")
        self.message.setWordWrap(True)
        self.message.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
        buttons = QtWidgets.QHBoxLayout()
        self.refresh_button = QtWidgets.QPushButton("Refresh all")
        self.read_button = QtWidgets.QPushButton("Read selected")
        self.load_button = QtWidgets.QPushButton("Load .param…")
        self.save_button = QtWidgets.QPushButton("Save .param…")
        self.refresh_button.clicked.connect(self._refresh_all)
        self.read_button.clicked.connect(self._read_selected)
        self.load_button.clicked.connect(self._load_dialog)
        self.save_button.clicked.connect(self._save_dialog)
        for b in (self.refresh_button, self.read_button, self.load_button, self.save_button):
            buttons.addWidget(b)
            b.setEnabled(commands is not None or b is self.save_button)
        buttons.addWidget(self.filter, 1)
        buttons.addWidget(self.count_label)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.addLayout(buttons)
        lay.addWidget(self.table, 1)
        lay.addWidget(self.message)
        self._rows: dict[str, int] = {}
        self._version = -1
        self._updating = False
        if commands is None:
            self.table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)

    # ---- showing -----------------------------------------------------------------------

    def refresh(self) -> None:
        """Show what the vehicle reported (only when its parameters changed)."""
        params = self.state.params
        if params.version == self._version:
            return
        self._version = params.version
        self._updating = True
        try:
            names = sorted(params.values, key=lambda n: (params.index.get(n, 1 << 30), n))
            if names != list(self._rows):
                self._rebuild(names)
            changed = False
            for name, row in self._rows.items():
                item = self.table.item(row, 1)
                text = f"{params.values[name]:.7g}"
                if item.text() != text:
                    item.setText(text)
                    changed = True
                item.setBackground(PENDING if name in params.pending else QtGui.QBrush())
            if changed:  # the column was sized before the values were in: 250000 showed "25…"
                self.table.resizeColumnToContents(1)
        finally:
            self._updating = False
        self._show_count()

    def _show_count(self) -> None:
        """"N of M" received, and how many the filter shows when there is one."""
        params = self.state.params
        total = params.count if params.count is not None else "?"
        text = f"{len(params.values)} of {total}"
        if self.filter.text().strip():
            shown = sum(not self.table.isRowHidden(row) for row in self._rows.values())
            text = f"{shown} shown, {text}"
        self.count_label.setText(text)

    def _rebuild(self, names: list[str]) -> None:
        params = self.state.params
        self.table.setRowCount(len(names))
        self._rows = {}
        for row, name in enumerate(names):
            unit, span, description = params.describe(name)
            for col, text in enumerate((name, "", unit, span, description)):
                item = QtWidgets.QTableWidgetItem(text)
                if col != 1:
                    item.setFlags(item.flags() & ~QtCore.Qt.ItemFlag.ItemIsEditable)
                self.table.setItem(row, col, item)
            self._rows[name] = row
        self.table.resizeColumnsToContents()
        self._apply_filter()

    def _apply_filter(self) -> None:
        needle = self.filter.text().strip().lower()
        for name, row in self._rows.items():
            hay = (name + " " + self.table.item(row, 4).text()).lower()
            self.table.setRowHidden(row, bool(needle) and needle not in hay)
        self._show_count()

    def value_text(self, name: str) -> str:
        """The value shown for ``name`` ("" if not listed), for tests."""
        row = self._rows.get(name)
        return "" if row is None else self.table.item(row, 1).text()

    # ---- editing -----------------------------------------------------------------------

    def _edited(self, item: QtWidgets.QTableWidgetItem) -> None:
        if self._updating or item.column() != 1:
            return
        name = self.table.item(item.row(), 0).text()
        self.set_value(name, item.text())

    def set_value(self, name: str, text: str) -> bool:
        """Check and send ``name = text``; return whether it was sent.

        A refused value puts the reported one back in the table and says why below it.
        """
        if self.commands is None:
            return False
        try:
            value = float(text)
        except ValueError:
            return self._refuse(name, f"{name}: {text!r} is not a number; nothing was sent")
        try:
            sent = self.commands.param_set(name, value)
        except ParamError as e:
            return self._refuse(name, f"{e}; nothing was sent")
        self.message.setText(f"{name} = {sent:g} sent; waiting for the vehicle")
        self.message.setStyleSheet("")
        self._version = -1
        self.refresh()
        return True

    def _refuse(self, name: str, text: str) -> bool:
        self.message.setText(text)
        self.message.setStyleSheet("color: #c00; font-weight: bold")
        self._version = -1  # put the reported value back
        self.refresh()
        return False

    def _refresh_all(self) -> None:
        if self.commands is not None:
            self.commands.param_request_list()
            self.message.setText("asked the vehicle for every parameter")
            self.message.setStyleSheet("")

    def _read_selected(self) -> None:
        if self.commands is None:
            return
        rows = sorted({i.row() for i in self.table.selectedItems()})
        for row in rows:
            self.commands.param_read(self.table.item(row, 0).text())
        self.message.setText(f"asked for {len(rows)} parameter(s)" if rows else
                             "select rows to read first")

    # ---- files ---------------------------------------------------------------------------

    def load_file(self, path: str) -> tuple[int, list[str]]:
        """Check and send every value of a .param file; return (sent, problems)."""
        if self.commands is None:
            return 0, ["playback: nothing can be sent"]
        notes: list[str] = []  # an older format's values, as read today
        values, problems = self.state.params.read_file(path, notes)
        sent = 0
        for name, value in values.items():
            try:
                self.commands.param_set(name, value)
                sent += 1
            except ParamError as e:  # checked already, but the vehicle's list may differ
                problems.append(str(e))
        text = f"{path}: {sent} value(s) sent"
        if problems:
            text += f"; {len(problems)} refused:\n" + "\n".join(problems[:8])
            if len(problems) > 8:
                text += f"\n… and {len(problems) - 8} more"
        if notes:
            text += f"\n{len(notes)} read from an older format:\n" + "\n".join(notes[:4])
        self.message.setText(text)
        self.message.setStyleSheet("color: #c00" if problems else "")
        self._version = -1
        self.refresh()
        return sent, problems

    def save_file(self, path: str) -> str | None:
        """Write the reported values to ``path``; return a problem or None."""
        try:
            n = self.state.params.write_file(path)
        except OSError as e:
            problem = f"cannot write {path}: {e.strerror}"
            self.message.setText(problem)
            self.message.setStyleSheet("color: #c00; font-weight: bold")
            return problem
        self.message.setText(f"{n} parameter(s) saved to {path}")
        self.message.setStyleSheet("")
        return None

    def _load_dialog(self) -> None:
        path, _ = QtWidgets.QFileDialog.getOpenFileName(self, "Load parameters", "",
                                                        "Parameters (*.param *.parm);;All (*)")
        if path:
            self.load_file(path)

    def _save_dialog(self) -> None:
        name = f"vehicle{self.state.sysid}.param"
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self, "Save parameters", name,
                                                        "Parameters (*.param);;All (*)")
        if path:
            self.save_file(path)
