"""The simulated bow camera through the real stream, decoded as the ground station decodes it.

Frames rendered by :class:`sitl.camera.Camera` are sent by :class:`video.stream.H264RtpSender`
(x264, RTP) to a free local UDP port and decoded by
:class:`video.receiver.VideoReceiver`, the station's own decoder.  The stories are
tests/sitl/test_camera.py's, on the decoded pictures; the thresholds leave room for H.264's
losses (a few counts per pixel at the encoder's default quality), and each says what was
measured.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

pytest.importorskip("av")

from rovtest.camera_scene import (  # noqa: E402
    WORLD,
    expected_floor_line_row,
    facing_the_box,
    floor_line_row,
)
from rovtest.ports import free_port_pair

from sitl.camera import BOX, Camera  # noqa: E402
from video.receiver import VideoReceiver  # noqa: E402
from video.stream import H264RtpSender  # noqa: E402

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

NO_BOX = dataclasses.replace(WORLD, boxes=())
W, H = 320, 240
FPS = 30.0  #: the test's sender rate, frames/s (the camera's is 15; faster keeps tests short)
#: A scene counts as received once this many frames of it have been decoded: the first P-frame
#: after a scene change is coarse; x264 refines a still picture over the next few.
SETTLE_FRAMES = 6


class Stream:
    """One sender → receiver pair over loopback; :meth:`decoded` sends a still picture until
    its settled version comes out of the decoder."""

    def __init__(self) -> None:
        self.port = free_port_pair()
        self.receiver = VideoReceiver(f"udp:{self.port}")
        self.sender = H264RtpSender("127.0.0.1", self.port, W, H, FPS)

    def decoded(self, rgb: np.ndarray, timeout_s: float = 10.0) -> np.ndarray:
        """``rgb`` sent repeatedly (paced at FPS) until the decoder has given SETTLE_FRAMES
        frames of it; return the last of them, RGB uint8 (height, width, 3)."""
        stamps: set[float] = set()
        seen = 0
        last_index = None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            t = time.time()
            stamps.add(round(t, 6))
            self.sender.send(rgb, t)
            time.sleep(1.0 / FPS)  # pacing the sender (the only sleep)
            frame = self.receiver.latest()
            if frame is None or frame.index == last_index:
                continue
            last_index = frame.index
            if frame.t_render_s is not None and round(frame.t_render_s, 6) in stamps:
                seen += 1
                if seen >= SETTLE_FRAMES:
                    return frame.rgb.copy()
        raise AssertionError(f"no settled frame decoded within {timeout_s} s "
                             f"(receiver: {self.receiver.problem})")

    def close(self) -> None:
        self.sender.close()
        self.receiver.close()


@pytest.fixture(scope="module")
def stream():
    s = Stream()
    yield s
    s.close()


def test_the_box_is_where_the_pose_says_in_the_decoded_stream(stream):
    """Facing the box at 2 m its pixels differ from open water; turned away, they don't.

    Measured (sum of |ΔR| + |ΔG| + |ΔB|, counts): inside the box's outline the decoded frames
    with and without it differ by 36 on average, off it the median difference is 0; turned
    away, 0.9 inside that outline and 6 at the 99th percentile of the frame.  The test asks
    for > 20 facing it, and < 8 and < 30 turned away.
    """
    with_box, without = Camera(WORLD, seed=1), Camera(NO_BOX, seed=1)
    eta = facing_the_box()
    box = with_box.materials(eta) == BOX
    assert 0.10 < box.mean() < 0.30, box.mean()
    a = stream.decoded(with_box.render(eta)).astype(int)
    b = stream.decoded(without.render(eta)).astype(int)
    diff = np.abs(a - b).sum(axis=2)
    core = erode(box, 4)  # the box's edges blur in the codec's blocks: judge its inside
    assert diff[core].mean() > 20, f"the box looks like open water: {diff[core].mean():.1f}"
    assert np.median(diff[~dilate(box, 8)]) <= 10, "pixels off the box changed"

    away = facing_the_box(math.pi)
    assert not (with_box.materials(away) == BOX).any()
    a = stream.decoded(with_box.render(away)).astype(int)
    b = stream.decoded(without.render(away)).astype(int)
    diff = np.abs(a - b).sum(axis=2)
    # Where the box would be in the image facing it, nothing stands out from the rest.
    assert diff[core].mean() < 8 and np.percentile(diff, 99) < 30, \
        f"turned away, the frame still shows something: {diff[core].mean():.1f}"


def erode(mask: np.ndarray, r: int) -> np.ndarray:
    """``mask`` shrunk by ``r`` pixels (a square structuring element)."""
    out = mask.copy()
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out &= np.roll(np.roll(mask, dy, axis=0), dx, axis=1)
    return out


def dilate(mask: np.ndarray, r: int) -> np.ndarray:
    """``mask`` grown by ``r`` pixels."""
    return ~erode(~mask, r)


DARK_ETA = (0.0, 0.0, 3.2, 0.0, math.radians(-20.0), 0.0)  # near the 4 m floor, nose 20° down


def test_lamps_light_a_dark_scene_at_4_m_in_the_decoded_stream(stream):
    """Lamps off, the floor at 4 m is dark: decoded mean 27 of 255 (measured; 28 as rendered);
    both lamps on: 119, +92.  The test asks for dark (< 40) and a rise of 60 at least."""
    cam = Camera(WORLD, seed=2)
    off = stream.decoded(cam.render(DARK_ETA, (False, False))).mean()
    on = stream.decoded(cam.render(DARK_ETA, (True, True))).mean()
    assert off < 40, f"lamps off at 4 m: decoded mean {off:.1f}, expected dark (< 40)"
    assert on - off >= 60, f"lamps on raised the decoded mean by {on - off:.1f}, expected >= 60"


def test_pitching_nose_down_moves_the_floor_line_up_the_decoded_image(stream):
    """Nose down, more of the image is floor, so its far edge rises (row numbers fall), where
    the pinhole geometry says to within 4 rows, after the codec."""
    cam = Camera(WORLD, seed=4)
    rows = []
    for pitch_deg in (0.0, -10.0, -20.0):
        eta = (6.0, 0.0, 3.0, 0.0, math.radians(pitch_deg), 0.0)
        row = floor_line_row(stream.decoded(cam.render(eta)))
        expected = expected_floor_line_row(cam, eta)
        assert abs(row - expected) <= 4, f"pitch {pitch_deg}°: decoded line at row {row}, " \
                                         f"expected {expected:.0f}"
        rows.append(row)
    assert rows[0] > rows[1] + 30 > rows[2] + 60, f"rows {rows}: expected each above the last"
