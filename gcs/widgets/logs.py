"""The onboard-log panel: list a vehicle's logs, download one to a folder, erase them.

A table of the logs the vehicle listed (number, date, size), "Refresh list", "Download…"
(the selected log, into a folder chosen in a dialog, under the vehicle's own file name
``vehicleS-0000000N.tlog``), "Cancel" and "Erase all…" (after a confirmation; the vehicle
keeps the log it is writing and refuses while armed, saying so in the status log), with a
progress bar for the download under way.  The protocol is :class:`gcs.log_download.LogDownload`.

The panel is fed by its owner: :meth:`LogPanel.apply` for each LOG_ENTRY and LOG_DATA of its
vehicle, :meth:`LogPanel.tick` on every network poll (to ask again for what went missing) and
:meth:`LogPanel.refresh` at 10 Hz (what is shown).  Wired into a vehicle tab it takes
``EndpointLogCommands(link.endpoint, sysid)`` and the link's clock.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from PySide6 import QtCore, QtWidgets

from gcs.log_download import LogCommands, LogDownload

COLUMNS = ("log", "date (UTC)", "size")


class LogPanel(QtWidgets.QWidget):
    """The logs of one vehicle (module docstring).

    Parameters
    ----------
    commands : LogCommands
        The vehicle's log requests.
    sysid : int
        The vehicle's system id (in the names of the files downloaded).
    clock : callable
        Time in s (the station's session time); default ``time.monotonic``.
    """

    def __init__(self, commands: LogCommands, sysid: int = 1,
                 clock: Callable[[], float] = time.monotonic,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.model = LogDownload(commands)
        self.sysid, self.clock = sysid, clock
        self.table = QtWidgets.QTableWidget(0, len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.verticalHeader().setVisible(False)
        self.table.verticalHeader().setDefaultSectionSize(20)
        self.table.horizontalHeader().setStretchLastSection(True)
        self.table.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectionBehavior.SelectRows)
        self.table.setSelectionMode(QtWidgets.QAbstractItemView.SelectionMode.SingleSelection)
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.refresh_button = QtWidgets.QPushButton("Refresh list")
        self.download_button = QtWidgets.QPushButton("Download…")
        self.cancel_button = QtWidgets.QPushButton("Cancel")
        self.erase_button = QtWidgets.QPushButton("Erase all…")
        self.refresh_button.clicked.connect(self.request_list)
        self.download_button.clicked.connect(self._download_dialog)
        self.cancel_button.clicked.connect(self.model.cancel)
        self.erase_button.clicked.connect(self._erase_dialog)
        self.progress = QtWidgets.QProgressBar()
        self.progress.setRange(0, 1000)
        self.progress.setFormat("%p%")
        self.message = QtWidgets.QLabel("press Refresh list")
        self.message.setWordWrap(True)
        self.message.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
        buttons = QtWidgets.QHBoxLayout()
        for b in (self.refresh_button, self.download_button, self.cancel_button,
                  self.erase_button):
            buttons.addWidget(b)
        buttons.addStretch(1)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.addLayout(buttons)
        lay.addWidget(self.table, 1)
        lay.addWidget(self.progress)
        lay.addWidget(self.message)
        self._shown: tuple = ()
        self.refresh()

    # ---- fed by the owner ----------------------------------------------------------------

    def apply(self, msg) -> bool:
        """Take a message of this vehicle; return whether it was a log message."""
        return self.model.apply(msg, self.clock())

    def tick(self) -> None:
        """Ask again for what went missing (every network poll)."""
        self.model.tick(self.clock())

    def refresh(self, now_s: float | None = None) -> None:
        """Show the list, the progress and the last message (only what changed); ``now_s`` is
        unused (the Setup page passes its clock to every section)."""
        m = self.model
        entries = sorted(m.entries.values(), key=lambda e: e.log_id)
        if tuple(entries) != self._shown:
            selected = self.selected_log()
            self._shown = tuple(entries)
            self.table.setRowCount(len(entries))
            for row, e in enumerate(entries):
                when = (QtCore.QDateTime.fromSecsSinceEpoch(e.time_utc, QtCore.QTimeZone.UTC)
                        .toString("yyyy-MM-dd hh:mm:ss") if e.time_utc else "")
                for col, text in enumerate((str(e.log_id), when, _size_text(e.size))):
                    self.table.setItem(row, col, QtWidgets.QTableWidgetItem(text))
                if e.log_id == selected:
                    self.table.selectRow(row)
            self.table.resizeColumnsToContents()
        size = m.expected_size
        downloading = m.state == "downloading"
        if downloading or m.state == "done":
            fraction = 1.0 if m.state == "done" else (m.received / size if size else 0.0)
            self.progress.setValue(round(1000 * min(fraction, 1.0)))
            # The bytes go in the bar, whose size is fixed: a label whose text changes at
            # 10 Hz would lay the window out again each time (gcs/README.md).
            self.progress.setFormat(f"%p%  {m.received} of {size or '?'} bytes")
        self.cancel_button.setEnabled(downloading)
        self.download_button.setEnabled(bool(entries))
        text = m.message
        if self.message.text() != text:
            self.message.setText(text)
            self.message.setStyleSheet("color: #c00; font-weight: bold"
                                       if m.state == "failed" else "")

    # ---- actions -------------------------------------------------------------------------

    def request_list(self) -> None:
        """Ask the vehicle for its logs."""
        self.model.request_list(self.clock())
        self.refresh()

    def selected_log(self) -> int | None:
        """The log id of the selected row, or None."""
        rows = {i.row() for i in self.table.selectedItems()}
        if not rows:
            return None
        return int(self.table.item(min(rows), 0).text())

    def file_for(self, log_id: int, folder: str | Path) -> Path:
        """Where log ``log_id`` goes in ``folder``."""
        return Path(folder) / f"vehicle{self.sysid}-{log_id:08d}.tlog"

    def download_to(self, folder: str | Path, log_id: int | None = None) -> Path | None:
        """Download log ``log_id`` (default: the selected one) into ``folder``; return the
        file it goes to, or None (why: in :attr:`message`)."""
        log_id = self.selected_log() if log_id is None else log_id
        if log_id is None:
            self.model.message = "select a log first"
            self.refresh()
            return None
        path = self.file_for(log_id, folder)
        problem = self.model.download(log_id, path, self.clock())
        self.progress.setValue(0)
        self.refresh()
        return None if problem else path

    def erase_all(self) -> None:
        """Ask the vehicle to erase its logs, then for the list again."""
        self.model.erase()
        self.request_list()

    def _download_dialog(self) -> None:
        if self.selected_log() is None:
            self.download_to("")  # says what to do
            return
        folder = QtWidgets.QFileDialog.getExistingDirectory(self, "Download the log into")
        if folder:
            self.download_to(folder)

    def _erase_dialog(self) -> None:
        answer = QtWidgets.QMessageBox.question(
            self, "Erase the onboard logs",
            f"Erase every log on vehicle {self.sysid} but the one it is writing?")
        if answer == QtWidgets.QMessageBox.StandardButton.Yes:
            self.erase_all()


def _size_text(size: int) -> str:
    return f"{size / 1e6:.1f} MB" if size >= 1e6 else f"{size / 1e3:.1f} kB"
