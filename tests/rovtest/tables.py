"""Finding what a Qt table shows, as the operator would: by the text in a column."""

from __future__ import annotations


def row_of(table, text: str, column: int = 0) -> int:
    """The one row of ``table`` (a QTableWidget) whose ``column`` reads exactly ``text``."""
    from PySide6 import QtCore

    items = table.findItems(text, QtCore.Qt.MatchFlag.MatchExactly)
    (row,) = [i.row() for i in items if i.column() == column]
    return row
