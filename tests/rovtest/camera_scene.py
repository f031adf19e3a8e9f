"""The packaged pool as the camera tests see it: poses and the pinhole geometry they check.

Shared by the renderer's tests (tests/sitl/test_camera.py) and the same checks through the
H.264 stream (tests/sitl/test_camera_stream.py).
"""

from __future__ import annotations

import math

import numpy as np

from rovcore.world import World
from sitl.camera import Camera, CameraConfig

WORLD = World.load()  # the packaged pool: box centre (6, -2, 3.5), 1 m a side
LENS_X = CameraConfig.load().position[0]  # m, body x of the lens


def facing_the_box(yaw_rad: float = 0.0) -> tuple[float, ...]:
    """η with the lens 2 m in front of the box's near face (n = 5.5), level, at its depth."""
    return (5.5 - 2.0 - LENS_X, -2.0, 3.5, 0.0, 0.0, yaw_rad)


def floor_line_row(img: np.ndarray) -> int:
    """Row where the floor begins below the far wall: the largest rise of green going down
    (the floor faces up and gets all the ambient light; the wall above it less)."""
    green = img[:, 190:240, 1].astype(float).mean(axis=1)  # beside the centre lane line
    k = 5
    rise = [green[r:r + k].mean() - green[r - k:r].mean() for r in range(k, len(green) - k)]
    return k + int(np.argmax(rise))


def expected_floor_line_row(cam: Camera, eta) -> float:
    """Pinhole geometry: where the line floor/north wall should be, row (0 = top)."""
    n, _, d, _, theta, _ = eta
    lens_n, lens_d = n + LENS_X * math.cos(theta), d - LENS_X * math.sin(theta)
    below = math.atan2(WORLD.floor_depth - lens_d, WORLD.north[1] - lens_n)  # rad under level
    return cam.height / 2 + cam.focal_px * math.tan(below + theta) - 0.5
