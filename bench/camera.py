"""How fast the simulated bow camera renders (sitl/camera.py) in the default pool world.

Prints ``key=value`` lines, medians over about 100 frames at a few poses:

- ``camera_render_ms``  CPU time of one frame, ray casting and lighting, lamps on (the dearer
                        case): what it costs one core, whatever else the machine is doing
- ``camera_fps``        frames per second that one core can render, 1000 / camera_render_ms
- ``camera_render_wall_ms``  the same in wall time (longer when other processes share the cores)

``--size WxH`` measures another size (default 320x240, the issue's goal: >= 15 frames/s).

Run: ``.venv/bin/python bench/camera.py``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

from rovcore.world import World
from sitl.camera import Camera

#: Poses η (x, y, z, φ, θ, ψ; m, rad): open pool, near the floor nose down, facing the box,
#: beside the pillar, looking up at the surface.
POSES = (
    (0.0, 0.0, 2.0, 0.0, 0.0, 0.0),
    (0.0, 0.0, 3.2, 0.0, math.radians(-20), 0.0),
    (2.6, -2.0, 3.5, 0.0, 0.0, 0.0),
    (-5.0, -1.0, 2.0, 0.0, 0.0, math.radians(90)),
    (-8.0, 0.0, 2.0, 0.05, math.radians(40), 0.3),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="320x240", help="WxH, pixels")
    parser.add_argument("--frames", type=int, default=100, help="frames to time")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.lower().split("x"))
    cam = Camera(World.load(), width=width, height=height)
    for eta in POSES:  # warm up: first-touch memory, numpy's caches
        cam.render(eta, (True, True))
    cpu, wall = [], []
    for i in range(args.frames):
        eta = POSES[i % len(POSES)]
        c0, w0 = time.process_time(), time.perf_counter()
        cam.render(eta, (True, True))
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    ms = statistics.median(cpu) * 1e3
    print(f"camera_render_ms={ms:.1f}")
    print(f"camera_fps={1000.0 / ms:.1f}")
    print(f"camera_render_wall_ms={statistics.median(wall) * 1e3:.1f}")


if __name__ == "__main__":
    main()
