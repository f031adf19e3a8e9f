"""``rov report --stills``: the video's frames at the times asked for, inside the HTML page."""

from __future__ import annotations

import base64
import io
import re

import numpy as np
import pytest

from logtools import report
from rovcore import UserError
from rovlink.protocol import COMP_AUTOPILOT, mavlink
from rovlink.tlog import TlogWriter
from video.recording import Mp4Recorder

T0 = 1767225600.0  #: the log's first stamp, s since the epoch
VIDEO_START_S = 0.5  #: the first frame, s after the log's first record
FPS = 10.0
BITS = 10


def bars(index: int) -> np.ndarray:
    rgb = np.zeros((240, 320, 3), np.uint8)
    for b in range(BITS):
        if index >> b & 1:
            rgb[:, b * 32:(b + 1) * 32] = 255
    return rgb


def index_of(rgb: np.ndarray) -> int:
    return sum(1 << b for b in range(BITS) if rgb[:, b * 32 + 8:(b + 1) * 32 - 8].mean() > 128)


@pytest.fixture
def dive(tmp_path):
    """A 4 s log of heartbeats and its video from 0.5 s, frame k at 0.5 + k/10 s."""
    path = tmp_path / "dive.tlog"
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=COMP_AUTOPILOT)
    with TlogWriter(path) as w:
        for k in range(41):
            msg = mav.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_GENERIC,
                                       0, 0, mavlink.MAV_STATE_ACTIVE)
            w.write(msg.pack(mav), T0 + k / 10)
    with Mp4Recorder(path.with_name("dive.vehicle1.mp4")) as rec:
        for k in range(30):
            while not rec.offer(bars(k), T0 + VIDEO_START_S + k / FPS):
                pass  # the writer is behind: offer again
    return path


def stills_in(page: str) -> list[int]:
    """The frame numbers of the stills embedded in the page (the figure is left out)."""
    import av

    out = []
    for data in re.findall(r'<img alt="video at [^"]*" src="data:image/png;base64,([^"]+)"',
                           page):
        with av.open(io.BytesIO(base64.b64decode(data))) as c:
            out.append(index_of(next(c.decode(video=0)).to_ndarray(format="rgb24")))
    return out


def test_stills_at_the_times_asked_are_in_the_page(dive):
    out, data = report.write_report(dive, dive.with_suffix(".html"), stills=[1.26, 3.0])
    page = out.read_text(encoding="utf-8")
    # 1.26 s is 0.76 s into the video: frame 7 (at 1.2 s); 3.0 s: frame 25
    assert stills_in(page) == [7, 25]
    assert "1.26 s (frame of 1.20 s)" in page and data.stills_note is None


def test_without_the_video_the_page_says_so_in_one_line(dive):
    dive.with_name("dive.vehicle1.mp4").unlink()
    out, data = report.write_report(dive, dive.with_suffix(".html"), stills=[1.0])
    page = out.read_text(encoding="utf-8")
    assert stills_in(page) == []
    assert data.stills_note == ("no video beside dive.tlog (looked for dive.vehicle1.mp4, "
                                "dive.mp4)")
    assert data.stills_note in page


def test_a_time_before_the_video_and_a_picture_output_are_said(dive):
    out, data = report.write_report(dive, dive.with_suffix(".html"), stills=[0.2, 1.0])
    assert stills_in(out.read_text(encoding="utf-8")) == [5]
    assert data.stills_note == "no still at 0.2 s: dive.vehicle1.mp4 starts at 0.50 s"
    with pytest.raises(UserError, match="HTML"):
        report.write_report(dive, dive.with_suffix(".png"), stills=[1.0])
