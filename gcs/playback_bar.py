"""The window's playback of a tlog: the bar that plays, pauses, seeks and sets the speed.

A tlog loads a slice of records per turn of Qt's loop (:meth:`gcs.playback.TlogPlayer.load_some`),
so a long one loads while the window stays responsive; then it plays from its start.  What the
player feeds (:mod:`gcs.playback`) the window shows in tabs of its own: the bar tells it when the
playback moved (new vehicles may have appeared, a seek shows another moment) and when it closed.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from PySide6 import QtCore, QtWidgets

from gcs.playback import SPEEDS, TlogPlayer

LOAD_RECORDS = 20000  #: records loaded per turn of Qt's loop


class PlaybackBar(QtWidgets.QToolBar):
    """The playback toolbar and the player it drives (module docstring); hidden while no tlog
    is open.

    Parameters
    ----------
    notice : callable
        ``notice(key, text, level)``: the window's notice bar, for a tlog that cannot be
        played or is damaged (key "tlog").
    clear_notice : callable
        ``clear_notice(key)``.
    on_moved : callable
        ``on_moved(seeked)``: the playback fed records (``seeked``: the pilot moved it
        elsewhere, so what is on screen must show the new moment at once).
    on_closed : callable
        The playback was closed: its tabs go.
    """

    def __init__(self, notice: Callable[[str, str, str], None],
                 clear_notice: Callable[[str], None], on_moved: Callable[[bool], None],
                 on_closed: Callable[[], None]) -> None:
        super().__init__("playback")
        self._notice, self._clear_notice = notice, clear_notice
        self._on_moved, self._on_closed = on_moved, on_closed
        self.player: TlogPlayer | None = None
        self.ready = False  #: the tlog is loaded and its problems (if any) shown
        self._play_wall = time.monotonic()
        self.setMovable(False)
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
            self.addWidget(w)
        self.hide()
        self._load_timer = QtCore.QTimer(self)
        self._load_timer.timeout.connect(self._load_step)

    def open(self, player: TlogPlayer) -> None:
        """Close any playback, then start loading ``player``'s tlog (progress and problems show
        in the window)."""
        self.close_tlog()
        self.ready = False
        self.player = player
        self.play_file.setText(player.path.name)
        self.show()
        self._load_timer.start(0)

    def _load_step(self) -> None:
        player = self.player
        if player is None:
            self._load_timer.stop()
            return
        if not player.load_some(LOAD_RECORDS):
            self.play_time.setText(f"loading… {player.records} records")
            return
        self._load_timer.stop()
        self.ready = True
        if player.error:
            self._notice("tlog", player.error, "error")
            self.play_time.setText("cannot play")
            return
        if player.damage:
            self._notice("tlog", f"{player.path.name}: {player.damage_text()}; playing the "
                         f"{player.records} good records", "warning")
        else:
            self._clear_notice("tlog")
        player.seek(0.0)
        player.play()
        self._play_wall = time.monotonic()
        self._on_moved(False)

    def close_tlog(self) -> None:
        """Stop playback and close its tabs."""
        self._load_timer.stop()
        if self.player is None:
            return
        self.player = None
        self._clear_notice("tlog")
        self.hide()
        self._on_closed()

    def advance(self) -> None:
        """Play on by the wall time since the last call (the window's fast tick)."""
        if self.player is not None and self.player.playing:
            wall = time.monotonic()
            self.player.advance(wall - self._play_wall)
            self._play_wall = wall
            self._on_moved(False)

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
            self._on_moved(True)
            self.refresh()

    def refresh(self) -> None:
        """Show where the playback is: its button, slider and time (the window's slow tick)."""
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

    def stop_loading(self) -> None:
        """Stop loading (the window is closing)."""
        self._load_timer.stop()
