"""The Simulation panel: inject faults into a simulated vehicle, and see what the SITL said.

A SITL (``rov sitl``) serves a *truth channel*: it binds a UDP port (``--truth``, default
``udpin:127.0.0.1:14602``) and sends ground truth (ROV_STATE, source TRUTH) to every peer
that said hello within the last few seconds; a peer injects a fault with ROV_SIM_FAULT and
the SITL answers every one with a STATUSTEXT to every peer (INFO ``"injected leak"``, or
WARNING and why it refused), and says on its own when it falls behind real time (WARNING
``"SITL 0.3 s late (2x): machine too busy"``); the panel shows every such line.  The station
reaches it through its own link, :class:`SimTruthLinks` (``rov gcs --sim-truth ADDR``), never
through the autopilot: the autopilot cannot tell a SITL from the real board, and must not.

- :class:`SimTruthLinks` — one link per truth address; says hello (a HEARTBEAT a second),
  reads the truth and the answers, and files them by the vehicle's system id (the SITL sends
  as its vehicle's id).
- :class:`SimulationPanel` — one vehicle's buttons: leak, magnetometer burst, stuck pressure,
  dead motor, link drop, buoyancy change, current, every other fault of the table from a list
  (its channel, value and direction beside it), clear all; and the SITL's answers.  The tab
  shows it only while that vehicle's truth arrives (:meth:`SimTruthLinks.present`).

The fault names, units and ranges are the SITL's table (``rovlink/sim_faults.py``), spoken as
MAVLink: the station imports nothing of ``sitl``.
"""

from __future__ import annotations

import collections
import math
import time
from dataclasses import dataclass, field

from PySide6 import QtCore, QtWidgets

from rovlink.endpoint import Endpoint
from rovlink.links import LinkError, client_address, open_transport
from rovlink.protocol import COMP_GCS, MOTOR_NAMES, N_PRESSURE, mavlink
from rovlink.sim_faults import FAULTS

HELLO_S = 1.0  #: say hello this often, s (the SITL forgets a peer silent for 5 s)
PRESENT_S = 3.0  #: a vehicle's truth channel counts as present while heard within this, s
ACKS_KEPT = 8  #: answers shown in the panel


@dataclass
class SimVehicle:
    """What one vehicle's SITL has said on its truth channel."""

    link: SimTruthLink
    heard_s: float = -math.inf  #: when truth last arrived, monotonic s
    truth_depth_m: float = math.nan
    #: the SITL's answers, newest last: (monotonic s, MAV_SEVERITY, text)
    answers: collections.deque = field(
        default_factory=lambda: collections.deque(maxlen=ACKS_KEPT))


class SimTruthLink:
    """A link to one SITL's truth channel.

    Parameters
    ----------
    address : str
        The SITL's ``--truth`` address; its ``udpin:`` form is read as where the SITL listens.
    system_id : int
        This station's MAVLink system id.

    Raises
    ------
    LinkError
        When the address cannot be opened.
    """

    def __init__(self, address: str, system_id: int = 255) -> None:
        self.address = client_address(address)
        self.endpoint = Endpoint(open_transport(self.address), system_id, COMP_GCS)
        self._hello_at = -math.inf

    def poll(self, vehicles: dict[int, SimVehicle]) -> None:
        """Say hello when due, read what arrived and file it in ``vehicles`` by system id."""
        now = time.monotonic()
        if now - self._hello_at >= HELLO_S:
            self._hello_at = now
            self.endpoint.send(self.endpoint.mav.heartbeat_encode(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                mavlink.MAV_STATE_ACTIVE))
        for msg in self.endpoint.recv():
            kind = msg.get_type()
            if kind not in ("ROV_STATE", "STATUSTEXT"):
                continue
            sysid = msg.get_srcSystem()
            v = vehicles.get(sysid)
            if v is None or v.link is not self:
                v = vehicles[sysid] = SimVehicle(self)
            if kind == "ROV_STATE" and msg.source == mavlink.ROV_STATE_TRUTH:
                v.heard_s = now
                v.truth_depth_m = msg.pos_ned[2]
            elif kind == "STATUSTEXT":
                v.answers.append((now, msg.severity, msg.text))

    def send_fault(self, name: str, index: int = 0, value: float = 0.0,
                   duration_s: float = 0.0, direction_deg: float = 0.0) -> None:
        """Send one ROV_SIM_FAULT (``duration_s`` 0 = until cleared, negative = clear)."""
        self.endpoint.send(self.endpoint.mav.rov_sim_fault_encode(
            name.encode(), index, value, duration_s, direction_deg))

    def close(self) -> None:
        """Close the socket."""
        self.endpoint.close()


class SimTruthLinks:
    """Every truth channel the station was given, and what each vehicle's SITL has said.

    Parameters
    ----------
    addresses : list of str
        ``rov gcs --sim-truth`` addresses (one per SITL).
    system_id : int
        This station's MAVLink system id.
    """

    def __init__(self, addresses: list[str] | None = None, system_id: int = 255) -> None:
        self.links: list[SimTruthLink] = []
        self.problems: list[str] = []  #: addresses that could not be opened, as sentences
        self.vehicles: dict[int, SimVehicle] = {}
        for address in addresses or []:
            try:
                self.links.append(SimTruthLink(address, system_id))
            except LinkError as e:
                self.problems.append(f"simulation truth channel: {e}")

    def poll(self) -> None:
        """Read every link (non-blocking; the window calls it on its fast timer)."""
        for link in self.links:
            link.poll(self.vehicles)

    def present(self, sysid: int) -> bool:
        """Whether vehicle ``sysid``'s SITL truth arrived within :data:`PRESENT_S`."""
        v = self.vehicles.get(sysid)
        return v is not None and time.monotonic() - v.heard_s < PRESENT_S

    def close(self) -> None:
        """Close every link."""
        for link in self.links:
            link.close()


class SimulationPanel(QtWidgets.QGroupBox):
    """One vehicle's fault buttons and the SITL's answers (module docstring).

    Parameters
    ----------
    links : SimTruthLinks
    sysid : int
        The vehicle's system id.
    """

    def __init__(self, links: SimTruthLinks, sysid: int,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(f"Simulation (SITL of vehicle {sysid})", parent)
        self.links, self.sysid = links, sysid
        self.buttons: dict[str, QtWidgets.QPushButton] = {}
        # The rows scroll inside the page: the page's height must not set the bottom pane's
        # minimum (a hidden tab's page still counts), or the pane squeezes the controls above
        # it and Ref DEC's Send goes out of sight at the default 1280×800.
        rows_widget = QtWidgets.QWidget()
        grid = QtWidgets.QGridLayout(rows_widget)
        self._grid = grid
        scroll = QtWidgets.QScrollArea()
        scroll.setWidget(rows_widget)
        scroll.setWidgetResizable(True)
        scroll.setFrameShape(QtWidgets.QFrame.Shape.NoFrame)
        outer = QtWidgets.QVBoxLayout(self)
        outer.setContentsMargins(0, 0, 0, 0)
        outer.addWidget(scroll)

        self.duration = self._spin(0.0, 600.0, 0.0, " s", 1, "0 = until cleared")
        self.mag_uT = self._spin(-1000.0, 1000.0, 40.0, " µT", 0)
        self.pressure_channel = QtWidgets.QComboBox()
        self.pressure_channel.addItems([f"channel {i}" for i in range(N_PRESSURE)])
        self.motor = QtWidgets.QComboBox()
        self.motor.addItems([f"{i} {name}" for i, name in enumerate(MOTOR_NAMES)])
        self.link_side = QtWidgets.QComboBox()
        self.link_side.addItem("board sends nothing", "link_tx_drop")
        self.link_side.addItem("board hears nothing", "link_rx_drop")
        self.buoyancy_N = self._spin(-200.0, 200.0, -10.0, " N", 1,
                                     "added to the buoyancy B; negative = heavier")
        self.current_speed = self._spin(0.0, 3.0, 0.3, " m/s", 2)
        self.current_towards = self._spin(-360.0, 360.0, 90.0, " °", 0,
                                          "where the water flows to, from north (90 = east)")

        rows = (
            ("leak", "Leak", (), "the leak sensor reads wet"),
            ("mag_burst", "Magnetometer burst", (self.mag_uT,), "along body x+z"),
            ("pressure_stuck", "Stuck pressure", (self.pressure_channel,), ""),
            ("motor_dead", "Dead motor", (self.motor,), ""),
            ("link", "Link drop", (self.link_side,), ""),
            ("buoyancy", "Buoyancy change", (self.buoyancy_N,), ""),
            ("current", "Current", (self.current_speed, QtWidgets.QLabel("towards"),
                                    self.current_towards), ""),
        )
        # Every other fault of the SITL's table (rovlink.sim_faults), with its own arguments.
        offered = {"leak", "mag_burst", "pressure_stuck", "motor_dead", "link_tx_drop",
                   "link_rx_drop", "buoyancy", "current"}
        self.other_fault = QtWidgets.QComboBox()
        for name, spec in FAULTS.items():
            if name not in offered:
                self.other_fault.addItem(name, name)
                self.other_fault.setItemData(self.other_fault.count() - 1, spec.effect,
                                             QtCore.Qt.ItemDataRole.ToolTipRole)
        self.other_index = QtWidgets.QComboBox()
        self.other_value = self._spin(-1000.0, 1000.0, 0.0, "", 2)
        self.other_direction = self._spin(-360.0, 360.0, 0.0, " °", 0)
        self.other_fault.currentIndexChanged.connect(self._other_fault_chosen)
        rows += (("other", "Inject", (self.other_fault, self.other_index, self.other_value,
                                      self.other_direction), "the fault chosen beside"),)
        for r, (key, label, inputs, tip) in enumerate(rows):
            button = QtWidgets.QPushButton(label)
            button.setToolTip(tip)
            button.clicked.connect(lambda _=False, k=key: self.inject(k))
            self.buttons[key] = button
            grid.addWidget(button, r, 0)
            box = QtWidgets.QHBoxLayout()
            for w in inputs:
                box.addWidget(w)
            box.addStretch(1)
            grid.addLayout(box, r, 1)
        # only now, in the layout: a widget without a parent that is made visible becomes a
        # window of its own, which takes the keyboard focus from the station's
        self._other_fault_chosen()
        r = len(rows)
        grid.addWidget(QtWidgets.QLabel("for"), r, 0, QtCore.Qt.AlignmentFlag.AlignRight)
        grid.addWidget(self.duration, r, 1)
        clear = QtWidgets.QPushButton("Clear all")
        clear.clicked.connect(self.clear_all)
        self.buttons["clear"] = clear
        grid.addWidget(clear, r + 1, 0)
        self.answers = QtWidgets.QLabel("")
        self.answers.setTextFormat(QtCore.Qt.TextFormat.PlainText)
        self.answers.setAlignment(QtCore.Qt.AlignmentFlag.AlignTop)
        self.answers.setMinimumWidth(260)
        self.answers.setToolTip("what the SITL said (answers, its lag reports), newest first")
        self.truth = QtWidgets.QLabel("")  # the SITL's truth: what the estimate should see
        grid.addWidget(self.truth, r + 1, 1)
        grid.addWidget(QtWidgets.QLabel("SITL said:"), 0, 2)
        grid.addWidget(self.answers, 1, 2, r + 1, 1)
        grid.setColumnStretch(2, 1)
        self._shown = ()

    @staticmethod
    def _spin(lo: float, hi: float, value: float, suffix: str, decimals: int,
              tip: str = "") -> QtWidgets.QDoubleSpinBox:
        spin = QtWidgets.QDoubleSpinBox()
        spin.setRange(lo, hi)
        spin.setDecimals(decimals)
        spin.setValue(value)
        spin.setSuffix(suffix)
        spin.setToolTip(tip)
        return spin

    def _other_fault_chosen(self) -> None:
        """Fit the inputs beside "Inject" to the fault chosen: its channels, its value's unit,
        range and default, and whether it has a direction."""
        spec = FAULTS[self.other_fault.currentData()]
        self.other_index.clear()
        self.other_index.addItems([f"{i} {n}" if n != str(i) else n
                                   for i, n in enumerate(spec.indices)])
        self.other_index.setVisible(bool(spec.indices))
        has_value = "value" in spec.args
        self.other_value.setVisible(has_value)
        if has_value:
            lo, hi = spec.value_range
            self.other_value.setRange(lo if math.isfinite(lo) else -1e6,
                                      hi if math.isfinite(hi) else 1e6)
            self.other_value.setSuffix(f" {spec.unit}" if spec.unit else "")
            if spec.default_value is not None:
                self.other_value.setValue(spec.default_value)
        self.other_direction.setVisible("direction" in spec.args)
        self.other_direction.setToolTip(spec.direction_text if "direction" in spec.args else "")

    def _link(self) -> SimTruthLink | None:
        v = self.links.vehicles.get(self.sysid)
        return v.link if v is not None else None

    def inject(self, key: str) -> None:
        """Send the fault of button ``key`` with the values in its inputs."""
        link = self._link()
        if link is None:
            return
        duration = self.duration.value()
        if key == "leak":
            link.send_fault("leak", value=1.0, duration_s=duration)
        elif key == "mag_burst":
            link.send_fault("mag_burst", value=self.mag_uT.value(), duration_s=duration)
        elif key == "pressure_stuck":
            link.send_fault("pressure_stuck", index=self.pressure_channel.currentIndex(),
                            duration_s=duration)
        elif key == "motor_dead":
            link.send_fault("motor_dead", index=self.motor.currentIndex(), duration_s=duration)
        elif key == "link":
            link.send_fault(self.link_side.currentData(), duration_s=duration)
        elif key == "buoyancy":
            link.send_fault("buoyancy", value=self.buoyancy_N.value(), duration_s=duration)
        elif key == "current":
            link.send_fault("current", value=self.current_speed.value(), duration_s=duration,
                            direction_deg=self.current_towards.value())
        elif key == "other":
            spec = FAULTS[self.other_fault.currentData()]
            link.send_fault(spec.name, index=max(0, self.other_index.currentIndex()),
                            value=self.other_value.value() if "value" in spec.args else 0.0,
                            duration_s=duration, direction_deg=self.other_direction.value())

    def clear_all(self) -> None:
        """End every fault of this vehicle's SITL."""
        link = self._link()
        if link is not None:
            link.send_fault("all", duration_s=-1.0)

    def answer_lines(self) -> list[str]:
        """The SITL's answers, newest first, as shown."""
        v = self.links.vehicles.get(self.sysid)
        if v is None:
            return []
        return [("⚠ " if severity <= mavlink.MAV_SEVERITY_WARNING else "✓ ") + text
                for _, severity, text in reversed(v.answers)]

    def refresh(self, now_s: float = 0.0) -> None:
        """Show the SITL's answers (10 Hz)."""
        lines = tuple(self.answer_lines())
        if lines != self._shown:
            self._shown = lines
            self.answers.setText("\n".join(lines))
        v = self.links.vehicles.get(self.sysid)
        depth = v.truth_depth_m if v is not None else math.nan
        text = f"true depth {depth:.2f} m" if math.isfinite(depth) else ""
        if self.truth.text() != text:
            self.truth.setText(text)
