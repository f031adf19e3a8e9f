"""Emulation of the APM board's firmware behaviour, frame for frame.

The firmware (``firmware/``) and this class implement the same contract, and the
board conformance suite (``tests/board/``) runs against both:

- at start: motors at 127, relays and lamps off, watchdog tripped (no command yet);
- every loop (100 Hz): apply the motor commands that arrived, run the watchdog,
  then send ``ROV_BOARD_ANALOG`` followed by ``RAW_IMU`` (which closes the frame), the
  ANALOG's ``check`` covering both (``rovlink.protocol.board_frame_check``);
  ``ROV_BOARD_STATUS`` every 10 loops and at every watchdog change, ``HEARTBEAT``
  every 100 loops;
- **watchdog:** when 20 loops in a row pass without a valid message from the
  onboard PC, relays and lamps go off and every motor goes to 127.  The next valid
  ``ROV_MOTOR_COMMAND`` re-arms it and is applied;
- a command frame with a bad CRC, a wrong length (longer than the message), a ``check``
  that does not match its fields (``rovlink.protocol.motor_command_check``), or relay/lamp
  bits outside the defined ones changes nothing and is counted in ``cmd_dropped``; one with
  a wrong check does not feed the watchdog either: it is damage, not the PC talking.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from rovlink.endpoint import Endpoint
from rovlink.fastcodec import frame_packer
from rovlink.protocol import (
    MOTOR_RELAY,
    MOTOR_STOP_CODE,
    board_frame_check,
    board_status,
    mavlink,
    motor_command_ok,
)

# The two frames of every loop, packed without building message objects.
_PACK_ANALOG = frame_packer(mavlink.MAVLink_rov_board_analog_message)
_PACK_RAW_IMU = frame_packer(mavlink.MAVLink_raw_imu_message)

WATCHDOG_LOOPS = 20
LOOP_HZ = 100
STATUS_EVERY = 10
HEARTBEAT_EVERY = 100
RELAY_BITS = 0b111
LAMP_BITS = 0b11


@dataclass
class BoardOutputs:
    """What the board drives: codes, relay and lamp bits."""

    codes: list[int] = field(default_factory=lambda: [MOTOR_STOP_CODE] * 5)
    relays: int = 0
    lamps: int = 0

    def motor_powered(self) -> list[bool]:
        """Whether each motor's relay is on."""
        return [bool(self.relays >> r & 1) for r in MOTOR_RELAY]


class BoardEmulator:
    """The board's loop, without the sensors (they come from :mod:`sitl.sensors`).

    Parameters
    ----------
    endpoint : Endpoint
        The serial/UDP/in-memory link to the onboard PC, with the board's identity
        (component :data:`rovlink.protocol.COMP_BOARD`).
    loop_hz : int
        Main-loop rate reported in ROV_BOARD_STATUS, Hz.
    """

    def __init__(self, endpoint: Endpoint, loop_hz: int = LOOP_HZ) -> None:
        self.ep = endpoint
        self.loop_hz = loop_hz
        self.out = BoardOutputs()
        self.loop_count = 0
        self.quiet_loops = WATCHDOG_LOOPS  # tripped until the first command
        self.tripped = True
        self.cmd_received = 0
        self.cmd_dropped = 0
        self.last_seq = 0
        self.rx_enabled = True
        self.tx_enabled = True
        self._status_due = True
        self._inbox: list = []  # messages read ahead by wait_for_command

    # ---- receive side ------------------------------------------------------------------

    def wait_for_command(self, timeout_s: float) -> bool:
        """Read ahead until a motor command is waiting, for up to ``timeout_s`` s of wall time.

        Lockstep uses this to wait for the answer to the frame just sent; the
        command is applied by the next :meth:`receive`, as on the real board.
        """
        deadline = time.monotonic() + timeout_s
        while True:
            if any(m.get_type() == "ROV_MOTOR_COMMAND" for m in self._inbox):
                return True
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self._read(remaining)

    def _read(self, timeout_s: float = 0.0) -> None:
        bad_before = self.ep.parser.bad_frames
        msgs = self.ep.recv(timeout_s)
        self.cmd_dropped += self.ep.parser.bad_frames - bad_before
        if self.rx_enabled:
            self._inbox.extend(msgs)

    def receive(self) -> None:
        """Apply what arrived since the last loop, and run the watchdog (one loop's worth)."""
        self._read()
        msgs, self._inbox = self._inbox, []
        heard = False
        for m in msgs:
            if m.get_type() == "ROV_MOTOR_COMMAND":
                if not motor_command_ok(m):
                    self.cmd_dropped += 1
                    continue
                self._apply(m)
            heard = True
        if heard:
            self.quiet_loops = 0
        else:
            self.quiet_loops += 1
        if self.quiet_loops >= WATCHDOG_LOOPS and not self.tripped:
            self.tripped = True
            self.out = BoardOutputs()  # relays off, lamps off, motors stop
            self._status_due = True

    def _apply(self, m) -> None:
        if m.relays & ~RELAY_BITS or m.lamps & ~LAMP_BITS:
            self.cmd_dropped += 1
            return
        self.cmd_received += 1
        self.last_seq = m.seq
        self.out = BoardOutputs(list(m.code), m.relays, m.lamps)
        if self.tripped:
            self.tripped = False
            self._status_due = True

    # ---- send side ---------------------------------------------------------------------

    def send_frame(self, time_usec: int, acc, gyro, mag, temperature: int, pressure, leak: int,
                   battery) -> None:
        """Send one loop's frames: ANALOG, then RAW_IMU, plus STATUS and HEARTBEAT when due."""
        mav = self.ep.mav
        self.loop_count += 1
        if not self.tx_enabled:
            return
        if self.loop_count % HEARTBEAT_EVERY == 1:
            self.ep.send(mav.heartbeat_encode(mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                                              mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                              mavlink.MAV_STATE_ACTIVE))
        if self._status_due or self.loop_count % STATUS_EVERY == 0:
            self.send_status(time_usec)
        send = self.ep.send_values
        counts = (acc[0], acc[1], acc[2], gyro[0], gyro[1], gyro[2], mag[0], mag[1], mag[2])
        check = board_frame_check(time_usec, pressure, leak, battery, counts, 0, temperature)
        send(_PACK_ANALOG, time_usec, pressure, leak, battery, check)
        send(_PACK_RAW_IMU, time_usec, *counts, 0, temperature)

    def send_status(self, time_usec: int) -> None:
        """Send ROV_BOARD_STATUS now."""
        self._status_due = False
        o = self.out
        self.ep.send(board_status(
            self.ep.mav, time_usec, self.loop_count & 0xFFFFFFFF, self.cmd_received & 0xFFFFFFFF,
            self.cmd_dropped & 0xFFFFFFFF, self.last_seq, self.loop_hz, o.codes, o.relays,
            o.lamps, int(self.tripped)))
