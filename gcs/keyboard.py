"""Driving with the keyboard when there is no gamepad.

The keys give what a pad's sticks give, and they go to the vehicle the same way: the window
turns them into one MANUAL_CONTROL (axes x, y, z, r, s and the ``buttons`` bits) on the pad's
path (:meth:`gcs.pilot_input.PilotInput.drive`), so the vehicle cannot tell a key from a stick.

=====================  ==================================  =====================================
key                    what it does                        sent as
=====================  ==================================  =====================================
W / S                  surge forward / back                x  +/−
Q / E                  sway to port / to starboard         y  −/+
A / D                  yaw to port / to starboard          r  −/+
R / F                  heave up / down                     z  above / below 500
T / G                  pitch nose up / down                s  +/−
Shift (held)           full deflection instead of half     (scales the axes above)
+ (or =) / − (or _)    gain up / down (the vehicle's)      button 11 / 12 (the pad's d-pad up /
                                                           down; ArduSub's gain_inc / gain_dec)
=====================  ==================================  =====================================

**Fixed deflection, no ramp.**  A held key is :data:`KEY_DEFLECTION` (half) of full stick,
Shift makes it :data:`SHIFT_DEFLECTION` (full), and letting go is neutral at once.  A ramp would
make the vehicle's answer depend on how long a key was held, which a pilot cannot see; a fixed
fraction is what the key always means.  How hard that pushes is the vehicle's pilot gain
(``JS_GAIN_*``), stepped by the gain keys exactly as by a pad's gain buttons: the gain stays on
the vehicle, which reports it (``PilotGain``) and the window shows it.  Opposite keys held
together cancel.

**Keys are not stolen from text fields.**  While a field that types has the keyboard focus (a
reference's spin box, the parameter filter, a cell being edited) every key goes to it and
nothing drives.  Keys with Ctrl, Alt or Meta held are the window's shortcuts (Ctrl+K, Ctrl+Q),
never driving keys.

**No stuck keys.**  A key held when the window loses the focus, or when a text field takes it,
is released: the axis goes neutral and the key must be pressed again to drive (a key held
across the change never comes back by itself).  Auto-repeat is ignored: holding a key is one
press.

**A tap counts.**  A gain key pressed and let go between two messages still goes out held in
the next one (as :class:`gcs.gamepad.ManualControlSender` does for the pad), so the vehicle
steps its gain once.
"""

from __future__ import annotations

from collections.abc import Callable

from PySide6 import QtCore, QtWidgets

from gcs.gamepad import BUTTONS, PilotCommand

Key = QtCore.Qt.Key
KEY_DEFLECTION = 0.5  #: fraction of full stick a held key gives
SHIFT_DEFLECTION = 1.0  #: ... and with Shift held
GAIN_UP_BIT = 1 << BUTTONS.index("dpup")  #: MANUAL_CONTROL bit of "gain up" (button 11)
GAIN_DOWN_BIT = 1 << BUTTONS.index("dpdown")  #: ... of "gain down" (button 12)

#: key → (pilot axis, sign); signs as :class:`gcs.gamepad.PilotCommand` (heave + up)
AXIS_KEYS: dict[int, tuple[str, int]] = {
    Key.Key_W: ("surge", +1), Key.Key_S: ("surge", -1),
    Key.Key_E: ("sway", +1), Key.Key_Q: ("sway", -1),
    Key.Key_D: ("yaw", +1), Key.Key_A: ("yaw", -1),
    Key.Key_R: ("heave", +1), Key.Key_F: ("heave", -1),
    Key.Key_T: ("pitch", +1), Key.Key_G: ("pitch", -1),
}
#: key → MANUAL_CONTROL button bit.  "+" and "=" are one key (with and without Shift on most
#: layouts), so both count, and a release under the other name still releases it.
BUTTON_KEYS: dict[int, int] = {
    Key.Key_Plus: GAIN_UP_BIT, Key.Key_Equal: GAIN_UP_BIT,
    Key.Key_Minus: GAIN_DOWN_BIT, Key.Key_Underscore: GAIN_DOWN_BIT,
}

KEY_HELP = ("Keyboard driving (drive with \"pad, else keyboard\"): W/S surge, Q/E sway, "
            "A/D yaw, R/F heave up/down, T/G pitch up/down; half stick, Shift held: full. "
            "+ / − step the vehicle's pilot gain. Keys do nothing while a text field has the "
            "focus; a pad, when connected, drives instead.")


def _held_name(key: int) -> str | None:
    """The name a key is held under: its axis and sign, its button bit, or "shift"."""
    if key in AXIS_KEYS:
        axis, sign = AXIS_KEYS[key]
        return f"{axis}{sign:+d}"
    if key in BUTTON_KEYS:
        return f"button{BUTTON_KEYS[key]}"
    if key == Key.Key_Shift:
        return "shift"
    return None


class KeyboardPilot:
    """Which driving keys are held, as a pilot command and MANUAL_CONTROL button bits.

    Nothing here knows Qt's events (:class:`KeyboardDriver` feeds it), so it is easy to test.
    """

    def __init__(self) -> None:
        self.held: set[str] = set()  #: names of the keys held ("surge+1", "button2048", "shift")
        self._tapped = 0  #: button bits pressed since the last :meth:`buttons`

    @staticmethod
    def is_driving_key(key: int) -> bool:
        """Whether ``key`` (a ``Qt.Key``) is one of the driving keys (Shift included)."""
        return _held_name(key) is not None

    def press(self, key: int) -> bool:
        """``key`` went down; return whether it is a driving key."""
        name = _held_name(key)
        if name is None:
            return False
        self.held.add(name)
        if key in BUTTON_KEYS:
            self._tapped |= BUTTON_KEYS[key]
        return True

    def release(self, key: int) -> bool:
        """``key`` came up; return whether it is a driving key."""
        name = _held_name(key)
        if name is None:
            return False
        self.held.discard(name)
        return True

    def release_all(self) -> None:
        """Let go of every key (focus lost): neutral, no button held."""
        self.held.clear()

    def command(self) -> PilotCommand:
        """The axes of the keys held, each −1…1 (:data:`KEY_DEFLECTION` or, with Shift,
        :data:`SHIFT_DEFLECTION`)."""
        scale = SHIFT_DEFLECTION if "shift" in self.held else KEY_DEFLECTION
        axes = dict.fromkeys(("surge", "sway", "heave", "yaw", "pitch"), 0.0)
        for key, (axis, sign) in AXIS_KEYS.items():
            if _held_name(key) in self.held:
                axes[axis] += sign * scale
        return PilotCommand(**axes)

    def buttons(self) -> int:
        """The button bits held, and those tapped since the last call (bit i: button i)."""
        bits = self._tapped
        for key, bit in BUTTON_KEYS.items():
            if _held_name(key) in self.held:
                bits |= bit
        self._tapped = 0
        return bits


def types_text(widget: QtWidgets.QWidget | None) -> bool:
    """Whether ``widget`` (or the field it is part of) takes typed text: an editable line,
    spin box, text box or combo box.  Keys pressed there are the field's."""
    while widget is not None:
        if isinstance(widget, QtWidgets.QLineEdit | QtWidgets.QAbstractSpinBox |
                      QtWidgets.QTextEdit | QtWidgets.QPlainTextEdit):
            return not widget.isReadOnly()
        if isinstance(widget, QtWidgets.QComboBox):
            return widget.isEditable()
        widget = widget.parentWidget()
    return False


_SHORTCUT_MODIFIERS = (QtCore.Qt.KeyboardModifier.ControlModifier
                       | QtCore.Qt.KeyboardModifier.AltModifier
                       | QtCore.Qt.KeyboardModifier.MetaModifier)


class KeyboardDriver(QtCore.QObject):
    """Feeds a :class:`KeyboardPilot` from the key events of one window (module docstring).

    It filters the application's events (so it sees a key before the widget with the focus
    does) but takes only driving keys, only for ``window``, only while ``active()`` and only
    when no text field has the focus; a key it takes goes no further (no button, list or
    table acts on it as well).  The filter sees every event of the application (some 600 a
    second with the plots running, about 1.5 % of a core in Python), so it is installed only
    while the keyboard is chosen (:meth:`listen`).

    Parameters
    ----------
    window : QWidget
        The window whose keys drive.
    active : callable () -> bool
        Whether the keyboard is the pilot's input now.
    """

    def __init__(self, window: QtWidgets.QWidget, active: Callable[[], bool]) -> None:
        super().__init__(window)
        self.window, self.active = window, active
        self.pilot = KeyboardPilot()
        self.listening = False  #: the event filter is installed
        app = QtWidgets.QApplication.instance()
        app.focusChanged.connect(self._focus_changed)  # a signal: costs nothing meanwhile
        self._app = app

    def listen(self, on: bool) -> None:
        """Install (or remove) the event filter; every key is let go either way."""
        self.pilot.release_all()
        if self._app is None or on == self.listening:
            return
        self.listening = on
        if on:
            self._app.installEventFilter(self)
        else:
            self._app.removeEventFilter(self)

    def close(self) -> None:
        """Stop listening (the window is closing)."""
        self.listen(False)
        if self._app is None:  # closed already (closeEvent, then shutdown)
            return
        app, self._app = self._app, None
        app.focusChanged.disconnect(self._focus_changed)

    def _ours(self, obj: QtCore.QObject) -> bool:
        return isinstance(obj, QtWidgets.QWidget) and obj.window() is self.window

    def eventFilter(self, obj: QtCore.QObject, event: QtCore.QEvent) -> bool:  # noqa: N802
        kind = event.type()
        if kind in (QtCore.QEvent.Type.KeyPress, QtCore.QEvent.Type.KeyRelease):
            return self._key(obj, event)
        if kind == QtCore.QEvent.Type.WindowDeactivate and obj is self.window:
            self.pilot.release_all()  # another window has the keys now: none stays held
        return False

    def _key(self, obj: QtCore.QObject, event) -> bool:
        key = event.key()
        if not self._ours(obj) or not KeyboardPilot.is_driving_key(key):
            return False
        release = event.type() == QtCore.QEvent.Type.KeyRelease
        if not self.active():
            self.pilot.release_all()
            return False
        if release:
            if event.isAutoRepeat():
                return True  # a repeat's release-press pair: the key is still held
            return self.pilot.release(key)  # a release always counts (modifiers or not)
        if event.modifiers() & _SHORTCUT_MODIFIERS:
            return False  # Ctrl+..., Alt+...: the window's shortcuts, not driving
        if types_text(obj) or types_text(QtWidgets.QApplication.focusWidget()):
            return False  # the field's key
        if event.isAutoRepeat():
            return True
        return self.pilot.press(key)

    def _focus_changed(self, old: QtWidgets.QWidget | None,
                       new: QtWidgets.QWidget | None) -> None:
        # A text field took the focus, or the focus left this window: no key stays held.
        if new is None or types_text(new) or new.window() is not self.window:
            self.pilot.release_all()
