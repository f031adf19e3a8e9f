"""Controls of one vehicle: arm, mode, EMERGENCY, references, motor sliders, lamps and relays.

Nothing here talks MAVLink: every button calls a :class:`Commands` method (the window binds it
to :class:`gcs.link.GcsLink` and the tab's system id).  What the buttons *show* — armed, which
mode — is what the vehicle reports, never what was clicked, so a refused command is visible as
such (the refusal itself is in the status log).  The mode buttons are the dialect's modes
(ROV_CUSTOM_MODE: :data:`rovlink.protocol.MODE_NAMES`), in the order of their numbers.

Manual motor sliders are live only in MANUAL mode while "drive with sliders" is ticked; they are
released (and zeroed) when the vehicle leaves MANUAL or disarms, so they never hold a thrust the
operator forgot.  While they drive, the tab sends ROV_MOTOR_MANUAL at :data:`SLIDER_RATE_HZ`
(the vehicle holds each for FS_PILOT_TIMEOUT, 1 s).
"""

from __future__ import annotations

import math
from typing import Protocol

from PySide6 import QtCore, QtGui, QtWidgets

from gcs.link import LAMPS, MOTOR_RELAYS
from gcs.params import definitions
from gcs.vehicle import VehicleState
from gcs.widgets.hud import heading_deg
from rovlink.protocol import MODE_NAMES, MOTOR_NAMES, mavlink

SLIDER_RATE_HZ = 10.0
TERMINATE_CONFIRM_S = 3.0  #: the second click must come within this, s
PLAYBACK_HINT = "playback: controls are off"  #: what a playback tab says where live hints go
#: CTL_TYPE values and their buttons: which controller flies ALT_HOLD
CONTROLLERS = ((0, "PID", mavlink.ROV_CONTROLLER_PID), (1, "LQ", mavlink.ROV_CONTROLLER_LQ))
EMERGENCY_KEY = "F12"
#: What a yaw reference field takes, deg: a heading as the station shows them (0 to 359.9,
#: as the tape, the HUD and the numbers) or as many pilots type them (-180 to 180).  The
#: vehicle's references are shown 0 to 359.9; what was typed is kept as typed (180 stays 180,
#: -90 stays -90) while the vehicle reports the same heading back.
YAW_RANGE_DEG = (-180.0, 360.0)


def _same_heading(a_deg: float, b_deg: float) -> bool:
    """Whether two headings (deg) are the same to the field's tenth of a degree (180 and
    -180 are)."""
    return abs((a_deg - b_deg + 180.0) % 360.0 - 180.0) < 0.05


class Commands(Protocol):
    """What the controls can ask of one vehicle."""

    def arm(self, on: bool) -> None: ...
    def set_mode(self, mode: int) -> None: ...
    def emergency(self) -> None: ...
    def terminate(self) -> None: ...
    def calibrate_level(self) -> None: ...
    def param_set(self, name: str, value: float) -> float: ...
    def set_relay(self, instance: int, on: bool) -> None: ...
    def motor_manual(self, thrust: list[float]) -> None: ...
    def dec_ref(self, depth_m: float, pitch_rad: float, yaw_rad: float,
                pitch_rate_rad_s: float | None, yaw_rate_rad_s: float | None,
                n_dot_m_s: float, e_dot_m_s: float, d_dot_m_s: float) -> None: ...
    def lq_ref(self, depth_m: float, pitch_rad: float, yaw_rad: float, u_m_s: float,
               v_m_s: float) -> None: ...


def _limit(state: VehicleState, name: str) -> float:
    """A reference limit: the vehicle's value when reported, else the registry default."""
    v = state.params.values.get(name)
    return v if v is not None else definitions()[name].default


def _spin(lo: float, hi: float, decimals: int, suffix: str,
          step: float) -> QtWidgets.QDoubleSpinBox:
    box = QtWidgets.QDoubleSpinBox()
    box.setRange(lo, hi)
    box.setDecimals(decimals)
    box.setSuffix(f" {suffix}")
    box.setSingleStep(step)
    box.setKeyboardTracking(False)
    box.setMinimumWidth(88)
    return box


class ReferenceForm(QtWidgets.QWidget):
    """Reference entry for one controller: ``kind`` is "dec" or "lq".

    The spin boxes' ranges are the vehicle's REF_* limits, so a value the vehicle would clamp
    cannot be entered.  A field the operator has not touched follows the references the vehicle
    reports, so "Send" never commands a stale or accidental value (0 m: surface).  A field the
    operator types in (or steps, or has the cursor in) is never refilled: it is marked until it
    is sent or reverted.  Send, or Enter in any field, sends exactly what is shown; a field
    whose text is no number ("", "-"), or that refused a key typed in it (the "e" of "1e999",
    the letters of "nan": the spin box drops them), refuses the send with a line in the status
    log naming it, until it is typed again — by Enter and by Send alike, though the spin box
    itself would put its last value back and send that.
    """

    def __init__(self, kind: str, state: VehicleState, commands: Commands | None) -> None:
        super().__init__()
        self.kind, self.state, self.commands = kind, state, commands
        form = QtWidgets.QFormLayout(self)
        form.setContentsMargins(4, 4, 4, 4)
        form.setVerticalSpacing(2)
        self.depth = _spin(0.0, 10.0, 2, "m", 0.1)
        self.pitch = _spin(-45.0, 45.0, 1, "°", 1.0)
        self.yaw = _spin(*YAW_RANGE_DEG, 1, "°", 5.0)
        self.u = _spin(-1.5, 1.5, 2, "m/s", 0.05)
        self.v = _spin(-1.5, 1.5, 2, "m/s", 0.05)
        for name in ("depth", "pitch", "yaw", "u", "v"):
            getattr(self, name).setObjectName(name)  # named in a refusal
        form.addRow("depth", self.depth)
        if kind == "dec":
            self.pitch_is_rate = QtWidgets.QCheckBox("pitch as rate (°/s)")
            self.yaw_is_rate = QtWidgets.QCheckBox("yaw as rate (°/s)")
            self.pitch_is_rate.toggled.connect(self._limits)
            self.yaw_is_rate.toggled.connect(self._limits)
            self.d_dot = _spin(-1.5, 1.5, 2, "m/s", 0.05)
            self.d_dot.setObjectName("d_dot")
            form.addRow("pitch", self.pitch)
            form.addRow("", self.pitch_is_rate)
            form.addRow("yaw", self.yaw)
            form.addRow("", self.yaw_is_rate)
            form.addRow("surge n_dot", self.u)
            form.addRow("sway e_dot", self.v)
            form.addRow("heave d_dot", self.d_dot)
        else:
            form.addRow("pitch θ", self.pitch)
            form.addRow("yaw ψ", self.yaw)
            form.addRow("surge u", self.u)
            form.addRow("sway v", self.v)
        row = QtWidgets.QHBoxLayout()
        self.send_button = QtWidgets.QPushButton("Send")
        self.send_button.setToolTip("Send these references (ROV_DEC_REF / ROV_LQ_REF)")
        self.send_button.clicked.connect(self.send)
        self.take_button = QtWidgets.QPushButton("Take current")
        self.take_button.setToolTip("Fill in the vehicle's depth and heading now, level pitch")
        self.take_button.clicked.connect(self.take_current)
        self.revert_button = QtWidgets.QPushButton("Revert")
        self.revert_button.setToolTip("Forget the edits: show what the vehicle reports")
        self.revert_button.clicked.connect(self.revert)
        row.addWidget(self.take_button)
        row.addWidget(self.revert_button)
        row.addWidget(self.send_button)
        form.addRow(row)
        self._params_version = -1
        self.edited_boxes: set[QtWidgets.QDoubleSpinBox] = set()  #: changed since the last send
        self._filling = False
        self.boxes = [self.depth, self.pitch, self.yaw, self.u, self.v]
        if kind == "dec":
            self.boxes.append(self.d_dot)
            self.pitch_is_rate.toggled.connect(lambda _: self._edit(self.pitch))
            self.yaw_is_rate.toggled.connect(lambda _: self._edit(self.yaw))
        for box in self.boxes:
            # typing counts at the first key, not at Enter or focus loss (keyboard tracking is
            # off, so valueChanged alone would come too late: telemetry would refill the field)
            box.lineEdit().textEdited.connect(lambda _, b=box: self._edit(b))
            box.valueChanged.connect(lambda _, b=box: self._edit(b))
            box.lineEdit().returnPressed.connect(self.send)
            # A key the field's validator refuses ("e" of "1e999", the letters of "nan") never
            # shows: the field would read a number the pilot did not type ("1").  Say so, and
            # send nothing until the field is typed again.
            box.lineEdit().inputRejected.connect(lambda b=box: self._typed(b, refused=True))
            box.lineEdit().textEdited.connect(lambda _, b=box: self._typed(b))
            # Enter, or leaving the field (a click on Send), makes a spin box put back its
            # last value when its text is no number ("" or "-"): that value must not go out
            # for what the pilot typed.  Enter is stopped before the box sees it, so the text
            # stays to be corrected; after a focus change :attr:`bad_text` still knows.
            box.installEventFilter(self)
        #: field → what the pilot's typing left in it, when that is no number in range or a
        #: key was refused ("e" of "1e999"); cleared by typing a good number, a send, a revert
        self.bad_text: dict[QtWidgets.QDoubleSpinBox, tuple[str, bool]] = {}
        self._limits()
        self.setEnabled(commands is not None)

    @property
    def edited(self) -> bool:
        """Whether the operator changed a field since the last send (or revert)."""
        return bool(self.edited_boxes)

    def eventFilter(self, watched: QtCore.QObject, event: QtCore.QEvent) -> bool:  # noqa: N802
        """Refuse Enter in a field whose text is no number, before the spin box reverts it;
        note such a text when the field loses the focus, before the box puts a number back."""
        if (event.type() == QtCore.QEvent.Type.FocusOut and watched in self.boxes
                and not watched.hasAcceptableInput() and watched not in self.bad_text):
            self.bad_text[watched] = (watched.cleanText(), False)
        if (event.type() == QtCore.QEvent.Type.KeyPress
                and event.key() in (QtCore.Qt.Key.Key_Return, QtCore.Qt.Key.Key_Enter)
                and watched in self.boxes and not self._sendable()):
            return True  # the refusal is in the status log; the text stays to be corrected
        return super().eventFilter(watched, event)

    def _typed(self, box: QtWidgets.QDoubleSpinBox, refused: bool = False) -> None:
        """The pilot typed in ``box`` (or a key was refused): keep what it reads if bad."""
        retyped = len(box.cleanText()) <= 1  # the first key over a selection, or emptied
        if refused or (box in self.bad_text and self.bad_text[box][1] and not retyped):
            self.bad_text[box] = (box.cleanText(), True)  # refused once: until typed anew
        elif box.hasAcceptableInput():
            self.bad_text.pop(box, None)
        else:
            self.bad_text[box] = (box.cleanText(), False)

    def _edit(self, box: QtWidgets.QDoubleSpinBox) -> None:
        if not self._filling and box not in self.edited_boxes:
            self.edited_boxes.add(box)
            box.setStyleSheet("QDoubleSpinBox { background: #fff3b0; }")
            box.setToolTip("edited: Send (or Enter) sends it, Revert forgets it")

    def _clear_edits(self) -> None:
        self.bad_text.clear()
        for box in self.edited_boxes:
            box.setStyleSheet("")
            box.setToolTip("")
        self.edited_boxes.clear()

    def revert(self) -> None:
        """Forget the operator's edits and show the references the vehicle reports."""
        self._clear_edits()
        refs = self.state.refs_in_use()
        if refs:
            self.fill(refs)
    def _limits(self) -> None:
        s = self.state
        depth_max, pitch_max = _limit(s, "REF_DEPTH_MAX"), _limit(s, "REF_PITCH_MAX")
        rate_max, speed_max = _limit(s, "REF_RATE_MAX"), _limit(s, "REF_SPEED_MAX")
        self.depth.setMaximum(depth_max)
        for box in (self.u, self.v) + ((self.d_dot,) if self.kind == "dec" else ()):
            box.setRange(-speed_max, speed_max)
        pitch_rate = self.kind == "dec" and self.pitch_is_rate.isChecked()
        yaw_rate = self.kind == "dec" and self.yaw_is_rate.isChecked()
        limit = rate_max if pitch_rate else pitch_max
        self.pitch.setRange(-limit, limit)
        self.pitch.setSuffix(" °/s" if pitch_rate else " °")
        if yaw_rate:
            self.yaw.setRange(-rate_max, rate_max)
        else:
            self.yaw.setRange(*YAW_RANGE_DEG)
        self.yaw.setSuffix(" °/s" if yaw_rate else " °")

    def refresh(self) -> None:
        """Follow the vehicle's reference limits when its parameters change, and start from the
        references the vehicle reports (so "Send" never commands an accidental 0 m)."""
        if self.state.params.version != self._params_version:
            self._params_version = self.state.params.version
            self._filling = True
            self._limits()
            self._filling = False
        refs = self.state.refs_in_use()
        if refs:  # every field but those the operator edited or is in
            self.fill(refs, skip={b for b in self.boxes if b in self.edited_boxes or b.hasFocus()})

    def fill(self, refs: dict[str, float], skip: set = frozenset()) -> None:
        """Show ``refs`` (SI, as :meth:`VehicleState.refs_in_use` gives them) in the form,
        leaving the boxes in ``skip`` as they are."""
        self._filling = True
        try:
            self._fill(refs, skip)
        finally:
            self._filling = False

    def _fill(self, refs: dict[str, float], skip: set) -> None:
        d = math.degrees
        refs = dict(refs)
        if self.kind == "dec":
            if self.pitch not in skip:
                self.pitch_is_rate.setChecked("pitch_rate" in refs)
            if self.yaw not in skip:
                self.yaw_is_rate.setChecked("yaw_rate" in refs)
            refs["pitch"] = refs.get("pitch_rate", refs.get("pitch", math.nan))
            if "yaw_rate" in refs:
                refs["yaw"] = math.nan
                if self.yaw not in skip:
                    self.yaw.setValue(d(refs["yaw_rate"]))
        for box, key in ((self.depth, "depth"), (self.pitch, "pitch"), (self.yaw, "yaw"),
                         (self.u, "u"), (self.v, "v")):
            value = refs.get(key, math.nan)
            if box in skip or not math.isfinite(value):
                continue
            if key == "yaw":
                if not _same_heading(box.value(), d(value)):  # else keep what was typed
                    box.setValue(heading_deg(value))
            else:
                box.setValue(d(value) if key == "pitch" else value)

    def _sendable(self) -> bool:
        """Whether every field reads a number in its range and took every key typed in it;
        if not, say which field, in the status log."""
        for box in self.boxes:
            name = box.objectName() or "a field"
            text, refused = self.bad_text.get(box, (box.cleanText(), False))
            if refused:
                why = (f"{name} refused a key that is not part of a number in its range "
                       f"(it reads {text!r}): type it again")
            elif box in self.bad_text or not box.hasAcceptableInput():  # "-", "", "2."
                why = f"{name} reads {text!r}, not a number in its range"
            else:
                continue
            self.state.note(self.state.t_last_s or 0.0, f"references not sent: {why}",
                            mavlink.MAV_SEVERITY_WARNING)
            return False
        return True

    def take_current(self) -> None:
        """Fill in the current depth and heading, level pitch and no speeds (marked as edits:
        they stay until sent or reverted)."""
        s = self.state
        if math.isfinite(s.depth):
            self.depth.setValue(max(0.0, s.depth))
        if math.isfinite(s.yaw) and not (self.kind == "dec" and self.yaw_is_rate.isChecked()):
            self.yaw.setValue(heading_deg(s.yaw))
        self.pitch.setValue(0.0)
        for box in (self.u, self.v) + ((self.d_dot,) if self.kind == "dec" else ()):
            box.setValue(0.0)
        for box in self.boxes:
            self._edit(box)

    def send(self) -> None:
        """Send the references shown (the text typed in a field counts even before Enter)."""
        if self.commands is None or not self._sendable():
            return
        for box in self.boxes:
            box.interpretText()  # what is shown becomes the value
        r = math.radians
        self._clear_edits()  # from now on, show what the vehicle reports back
        if self.kind == "lq":
            self.commands.lq_ref(self.depth.value(), r(self.pitch.value()), r(self.yaw.value()),
                                 self.u.value(), self.v.value())
            return
        pitch_rate = self.pitch_is_rate.isChecked()
        yaw_rate = self.yaw_is_rate.isChecked()
        refs = self.state.refs_in_use()
        # With a rate chosen, the angle field still travels; keep the vehicle's current one.
        pitch = refs.get("pitch", 0.0) if pitch_rate else r(self.pitch.value())
        yaw = refs.get("yaw", 0.0) if yaw_rate else r(self.yaw.value())
        self.commands.dec_ref(self.depth.value(), pitch, yaw,
                              r(self.pitch.value()) if pitch_rate else None,
                              r(self.yaw.value()) if yaw_rate else None,
                              self.u.value(), self.v.value(), self.d_dot.value())


class MotorSliders(QtWidgets.QWidget):
    """Five vertical sliders, −100…100 % thrust, for MANUAL mode (module docstring)."""

    def __init__(self, state: VehicleState, commands: Commands | None) -> None:
        super().__init__()
        self.state, self.commands = state, commands
        self.enable = QtWidgets.QCheckBox("drive motors with sliders (MANUAL, armed)")
        self.enable.toggled.connect(self._toggled)
        self.sliders: list[QtWidgets.QSlider] = []
        self.codes: list[QtWidgets.QLabel] = []
        grid = QtWidgets.QGridLayout()
        for i, name in enumerate(MOTOR_NAMES):
            s = QtWidgets.QSlider(QtCore.Qt.Orientation.Vertical)
            s.setRange(-100, 100)
            s.setTickInterval(50)
            s.setTickPosition(QtWidgets.QSlider.TickPosition.TicksBothSides)
            s.setMinimumHeight(70)
            s.setEnabled(False)
            s.setToolTip(f"{name}: thrust fraction, %")
            code = QtWidgets.QLabel("—")
            code.setAlignment(QtCore.Qt.AlignmentFlag.AlignCenter)
            code.setToolTip("the motor code the vehicle reports (127 = stop)")
            grid.addWidget(QtWidgets.QLabel(name), 0, i, QtCore.Qt.AlignmentFlag.AlignCenter)
            grid.addWidget(s, 1, i, QtCore.Qt.AlignmentFlag.AlignHCenter)
            grid.addWidget(code, 2, i)
            self.sliders.append(s)
            self.codes.append(code)
        zero = QtWidgets.QPushButton("Zero all")
        zero.clicked.connect(self.zero)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        lay.addWidget(self.enable)
        lay.addLayout(grid)
        lay.addWidget(zero)
        self._next_send_s = -math.inf
        self.setEnabled(commands is not None)

    @property
    def driving(self) -> bool:
        """Whether the sliders are driving the motors now."""
        return self.enable.isChecked()

    def thrust(self) -> list[float]:
        """The sliders' values as thrust fractions −1…1."""
        return [s.value() / 100.0 for s in self.sliders]

    def zero(self) -> None:
        """All sliders to 0."""
        for s in self.sliders:
            s.setValue(0)

    def _toggled(self, on: bool) -> None:
        for s in self.sliders:
            s.setEnabled(on)
        if not on:
            self.zero()
            if self.commands is not None:
                self.commands.motor_manual([0.0] * len(MOTOR_NAMES))
        self._next_send_s = -math.inf

    def tick(self, now_s: float) -> None:
        """Send the sliders if they drive and a send is due; release them outside MANUAL."""
        s = self.state
        if self.driving and (s.mode != mavlink.ROV_MODE_MANUAL or s.armed is False):
            self.enable.setChecked(False)  # left MANUAL or disarmed: let go
            return
        if self.driving and self.commands is not None and now_s >= self._next_send_s:
            self._next_send_s = now_s + 1.0 / SLIDER_RATE_HZ
            self.commands.motor_manual(self.thrust())

    def refresh(self) -> None:
        """Show the motor codes the vehicle reports, and whether the sliders may be used."""
        codes = self.state.motor_codes
        for i, label in enumerate(self.codes):
            text = "—" if codes is None else str(codes[i])
            if label.text() != text:
                label.setText(text)
        usable = self.state.mode == mavlink.ROV_MODE_MANUAL and bool(self.state.armed)
        self.enable.setEnabled(usable or self.driving)


class RelayPanel(QtWidgets.QWidget):
    """Lamps and motor relays (MAV_CMD_DO_SET_RELAY, instances 3–4 and 0–2).

    The vehicle does not report their state, so the boxes show what was last commanded.
    """

    def __init__(self, commands: Commands | None) -> None:
        super().__init__()
        self.commands = commands
        self.boxes: dict[int, QtWidgets.QCheckBox] = {}
        lay = QtWidgets.QGridLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        for col, instance in enumerate(LAMPS):
            box = QtWidgets.QCheckBox(f"lamp {instance - 2}")
            lay.addWidget(box, 0, col)
            self.boxes[instance] = box
        for col, instance in enumerate(MOTOR_RELAYS):
            box = QtWidgets.QCheckBox(f"motor relay {instance + 1}")
            box.setChecked(True)  # the autopilot powers every motor relay while armed
            lay.addWidget(box, 1, col)
            self.boxes[instance] = box
        self.reported = QtWidgets.QLabel("board reports: —")
        self.reported.setToolTip("What the board says its outputs are (ROV_STATUS, from its "
                                 "ROV_BOARD_STATUS); the boxes are what was asked for")
        self.reported.setStyleSheet("color: #555")
        lay.addWidget(self.reported, 2, 0, 1, 3)
        for instance, box in self.boxes.items():
            box.toggled.connect(lambda on, i=instance: self._toggled(i, on))
        self.setEnabled(commands is not None)

    def _toggled(self, instance: int, on: bool) -> None:
        if self.commands is not None:
            self.commands.set_relay(instance, on)

    def show_reported(self, outputs: tuple[int, int, int]) -> None:
        """Show the board's (relays, lamps, state) from ROV_STATUS."""
        relays, lamps, state = outputs
        if state == 0:
            text = "board reports: —"
        elif state == 2:
            text = "<b style='color:#c00'>board watchdog tripped: everything off</b>"
        else:
            on = [f"relay {r + 1}" for r in MOTOR_RELAYS if relays >> r & 1]
            on += [f"lamp {i - 2}" for i in LAMPS if lamps >> (i - LAMPS[0]) & 1]
            text = "board reports on: " + (", ".join(on) if on else "nothing")
        if text != self.reported.text():
            self.reported.setText(text)


class ControlPanel(QtWidgets.QWidget):
    """Arm, disarm, modes, EMERGENCY and terminate on top; references, sliders and relays below.

    Parameters
    ----------
    state : VehicleState
    commands : Commands or None
        None for a tab that plays a tlog: everything is shown, nothing can be sent.
    """

    def __init__(self, state: VehicleState, commands: Commands | None,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.state, self.commands = state, commands
        live = commands is not None
        self.arm_button = QtWidgets.QPushButton("ARM")
        self.disarm_button = QtWidgets.QPushButton("DISARM")
        self.arm_button.clicked.connect(lambda: commands.arm(True))
        self.disarm_button.clicked.connect(lambda: commands.arm(False))
        self.mode_buttons: dict[int, QtWidgets.QPushButton] = {}
        modes = QtWidgets.QHBoxLayout()
        for mode, label in MODE_NAMES.items():  # every mode of the dialect, in its order
            b = QtWidgets.QPushButton(label)
            b.clicked.connect(lambda _=False, m=mode: commands.set_mode(m))
            modes.addWidget(b)
            self.mode_buttons[mode] = b
        # The controller of ALT_HOLD is a parameter (CTL_TYPE); what flies now is reported.
        controllers = QtWidgets.QHBoxLayout()
        controllers.addWidget(QtWidgets.QLabel("ALT_HOLD by"))
        self.controller_buttons: dict[int, QtWidgets.QPushButton] = {}
        for value, label, _ in CONTROLLERS:
            b = QtWidgets.QPushButton(label)
            b.setToolTip(f"PARAM_SET CTL_TYPE {value}: ALT_HOLD is flown by the {label} "
                         "controller (STABILIZE is always PID)")
            b.clicked.connect(lambda _=False, v=value: commands.param_set("CTL_TYPE", v))
            controllers.addWidget(b)
            self.controller_buttons[value] = b
        self.flying_label = QtWidgets.QLabel("")
        self.flying_label.setToolTip("The controller flying now, as ROV_STATUS reports it")
        controllers.addWidget(self.flying_label, 1)
        self.surface_label = QtWidgets.QLabel("")
        self.surface_label.setWordWrap(True)  # a long note must not widen the column
        # Two lines kept for it whether it says anything or not: a hint that appears (SURFACE
        # and why) must not push EMERGENCY and the forms down under the pilot's pointer.
        bold = QtGui.QFont(self.surface_label.font())
        bold.setBold(True)
        self.surface_label.setFixedHeight(2 * QtGui.QFontMetrics(bold).lineSpacing() + 2)
        self.surface_label.setAlignment(QtCore.Qt.AlignmentFlag.AlignLeft
                                        | QtCore.Qt.AlignmentFlag.AlignTop)
        self.emergency_button = QtWidgets.QPushButton(f"EMERGENCY  ({EMERGENCY_KEY})")
        self.emergency_button.setToolTip("Stop translating, level and rise to the surface "
                                         f"(MAV_CMD_NAV_RETURN_TO_LAUNCH). Key: {EMERGENCY_KEY}; "
                                         f"Shift+{EMERGENCY_KEY} for every vehicle.")
        self.emergency_button.setMinimumHeight(54)
        f = self.emergency_button.font()
        f.setPointSize(15)
        f.setBold(True)
        self.emergency_button.setFont(f)
        self.emergency_button.setStyleSheet(
            "QPushButton { background: #d00000; color: white; border: 3px solid #700; "
            "border-radius: 6px; } QPushButton:pressed { background: #900; }"
            "QPushButton:disabled { background: #b88; }")
        self.emergency_button.clicked.connect(lambda: commands.emergency())
        self.terminate_button = QtWidgets.QPushButton("Stop motors (terminate)")
        self.terminate_button.setToolTip("MAV_CMD_DO_FLIGHTTERMINATION: motors stop and the "
                                         "vehicle disarms; click twice to confirm")
        self.terminate_button.clicked.connect(self._terminate_clicked)
        self._terminate_armed_until = -math.inf
        self.level_button = QtWidgets.QPushButton("Calibrate level")
        self.level_button.setToolTip("Disarmed, still and upright: learn the accelerometer's y "
                                     "bias (MAV_CMD_PREFLIGHT_CALIBRATION, level horizon), 2 s")
        self.level_button.clicked.connect(lambda: commands.calibrate_level())

        self.dec_form = ReferenceForm("dec", state, commands)
        self.lq_form = ReferenceForm("lq", state, commands)
        self.sliders = MotorSliders(state, commands)
        self.relays = RelayPanel(commands)
        pages = QtWidgets.QTabWidget()
        pages.addTab(self.dec_form, "Ref DEC")
        pages.addTab(self.lq_form, "Ref LQ")
        pages.addTab(self.sliders, "Motors")
        pages.addTab(self.relays, "Lamps/relays")
        self.pages = pages

        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        arm_row = QtWidgets.QHBoxLayout()
        arm_row.addWidget(self.arm_button)
        arm_row.addWidget(self.disarm_button)
        lay.addLayout(arm_row)
        lay.addLayout(modes)
        lay.addLayout(controllers)
        lay.addWidget(self.surface_label)
        lay.addWidget(self.emergency_button)
        # Side by side, in halves that no text changes ("Click again: STOP MOTORS"): the
        # column stays short enough for Ref DEC's Send to be in sight at 1280×800.
        rare = QtWidgets.QGridLayout()
        for col, button in enumerate((self.terminate_button, self.level_button)):
            button.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored,
                                 QtWidgets.QSizePolicy.Policy.Fixed)
            rare.addWidget(button, 0, col)
            rare.setColumnStretch(col, 1)
        lay.addLayout(rare)
        lay.addWidget(pages, 1)
        for w in [self.arm_button, self.disarm_button, self.emergency_button,
                  self.terminate_button, self.level_button, *self.mode_buttons.values(),
                  *self.controller_buttons.values()]:
            w.setEnabled(live)
        if not live:
            self.surface_label.setText(PLAYBACK_HINT)
        self._shown: tuple = ()

    def _terminate_clicked(self) -> None:
        now = QtCore.QDateTime.currentMSecsSinceEpoch() / 1000.0
        if now <= self._terminate_armed_until:
            self._terminate_armed_until = -math.inf
            self.terminate_button.setText("Stop motors (terminate)")
            self.commands.terminate()
        else:
            self._terminate_armed_until = now + TERMINATE_CONFIRM_S
            self.terminate_button.setText("Click again: STOP MOTORS")
            QtCore.QTimer.singleShot(int(TERMINATE_CONFIRM_S * 1000), self._terminate_reset)

    def _terminate_reset(self) -> None:
        now = QtCore.QDateTime.currentMSecsSinceEpoch() / 1000.0
        if now > self._terminate_armed_until:
            self.terminate_button.setText("Stop motors (terminate)")

    def tick(self, now_s: float) -> None:
        """The fast part: motor sliders (every network poll)."""
        self.sliders.tick(now_s)

    def refresh(self) -> None:
        """Show the reported arming and mode (10 Hz)."""
        s = self.state
        ctl_type = s.params.values.get("CTL_TYPE")
        shown = (s.armed, s.mode, s.controller, ctl_type, s.mode_reason)
        if shown != self._shown:
            self._shown = shown
            on = "QPushButton { background: %s; color: white; font-weight: bold; }"
            self.arm_button.setStyleSheet(on % "#c00000" if s.armed else "")
            self.disarm_button.setStyleSheet(on % "#2e7d32" if s.armed is False else "")
            for mode, b in self.mode_buttons.items():
                b.setStyleSheet(on % "#1565c0" if s.mode == mode else "")
            for value, b in self.controller_buttons.items():
                b.setStyleSheet(on % "#6a1b9a" if ctl_type == value else "")
            flying = {c: label for _, label, c in CONTROLLERS}.get(s.controller)
            self.flying_label.setText(f"flying: <b>{flying}</b>" if flying else "")
            why = f" ({s.mode_reason})" if s.mode_reason else ""
            if s.mode == mavlink.ROV_MODE_SURFACE:
                hint = (f"<b style='color:#c00'>SURFACE{why}: emergency ascent — pick a mode "
                        "to take over</b>")
            elif s.mode_reason.startswith(("FAILSAFE", "estimator")):  # a mode no one chose
                hint = f"<b style='color:#a60'>{s.mode_name}{why}</b>"
            else:  # nothing to say: no SURFACE hint left from before (a playback seek back)
                hint = "" if self.commands is not None else PLAYBACK_HINT
            self.surface_label.setText(hint)
            self.surface_label.setToolTip(hint)  # whole, should two lines not hold it
        self.dec_form.refresh()
        self.lq_form.refresh()
        self.sliders.refresh()
        self.relays.show_reported(s.board_outputs)


def emergency_shortcut(parent: QtWidgets.QWidget, callback, all_callback) -> list[QtGui.QShortcut]:
    """The EMERGENCY keys for the whole window: F12 (this tab's vehicle), Shift+F12 (all)."""
    ctx = QtCore.Qt.ShortcutContext.ApplicationShortcut
    one = QtGui.QShortcut(QtGui.QKeySequence(EMERGENCY_KEY), parent, context=ctx)
    one.activated.connect(callback)
    every = QtGui.QShortcut(QtGui.QKeySequence(f"Shift+{EMERGENCY_KEY}"), parent, context=ctx)
    every.activated.connect(all_callback)
    return [one, every]
