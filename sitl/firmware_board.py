"""The real board firmware, running in simavr, as the board of a :class:`sitl.sim.Simulation`.

``firmware/simhost`` runs the firmware's ``.elf`` in an emulated ATmega2560: UART0 is bridged
to a UDP socket that the autopilot talks to as to a board, and a control socket takes the
sensor values for each loop and returns what the firmware drives (PWM duty on the motor
pins, relay and lamp pins).  :class:`FirmwareBoard` has the duties of
:class:`sitl.board.BoardEmulator` towards the plant — its :attr:`~FirmwareBoard.out` drives
the motors, :meth:`~FirmwareBoard.send_frame` takes the sensors of the loop — but the frames
to the autopilot are sent by the firmware itself, over its UART bridge.

Lockstep: each :meth:`FirmwareBoard.send_frame` runs exactly one firmware loop (10 ms of AVR
time) with those sensor values, as fast as the host allows; see
``firmware/simhost/ctl_protocol.h`` for where the AVR stops between steps.  One consequence
for the plant: the outputs used to integrate step k+1 are those the firmware drove during loop
k (it applied its commands before it read the sensors, as the real board does), which is
physically right and one loop later than the Python emulation's shortcut.

Use::

    board = FirmwareBoard.start(uart="udpout:127.0.0.1:14601")   # builds if needed
    sim = Simulation(None, SimConfig(), board=board)
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import select
import shutil
import socket
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from rovcore import UserError
from rovlink.endpoint import Endpoint
from rovlink.links import Transport
from rovlink.protocol import COMP_BOARD
from sitl.board import LOOP_HZ, BoardOutputs

#: The repository's firmware folder (this file is ``sitl/firmware_board.py``).
FIRMWARE_DIR = Path(__file__).resolve().parent.parent / "firmware"
ARDUINO_CORE = Path("/usr/share/arduino/hardware/arduino/avr/cores/arduino")
SIMAVR_HEADER = Path("/usr/include/simavr/sim_avr.h")
AVR_LIBC_HEADER = Path("/usr/lib/avr/include/avr/io.h")
DEBIAN_PACKAGES = "gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev make gcc"

#: Control protocol (firmware/simhost/ctl_protocol.h), little-endian and packed.
CTL_VERSION = 1
CTL_HELLO, CTL_STEP, CTL_WAIT, CTL_SEND, CTL_QUIT = 1, 2, 3, 4, 5
CTL_REPLY = 0x80
CTL_DROP_RX, CTL_DROP_TX = 0x01, 0x02
_HEADER = struct.Struct("<BBH")
_SENSORS = struct.Struct("<3h3h3hh2HH6H")
_STEP = struct.Struct("<BBHHBB")  # header, loops, flags, reserved; the sensors follow
_WAIT = struct.Struct("<BBHI")
_REPLY = struct.Struct("<BBHHHIQ5I5IBBBBIIIIII")


class FirmwareUnavailable(UserError):
    """The firmware cannot be built here: its toolchain is missing."""


class SimHostError(UserError):
    """simhost failed to build, start or answer."""


@dataclass(frozen=True)
class SensorValues:
    """What the board's sensors read in one loop, in the board protocol's units, body axes.

    Attributes
    ----------
    acc, gyro, mag : tuple of 3 int
        RAW_IMU counts: accelerometer at 8192 LSB/g (specific force), gyro at 65.5 LSB/(deg/s),
        magnetometer at 1090 LSB/gauss.
    temperature_cdeg : int
        MPU-6000 die temperature, centi-degrees Celsius.
    pressure : tuple of 2 int
        ADC counts (5 V = 1023): main and bow pressure sensors.
    leak : int
        ADC counts.
    battery : tuple of 6 int
        ADC counts.
    """

    acc: tuple[int, int, int] = (0, 0, -8192)
    gyro: tuple[int, int, int] = (0, 0, 0)
    mag: tuple[int, int, int] = (0, 0, 0)
    temperature_cdeg: int = 2500
    pressure: tuple[int, int] = (0, 0)
    leak: int = 0
    battery: tuple[int, int, int, int, int, int] = (0, 0, 0, 0, 0, 0)

    def pack(self) -> bytes:
        """The ``ctl_sensors`` struct; values are saturated to what the fields can hold."""

        def i16(v: int) -> int:
            return max(-32768, min(32767, int(v)))

        def adc(v: int) -> int:
            return max(0, min(1023, int(v)))

        return _SENSORS.pack(*map(i16, self.acc), *map(i16, self.gyro), *map(i16, self.mag),
                             i16(self.temperature_cdeg), *map(adc, self.pressure),
                             adc(self.leak), *map(adc, self.battery))


@dataclass(frozen=True)
class HostState:
    """What simhost reports after a request (``ctl_reply``).

    Attributes
    ----------
    loops_run : int
        Firmware loops that started during the request.
    loops : int
        Loops since the firmware's loop clock started.
    avr_time_us : int
        AVR time since reset, us.
    duty : tuple of 5 float
        Duty cycle on each motor pin, 0..1 (T, yf, yr, zf, zr).
    pwm_period_ns : tuple of 5 int
        Last PWM period seen on each motor pin, ns; 0 when the pin is held constant.
    relays, lamps : int
        Pin levels as bits (bit n = relay/lamp n+1 high).
    leds : int
        Bit 0: LED A pin level; bit 1: LED B pin level (the APM's LEDs light when low).
    uart_peer : bool
        The UART bridge knows where to send.
    uart_pending : int
        Datagrams received on the UART socket since the last STEP took them.
    uart_in_bytes, uart_out_bytes : int
        Bytes into and out of the AVR's UART since reset.
    bridge_dropped : int
        Bytes lost because the bridge's queue was full.
    busy_us_last, busy_us_max : int
        How long the last loop worked, and the longest loop of the request, us (measured on
        LED C, which the firmware lights while a loop works).
    """

    loops_run: int
    loops: int
    avr_time_us: int
    duty: tuple[float, ...]
    pwm_period_ns: tuple[int, ...]
    relays: int
    lamps: int
    leds: int
    uart_peer: bool
    uart_pending: int
    uart_in_bytes: int
    uart_out_bytes: int
    bridge_dropped: int
    busy_us_last: int
    busy_us_max: int

    @property
    def codes(self) -> list[int]:
        """Motor codes 0..255 that the measured duties stand for (duty = code / 255)."""
        return [round(d * 255) for d in self.duty]

    def outputs(self) -> BoardOutputs:
        """The pins as :class:`sitl.board.BoardOutputs`."""
        return BoardOutputs(self.codes, self.relays, self.lamps)


# ---- building ------------------------------------------------------------------------------

def missing_tools() -> list[str]:
    """What the firmware build needs and this machine lacks (empty if nothing)."""
    missing = [tool for tool in ("make", "gcc", "avr-gcc", "avr-g++") if not shutil.which(tool)]
    for path, package in ((ARDUINO_CORE, "arduino-core-avr"), (AVR_LIBC_HEADER, "avr-libc"),
                          (SIMAVR_HEADER, "libsimavr-dev")):
        if not path.exists():
            missing.append(package)
    return missing


def ensure_built(firmware_dir: Path = FIRMWARE_DIR) -> tuple[Path, Path]:
    """Build the firmware and simhost if they are out of date; return their paths.

    Parameters
    ----------
    firmware_dir : Path
        The ``firmware/`` folder of the repository.

    Returns
    -------
    elf, simhost : Path

    Raises
    ------
    FirmwareUnavailable
        The toolchain is missing and nothing was built before.
    SimHostError
        ``make`` failed.
    """
    build = firmware_dir / "build"
    elf, host = build / "rov_board.elf", build / "simhost"
    missing = missing_tools()
    if missing:
        if elf.exists() and host.exists():
            return elf, host  # built earlier, cannot check it is current
        raise FirmwareUnavailable(
            f"the firmware toolchain is missing ({', '.join(missing)}): "
            f"apt-get install {DEBIAN_PACKAGES} (tools/run.sh does it)")
    if not (firmware_dir / "Makefile").exists():
        raise FirmwareUnavailable(f"no firmware sources at {firmware_dir}")
    build.mkdir(exist_ok=True)
    with open(build / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # two processes must not run make in one tree
        r = subprocess.run(["make", "-C", str(firmware_dir), f"PYTHON={sys.executable}", "all",
                            "simhost"], capture_output=True, text=True)
    if r.returncode != 0:
        lines = (r.stdout + r.stderr).strip().splitlines() or ["no output"]
        why = next((line for line in lines if "error" in line.lower()), lines[-1])
        raise SimHostError(f"make -C {firmware_dir} failed: {why.strip()}")
    return elf, host


# ---- the host process ----------------------------------------------------------------------

class SimHost:
    """A running ``simhost`` and its control socket.

    Parameters
    ----------
    elf, simhost : Path
        The firmware and the host program (:func:`ensure_built`).
    uart : str
        The UART bridge: ``udpin:HOST:PORT`` (port 0: any free one) waits for the autopilot
        to send first, ``udpout:HOST:PORT`` streams to it.
    timeout_s : float
        Wall time to wait for the host to start and for each answer, s.
    """

    def __init__(self, elf: Path, simhost: Path, uart: str = "udpin:127.0.0.1:0",
                 timeout_s: float = 20.0) -> None:
        self.timeout_s = timeout_s
        self.proc = subprocess.Popen([str(simhost), "--uart", uart, str(elf)],
                                     stdout=subprocess.PIPE, text=True)
        try:
            line = self._ready_line()
            fields = dict(f.split("=", 1) for f in line.split()[2:])
            self.uart_address: str = fields["uart"]
            host, port = fields["ctl"].rsplit(":", 1)
        except Exception:
            self.close()
            raise
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect((host, int(port)))
        self.sock.settimeout(timeout_s)
        self._seq = 0
        if self.hello() is None:
            self.close()
            raise SimHostError("simhost speaks another control protocol version; rebuild it")

    def _ready_line(self) -> str:
        assert self.proc.stdout is not None
        ready, _, _ = select.select([self.proc.stdout], [], [], self.timeout_s)
        line = self.proc.stdout.readline() if ready else ""
        if not line.startswith("simhost ready"):
            code = self.proc.poll()
            why = f"exit code {code}" if code is not None else "no ready line"
            raise SimHostError(f"simhost did not start ({why}); run it by hand to see why")
        return line

    def _request(self, payload: bytes) -> HostState | None:
        self.sock.send(payload)
        seq = _HEADER.unpack_from(payload)[2]
        while True:
            try:
                data = self.sock.recv(4096)
            except (TimeoutError, ConnectionRefusedError) as e:
                code = self.proc.poll()
                state = f"exited with {code}" if code is not None else "is still running"
                raise SimHostError(f"simhost did not answer ({state}): {e}") from None
            if len(data) < _REPLY.size:
                continue
            r = _REPLY.unpack_from(data)
            if r[2] != seq:
                continue  # a late answer to an earlier request
            if r[1] != CTL_VERSION or r[3] != _REPLY.size:
                return None
            return HostState(r[4], r[5], r[6], tuple(d / 1e6 for d in r[7:12]), r[12:17],
                             r[17], r[18], r[19], bool(r[20]), *r[21:27])

    def _header(self, kind: int) -> bytes:
        self._seq = (self._seq + 1) & 0xFFFF
        return _HEADER.pack(kind, CTL_VERSION, self._seq)

    def hello(self) -> HostState | None:
        """The current state, without running anything (None: protocol version mismatch)."""
        return self._request(self._header(CTL_HELLO))

    def step(self, loops: int = 1, sensors: SensorValues | None = None, drop_rx: bool = False,
             drop_tx: bool = False) -> HostState:
        """Run ``loops`` firmware loops (``loops`` x 10 ms of AVR time) with these sensors.

        ``drop_rx``/``drop_tx`` cut the UART link in one direction for the step.
        """
        head = self._header(CTL_STEP)
        flags = (CTL_DROP_RX if drop_rx else 0) | (CTL_DROP_TX if drop_tx else 0)
        payload = _STEP.pack(*_HEADER.unpack(head), loops, flags, 0)
        state = self._request(payload + (sensors or SensorValues()).pack())
        assert state is not None
        return state

    def wait(self, timeout_s: float) -> HostState:
        """Block until the UART side received a datagram since the last step, or timeout."""
        head = self._header(CTL_WAIT)
        ms = max(0, int(timeout_s * 1000))
        self.sock.settimeout(self.timeout_s + timeout_s)
        try:
            state = self._request(_WAIT.pack(*_HEADER.unpack(head), ms))
        finally:
            self.sock.settimeout(self.timeout_s)
        assert state is not None
        return state

    def send(self, data: bytes) -> None:
        """Pass bytes to the UART peer, as another device on the same link would."""
        for i in range(0, len(data), 60000):
            self.sock.send(self._header(CTL_SEND) + data[i:i + 60000])

    def close(self) -> None:
        """Ask the host to quit (kill it if it does not) and release the socket."""
        sock = getattr(self, "sock", None)
        if sock is not None and self.proc.poll() is None:
            with contextlib.suppress(OSError):
                sock.settimeout(1.0)
                sock.send(self._header(CTL_QUIT))
                sock.recv(4096)
        if sock is not None:
            sock.close()
            self.sock = None
        try:
            self.proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        if self.proc.stdout is not None:
            self.proc.stdout.close()


class _Passthrough(Transport):
    """Bytes written here reach the autopilot on the board link, beside the firmware's own."""

    def __init__(self, host: SimHost) -> None:
        self.host = host
        self.name = f"simhost-passthrough:{host.uart_address}"

    def write(self, data: bytes) -> None:
        if data:
            self.host.send(data)

    def read(self, timeout_s: float = 0.0) -> bytes:
        return b""  # what the autopilot sends goes to the firmware's UART


class FirmwareBoard:
    """The firmware in simavr, in place of :class:`sitl.board.BoardEmulator`.

    Parameters
    ----------
    host : SimHost
        A started host; the board takes ownership and closes it.
    system_id : int
        MAVLink system id for the frames the SITL itself adds (SONAR); the firmware's own
        frames carry its compiled-in id, 1.
    """

    def __init__(self, host: SimHost, system_id: int = 1) -> None:
        self.host = host
        self.ep = Endpoint(_Passthrough(host), system_id, COMP_BOARD)
        self.loop_hz = LOOP_HZ
        self.rx_enabled = True  #: False cuts autopilot -> board (the link_rx_drop fault)
        self.tx_enabled = True  #: False cuts board -> autopilot (the link_tx_drop fault)
        state = host.hello()
        assert state is not None
        self.state: HostState = state
        self.out: BoardOutputs = state.outputs()

    @classmethod
    def start(cls, uart: str = "udpin:127.0.0.1:0", system_id: int = 1) -> FirmwareBoard:
        """Build what is out of date, start simhost with this UART bridge, return the board."""
        elf, simhost = ensure_built()
        return cls(SimHost(elf, simhost, uart), system_id)

    @property
    def uart_address(self) -> str:
        """Where the firmware's UART is, as a pymavlink address (``udpin:HOST:PORT``...)."""
        return self.host.uart_address

    def receive(self) -> None:
        """Nothing to do: the firmware reads its own UART during :meth:`send_frame`."""

    def send_frame(self, time_usec: int, acc, gyro, mag, temperature: int, pressure, leak: int,
                   battery) -> None:
        """Run one firmware loop that reads these sensor values; it sends its own frames.

        ``time_usec`` is not used: the firmware stamps frames with its own clock.
        """
        sensors = SensorValues(tuple(acc), tuple(gyro), tuple(mag), temperature,
                               tuple(pressure), leak, tuple(battery))
        self.state = self.host.step(1, sensors, drop_rx=not self.rx_enabled,
                                    drop_tx=not self.tx_enabled)
        self.out = self.state.outputs()

    def wait_for_command(self, timeout_s: float) -> bool:
        """Wait (wall time) until the autopilot has sent something since the last loop."""
        return self.host.wait(timeout_s).uart_pending > 0

    def close(self) -> None:
        """Stop simhost."""
        self.host.close()


def start_firmware_board(uart: str, system_id: int = 1) -> FirmwareBoard:
    """:meth:`FirmwareBoard.start` for ``rov sitl --board firmware``, which bridges UDP only."""
    if uart.startswith("udp:"):
        uart = "udpin:" + uart[4:]  # pymavlink's alias
    if not uart.startswith(("udpin:", "udpout:")):
        raise UserError(f"--board firmware bridges its UART to UDP only; got --board-link {uart}")
    if os.name != "posix":
        raise UserError("--board firmware needs Linux (simavr)")
    return FirmwareBoard.start(uart, system_id)
