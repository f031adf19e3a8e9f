"""Two boards behind the same interface: the SITL's Python emulation and the real firmware.

Both are a :class:`sitl.sim.Simulation` whose sensor model is replaced by fixed values the test
sets (:attr:`Target.sensors`), so what the board reports can be compared with what it was
given.  The test plays the autopilot on :attr:`Target.pilot`:

- ``sitl``: :class:`sitl.board.BoardEmulator` over an in-memory link;
- ``firmware``: ``firmware/build/rov_board.elf`` in simavr (``firmware/simhost``), through
  :class:`sitl.firmware_board.FirmwareBoard`, its UART bridged to UDP.

The firmware is built once per session (``make -C firmware all simhost``); the firmware
target is skipped, with the reason, only when the toolchain is not installed.
"""

from __future__ import annotations

import pytest

from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport, open_transport
from rovlink.protocol import COMP_AUTOPILOT, COMP_BOARD, motor_command
from sitl.board import BoardOutputs
from sitl.firmware_board import (
    FirmwareBoard,
    FirmwareUnavailable,
    SensorValues,
    SimHost,
    ensure_built,
)
from sitl.sim import SimConfig, Simulation


class FixedSensors:
    """Stands in for :class:`sitl.sensors.Sensors`: returns whatever the test set."""

    def __init__(self) -> None:
        self.values = SensorValues()

    def imu(self, *_args):
        v = self.values
        return list(v.acc), list(v.gyro), list(v.mag), v.temperature_cdeg

    def analog(self, *_args):
        v = self.values
        return list(v.pressure), v.leak, list(v.battery)


class Target:
    """A board under test, the autopilot's end of its link, and fixed sensor readings."""

    name = "?"

    def __init__(self, sim: Simulation, pilot: Endpoint) -> None:
        self.sim = sim
        self.pilot = pilot
        self._sensors = FixedSensors()
        sim.sensors = self._sensors
        self.seq = 0

    @property
    def sensors(self) -> SensorValues:
        """What every sensor reads from the next loop on."""
        return self._sensors.values

    @sensors.setter
    def sensors(self, values: SensorValues) -> None:
        self._sensors.values = values

    def command(self, codes=(127,) * 5, relays=0b111, lamps=0, seq: int | None = None) -> None:
        """Send one ROV_MOTOR_COMMAND (the next sequence number unless ``seq`` is given)."""
        self.seq = (self.seq + 1) & 0xFFFF if seq is None else seq
        mav = self.pilot.mav
        self.pilot.send(motor_command(mav, self.seq, codes, relays, lamps))

    def write(self, data: bytes) -> None:
        """Raw bytes to the board's input."""
        self.pilot.transport.write(data)

    def step(self, loops: int = 1, **command) -> list:
        """Run ``loops`` board loops; before each, send ``command(**command)`` if given."""
        out = []
        for _ in range(loops):
            if command:
                self.command(**command)
            self.sim.step()
            out += self.pilot.recv()
        return out

    def outputs(self) -> BoardOutputs:
        """What the board drives now (the firmware's: measured on its pins)."""
        return self.sim.board.out

    def duty(self) -> list[float]:
        """PWM duty on the five motor outputs, 0..1."""
        raise NotImplementedError

    def close(self) -> None:
        self.pilot.close()


class SitlTarget(Target):
    name = "sitl"

    def __init__(self) -> None:
        a, b = MemoryTransport.pair("board")
        super().__init__(Simulation(Endpoint(a, 1, COMP_BOARD), SimConfig(sonar=False)),
                         Endpoint(b, 1, COMP_AUTOPILOT))

    def duty(self) -> list[float]:
        return [c / 255 for c in self.sim.board.out.codes]  # the codes are the contract


class FirmwareTarget(Target):
    name = "firmware"

    def __init__(self, elf, simhost) -> None:
        board = FirmwareBoard(SimHost(elf, simhost))
        _, host, port = board.uart_address.split(":")
        pilot = Endpoint(open_transport(f"udpout:{host}:{port}"), 1, COMP_AUTOPILOT)
        # An empty datagram tells the bridge where the autopilot is before it sends anything.
        pilot.transport.sock.sendto(b"", (host, int(port)))
        super().__init__(Simulation(None, SimConfig(sonar=False), board=board), pilot)
        self.board = board

    def duty(self) -> list[float]:
        return list(self.board.state.duty)

    def close(self) -> None:
        super().close()
        self.board.close()


@pytest.fixture(scope="session")
def firmware_build():
    """``(elf, simhost)``, built once per session; skips if the toolchain is absent."""
    try:
        return ensure_built()
    except FirmwareUnavailable as e:
        pytest.skip(str(e))


@pytest.fixture(params=["sitl", "firmware"])
def board(request):
    """Each conformance test runs once against each board."""
    if request.param == "sitl":
        target: Target = SitlTarget()
    else:
        target = FirmwareTarget(*request.getfixturevalue("firmware_build"))
    yield target
    target.close()


@pytest.fixture
def firmware(firmware_build):
    """The firmware target alone, for what only the firmware has (PWM periods, LEDs)."""
    target = FirmwareTarget(*firmware_build)
    yield target
    target.close()
