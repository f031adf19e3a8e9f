"""The pilot's input: the gamepad, the keyboard or the on-screen sticks, made into MANUAL_CONTROL.

The pilot's input is the gamepad when one is connected, else the keyboard or the on-screen
sticks if the pilot chose one ("drive with" in the status bar), else none; all of them make the
same MANUAL_CONTROL (:meth:`PilotInput.drive`), sent to the live vehicle on screen
(:attr:`PilotInput.target`).  The status bar always says which input drives, and where (README,
"Driving without a gamepad").

Nothing one input held carries over to another input or to another vehicle: changing either
lets go of every key and stick, and a vehicle left behind gets neutral sticks.  A pad that is
unplugged, with no other input chosen, sends neutral sticks (never its last position) until the
pilot plugs one in or picks another input.
"""

from __future__ import annotations

from collections.abc import Callable

from PySide6 import QtCore, QtWidgets

from gcs.gamepad import NEUTRAL_FIELDS, Gamepad, ManualControlSender, load_map
from gcs.keyboard import KEY_HELP, KeyboardDriver
from gcs.link import GcsLink
from gcs.widgets.sticks import VirtualSticks
from rovlink.protocol import mavlink

#: Without a pad, the pilot drives with one of these (the "drive with" box); a pad that is
#: connected always drives instead.  The default is the keyboard: a new pilot without a pad
#: expects to drive.
FALLBACK_SOURCES = (("none", "pad only"), ("keyboard", "pad, else keyboard"),
                    ("sticks", "pad, else on-screen sticks"))
DEFAULT_FALLBACK = "keyboard"
NO_PILOT_INPUT = "no pilot input: connect a pad, or use keyboard/sticks"


class PilotInput:
    """The pilot's input of one window (module docstring).

    Parameters
    ----------
    window : QMainWindow
        Gets the "drive with" box and the input label in its status bar, the on-screen sticks
        in a dock under its tabs (shown when chosen), and gives its key events to the keyboard.
    link : GcsLink
        Where MANUAL_CONTROL and the pad's EMERGENCY go; its fleet gives the pilot gain.
    pad_label : QLabel
        The window's label for the gamepad's state (in its toolbar).
    notice : callable
        ``notice(key, text)``: a problem of the pad or its map, for the window's notice bar.
    gamepad : bool
        Whether to use a gamepad at all.
    gamepad_map : str, optional
        The pad's map file (None: the user's, else the default map; :func:`gcs.gamepad.load_map`).
    drive_with : str
        What drives without a pad: a key of :data:`FALLBACK_SOURCES`.
    """

    def __init__(self, window: QtWidgets.QMainWindow, link: GcsLink, pad_label: QtWidgets.QLabel,
                 notice: Callable[[str, str], None], gamepad: bool = True,
                 gamepad_map: str | None = None, drive_with: str = DEFAULT_FALLBACK) -> None:
        self.link = link
        self.pad_label = pad_label
        self._build(window)
        self.pad: Gamepad | None = None
        self.sender = ManualControlSender()
        self.target: int | None = None  #: the live vehicle on screen, which the input drives
        self.pad_lost = False  #: a pad was unplugged and none is back: neutral commands go out
        if gamepad:
            mapping, problem = load_map(gamepad_map)
            if problem:
                notice("gamepad-map", problem)
            self.pad = Gamepad(mapping)
            if not self.pad.start():
                notice("gamepad", self.pad.error or "no gamepad support")
        self.keyboard = KeyboardDriver(window, lambda: self.source() == "keyboard")
        index = self.source_box.findData(drive_with)
        self.source_box.setCurrentIndex(index if index >= 0 else 0)
        self._fallback_changed()
        self._last_source = self.source()

    def _build(self, window: QtWidgets.QMainWindow) -> None:
        self.source_box = QtWidgets.QComboBox()
        for key, text in FALLBACK_SOURCES:
            self.source_box.addItem(text, key)
        self.source_box.setToolTip(KEY_HELP)
        # No keyboard focus: the box would take letters to search its items, and the keys are
        # what the pilot has just chosen to drive with.
        self.source_box.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)
        self.source_box.currentIndexChanged.connect(self._fallback_changed)
        self.pilot_label = QtWidgets.QLabel(NO_PILOT_INPUT)
        self.pilot_label.setFixedWidth(460)  # a changing text must not re-lay out the window
        self.pilot_label.setToolTip(KEY_HELP + " What a silence does is the vehicle's "
                                    "FS_PILOT_INPUT, not this station's.")
        bar = window.statusBar()
        bar.setSizeGripEnabled(False)
        bar.addPermanentWidget(QtWidgets.QLabel("drive with:"))
        bar.addPermanentWidget(self.source_box)
        bar.addPermanentWidget(self.pilot_label)
        self.sticks = VirtualSticks()
        self.sticks_dock = QtWidgets.QDockWidget("On-screen sticks")
        self.sticks_dock.setObjectName("sticks")
        self.sticks_dock.setWidget(self.sticks)
        self.sticks_dock.setFeatures(QtWidgets.QDockWidget.DockWidgetFeature.NoDockWidgetFeatures)
        window.addDockWidget(QtCore.Qt.DockWidgetArea.BottomDockWidgetArea, self.sticks_dock)
        self.sticks_dock.hide()

    def set_target(self, sysid: int | None) -> None:
        """Drive the live vehicle ``sysid`` from now on (None: no live vehicle on screen)."""
        if sysid == self.target:
            return
        self._release()  # keys and sticks held do not carry to another vehicle
        if self.target is not None and (self.pad is not None and self.pad.connected
                                        or self.pad_lost or self.source() != "none"):
            # The pad moves to another vehicle: leave this one with neutral sticks.
            self.link.manual_control(self.target, *NEUTRAL_FIELDS)
        self.target = sysid
        self.sender = ManualControlSender()  # no press seen for one vehicle goes to another

    def drive(self, now: float, sliders_driving: bool = False) -> None:
        """Poll the pad, act on the station's buttons, send MANUAL_CONTROL (sticks and the
        other buttons, for the vehicle to act on) to :attr:`target`.

        Parameters
        ----------
        now : float
            The link's session time, s.
        sliders_driving : bool
            Whether the target's motor sliders drive it: the vehicle's pilot-input failsafe
            counts only MANUAL_CONTROL, so neutral sticks keep it fed.
        """
        pad, target = self.pad, self.target
        reading = pad.poll() if pad is not None else None
        if reading is not None:
            for event in reading.events:
                for state in self.link.fleet.vehicles.values():
                    state.note(now, event, mavlink.MAV_SEVERITY_WARNING
                               if "unplugged" in event else mavlink.MAV_SEVERITY_INFO)
                # Unplugged with keyboard or sticks chosen: they take over, nothing is lost.
                self.pad_lost = "unplugged" in event and self._fallback() == "none"
                if "unplugged" in event:  # nothing the gone pad held goes out after it
                    self.sender = ManualControlSender()
            if target is not None:
                for action in reading.actions:
                    self._pad_action(target, action)
        source = self.source()
        if source != self._last_source:  # one source at a time: what the other held is let go
            self._last_source = source
            self._release()
        if target is None:
            return
        if reading is not None and reading.command is not None:
            fields, buttons = reading.command.manual_control(), reading.buttons
        elif source in ("keyboard", "sticks"):  # the same message a pad's sticks make
            device = self.keyboard.pilot if source == "keyboard" else self.sticks
            fields, buttons = device.command().manual_control(), device.buttons()
        elif self.pad_lost or sliders_driving:  # unplugged: neutral, never the last position
            fields, buttons = NEUTRAL_FIELDS, 0
        else:
            return
        sent = self.sender.due(now, fields, buttons)
        if sent is not None:
            self.link.manual_control(target, *sent[:5], buttons=sent[5])

    def _fallback(self) -> str:
        """What the pilot chose to drive with when no pad is connected."""
        return self.source_box.currentData()

    def source(self) -> str:
        """The pilot's input now: "pad" (a connected pad always wins), else "keyboard" or
        "sticks" as chosen in the "drive with" box, or "none"."""
        if self.pad is not None and self.pad.connected:
            return "pad"
        return self._fallback()

    def _fallback_changed(self) -> None:
        fallback = self._fallback()
        self.sticks_dock.setVisible(fallback == "sticks")
        self.keyboard.listen(fallback == "keyboard")
        if fallback != "none":
            self.pad_lost = False  # the pilot picked another input: no more neutral for the pad
        self._release()  # now, not at the next poll: the new input may be in use
        self._last_source = self.source()
        self._pilot_status()

    def _release(self) -> None:
        self.keyboard.pilot.release_all()
        self.sticks.release_all()

    def _pad_action(self, sysid: int, action: str) -> None:
        """A button the map gives the station (every other one is the vehicle's)."""
        if action == "emergency":
            self.link.emergency(sysid)

    def show_status(self) -> None:
        """The pad's state in its label and the input's in the status bar (fixed width)."""
        pad = self.pad
        if pad is None:
            text = "gamepad: off"
        elif pad.error:
            text = "gamepad: not available"
        elif pad.connected:
            target = f"→ vehicle {self.target}" if self.target is not None else \
                "(no live vehicle on screen)"
            rest = "" if pad.at_rest_seen else " · centre the sticks, let go of the buttons"
            text = f"gamepad: {pad.name}{self._gain_text()} {target}{rest}"
        elif self.pad_lost:
            text = "<b style='color:#c00'>gamepad UNPLUGGED: sending neutral</b>"
        else:
            text = "gamepad: none (plug one in)"
        if self.pad_label.text() != text:
            self.pad_label.setText(text)
        self._pilot_status()

    def _gain_text(self) -> str:
        """The target's pilot gain as it reports it (" · gain 50 %"), or ""."""
        state = self.link.fleet.vehicles.get(self.target)
        gain = state.named_values.get("PilotGain") if state is not None else None
        return f" · gain {gain * 100:.0f} %" if gain is not None else ""

    def _pilot_status(self) -> None:
        source = self.source()
        state = self.link.fleet.vehicles.get(self.target)
        armed = state is not None and bool(state.armed)
        if source == "none":
            text = NO_PILOT_INPUT
            # Plain words, not an alarm; amber once it matters (the vehicle is armed).
            style = "color: #a60; font-weight: bold" if armed else ""
        else:
            name = {"pad": f"gamepad {self.pad.name if self.pad else ''}".strip(),
                    "keyboard": "keyboard (keys: hover here)",
                    "sticks": "on-screen sticks"}[source]
            target = (f" → vehicle {self.target}" if self.target is not None
                      else " (no live vehicle on screen)")
            text, style = f"pilot input: {name}{self._gain_text()}{target}", ""
        if self.pilot_label.text() != text:
            self.pilot_label.setText(text)
        if self.pilot_label.styleSheet() != style:
            self.pilot_label.setStyleSheet(style)

    def close(self) -> None:
        """Stop listening to the keyboard and close the pad."""
        self.keyboard.close()
        if self.pad is not None:
            self.pad.close()
