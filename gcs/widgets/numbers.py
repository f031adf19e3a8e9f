"""The numbers: attitude, rates, depth, references, motor codes, batteries, leak, link quality.

Angles in degrees and rates in °/s at the interface, everything else SI (README.md,
"Conventions").  Values not received yet show as "—".  Refreshed ten times a second; a label is
only touched when its text changes, which keeps Qt's layout work away.
"""

from __future__ import annotations

import math

from PySide6 import QtGui, QtWidgets

from gcs.vehicle import VehicleState
from gcs.widgets.hud import heading_text
from rovlink.protocol import FAILSAFE_NAMES, MOTOR_NAMES, N_BATTERY

DASH = "—"
#: What the less obvious numbers mean (their labels' and values' tooltips).
TIPS = {
    "mag rej": "Compass samples the vehicle's estimator rejected since it started, because the "
               "field's strength was off the Earth's (EKF_EPS_M) or its dip or heading did "
               "not fit: a magnet, a motor's current or a compass to calibrate. A few now and "
               "then is normal; a count that climbs at rest is not.",
    "acc rej": "Accelerometer samples the estimator rejected since it started, because they "
               "were not gravity alone (EKF_EPS_A) or did not fit the attitude: hard "
               "manoeuvres, knocks.",
    "refused": "Frames from a ground station the vehicle refused: bad CRC, bad signature, "
               "unknown message id.",
    "loss %": "Messages missing from the sequence numbers over the last 5 s, % of those sent.",
}


def fmt(value: float | None, spec: str, scale: float = 1.0) -> str:
    """``value × scale`` formatted with ``spec``, or "—" when unknown or not finite."""
    if value is None or not math.isfinite(value):
        return DASH
    return format(value * scale, spec)


def deg(value: float | None, spec: str = "+6.1f") -> str:
    """Radians shown as degrees."""
    return fmt(value, spec, 180.0 / math.pi)


def heading(value: float | None) -> str:
    """Radians shown as a heading, 000.0–359.9° (359.96° is 000.0°), as everywhere
    (:func:`gcs.widgets.hud.heading_text`)."""
    if value is None or not math.isfinite(value):
        return DASH
    return heading_text(value)


class NumbersPanel(QtWidgets.QWidget):
    """A compact grid of labelled values (module docstring)."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.values: dict[str, QtWidgets.QLabel] = {}
        mono = QtGui.QFontDatabase.systemFont(QtGui.QFontDatabase.SystemFont.FixedFont)
        mono.setPointSizeF(9)
        grid = QtWidgets.QGridLayout(self)
        grid.setContentsMargins(2, 2, 2, 2)
        grid.setHorizontalSpacing(8)
        grid.setVerticalSpacing(1)
        columns = [
            ("Attitude", ["roll °", "pitch °", "yaw °", "p °/s", "q °/s", "r °/s"]),
            ("Depth", ["depth m", "rate m/s", "p0 hPa", "p1 hPa", "mode", "armed"]),
            ("Reference", ["ref depth m", "ref pitch °", "ref yaw °", "ref u m/s", "ref v m/s",
                           "saturated"]),
            ("Motors", [f"{n} code" for n in MOTOR_NAMES] + ["leak"]),
            ("Battery", [f"pack {i + 1} V" for i in range(N_BATTERY)] + ["lowest V"]),
            ("Link", ["msgs/s", "heartbeat s", "loss %", "mag rej", "acc rej", "refused"]),
        ]
        for col, (title, names) in enumerate(columns):
            head = QtWidgets.QLabel(f"<b>{title}</b>")
            grid.addWidget(head, 0, 2 * col, 1, 2)
            for row, name in enumerate(names, start=1):
                label = QtWidgets.QLabel(name)
                label.setStyleSheet("color: #555")
                value = QtWidgets.QLabel(DASH)
                value.setFont(mono)
                # A fixed size keeps a changing text from re-laying out (and repainting) the
                # whole window ten times a second.
                widest = "STABILIZE PID" if name == "mode" else "-0000.00"
                value.setFixedSize(QtGui.QFontMetrics(mono).horizontalAdvance(widest) + 4,
                                   QtGui.QFontMetrics(mono).height() + 2)
                if name in TIPS:
                    label.setToolTip(TIPS[name])
                    value.setToolTip(TIPS[name])
                grid.addWidget(label, row, 2 * col)
                grid.addWidget(value, row, 2 * col + 1)
                self.values[name] = value
        self.failsafe_line = QtWidgets.QLabel("")
        self.failsafe_line.setWordWrap(True)
        grid.addWidget(self.failsafe_line, 8, 0, 1, 2 * len(columns))

    def text(self, name: str) -> str:
        """The text shown for ``name`` (for tests)."""
        return self.values[name].text()

    def _set(self, name: str, text: str, style: str = "") -> None:
        label = self.values[name]
        if label.text() != text:
            label.setText(text)
        if label.styleSheet() != style:
            label.setStyleSheet(style)

    def refresh(self, s: VehicleState, now_s: float) -> None:
        """Show the values of ``s`` as of ``now_s`` (s)."""
        self._set("roll °", deg(s.roll))
        self._set("pitch °", deg(s.pitch))
        self._set("yaw °", heading(s.yaw))
        self._set("p °/s", deg(s.p))
        self._set("q °/s", deg(s.q))
        self._set("r °/s", deg(s.r))
        self._set("depth m", fmt(s.depth, "6.2f"))
        self._set("rate m/s", fmt(s.depth_rate, "+6.2f"))
        self._set("p0 hPa", fmt(s.pressure_hpa[0], "7.1f"))
        self._set("p1 hPa", fmt(s.pressure_hpa[1], "7.1f"))
        self._set("mode", s.mode_name)
        armed = DASH if s.armed is None else "ARMED" if s.armed else "disarmed"
        self._set("armed", armed, "color: #c00; font-weight: bold" if s.armed else "")
        refs = s.refs_in_use()
        self._set("ref depth m", fmt(refs.get("depth"), "6.2f"))
        if "pitch_rate" in refs:
            self._set("ref pitch °", deg(refs["pitch_rate"]) + "/s")
        else:
            self._set("ref pitch °", deg(refs.get("pitch")))
        if "yaw_rate" in refs:
            self._set("ref yaw °", deg(refs["yaw_rate"]) + "/s")
        else:
            yaw = refs.get("yaw")
            self._set("ref yaw °", heading(yaw))
        self._set("ref u m/s", fmt(refs.get("u"), "+5.2f"))
        self._set("ref v m/s", fmt(refs.get("v"), "+5.2f"))
        heard = s.t_last_s is not None
        self._set("saturated", DASH if not heard else "yes" if s.saturated else "no",
                  "color: #c60; font-weight: bold" if s.saturated else "")
        codes = s.motor_codes
        for i, name in enumerate(MOTOR_NAMES):
            self._set(f"{name} code", DASH if codes is None else f"{codes[i]:3d}")
        self._set("leak", "WET" if s.leak else "dry" if s.t_last_s is not None else DASH,
                  "background: #d00; color: white; font-weight: bold" if s.leak else "")
        low = s.battery_low_v()
        for i, v in enumerate(s.battery_v):
            style = "color: #c00; font-weight: bold" if math.isfinite(v) and v < low else ""
            self._set(f"pack {i + 1} V", fmt(v, "5.2f"), style)
        lowest = s.battery_min_v
        self._set("lowest V", fmt(lowest, "5.2f"),
                  "color: #c00; font-weight: bold" if math.isfinite(lowest) and lowest < low
                  else "")
        rate = s.link.rate_hz(now_s) if s.t_last_s is not None else math.nan
        self._set("msgs/s", fmt(rate, "5.0f"))
        age = s.heartbeat_age_s(now_s)
        self._set("heartbeat s", fmt(age, "5.1f"),
                  "color: #c00; font-weight: bold" if 1.5 < age < math.inf else "")
        self._set("loss %", fmt(s.link.loss_pct(now_s), "5.1f"))
        for name, value in (("mag rej", s.mag_rejected), ("acc rej", s.acc_rejected),
                            ("refused", s.gcs_refused)):
            self._set(name, f"{value}" if heard else DASH)
        active = [name for bit, name in FAILSAFE_NAMES.items() if s.failsafes & bit]
        text = ("<b style='color:#c00'>failsafes: " + ", ".join(active) + "</b>") if active \
            else ""
        if self.failsafe_line.text() != text:
            self.failsafe_line.setText(text)
