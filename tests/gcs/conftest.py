"""Test support for the ground station: a synthetic vehicle, a lockstep vehicle over UDP, a window.

- :class:`FakeVehicle` — a vehicle-side endpoint on UDP that streams the autopilot's telemetry
  mix (the messages and units of ``autopilot/node.py``) from values the test sets, answers
  commands, PARAM and TIMESYNC requests, and records everything the station sends — "capture
  on the vehicle-side endpoint".
- :class:`LockstepVehicle` — the real SITL + autopilot (:class:`autopilot.lockstep.Lockstep`)
  whose GCS link is put on UDP towards the station, stepped in real time by a Qt timer.
- the ``window`` fixture — a :class:`gcs.app.MainWindow` listening on a free local UDP port.

Every wait is ``qtbot.waitUntil`` on a condition; nothing sleeps.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import pytest

from rovlink.endpoint import Endpoint
from rovlink.links import UdpTransport
from rovlink.protocol import COMP_AUTOPILOT, COMP_BOARD, DIALECT_VERSION, mavlink
from rovlink.tlog import TlogWriter


class HeldLink:
    """A transport that holds what is written for ``delay_s`` (wall s) before it goes: a link
    that queues (a slow radio, a full buffer on the way), in order."""

    def __init__(self, transport) -> None:
        self.transport = transport
        self.delay_s = 0.0
        self._held: list[tuple[float, bytes]] = []

    def write(self, data: bytes) -> None:
        if self.delay_s <= 0.0 and not self._held:
            self.transport.write(data)
        else:
            self._held.append((time.monotonic() + self.delay_s, bytes(data)))
        self.flush()

    def flush(self) -> None:
        now = time.monotonic()
        while self._held and self._held[0][0] <= now:
            self.transport.write(self._held.pop(0)[1])

    def read(self, timeout_s: float = 0.0) -> bytes:
        return self.transport.read(timeout_s)

    def close(self) -> None:
        self.transport.close()


class FakeVehicle:
    """A synthetic vehicle talking to the station at ``127.0.0.1:gcs_port`` (module docstring).

    Parameters
    ----------
    gcs_port : int
        The station's UDP port.
    sysid : int
    tlog : path, optional
        Log both directions, as the vehicle saw them.
    """

    def __init__(self, gcs_port: int, sysid: int = 1, tlog=None, realtime: bool = False) -> None:
        #: its link to the station (``link.delay_s`` holds every frame that long on the way)
        self.link = HeldLink(UdpTransport("127.0.0.1", gcs_port, listen=False))
        self.ep = Endpoint(self.link, sysid, COMP_AUTOPILOT, tlog=tlog)
        self.sysid = sysid
        self.received: list = []
        self.t_s = 0.0  #: the vehicle's clock (its messages' time_boot_ms, time_usec), s
        #: the clock follows the wall clock (a vehicle's runs on while its link is silent);
        #: else it is stepped by each send_telemetry
        self.realtime = realtime
        self._start = time.monotonic()
        self.mode = mavlink.ROV_MODE_MANUAL
        self.armed = False
        self.leak = False
        self.failsafes = 0
        self.mode_reason = ""  #: why the vehicle is in its mode (ROV_STATUS.mode_reason)
        self.board_outputs = (0b111, 0, 1)  # relays, lamps, board state (1 running)
        self.roll, self.pitch, self.yaw = 0.05, -0.1, 1.0  # rad
        self.rates = (0.01, -0.02, 0.03)  # rad/s
        self.depth, self.depth_rate = 1.25, 0.05  # m, m/s
        self.codes = [127, 130, 124, 150, 100]
        self.packs_v = [24.1, 24.0, 23.9, 24.2, 24.0, 23.8]
        self.sonar_m = [3.0, 4.5, math.inf, 6.0, 12.0, 2.0, 1.2, 8.0, 1.5]
        self.ref = (2.0, 0.0, 1.2)  # depth m, pitch rad, yaw rad
        self.params = {"REF_DEPTH_MAX": 10.0, "DEC_PR_KP": 2.0, "BATT_LOW_VOLT": 21.8,
                       "SR_ATTITUDE_HZ": 50.0}
        self.acks = True  #: answer COMMAND_LONG with COMMAND_ACK
        self.heartbeats = True
        #: answer TIMESYNC requests (tc1 its time in ns, ts1 echoed, as ArduPilot), this long
        #: after they came (wall s: a link that holds them); None: not at all
        self.timesync_delay_s: float | None = 0.0
        self._timesync_due: list[tuple[float, int]] = []

    def close(self) -> None:
        self.ep.close()

    # ---- telemetry ---------------------------------------------------------------------

    def send_telemetry(self, dt_s: float = 0.02) -> None:
        """One 50 Hz frame of the autopilot's streams at their default rates: attitude and
        state 50 Hz, depth and motors 25 Hz, sensors 10 Hz, references 5 Hz, SONAR ~4 Hz,
        status 2 Hz (and on every change, which :meth:`status` sends at once), heartbeat 1 Hz.
        """
        m, ep = self.ep.mav, self.ep
        self.t_s = time.monotonic() - self._start if self.realtime else self.t_s + dt_s
        k = self.frame = getattr(self, "frame", -1) + 1
        ms = int(self.t_s * 1000)
        us = int(self.t_s * 1e6)
        if self.heartbeats and k % 50 == 0:
            self.heartbeat()
        ep.send(m.attitude_encode(ms, self.roll, self.pitch, self.yaw, *self.rates))
        ep.send(m.attitude_quaternion_encode(ms, 1.0, 0.0, 0.0, 0.0, *self.rates))
        ep.send(m.rov_state_encode(us, mavlink.ROV_STATE_ESTIMATE, [1.0, 0, 0, 0],
                                   list(self.rates), [math.nan, math.nan, self.depth],
                                   [math.nan, math.nan, self.depth_rate],
                                   [math.nan] * 3))
        if k % 2 == 0:
            ep.send(m.vfr_hud_encode(0, 0, int(math.degrees(self.yaw)) % 360, 0, -self.depth,
                                     -self.depth_rate))
            ep.send(m.local_position_ned_encode(ms, math.nan, math.nan, self.depth, math.nan,
                                                math.nan, self.depth_rate))
            pwm = [int(round(1500 + 400 * (c - 127) / 128)) for c in self.codes]
            ep.send(m.servo_output_raw_encode(us & 0xFFFFFFFF, 0, *pwm, 0, 0, 0))
        if k % 25 == 0:
            mv = [int(v * 1000) for v in self.packs_v] + [65535] * 4
            ep.send(m.battery_status_encode(0, mavlink.MAV_BATTERY_FUNCTION_ALL,
                                            mavlink.MAV_BATTERY_TYPE_LION, 32767, mv, -1, -1,
                                            -1, -1))
            ep.send(m.sys_status_encode(0, 0, 0, 0, int(min(self.packs_v) * 1000), -1, -1, 0, 0,
                                        0, 0, 0, 0))
            self.status()
        if k % 5 == 0:
            ep.send(m.scaled_pressure_encode(ms, 1013.25 + 98.0 * self.depth, 0.0, 2500))
            ep.send(m.scaled_pressure2_encode(ms, 1013.25 + 98.0 * self.depth, 0.0, 2500))
            ep.send(m.raw_imu_encode(us, 0, 0, -8192, 0, 0, 0, 200, 0, 400, 0, 2500))
        if k % 10 == 0:
            depth, pitch, yaw = self.ref
            ep.send(m.rov_dec_ref_encode(self.sysid, 0, 0, pitch, yaw, 0, 0, 0, 0, 0, depth))
            ep.send(m.rov_lq_ref_encode(self.sysid, 0, math.nan, math.nan, depth, pitch, yaw, 0,
                                        0))
        if k % 12 == 0:
            orientations = [0, 1, 2, 3, 4, 5, 6, 7, mavlink.MAV_SENSOR_ROTATION_PITCH_270]
            for i, (o, r) in enumerate(zip(orientations, self.sonar_m, strict=True)):
                cm = 2001 if math.isinf(r) else int(r * 100)
                ep.send(m.distance_sensor_encode(ms, 30, 2000, cm,
                                                 mavlink.MAV_DISTANCE_SENSOR_ULTRASOUND, i, o,
                                                 255, 0.1, 0.1, [0.0] * 4, 100))

    def heartbeat(self) -> None:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        state = mavlink.MAV_STATE_CRITICAL if self.failsafes else mavlink.MAV_STATE_STANDBY
        self.ep.send(self.ep.mav.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE,
                                                  mavlink.MAV_AUTOPILOT_GENERIC, base, self.mode,
                                                  state, DIALECT_VERSION))

    def status(self) -> None:
        self.ep.send(self.ep.mav.rov_status_encode(
            int(self.t_s * 1e6), self.mode, int(self.armed), self.failsafes, int(self.leak), 0,
            3, 4, 0, min(self.packs_v), *self.board_outputs, 0, 0, self.mode_reason.encode()))

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_WARNING) -> None:
        self.ep.send(self.ep.mav.statustext_encode(severity, text.encode()))

    # ---- from the station ----------------------------------------------------------------

    def poll(self) -> list:
        """Read what the station sent, answer it like the autopilot, and record it."""
        self.link.flush()
        msgs = self.ep.recv()
        self.received += msgs
        m = self.ep.mav
        for msg in msgs:
            kind = msg.get_type()
            if (kind == "COMMAND_LONG" and msg.target_system == self.sysid and self.acks
                    and msg.target_component in (0, COMP_AUTOPILOT)):  # not the camera's
                if msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                    self.armed = msg.param1 == 1.0
                elif msg.command == mavlink.MAV_CMD_DO_SET_MODE:
                    self.mode = int(msg.param2)
                elif msg.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                    self.mode = mavlink.ROV_MODE_SURFACE
                self.ep.send(m.command_ack_encode(msg.command, mavlink.MAV_RESULT_ACCEPTED))
            elif kind == "PARAM_REQUEST_LIST" and msg.target_system == self.sysid:
                for i, (name, v) in enumerate(self.params.items()):
                    self.ep.send(m.param_value_encode(name.encode(), v,
                                                      mavlink.MAV_PARAM_TYPE_REAL32,
                                                      len(self.params), i))
            elif kind == "PARAM_SET" and msg.target_system == self.sysid:
                name = msg.param_id.split("\x00")[0]
                self.params[name] = msg.param_value
                self.ep.send(m.param_value_encode(name.encode(), msg.param_value,
                                                  mavlink.MAV_PARAM_TYPE_REAL32,
                                                  len(self.params), list(self.params).index(name)))
            elif kind == "TIMESYNC" and msg.tc1 == 0 and self.timesync_delay_s is not None:
                self._timesync_due.append((time.monotonic() + self.timesync_delay_s, msg.ts1))
        now = time.monotonic()
        for due in [d for d in self._timesync_due if d[0] <= now]:
            self._timesync_due.remove(due)
            self.ep.send(m.timesync_encode(max(1, int(self.t_s * 1e9)), due[1]))
        return msgs

    def of_type(self, kind: str) -> list:
        """Every message of ``kind`` received so far."""
        return [m for m in self.received if m.get_type() == kind]

    def last(self, kind: str):
        """The newest message of ``kind``, or None."""
        found = self.of_type(kind)
        return found[-1] if found else None


#: The most simulated time a :class:`LockstepVehicle` steps beyond the wall time that passed, s.
MAX_BURST_S = 0.1


class LockstepVehicle:
    """SITL + the real autopilot in lockstep, its GCS link on UDP to the station, stepped in
    real time from a Qt timer (so the station's 1 Hz heartbeat keeps it from surfacing).

    Parameters
    ----------
    gcs_port : int
        The station's UDP port.
    truth : bool
        Also serve the SITL's truth channel (:class:`sitl.runner.TruthChannel`, as ``rov
        sitl`` does) on a free local ``udpin`` port, :attr:`truth_address`: give it to the
        station as ``GcsOptions(sim_truth=[...])`` (``rov gcs --sim-truth``) for its Simulation
        page.  Off by default: without it nothing changes.
    sim_config : keyword arguments for :class:`sitl.sim.SimConfig`.
    """

    def __init__(self, gcs_port: int, truth: bool = False, **sim_config) -> None:
        from PySide6 import QtCore

        from autopilot.lockstep import Lockstep

        self.ls = Lockstep(gcs_log=False, **sim_config)
        self.truth = None  #: the truth channel, when asked for
        self.truth_address: str | None = None  #: where it listens, ``udpin:127.0.0.1:PORT``
        if truth:
            from sitl.runner import TRUTH_PEER_TIMEOUT_S, TruthChannel

            server = UdpTransport("127.0.0.1", 0, listen=True,
                                  peer_timeout_s=TRUTH_PEER_TIMEOUT_S)
            self.truth_address = f"udpin:127.0.0.1:{server.local_address[1]}"
            # every=2: 50 Hz at the board's 100 Hz, as rov sitl sends it
            self.truth = TruthChannel(Endpoint(server, 1, COMP_BOARD), every=2)
        self.ls.heartbeats = False  # the station under test sends the heartbeats
        udp = UdpTransport("127.0.0.1", gcs_port, listen=False)
        self.ls.ap.gcs.transport = udp  # the autopilot now talks to the station over UDP
        self.received: list = []
        self._recv = self.ls.ap.gcs.recv
        self.ls.ap.gcs.recv = self._capture  # record what the station sends
        self.start = time.monotonic()
        self.timer = QtCore.QTimer()
        self.timer.setTimerType(QtCore.Qt.TimerType.PreciseTimer)
        self.timer.timeout.connect(self.catch_up)
        self.timer.start(5)

    def _capture(self, timeout_s: float = 0.0) -> list:
        msgs = self._recv(timeout_s)
        self.received += msgs
        return msgs

    def catch_up(self) -> None:
        """Step until simulated time matches the wall time since start.

        One call steps at most :data:`MAX_BURST_S` of simulated time: when the machine is too
        busy to keep up, the simulation falls behind and drops what it could not step, as the
        real-time SITL does.  Catching up in a burst would let seconds
        of simulated time pass between two of the station's wall-clock heartbeats, and the
        vehicle's GCS failsafe would fire for a station that never fell silent."""
        now = time.monotonic()
        target = now - self.start
        if target > self.ls.t + MAX_BURST_S:  # behind: drop the time it could not step
            target = self.ls.t + MAX_BURST_S
            self.start = now - target
        while self.ls.t < target:
            self._step()

    def _step(self) -> None:
        """One frame, and the truth channel's turn (truth out, fault commands in)."""
        self.ls.step()
        if self.truth is not None:
            self.truth.serve(self.ls.sim)

    def run_ahead(self, seconds: float, before_step: Callable[[float], None] | None = None,
                  poll_every: int = 10) -> None:
        """Step ``seconds`` of simulated time as fast as the machine can, not in real time
        (a compass calibration's turns take half a minute), letting Qt run every
        ``poll_every`` frames so the station reads what arrives; ``before_step(t_s)`` is
        called before each frame (to turn the vehicle by hand).  Real-time stepping goes on
        afterwards from where the simulation got to.

        The station's heartbeat is on the wall clock: meanwhile the vehicle hears it about
        once in every few simulated seconds, enough for nothing the story needs."""
        from PySide6 import QtWidgets

        self.timer.stop()
        end, frames = self.ls.t + seconds, 0
        while self.ls.t < end:
            if before_step is not None:
                before_step(self.ls.t)
            self._step()
            frames += 1
            if frames % poll_every == 0:
                QtWidgets.QApplication.processEvents()
        self.start = time.monotonic() - self.ls.t
        self.timer.start(5)

    def of_type(self, kind: str) -> list:
        return [m for m in self.received if m.get_type() == kind]

    def close(self) -> None:
        self.timer.stop()
        self.ls.ap.gcs.transport.close()
        if self.truth is not None:
            self.truth.endpoint.close()


def free_listener() -> UdpTransport:
    """A station-side UDP listener on a free local port."""
    return UdpTransport("127.0.0.1", 0, listen=True)


@pytest.fixture
def window(qtbot):
    """A MainWindow on a free UDP port, without a gamepad; ``window.port`` is the port."""
    from gcs.app import GcsOptions, MainWindow

    listener = free_listener()
    w = MainWindow(GcsOptions(gamepad=False), transports=[listener])
    w.port = listener.local_address[1]
    qtbot.addWidget(w)
    w.show()
    yield w
    w.shutdown()


@pytest.fixture
def vehicle(window, make_vehicle, qtbot):
    """A FakeVehicle (system id 1) streaming at 50 Hz to ``window``, already heard by it."""
    v = make_vehicle(window.port)
    qtbot.waitUntil(lambda: window.tab(1) is not None, timeout=2000)
    return v


@pytest.fixture(scope="session")
def fake_vehicle_class() -> type[FakeVehicle]:
    """:class:`FakeVehicle` itself, for module-scoped fixtures (conftest is not importable)."""
    return FakeVehicle


@pytest.fixture
def make_vehicle(qtbot):
    """``make_vehicle(port, sysid=1)``: a FakeVehicle streaming at 50 Hz from a Qt timer."""
    from PySide6 import QtCore

    made = []

    def make(port: int, sysid: int = 1, tlog=None) -> FakeVehicle:
        v = FakeVehicle(port, sysid, tlog=tlog, realtime=True)
        v.timer = QtCore.QTimer()
        v.timer.timeout.connect(lambda: (v.send_telemetry(), v.poll()))
        v.timer.start(20)
        made.append(v)
        return v

    yield make
    for v in made:
        v.timer.stop()
        v.close()


@pytest.fixture
def wait_for(qtbot) -> Callable[..., None]:
    """``wait_for(condition, timeout_ms=2000)``: qtbot.waitUntil on anything truthy."""
    def wait(condition: Callable[[], object], timeout_ms: int = 2000) -> None:
        qtbot.waitUntil(lambda: bool(condition()), timeout=timeout_ms)

    return wait


def write_tlog(path, records) -> None:
    """Write ``(t_s, frame bytes)`` records as a tlog."""
    with TlogWriter(path) as w:
        for t, frame in records:
            w.write(frame, t)


@pytest.fixture
def lockstep_vehicle(qtbot):
    """``lockstep_vehicle(port, truth=False, **sim_config)``: SITL + the real autopilot
    streaming to the station on ``port``, stepped in real time until the test ends (with
    ``truth``, also its truth channel: :class:`LockstepVehicle`)."""
    made = []

    def make(port: int, truth: bool = False, **sim_config) -> LockstepVehicle:
        v = LockstepVehicle(port, truth=truth, **sim_config)
        made.append(v)
        return v

    yield make
    for v in made:
        v.close()
