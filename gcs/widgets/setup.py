"""A vehicle's Setup page: the motor test and the compass calibration, side by side.

Nothing here talks MAVLink: the buttons call :class:`SetupCommands` methods (bound by
:class:`gcs.tab.VehicleCommands` to the tab's vehicle), and what is shown is what the vehicle
reports (:class:`gcs.vehicle.VehicleState`: motor codes from SERVO_OUTPUT_RAW,
MAG_CAL_PROGRESS, MAG_CAL_REPORT, COMMAND_ACK, the vehicle's STATUSTEXTs), never what was
clicked.

- **Motor test** (``autopilot/motor_test.py`` has the vehicle's rules): a motor, a code
  (127 = stop; above pushes along the thruster's direction, below against it) and a duration.
  *Start* is enabled only while the confirmation box is ticked, the vehicle reports itself
  disarmed and the code is not the stop; each start unticks the box, so every test is
  confirmed anew.  *Stop* is always there.  The vehicle stops the test by itself when its
  time is up or this station falls silent.
- **Compass calibration** (``autopilot/mag_cal.py``): *Start* (optionally saving a good fit
  by itself), then turn the vehicle through 360° nose down and 360° nose up while the bar
  fills; the result shows the hard iron in EKF_MAG_HX/HY/HZ's terms (µT) and the fit's RMS;
  *Accept* keeps it, *Cancel* forgets it.

More sections (a log download panel, …) go in with :meth:`SetupPanel.add_section`; a section
with a ``refresh(now_s)`` method is refreshed with the page (10 Hz).
"""

from __future__ import annotations

from typing import Protocol

from PySide6 import QtCore, QtWidgets

from gcs.vehicle import MG_PER_UT, VehicleState
from rovlink.protocol import MOTOR_NAMES, MOTOR_STOP_CODE, mavlink

MOTOR_WHAT = ("main stern", "lateral fore", "lateral aft", "vertical fore", "vertical aft")
DEFAULT_CODE = 150  #: a gentle push forward
DEFAULT_DURATION_S = 3.0
MAX_DURATION_S = 10.0  #: the vehicle refuses longer runs
RESULT_NAMES = {
    mavlink.MAV_RESULT_ACCEPTED: "accepted", mavlink.MAV_RESULT_DENIED: "denied",
    mavlink.MAV_RESULT_UNSUPPORTED: "unsupported", mavlink.MAV_RESULT_FAILED: "failed",
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "not now",
}
MAG_CAL_WORDS = {
    mavlink.MAG_CAL_NOT_STARTED: "not started", mavlink.MAG_CAL_WAITING_TO_START: "waiting",
    mavlink.MAG_CAL_RUNNING_STEP_ONE: "collecting", mavlink.MAG_CAL_RUNNING_STEP_TWO: "collecting",
    mavlink.MAG_CAL_SUCCESS: "success", mavlink.MAG_CAL_FAILED: "failed",
    mavlink.MAG_CAL_FAILED_ORIENTATION: "failed (orientation)",
    mavlink.MAG_CAL_FAILED_RADIUS: "failed (radius)",
    mavlink.MAG_CAL_FAILED_OFFSETS: "failed (offsets too large)",
    mavlink.MAG_CAL_FAILED_DIAG_SCALING: "failed (scaling)",
    mavlink.MAG_CAL_FAILED_RESIDUALS_HIGH: "failed (fit too rough)",
}


class SetupCommands(Protocol):
    """What the Setup page can ask of one vehicle."""

    def motor_test(self, motor: int, code: int, duration_s: float) -> None: ...
    def motor_test_stop(self, motor: int) -> None: ...
    def start_mag_cal(self, autosave: bool) -> None: ...
    def accept_mag_cal(self) -> None: ...
    def cancel_mag_cal(self) -> None: ...


class VehicleLines:
    """The newest of the vehicle's STATUSTEXTs that start with ``prefix``, read from the status
    log as lines arrive (only the new ones are looked at)."""

    def __init__(self, state: VehicleState, *prefixes: str) -> None:
        self.state, self.prefixes = state, prefixes
        self.last = ""
        self._serial = 0

    def update(self) -> str:
        """The newest matching line so far ("" if none)."""
        s = self.state
        new = min(s.log_serial - self._serial, len(s.log))
        self._serial = s.log_serial
        if new > 0:
            for line in list(s.log)[-new:]:
                if line.source == "vehicle" and line.text.startswith(self.prefixes):
                    self.last = line.text
        return self.last


def _set_text(label: QtWidgets.QLabel, text: str) -> None:
    if label.text() != text:
        label.setText(text)


class MotorTestPanel(QtWidgets.QGroupBox):
    """One motor at a chosen code for a few seconds (module docstring)."""

    def __init__(self, state: VehicleState, commands: SetupCommands | None) -> None:
        super().__init__("Motor test")
        self.state, self.commands = state, commands
        self.motor = QtWidgets.QComboBox()
        for i, (name, what) in enumerate(zip(MOTOR_NAMES, MOTOR_WHAT, strict=True)):
            self.motor.addItem(f"{i + 1}  {name}  ({what})", i + 1)
        self.code_slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.code_slider.setRange(0, 255)
        self.code_slider.setMinimumWidth(140)
        self.code = QtWidgets.QSpinBox()
        self.code.setRange(0, 255)
        self.code.setToolTip("Motor code 0–255: 127 stops, above pushes along the thruster's "
                             "direction, below against it")
        self.code_slider.valueChanged.connect(self.code.setValue)
        self.code.valueChanged.connect(self.code_slider.setValue)
        self.code.setValue(DEFAULT_CODE)
        self.duration = QtWidgets.QDoubleSpinBox()
        self.duration.setRange(0.5, MAX_DURATION_S)
        self.duration.setDecimals(1)
        self.duration.setSuffix(" s")
        self.duration.setValue(DEFAULT_DURATION_S)
        self.confirm = QtWidgets.QCheckBox("Propellers clear, people away: spin this motor")
        self.start_button = QtWidgets.QPushButton("Start")
        self.start_button.setToolTip("MAV_CMD_DO_MOTOR_TEST: tick the box first; disarmed only")
        self.stop_button = QtWidgets.QPushButton("Stop")
        self.stop_button.setToolTip("Stop the motor test now (every motor to 127)")
        self.start_button.clicked.connect(self.start)
        self.stop_button.clicked.connect(self.stop)
        self.confirm.toggled.connect(lambda _: self._enable())
        self.code.valueChanged.connect(lambda _: self._enable())
        self.reported = QtWidgets.QLabel("—")
        self.reported.setToolTip("The motor codes the vehicle reports (SERVO_OUTPUT_RAW)")
        self.reported.setFixedWidth(260)  # it changes at 10 Hz: no re-layout of the window
        self.status = QtWidgets.QLabel("")
        self.status.setWordWrap(True)  # a long refusal must not widen the page
        self.status.setMinimumWidth(260)
        code_row = QtWidgets.QHBoxLayout()
        code_row.addWidget(self.code_slider, 1)
        code_row.addWidget(self.code)
        buttons = QtWidgets.QHBoxLayout()
        buttons.addWidget(self.start_button)
        buttons.addWidget(self.stop_button)
        form = QtWidgets.QFormLayout(self)
        form.setContentsMargins(6, 6, 6, 6)
        form.addRow("motor", self.motor)
        form.addRow("code", code_row)
        form.addRow("for", self.duration)
        form.addRow(self.confirm)
        form.addRow(buttons)
        form.addRow("vehicle", self.reported)
        form.addRow(self.status)
        self.lines = VehicleLines(state, "motor test")
        self.setEnabled(commands is not None)
        self._enable()

    def _enable(self) -> None:
        ok = (self.commands is not None and self.confirm.isChecked()
              and self.state.armed is False and self.code.value() != MOTOR_STOP_CODE)
        self.start_button.setEnabled(ok)

    def start(self) -> None:
        """Send the test shown, if confirmed; the confirmation is then spent."""
        if not self.start_button.isEnabled():
            return
        self.commands.motor_test(self.motor.currentData(), self.code.value(),
                                 self.duration.value())
        self.confirm.setChecked(False)

    def stop(self) -> None:
        """Stop the motor test."""
        if self.commands is not None:
            self.commands.motor_test_stop(self.motor.currentData())

    def refresh(self, now_s: float) -> None:
        """Follow the vehicle: arming, the codes it reports, its answer and its words."""
        s = self.state
        if s.armed and self.confirm.isChecked():
            self.confirm.setChecked(False)  # armed: no test; confirm again once disarmed
        self._enable()
        codes = s.motor_codes
        _set_text(self.reported, "—" if codes is None else "  ".join(
            f"{n} {c}" for n, c in zip(MOTOR_NAMES, codes, strict=True)))
        ack = s.acks.get(mavlink.MAV_CMD_DO_MOTOR_TEST)
        answer = f"last command {RESULT_NAMES.get(ack[0], ack[0])}" if ack else ""
        said = self.lines.update()
        if s.armed:
            text = "armed: the motor test is for a disarmed vehicle"
        else:
            text = " · ".join(t for t in (said, answer) if t)
        _set_text(self.status, text)


class CompassPanel(QtWidgets.QGroupBox):
    """The compass (hard iron) calibration (module docstring)."""

    def __init__(self, state: VehicleState, commands: SetupCommands | None) -> None:
        super().__init__("Compass calibration")
        self.state, self.commands = state, commands
        self.autosave = QtWidgets.QCheckBox("save a good fit by itself")
        self.start_button = QtWidgets.QPushButton("Start")
        self.start_button.setToolTip("MAV_CMD_DO_START_MAG_CAL; disarmed only")
        self.accept_button = QtWidgets.QPushButton("Accept")
        self.accept_button.setToolTip("Keep the fit: EKF_MAG_HX/HY/HZ (MAV_CMD_DO_ACCEPT_MAG_CAL)")
        self.cancel_button = QtWidgets.QPushButton("Cancel")
        self.cancel_button.setToolTip("Stop collecting, forget the fit")
        self.start_button.clicked.connect(lambda: self.commands.start_mag_cal(
            self.autosave.isChecked()))
        self.accept_button.clicked.connect(lambda: self.commands.accept_mag_cal())
        self.cancel_button.clicked.connect(lambda: self.commands.cancel_mag_cal())
        self.progress = QtWidgets.QProgressBar()
        self.progress.setRange(0, 100)
        self.progress.setValue(0)
        self.phase = QtWidgets.QLabel("not running")
        self.phase.setFixedWidth(260)  # it changes with every progress report
        self.result = QtWidgets.QLabel("—")
        self.result.setWordWrap(True)
        self.result.setMinimumWidth(260)
        self.said = QtWidgets.QLabel("")
        self.said.setWordWrap(True)
        buttons = QtWidgets.QHBoxLayout()
        for b in (self.start_button, self.accept_button, self.cancel_button):
            buttons.addWidget(b)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(6, 6, 6, 6)
        lay.addWidget(QtWidgets.QLabel("Disarmed, away from iron: Start, then turn the vehicle "
                                       "360° nose down and 360° nose up."))
        lay.itemAt(0).widget().setWordWrap(True)
        lay.addWidget(self.autosave)
        lay.addLayout(buttons)
        lay.addWidget(self.progress)
        lay.addWidget(self.phase)
        lay.addWidget(self.result)
        lay.addWidget(self.said)
        self.lines = VehicleLines(state, "compass cal", "calibrated: EKF_MAG_H")
        self.setEnabled(commands is not None)
        self.refresh(0.0)

    def refresh(self, now_s: float) -> None:
        """Follow the vehicle's MAG_CAL_PROGRESS and MAG_CAL_REPORT."""
        s, live = self.state, self.commands is not None
        collecting = s.mag_cal_collecting(now_s)
        report = s.mag_cal_report if s.mag_cal_report_t_s >= s.mag_cal_progress_t_s else None
        progress = s.mag_cal_progress
        if collecting:
            self.progress.setValue(progress.completion_pct)
            _set_text(self.phase, f"{MAG_CAL_WORDS.get(progress.cal_status, 'collecting')}: "
                      f"{progress.completion_pct} % (attempt {progress.attempt})")
        elif report is not None:
            good = report.cal_status == mavlink.MAG_CAL_SUCCESS
            if good:
                self.progress.setValue(100)
            _set_text(self.phase, MAG_CAL_WORDS.get(report.cal_status, str(report.cal_status)))
        else:
            _set_text(self.phase, "not running")
        _set_text(self.result, self._result_text(report))
        pending = (report is not None and report.cal_status == mavlink.MAG_CAL_SUCCESS
                   and not report.autosaved)
        self.start_button.setEnabled(live and s.armed is False)
        self.accept_button.setEnabled(live and pending and s.armed is False)
        self.cancel_button.setEnabled(live and (collecting or pending))
        _set_text(self.said, self.lines.update())

    def _result_text(self, report) -> str:
        if report is None:
            return "—"
        h = self.state.mag_cal_hard_iron_uT()
        fit = report.fitness / MG_PER_UT
        if report.cal_status != mavlink.MAG_CAL_SUCCESS:
            return f"fit RMS {fit:.2f} µT — nothing to keep"
        saved = "saved" if report.autosaved else "not saved yet: Accept or Cancel"
        return (f"hard iron {h[0]:.2f}  {h[1]:.2f}  {h[2]:.2f} µT (EKF_MAG_HX/HY/HZ), "
                f"fit RMS {fit:.2f} µT — {saved}")


class SetupPanel(QtWidgets.QWidget):
    """The Setup page: its sections in a row, scrolling sideways on a narrow window.

    Parameters
    ----------
    state : VehicleState
    commands : SetupCommands or None
        None for a tab that plays a tlog: everything shown, nothing sent.
    """

    def __init__(self, state: VehicleState, commands: SetupCommands | None,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.state, self.commands = state, commands
        self.sections: list[QtWidgets.QWidget] = []
        inner = QtWidgets.QWidget()
        self._row = QtWidgets.QHBoxLayout(inner)
        self._row.setContentsMargins(2, 2, 2, 2)
        self._row.addStretch(1)
        scroll = QtWidgets.QScrollArea()
        scroll.setWidget(inner)
        scroll.setWidgetResizable(True)
        scroll.setFrameShape(QtWidgets.QFrame.Shape.NoFrame)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(scroll)
        self.motor_test = self.add_section(MotorTestPanel(state, commands))
        self.compass = self.add_section(CompassPanel(state, commands))

    def add_section(self, widget: QtWidgets.QWidget) -> QtWidgets.QWidget:
        """Put one more section at the end of the row; return it.  A section with a
        ``refresh(now_s)`` method is refreshed with the page."""
        self._row.insertWidget(self._row.count() - 1, widget, 0, QtCore.Qt.AlignmentFlag.AlignTop)
        self.sections.append(widget)
        return widget

    def refresh(self, now_s: float) -> None:
        """Every section that wants it (10 Hz)."""
        for section in self.sections:
            refresh = getattr(section, "refresh", None)
            if refresh is not None:
                refresh(now_s)
