"""The simulated bow camera (sitl/camera.py), on the renderer itself: geometry, light, noise.

The same stories are to be repeated through the real H.264 stream (test_camera_stream.py); here the
frames come straight from :meth:`Camera.render`.
"""

import dataclasses
import math

import numpy as np
import pytest
from rovtest.camera_scene import (
    WORLD,
    expected_floor_line_row,
    facing_the_box,
    floor_line_row,
)

from rovcore.vehicle import VehicleFileError
from sitl.camera import BOX, FLOOR, Camera, CameraConfig

NO_BOX = dataclasses.replace(WORLD, boxes=())


def test_the_box_is_where_the_pose_says():
    """Facing the box at 2 m its pixels differ from open water; turned away nothing differs."""
    with_box, without = Camera(WORLD, seed=1), Camera(NO_BOX, seed=1)
    eta = facing_the_box()
    box_pixels = with_box.materials(eta) == BOX
    # The box's 1 m face at 2 m spans 2 atan(0.25) = 28 deg of the 70 deg view: about 40 %
    # of the width; it is square, so about a sixth of the frame.
    assert 0.10 < box_pixels.mean() < 0.30, box_pixels.mean()
    diff = np.abs(with_box.render(eta).astype(int) - without.render(eta).astype(int)).sum(axis=2)
    assert diff[box_pixels].mean() > 30, "the box looks like open water"
    assert np.median(diff[~box_pixels]) == 0, "pixels off the box changed"

    away = facing_the_box(math.pi)
    assert not (with_box.materials(away) == BOX).any()
    same = np.array_equal(with_box.render(away), without.render(away))
    assert same, "turned away from the box, the frame still shows it"


DARK_ETA = (0.0, 0.0, 3.2, 0.0, math.radians(-20.0), 0.0)  # near the 4 m floor, nose 20° down


def test_lamps_light_a_dark_scene_at_4_m():
    """With the lamps off the floor at 4 m is dark: mean 28 of 255 (measured); with both on
    the near floor is lit: mean 120, +92.  The test asks for dark (< 40) and +60 at least."""
    cam = Camera(WORLD, seed=2)
    off = cam.render(DARK_ETA, (False, False)).mean()
    on = cam.render(DARK_ETA, (True, True)).mean()
    assert off < 40, f"lamps off at 4 m: mean {off:.1f}, expected dark (< 40)"
    assert on - off >= 60, f"lamps on raised the mean by {on - off:.1f}, expected >= 60"


def test_each_lamp_lights_its_own_side():
    """Lamp 1 is to port (left in the image), lamp 2 to starboard."""
    cam = Camera(WORLD, seed=3)
    off = cam.render(DARK_ETA, (False, False)).astype(float)
    gain = [cam.render(DARK_ETA, lamps).astype(float) - off for lamps in ((True, False),
                                                                           (False, True))]
    half = cam.width // 2
    left_1, right_1 = gain[0][:, :half].mean(), gain[0][:, half:].mean()
    left_2, right_2 = gain[1][:, :half].mean(), gain[1][:, half:].mean()
    assert left_1 > right_1 + 2 and right_2 > left_2 + 2, (left_1, right_1, left_2, right_2)


def test_pitching_nose_down_moves_the_floor_line_up_the_image():
    """Down is floor: nose down, more of the image is floor, so its far edge rises."""
    cam = Camera(WORLD, seed=4)
    rows = []
    for pitch_deg in (0.0, -10.0, -20.0):
        eta = (6.0, 0.0, 3.0, 0.0, math.radians(pitch_deg), 0.0)
        row = floor_line_row(cam.render(eta))
        expected = expected_floor_line_row(cam, eta)
        assert abs(row - expected) <= 3, f"pitch {pitch_deg}: line at row {row}, expected " \
                                         f"{expected:.0f}"
        rows.append(row)
    assert rows[0] > rows[1] + 30 > rows[2] + 60, f"rows {rows}: expected each above the last"
    # And the geometry agrees with the pixels: floor under the line, wall above it.
    mat = cam.materials((6.0, 0.0, 3.0, 0.0, math.radians(-10.0), 0.0))
    assert (mat[rows[1] + 3:, 215] == FLOOR).all() and (mat[:rows[1] - 3, 215] != FLOOR).all()


def test_same_seed_same_frames_and_the_noise_is_fresh_each_frame():
    poses = [DARK_ETA, facing_the_box(), (0.0, 0.0, 1.0, 0.1, 0.2, 0.3)]
    a, b, c = Camera(WORLD, seed=7), Camera(WORLD, seed=7), Camera(WORLD, seed=8)
    frames_a = [a.render(eta, (True, False)) for eta in poses]
    frames_b = [b.render(eta, (True, False)) for eta in poses]
    frames_c = [c.render(eta, (True, False)) for eta in poses]
    assert all(np.array_equal(x, y) for x, y in zip(frames_a, frames_b, strict=True))
    assert not any(np.array_equal(x, y) for x, y in zip(frames_a, frames_c, strict=True))
    again = a.render(poses[0], (True, False))
    noise = again.astype(int) - frames_a[0].astype(int)
    assert 1.0 < noise.std() < 5.0, "sensor noise should be a few counts, fresh every frame"


def test_frame_size_and_type():
    cam = Camera(WORLD, width=64, height=48)
    img = cam.render((0, 0, 1, 0, 0, 0))
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8
    with pytest.raises(ValueError, match="16..4096"):
        Camera(WORLD, width=8, height=8)


def test_the_vehicle_file_gives_pose_optics_and_lamps(tmp_path):
    cfg = CameraConfig.load()
    assert cfg.position[0] > 0.8 and math.degrees(cfg.hfov) == pytest.approx(70.0)
    assert len(cfg.lamps) == 2 and cfg.lamps[0].position[1] < 0 < cfg.lamps[1].position[1]
    bad = tmp_path / "vehicle.toml"
    bad.write_text("[camera]\nposition = [0.9, 0, 0]\ntilt_deg = 0\nhfov_deg = 200\n")
    with pytest.raises(VehicleFileError, match="camera.hfov_deg"):
        CameraConfig.load(bad)
    bad.write_text("[camera]\nposition = [0.9, 0, 0]\ntilt_deg = 0\nhfov_deg = 70\n")
    with pytest.raises(VehicleFileError, match="lamps"):
        CameraConfig.load(bad)
