"""The board firmware in simavr: image size, loop run time, and how fast the host runs it.

Prints ``key=value`` lines (medians of several runs where timing is involved):

- ``firmware_flash_bytes``, ``firmware_ram_bytes``  flash and static RAM of the image
  (of 253 952 and 8192 bytes)
- ``firmware_loop_busy_us``   how long one main loop works with normal traffic (one command a
                              loop), AVR time, measured on LED C
- ``firmware_flood_busy_us``  the longest loop while the UART is flooded with random bytes at
                              ten times the line rate (the bound: 128 bytes parsed a loop)
- ``firmware_rtf``            AVR seconds per wall second in lockstep, one STEP per loop with
                              a command sent before each (what ``rov sitl --board firmware``
                              does)
- ``firmware_rtf_batch``      the same with 100 loops per STEP and no commands

Run: ``.venv/bin/python bench/firmware_speed.py`` (builds the firmware first if needed).
"""

from __future__ import annotations

import random
import re
import statistics
import subprocess
import time

from rovlink.endpoint import Endpoint
from rovlink.links import UdpTransport
from rovlink.protocol import motor_command
from sitl.firmware_board import FIRMWARE_DIR, SensorValues, SimHost, ensure_built


def connect(host: SimHost) -> Endpoint:
    addr, port = host.uart_address.split(":")[1:]
    pilot = Endpoint(UdpTransport(addr, int(port), listen=False), 1, 1)
    pilot.transport.sock.sendto(b"", (addr, int(port)))
    return pilot


def main() -> None:
    elf, simhost = ensure_built()
    size = subprocess.run(["make", "-s", "-C", str(FIRMWARE_DIR), "size"], check=True,
                          capture_output=True, text=True).stdout
    flash, ram = re.search(r"flash (\d+) of .* RAM (\d+) of", size).groups()
    print(f"firmware_flash_bytes={flash}")
    print(f"firmware_ram_bytes={ram}")

    host = SimHost(elf, simhost)
    pilot = connect(host)
    sensors = SensorValues(mag=(150, 20, 480), pressure=(420, 430), leak=31, battery=(700,) * 6)
    busy, flood = [], []
    for k in range(300):
        pilot.send(motor_command(pilot.mav, k, [150] * 5, 7, 0))
        busy.append(host.step(1, sensors).busy_us_last)
        pilot.transport.read()
    rng = random.Random(1)
    for _ in range(100):
        pilot.transport.write(rng.randbytes(5000))
        flood.append(host.step(1, sensors).busy_us_max)
        pilot.transport.read()
    print(f"firmware_loop_busy_us={statistics.median(busy[10:]):.0f}")
    print(f"firmware_flood_busy_us={max(flood):.0f}")

    host.step(50)  # let the flood drain
    rtf, batch = [], []
    for _ in range(5):
        start = time.perf_counter()
        for k in range(200):
            pilot.send(motor_command(pilot.mav, k, [150] * 5, 7, 0))
            host.step(1, sensors)
            pilot.transport.read()
        rtf.append(2.0 / (time.perf_counter() - start))
        start = time.perf_counter()
        host.step(200, sensors)
        pilot.transport.read()
        batch.append(2.0 / (time.perf_counter() - start))
    print(f"firmware_rtf={statistics.median(rtf):.1f}")
    print(f"firmware_rtf_batch={statistics.median(batch):.1f}")
    host.close()
    pilot.close()


if __name__ == "__main__":
    main()
