"""The MP4 beside a tlog: frames stamped on the tlog's clock come back at those times; a full
queue drops instead of waiting; a cut-short file plays what it holds."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from video.recording import (
    Mp4Recorder,
    RecordedVideo,
    VideoFileError,
    find_recording,
    png_bytes,
    recording_path,
)

BITS = 10  #: a frame's index is written as 10 black/white bars, 32 px each (1024 frames)
T0 = 1718000000.25  #: first frame's tlog time, s since the epoch
FPS = 15.0


def bars(index: int, h: int = 240, w: int = 320) -> np.ndarray:
    """A frame whose bars spell ``index`` in binary, bit 0 on the left."""
    rgb = np.zeros((h, w, 3), np.uint8)
    for b in range(BITS):
        if index >> b & 1:
            rgb[:, b * 32:(b + 1) * 32] = 255
    return rgb


def index_of(rgb: np.ndarray) -> int:
    """The index :func:`bars` wrote (each bar's middle, so compression blur does not count)."""
    return sum(1 << b for b in range(BITS) if rgb[:, b * 32 + 8:(b + 1) * 32 - 8].mean() > 128)


def record(path, n: int, times=None) -> Mp4Recorder:
    rec = Mp4Recorder(path)
    for i in range(n):
        t = T0 + i / FPS if times is None else times[i]
        while not rec.offer(bars(i), t):  # the writer is behind: give it the frame again
            threading.Event().wait(0.001)
    rec.close()
    return rec


def test_every_frame_comes_back_at_its_tlog_time(tmp_path):
    # An irregular rate: a hiccup of 0.4 s after frame 30.
    times = [T0 + i / FPS + (0.4 if i > 30 else 0.0) for i in range(60)]
    rec = record(tmp_path / "v.mp4", 60, times)
    assert (rec.written, rec.errors, rec.problem) == (60, 0, None)
    video = RecordedVideo(tmp_path / "v.mp4")
    assert video.t0_s == T0 and video.damage is None
    np.testing.assert_allclose(video.times_s, times, atol=1.5 / 90000, rtol=0)
    for t, want in ((0.0, 0), (0.5, 7), (2.05, 30), (2.3, 30), (2.5, 31), (3.9, 52),
                    (0.1, 1), (-0.01, None)):  # the last ones backwards: a seek
        index = video.index_at(T0 + t)
        assert index == want, t
        if want is not None:
            assert index_of(video.frame(index)) == want, t
    video.close()


def test_a_full_queue_drops_and_counts_instead_of_waiting(tmp_path):
    rec = Mp4Recorder(tmp_path / "v.mp4", queue_frames=2)
    gate = threading.Event()
    rec._write = lambda rgb, stamp: gate.wait(5.0)  # a writer stuck on a slow disk
    accepted = [rec.offer(bars(i), T0 + i) for i in range(10)]
    # The writer holds at most one, the queue two: the rest are dropped, not waited for.
    assert sum(accepted) <= 3 and rec.dropped == 10 - sum(accepted) >= 7
    gate.set()
    rec.close()


def test_a_cut_short_file_plays_what_it_holds_and_says_so(tmp_path):
    record(tmp_path / "v.mp4", 100)
    data = (tmp_path / "v.mp4").read_bytes()
    (tmp_path / "cut.mp4").write_bytes(data[: len(data) // 2])
    video = RecordedVideo(tmp_path / "cut.mp4")
    assert 20 < len(video) < 100
    assert video.damage and "cut.mp4" in video.damage
    last = video.index_at(T0 + 100)
    assert index_of(video.frame(last)) == last == len(video) - 1
    (tmp_path / "junk.mp4").write_bytes(b"\x00\x01junk" * 100)
    with pytest.raises(VideoFileError, match="cannot play video junk.mp4"):
        RecordedVideo(tmp_path / "junk.mp4")


def test_names_beside_the_tlog_and_the_missing_line(tmp_path):
    tlog = tmp_path / "dive.tlog"
    assert recording_path(tlog, 2) == tmp_path / "dive.vehicle2.mp4"
    path, problem = find_recording(tlog, 1)
    assert path is None
    assert problem == "no video beside dive.tlog (looked for dive.vehicle1.mp4, dive.mp4)"
    (tmp_path / "dive.mp4").write_bytes(b"")
    assert find_recording(tlog, 1)[0] == tmp_path / "dive.mp4"


def test_a_still_is_a_png_of_the_frame():
    import io

    import av

    png = png_bytes(bars(613))
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    with av.open(io.BytesIO(png)) as c:
        assert index_of(next(c.decode(video=0)).to_ndarray(format="rgb24")) == 613
