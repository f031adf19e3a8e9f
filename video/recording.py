"""Video recorded beside a tlog: an MP4 whose every frame carries its time on the tlog's clock.

``rov gcs --tlog FILE.tlog`` records each vehicle's video to ``FILE.vehicleN.mp4`` (N the
vehicle's system id, :func:`recording_path`); ``rov gcs --playback FILE.tlog`` and ``rov
report`` read it back (:class:`RecordedVideo`).  The name carries the system id always, also
for one vehicle, because a station does not know at start how many vehicles it will hear; a
file named ``FILE.mp4`` (another tool's, or renamed by hand) is taken as vehicle 1's
(:func:`recording_candidates`).

How a frame's tlog time is kept
-------------------------------
The tlog stamps records with the ground station's clock (``time.time()``, s since the epoch,
:mod:`gcs.link`).  The recorder stamps each frame with the same clock when the frame is handed
to it (just after it is decoded), and writes:

- the first frame's stamp, to the microsecond, in the MP4's ``comment`` tag:
  ``rov-video tlog_t0_s=1718000000.123456`` (:data:`T0_TAG`);
- every frame's pts as ``stamp - t0`` in a 1/90000 s time base (the MPEG clock; MP4 keeps
  it exactly), made strictly increasing.

So ``t0 + pts × time_base`` is the frame's tlog time to within 1/90000 s
(:attr:`RecordedVideo.times_s`).  The frame rate may vary (a hiccup, a lost frame): nothing
assumes a constant one.

Why re-encode instead of remuxing the received H.264: the receiver hands out decoded frames
(also from a webcam, which sends no H.264), joining an RTP stream mid-GOP gives packets an MP4
cannot start with, and x264 at ``ultrafast`` costs about a millisecond a 320×240 frame.  The
MP4 is fragmented (``movflags=frag_keyframe+empty_moov``): the index is written with each
keyframe (one a second), so a station that is killed loses at most the last second of video
and the file still plays.

Threading: :meth:`Mp4Recorder.offer` only puts the frame in a bounded queue and never waits;
a writer thread of its own encodes and writes.  When the writer falls behind, frames are
dropped and counted (:attr:`Mp4Recorder.dropped`), so recording never slows the caller.
"""

from __future__ import annotations

import bisect
import queue
import re
import threading
import time
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path

import numpy as np

TIME_BASE = Fraction(1, 90000)  #: pts unit of the recording, s
T0_TAG = "comment"  #: the MP4 metadata tag that holds the first frame's tlog time
_T0_TEXT = "rov-video tlog_t0_s={:.6f}"
_T0_RE = re.compile(r"rov-video tlog_t0_s=([0-9.eE+-]+)")
QUEUE_FRAMES = 30  #: frames the recorder's queue holds (2 s at 15 frames/s) before it drops
KEYFRAME_S = 1.0  #: a keyframe (and an MP4 fragment) this often, s of frames at the hint rate
#: The recorder's writer looks at its stop flag this often while idle, s.
_IDLE_POLL_S = 0.2


class VideoFileError(Exception):
    """A recording cannot be read or written; the message is one line that says why."""


def recording_path(tlog: str | Path, sysid: int) -> Path:
    """Where ``rov gcs --tlog`` records vehicle ``sysid``'s video: ``FILE.vehicleN.mp4``.

    Parameters
    ----------
    tlog : path
        The tlog, ``FILE.tlog`` (any suffix is replaced).
    sysid : int
        MAVLink system id of the vehicle.

    Returns
    -------
    Path
        ``FILE.vehicle<sysid>.mp4`` in the tlog's folder.
    """
    tlog = Path(tlog)
    return tlog.with_name(f"{tlog.stem}.vehicle{int(sysid)}.mp4")


def recording_candidates(tlog: str | Path, sysid: int) -> list[Path]:
    """The files a playback of ``tlog`` looks for, in order, for vehicle ``sysid``.

    ``FILE.vehicleN.mp4``, and for vehicle 1 also ``FILE.mp4`` (module docstring).
    """
    tlog = Path(tlog)
    out = [recording_path(tlog, sysid)]
    if int(sysid) == 1:
        out.append(tlog.with_suffix(".mp4"))
    return out


def find_recording(tlog: str | Path, sysid: int) -> tuple[Path | None, str | None]:
    """The recording beside ``tlog`` for vehicle ``sysid``, or None and the one line to show.

    Returns
    -------
    (Path or None, str or None)
        The file, or None and ``"no video beside FILE.tlog (looked for A, B)"``.
    """
    candidates = recording_candidates(tlog, sysid)
    for c in candidates:
        if c.is_file():
            return c, None
    looked = ", ".join(c.name for c in candidates)
    return None, f"no video beside {Path(tlog).name} (looked for {looked})"


def _av_error_line(e: BaseException) -> str:
    return getattr(e, "strerror", None) or str(e) or type(e).__name__


# ---- writing -------------------------------------------------------------------------------

class Mp4Recorder:
    """Record frames to a fragmented MP4, each stamped on a given clock (module docstring).

    Parameters
    ----------
    path : path
        The MP4 to write (replaced if it exists; its folder must exist).  It is created at
        the first frame, so a vehicle without video leaves no file.
    clock : callable
        The tlog's clock, s since the epoch (``time.time`` by default); read in the caller's
        thread when a frame is offered.
    fps_hint : float
        The expected frame rate, frames/s; sets the keyframe interval (:data:`KEYFRAME_S`)
        only, never a frame's time.
    queue_frames : int
        Frames waiting for the writer before new ones are dropped.

    Attributes
    ----------
    written : int
        Frames in the file.
    dropped : int
        Frames offered while the queue was full (the writer fell behind), not recorded.
    errors : int
        Frames that could not be encoded or written.
    problem : str or None
        One line when the file could not be written (then every frame is counted in
        :attr:`errors`).
    t0_s : float or None
        The first frame's stamp, s since the epoch (also in the file's ``comment`` tag).
    """

    def __init__(self, path: str | Path, clock: Callable[[], float] = time.time,
                 fps_hint: float = 15.0, queue_frames: int = QUEUE_FRAMES) -> None:
        self.path = Path(path)
        self.clock = clock
        self.fps_hint = float(fps_hint) if fps_hint and fps_hint > 0 else 15.0
        self.written = self.dropped = self.errors = 0
        self.problem: str | None = None
        self.t0_s: float | None = None
        self._queue: queue.Queue = queue.Queue(maxsize=max(1, int(queue_frames)))
        self._stop = threading.Event()
        self._out = None
        self._stream = None
        self._size: tuple[int, int] | None = None  #: (width, height) of the file, px
        self._last_pts = -1
        self._thread = threading.Thread(target=self._run, name=f"record {self.path.name}",
                                        daemon=True)
        self._thread.start()

    def offer(self, frame, t_s: float | None = None) -> bool:
        """Queue one frame for the file; never waits.  Return whether it was queued.

        Parameters
        ----------
        frame : VideoFrame or ndarray, shape (H, W, 3), uint8
            The picture (RGB), or anything with such an ``rgb`` attribute
            (:class:`video.receiver.VideoFrame`).  It is kept, not copied: do not change it.
        t_s : float, optional
            Its time on the tlog's clock, s since the epoch; default ``clock()`` now.
        """
        if self._stop.is_set():
            return False
        rgb = getattr(frame, "rgb", frame)
        stamp = float(self.clock() if t_s is None else t_s)
        try:
            self._queue.put_nowait((rgb, stamp))
        except queue.Full:
            self.dropped += 1
            return False
        return True

    def close(self, timeout_s: float = 5.0) -> None:
        """Write what is queued, finish the file and stop the writer (idempotent).

        Parameters
        ----------
        timeout_s : float
            Longest wait for the writer, s; what it has not written by then is lost (the
            fragments written before still play).
        """
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=timeout_s)

    def __enter__(self) -> Mp4Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the writer thread -----------------------------------------------------------------

    def _run(self) -> None:
        try:
            while True:
                try:
                    rgb, stamp = self._queue.get(timeout=_IDLE_POLL_S)
                except queue.Empty:
                    if self._stop.is_set():
                        break
                    continue
                self._write(rgb, stamp)
        finally:
            self._finish()

    def _open(self, rgb: np.ndarray, stamp: float) -> None:
        import av

        h, w = rgb.shape[:2]
        self._size = (w - w % 2, h - h % 2)  # 4:2:0 needs even sides
        self.t0_s = stamp
        try:
            out = av.open(str(self.path), mode="w", format="mp4",
                          options={"movflags": "frag_keyframe+empty_moov+default_base_moof"})
        except Exception as e:  # noqa: BLE001 - FFmpeg's errors come in many classes
            self.problem = f"cannot record video to {self.path}: {_av_error_line(e)}"
            return
        out.metadata[T0_TAG] = _T0_TEXT.format(stamp)
        stream = out.add_stream("libx264", rate=Fraction(self.fps_hint).limit_denominator(1001))
        stream.width, stream.height = self._size
        stream.pix_fmt = "yuv420p"
        stream.time_base = TIME_BASE
        stream.codec_context.time_base = TIME_BASE
        keyint = max(1, round(self.fps_hint * KEYFRAME_S))
        stream.codec_context.options = {
            "preset": "ultrafast", "tune": "zerolatency",
            # keyframes on a fixed beat: each starts a fragment, and a seek decodes ≤ 1 s
            "x264-params": f"keyint={keyint}:min-keyint={keyint}:scenecut=0",
        }
        self._out, self._stream = out, stream

    def _write(self, rgb, stamp: float) -> None:
        import av

        try:
            rgb = np.asarray(rgb)
            if rgb.ndim != 3 or rgb.shape[2] < 3 or rgb.dtype != np.uint8:
                raise ValueError(f"frame is {rgb.dtype} {rgb.shape}, not uint8 (H, W, 3)")
            if self._size is None:
                self._open(rgb, stamp)
            if self._out is None:
                self.errors += 1
                return
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb[..., :3]),
                                               format="rgb24")
            w, h = self._size
            frame = frame.reformat(width=w, height=h, format="yuv420p")  # a new size fits
            # Strictly increasing pts, even if the clock stood still or stepped back.
            pts = max(self._last_pts + 1, round((stamp - self.t0_s) / TIME_BASE))
            frame.pts, frame.time_base = pts, TIME_BASE
            self._last_pts = pts
            for packet in self._stream.encode(frame):
                self._out.mux(packet)
            self.written += 1
        except Exception:  # noqa: BLE001 - one bad frame must not end the recording
            self.errors += 1

    def _finish(self) -> None:
        if self._out is None:
            return
        try:
            for packet in self._stream.encode():  # the frames still in the encoder
                self._out.mux(packet)
        except Exception:  # noqa: BLE001
            self.errors += 1
        try:
            self._out.close()
        except Exception:  # noqa: BLE001 - the fragments written before still play
            self.errors += 1
        self._out = None


# ---- reading -------------------------------------------------------------------------------

class RecordedVideo:
    """A recording made by :class:`Mp4Recorder`, read frame by frame at tlog times.

    Parameters
    ----------
    path : path
        The MP4.

    Raises
    ------
    VideoFileError
        The file cannot be opened, holds no video, or no frame could be read (one line).

    Attributes
    ----------
    times_s : list of float
        Every frame's tlog time, s since the epoch, increasing.
    t0_s : float
        The first frame's tlog time, s (from the ``comment`` tag; without the tag, 0 and the
        times are the file's own).
    damage : str or None
        One line when the file ends in damage (a killed recorder): what was read before it
        plays.

    Notes
    -----
    Opening reads every packet's time (no decoding: about a millisecond per second of video);
    :meth:`frame` decodes forward from the frame shown last when it can, and otherwise seeks
    to the keyframe before the frame wanted (one a second) and decodes forward from there.
    """

    def __init__(self, path: str | Path) -> None:
        import av

        self.path = Path(path)
        self.damage: str | None = None
        try:
            self._container = av.open(str(self.path))
        except Exception as e:  # noqa: BLE001
            raise VideoFileError(f"cannot play video {self.path.name}: "
                                 f"{_av_error_line(e)}") from None
        try:
            if not self._container.streams.video:
                raise VideoFileError(f"cannot play video {self.path.name}: no video stream")
            self._stream = self._container.streams.video[0]
            self._stream.thread_type = "NONE"  # one frame in, one out: frame threads lag
            match = _T0_RE.search(self._container.metadata.get(T0_TAG, ""))
            self.t0_s = float(match.group(1)) if match else 0.0
            self._pts: list[int] = []
            self._keys: list[int] = []  #: indices of the keyframes
            try:
                for packet in self._container.demux(self._stream):
                    if packet.size == 0 or packet.pts is None:
                        continue
                    if packet.is_keyframe:
                        self._keys.append(len(self._pts))
                    self._pts.append(packet.pts)
            except Exception as e:  # noqa: BLE001 - a truncated tail: keep what came before
                self.damage = (f"video {self.path.name} is damaged after {len(self._pts)} "
                               f"frames ({_av_error_line(e)}); playing those")
            if not self._pts or not self._keys:
                raise VideoFileError(f"cannot play video {self.path.name}: no frame in it "
                                     "(empty or damaged)")
            order = np.argsort(self._pts, kind="stable")  # presentation order
            self._pts = [self._pts[i] for i in order]
            keys = set(int(np.flatnonzero(order == k)[0]) for k in self._keys)
            self._keys = sorted(keys)
            tb = self._stream.time_base
            self.times_s = [self.t0_s + float(p * tb) for p in self._pts]
            self._index_of_pts = {p: i for i, p in enumerate(self._pts)}
            self._decoded = None  #: iterator of decoded frames after the last seek
            self._pos: int | None = None  #: index of the frame last decoded
            self._rgb: np.ndarray | None = None
            self._check_tail()
        except BaseException:
            self._container.close()
            raise

    def _check_tail(self) -> None:
        """Decode the last keyframe's group: a killed recorder leaves its last frames cut
        short, which demuxing cannot see.  Unreadable frames at the end are dropped and said
        in :attr:`damage`."""
        n = len(self._pts)
        good = -1
        try:
            self._container.seek(self._pts[self._keys[-1]], stream=self._stream, backward=True)
            for decoded in self._container.decode(self._stream):
                i = self._index_of_pts.get(decoded.pts)
                if i is None:
                    continue
                if decoded.is_corrupt:
                    break
                good = max(good, i)
        except Exception:  # noqa: BLE001 - damaged: what decoded before it counts
            pass
        if good < self._keys[-1]:  # not even the last keyframe: look no further back, though
            good = self._keys[-1] - 1
        if good < n - 1:
            lost = n - 1 - good
            self._pts, self.times_s = self._pts[:good + 1], self.times_s[:good + 1]
            self._keys = [k for k in self._keys if k <= good]
            if not self._pts or not self._keys:
                raise VideoFileError(f"cannot play video {self.path.name}: no frame in it "
                                     "can be decoded")
            self.damage = self.damage or (
                f"video {self.path.name} ends damaged: its last {lost} frame(s) cannot be "
                f"decoded; playing the {good + 1} before")

    def __len__(self) -> int:
        return len(self._pts)

    def index_at(self, t_s: float) -> int | None:
        """The frame shown at tlog time ``t_s`` (s): the latest with time ≤ ``t_s``; None
        before the first."""
        i = bisect.bisect_right(self.times_s, t_s) - 1
        return i if i >= 0 else None

    def frame(self, index: int) -> np.ndarray | None:
        """Frame ``index`` as RGB, shape (H, W, 3), uint8; None if it cannot be decoded (it
        or all before it up to its keyframe are damaged)."""
        index = max(0, min(int(index), len(self._pts) - 1))
        if self._pos == index and self._rgb is not None:
            return self._rgb
        key = self._keys[max(0, bisect.bisect_right(self._keys, index) - 1)]
        if self._pos is None or not key <= self._pos < index:
            # Not reachable by decoding forward from where we are: seek to its keyframe.
            try:
                self._container.seek(self._pts[key], stream=self._stream, backward=True)
            except Exception:  # noqa: BLE001
                return None
            self._decoded = self._container.decode(self._stream)
            self._pos, self._rgb = None, None
        try:
            for decoded in self._decoded:
                i = self._index_of_pts.get(decoded.pts)
                if i is None:
                    continue
                self._pos = i
                if i >= index:
                    self._rgb = decoded.to_ndarray(format="rgb24")
                    return self._rgb
        except Exception:  # noqa: BLE001 - a damaged frame: show nothing new
            pass
        self._decoded, self._pos, self._rgb = None, None, None  # seek next time
        return None

    def close(self) -> None:
        """Close the file (idempotent)."""
        try:
            self._container.close()
        except Exception:  # noqa: BLE001
            pass


def png_bytes(rgb: np.ndarray) -> bytes:
    """A PNG file of ``rgb`` (shape (H, W, 3), uint8), through FFmpeg's PNG encoder.

    Parameters
    ----------
    rgb : ndarray
        The picture.

    Returns
    -------
    bytes
        The whole PNG file.
    """
    import av

    rgb = np.ascontiguousarray(np.asarray(rgb, dtype=np.uint8)[..., :3])
    codec = av.CodecContext.create("png", "w")
    codec.width, codec.height, codec.pix_fmt = rgb.shape[1], rgb.shape[0], "rgb24"
    codec.time_base = Fraction(1, 1)
    frame = av.VideoFrame.from_ndarray(rgb, format="rgb24")
    frame.pts = 0
    packets = list(codec.encode(frame)) + list(codec.encode(None))
    return b"".join(bytes(p) for p in packets)
