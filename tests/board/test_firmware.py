"""What only the firmware has: its build, its pins and LEDs, simhost, and the plant in the loop."""

from __future__ import annotations

import random
import re
import subprocess
import sys

import pytest

from rovlink.endpoint import Endpoint
from rovlink.links import UdpTransport
from rovlink.protocol import mavlink, motor_command
from sitl import firmware_board
from sitl.board import BoardEmulator
from sitl.firmware_board import (
    FIRMWARE_DIR,
    FirmwareBoard,
    FirmwareUnavailable,
    SensorValues,
    SimHost,
)
from sitl.sim import SimConfig, Simulation

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

FLASH_FOR_PROGRAM = 253_952  # 256 KiB less the 8 KiB bootloader
RAM = 8192


def test_image_fits_flash_and_ram_with_margin(firmware_build):
    out = subprocess.run(["make", "-s", "-C", str(FIRMWARE_DIR), "size"], capture_output=True,
                         text=True, check=True).stdout
    m = re.search(r"flash (\d+) of (\d+) bytes.*static RAM (\d+) of (\d+) bytes", out)
    assert m, out
    flash, flash_max, ram, ram_max = map(int, m.groups())
    assert (flash_max, ram_max) == (FLASH_FOR_PROGRAM, RAM)
    # The margins README.md promises: at most a quarter of the flash, half the static RAM
    # (the stack needs the rest: the MAVLink parser alone puts ~300 bytes on it).
    assert flash < FLASH_FOR_PROGRAM // 4, out
    assert ram < RAM // 2, out


def test_c_headers_are_generated_from_the_dialect_and_never_committed(firmware_build):
    rov = FIRMWARE_DIR / "build" / "mavlink" / "rov"
    for msgid, cls in mavlink.mavlink_map.items():
        if not 46000 <= msgid < 46100:
            continue
        name = cls.msgname.lower()
        text = (rov / f"mavlink_msg_{name}.h").read_text()
        crc = re.search(rf"#define MAVLINK_MSG_ID_{cls.msgname}_CRC (\d+)", text)
        length = re.search(rf"#define MAVLINK_MSG_ID_{cls.msgname}_LEN (\d+)", text)
        assert crc and int(crc.group(1)) == cls.crc_extra, name
        assert length and int(length.group(1)) == cls.unpacker.size, name
    tracked = subprocess.run(["git", "ls-files", str(FIRMWARE_DIR)], capture_output=True,
                             text=True, cwd=FIRMWARE_DIR).stdout.split()
    assert not [f for f in tracked if "build/" in f or "mavlink_msg_" in f], tracked


def test_pwm_runs_at_980_hz_and_codes_0_and_255_hold_the_pin(firmware):
    firmware.step(3, codes=(0, 127, 255, 1, 254))
    state = firmware.board.state
    period = 64 * 255 / 16e6 * 1e9  # clock / 64, TOP = 254: 1.02 ms
    assert state.pwm_period_ns[0] == 0 and state.pwm_period_ns[2] == 0
    for i in (1, 3, 4):
        assert abs(state.pwm_period_ns[i] - period) < 100, state.pwm_period_ns
    assert state.duty[0] == 0.0 and state.duty[2] == 1.0


def test_leds_show_the_loop_the_watchdog_and_the_load(firmware):
    levels = []
    for _ in range(6):
        firmware.step()
        levels.append(firmware.board.state.leds & 1)
    assert levels == [levels[0], 1 - levels[0]] * 3, "LED A changes state every loop"
    assert firmware.board.state.leds & 2 == 0, "LED B (lit when low) while tripped"
    firmware.step(codes=(127,) * 5)
    assert firmware.board.state.leds & 2, "LED B off once commanded"
    busy = firmware.board.state.busy_us_last
    assert 500 < busy < 5000, f"a loop works {busy} us of its 10 000"


def test_runs_are_deterministic(firmware_build):
    def run():
        board = FirmwareBoard(SimHost(*firmware_build))
        host, port = board.uart_address.split(":")[1:]
        pilot = Endpoint(UdpTransport(host, int(port), listen=False), 1, 1)
        pilot.transport.sock.sendto(b"", (host, int(port)))
        rng, out = random.Random(1), []
        for k in range(60):
            pilot.send(motor_command(pilot.mav, k, [rng.randrange(256)] * 5, 7, 3))
            board.host.step(1, SensorValues(acc=(rng.randrange(-999, 999), 0, -8192)))
            out.append((board.host.hello().codes, pilot.transport.read()))
        board.close()
        pilot.close()
        return out

    assert run() == run()


def test_the_plant_moves_as_the_firmware_drives_it(firmware_build):
    """The same command story with the Python board and with the firmware: same dive."""

    def dive(board_kind: str) -> list[float]:
        config = SimConfig(seed=4, sonar=False, start_pos_ned=(0.0, 0.0, 1.0))
        if board_kind == "firmware":
            fw = FirmwareBoard(SimHost(*firmware_build))
            host, port = fw.uart_address.split(":")[1:]
            pilot = Endpoint(UdpTransport(host, int(port), listen=False), 1, 1)
            pilot.transport.sock.sendto(b"", (host, int(port)))
            sim = Simulation(None, config, board=fw)
        else:
            from rovlink.links import MemoryTransport

            a, b = MemoryTransport.pair()
            sim = Simulation(Endpoint(a, 1, 158), config)
            pilot = Endpoint(b, 1, 1)
        depths, imu = [], []
        for k in range(300):  # 1 s stopped, then 2 s with both vertical thrusters at 230
            codes = [127] * 5 if k < 100 else [127, 127, 127, 230, 230]
            pilot.send(motor_command(pilot.mav, k, codes, 0b111, 0))
            sim.step()
            imu += [m for m in pilot.recv() if m.get_type() == "RAW_IMU"]
            depths.append(sim.truth().pos_ned[2])
        if board_kind == "firmware":
            fw.close()
        assert len(imu) >= 299 and abs(sum(m.zacc for m in imu[:50]) / 50 + 8192) < 400
        return depths

    python, firmware = dive("python"), dive("firmware")
    moved = abs(python[-1] - python[100])
    assert moved > 0.05, "the thrusters should move the vehicle"
    assert abs(firmware[-1] - python[-1]) < 0.05 * moved, (firmware[-1], python[-1])


def test_rov_sitl_with_the_firmware_answers_an_autopilot(firmware_build):
    pilot = Endpoint(UdpTransport("127.0.0.1", 0, listen=True), 1, 1)
    port = pilot.transport.local_address[1]
    proc = subprocess.Popen([sys.executable, "-m", "autopilot.cli", "sitl", "--board", "firmware",
                             "--lockstep", "--duration", "1", "--truth", "none",
                             "--board-link", f"udpout:127.0.0.1:{port}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    frames, seq = [], 0
    try:
        while proc.poll() is None:
            for m in pilot.recv(timeout_s=0.2):
                frames.append(m)
                if m.get_type() == "RAW_IMU":
                    seq += 1
                    pilot.send(motor_command(pilot.mav, seq, [140] * 5, 0b111, 0))
        out, err = proc.communicate(timeout=10)
        frames += pilot.recv(timeout_s=0.1)  # what the last loop sent before the exit
    finally:
        if proc.poll() is None:
            proc.kill()
        pilot.close()
    assert proc.returncode == 0, err
    imu = [m for m in frames if m.get_type() == "RAW_IMU"]
    status = [m for m in frames if m.get_type() == "ROV_BOARD_STATUS"]
    assert len(imu) == 100, len(imu)
    assert status[-1].cmd_received >= 95 and status[-1].watchdog_tripped == 0
    assert list(status[-1].code) == [140] * 5


def test_rov_sitl_explains_what_the_firmware_board_cannot_do(capsys):
    from autopilot.cli import main

    assert main(["sitl", "--board", "firmware", "--board-link", "/dev/ttyUSB0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "UDP" in err
    assert main(["sitl", "--board", "firmware", "--rate", "50"]) == 2
    assert "100 Hz" in capsys.readouterr().err


def test_a_missing_toolchain_is_a_one_line_error(monkeypatch, tmp_path):
    monkeypatch.setattr(firmware_board.shutil, "which", lambda tool: None)
    with pytest.raises(FirmwareUnavailable) as e:
        firmware_board.ensure_built(tmp_path)
    text = str(e.value)
    assert "\n" not in text and "apt-get install" in text and "avr-gcc" in text


def test_sitl_board_emulator_is_still_the_default():
    from rovlink.links import MemoryTransport

    a, _ = MemoryTransport.pair()
    assert isinstance(Simulation(Endpoint(a, 1, 158)).board, BoardEmulator)
    with pytest.raises(ValueError):
        Simulation(None)
