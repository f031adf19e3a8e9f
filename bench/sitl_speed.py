"""How fast the SITL runs: plant step cost and the lockstep real-time factor.

Prints ``key=value`` lines (medians of several runs):

- ``plant_step_us``   one integration step of the plant (200 Hz, AB4 with an RK4 start)
- ``plant_frame_us``  one 100 Hz board frame of plant work (two steps, specific force, collisions)
- ``sitl_frame_us``   one whole SITL frame: command decode, board emulation, plant, power,
                      sensors, SONAR (the fixed beams) and the encoding of the frames, over
                      the in-memory link
- ``sitl_scanning_frame_us``  the same with the scanning SONAR head (``--sonar scanning``)
- ``sitl_rtf``        simulated seconds per wall second for the SITL side alone, at 100 Hz
- ``remus100_dynamics_us``  one ``dynamics()`` call of the remus100 vehicle in Fossen's
                      PythonVehicleSimulator (a forward-Euler step), for comparison; only when
                      the environment variable PVS_SRC names that project's ``src`` folder.

Run: ``.venv/bin/python bench/sitl_speed.py``.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
import timeit

from rovcore.vehicle import Vehicle
from rovcore.world import World
from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport
from rovlink.protocol import COMP_AUTOPILOT, COMP_BOARD, motor_command
from sitl.plant import Plant
from sitl.sim import SimConfig, Simulation


def median_us(fn, number: int, repeat: int = 7) -> float:
    return statistics.median(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def plant_figures() -> tuple[float, float]:
    plant = Plant(Vehicle.load(), World.load())
    plant.reset((0.0, 0.0, 2.0))
    volts = [6.0, 1.0, -1.0, 2.0, 2.0]
    for _ in range(10):  # past the RK4 start-up
        plant.step(volts)
    return (median_us(lambda: plant.step(volts), 5000),
            median_us(lambda: plant.advance(0.01, volts), 2000))


def sitl_figures(seconds: float = 20.0, sonar_head: str = "fixed") -> tuple[float, float]:
    """Lockstep over the in-memory link with a canned autopilot answer to every frame."""
    a, b = MemoryTransport.pair()
    sim = Simulation(Endpoint(a, 1, COMP_BOARD), SimConfig(seed=1, start_pos_ned=(0, 0, 2.0),
                                                           sonar_head=sonar_head))
    pilot = Endpoint(b, 1, COMP_AUTOPILOT)
    answer = pilot.send(motor_command(pilot.mav, 0, [150, 127, 127, 140, 140], 7, 0))
    frames = round(seconds * sim.config.loop_hz)
    walls = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(frames):
            sim.step()
            b.read()  # what the autopilot would read
            b.write(answer)  # and its answer to the frame
        walls.append(time.perf_counter() - start)
    wall = statistics.median(walls)
    return wall / frames * 1e6, seconds / wall


def remus100_us() -> float | None:
    src = os.environ.get("PVS_SRC")
    if not src:
        return None
    import numpy as np

    sys.path.insert(0, src)
    from python_vehicle_simulator.vehicles.remus100 import remus100

    v = remus100()
    eta, nu = np.array([0, 0, 5, 0, 0, 0], float), np.array([1.0, 0, 0, 0, 0, 0])
    u_actual, u_control = np.array([0.0, 0.0, 1000.0]), np.array([0.1, 0.1, 1200.0])
    return median_us(lambda: v.dynamics(eta, nu, u_actual, u_control, 0.02), 2000)


def main() -> None:
    step_us, frame_us = plant_figures()
    print(f"plant_step_us={step_us:.1f}")
    print(f"plant_frame_us={frame_us:.1f}")
    sitl_us, rtf = sitl_figures()
    print(f"sitl_frame_us={sitl_us:.1f}")
    print(f"sitl_rtf={rtf:.0f}")
    print(f"sitl_scanning_frame_us={sitl_figures(sonar_head='scanning')[0]:.1f}")
    remus = remus100_us()
    if remus is not None:
        print(f"remus100_dynamics_us={remus:.1f}")


if __name__ == "__main__":
    main()
