"""The receiving end of the stream :mod:`video.stream` describes: :class:`VideoReceiver`
decodes H.264 over RTP (or reads a local webcam) in a thread of its own and keeps only the
newest frame, so a slow GUI never builds up latency; each :class:`VideoFrame` carries the
render time the sender stamped on it.
"""

from __future__ import annotations

import os
import socket
import tempfile
import threading
import time
from dataclasses import dataclass

import numpy as np

from video.stream import VideoError, av_error_line, open_v4l2, render_time_of, sdp_text

#: How long a read waits before the receiver's thread looks at its stop flag again, s
#: (what :meth:`VideoReceiver.close` may take).
READ_POLL_S = 0.2
#: No frame for this long while open: the problem says so, and the input is reopened (a
#: restarted sender starts new RTP sequence numbers and SSRC), s.
STALE_S = 1.0
#: This many packets that fail to decode with no frame between them make the stream "corrupt"
#: rather than silent (a stream that simply stops leaves one or two such behind).
CORRUPT_PACKETS = 10


@dataclass
class VideoFrame:
    """One decoded picture.

    Attributes
    ----------
    rgb : ndarray, shape (H, W, 3), uint8
        The picture, RGB.
    index : int
        Decoded frames before this one since the receiver started (0 for the first).
    t_received_s : float
        ``time.time()`` when it was decoded, s.
    t_render_s : float or None
        ``time.time()`` at the sender when it was rendered, s, from the stream's render-time
        SEI; None when the stream carries none (a webcam, another camera).
    """

    rgb: np.ndarray
    index: int
    t_received_s: float
    t_render_s: float | None


class VideoReceiver:
    """Decode a video source in a daemon thread and keep the newest frame.

    Parameters
    ----------
    source : str
        ``"udp:PORT"`` (or ``"udp://HOST:PORT"``, the URI VIDEO_STREAM_INFORMATION gives):
        H.264 over RTP, payload type 96, received on local UDP ``PORT``;
        ``"/dev/videoN"``: a V4L2 webcam on this machine.

    Attributes
    ----------
    problem : str or None
        One line while the source is missing, busy, silent or corrupt; None while frames come.
    frames : int
        Frames decoded so far.
    errors : int
        Packets that failed to decode, frames decoded with damage that FFmpeg concealed (still
        shown: a smeared picture beats a frozen one), and failures of the thread's own.
    on_frame : callable or None
        Called as ``on_frame(frame)`` with every :class:`VideoFrame`, in the receiver's
        thread, as it is decoded (a recorder: :class:`video.recording.Mp4Recorder`'s
        ``offer``).  It must return at once; what it raises is counted in :attr:`errors`.

    Notes
    -----
    The constructor never raises: a bad source name, a port in use or a missing device
    only sets :attr:`problem`, and the thread keeps trying (once a second), so the picture
    comes back on its own when the camera does.  The thread reopens the input when no frame
    has come for :data:`STALE_S` (a restarted sender), and stops within about
    :data:`READ_POLL_S` of :meth:`close`.  Time the thread itself did not run (its whole
    process stood still: stopped, swapped out, starved) is not the stream's silence: the
    socket kept what arrived, and the thread reads it when it runs again.
    """

    def __init__(self, source: str) -> None:
        self.source = source
        self.problem: str | None = None
        self.frames = 0
        self.errors = 0
        self.on_frame = None
        self._bad_since_frame = 0  #: packets that failed to decode since the last frame
        self._awake_s = time.time()  #: when the thread last looked at the clock, s
        self._resumed_s = 0.0  #: when it last found it had stood still itself, s
        self._latest: VideoFrame | None = None
        self._stop = threading.Event()
        self._port: int | None = None
        self._device: str | None = None
        text = str(source).strip()
        if text.startswith("/dev/"):
            self._device = text
        else:
            kind, _, rest = text.partition(":")
            port = rest.rsplit(":", 1)[-1] if kind == "udp" else ""
            if port.isdigit() and 0 < int(port) < 65536:
                self._port = int(port)
            else:
                self.problem = (f"bad video source {source!r}: give udp:PORT "
                                "(e.g. udp:5600) or /dev/videoN")
        self._thread = threading.Thread(target=self._run, name=f"video {source}", daemon=True)
        if self._port is not None or self._device is not None:
            self._thread.start()

    def latest(self) -> VideoFrame | None:
        """The newest decoded frame, or None before the first; never blocks."""
        return self._latest

    @property
    def running(self) -> bool:
        """Whether the decoding thread is alive."""
        return self._thread.is_alive()

    def close(self) -> None:
        """Stop the thread (within about :data:`READ_POLL_S`) and release the port or device."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)

    def __enter__(self) -> VideoReceiver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the thread -------------------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                if self._device is not None:
                    self._run_v4l2()
                else:
                    self._run_rtp()
            except Exception as e:  # noqa: BLE001 - nothing may end the thread but close()
                self.errors += 1
                self.problem = f"video on {self.source} failed: {av_error_line(e)}"
            self._stop.wait(0.05)

    def _publish(self, rgb: np.ndarray, t_render_s: float | None) -> None:
        frame = VideoFrame(rgb, self.frames, time.time(), t_render_s)
        self._latest = frame
        self.frames += 1
        self._bad_since_frame = 0
        self.problem = None
        listener = self.on_frame
        if listener is not None:
            try:
                listener(frame)
            except Exception:  # noqa: BLE001 - a listener's trouble must not stop the video
                self.errors += 1

    def _run_v4l2(self) -> None:
        try:
            frames = open_v4l2(self._device)
        except VideoError as e:
            self.problem = str(e)
            self._stop.wait(1.0)
            return
        for rgb in frames:
            self._publish(rgb, None)
            if self._stop.is_set():
                break
        else:
            if not self._stop.is_set():
                self.problem = f"camera {self._device} stopped sending: is it unplugged?"
        frames.close()

    def _port_in_use(self) -> bool:
        """Whether another program holds the RTP port (FFmpeg would only say 'I/O error')."""
        for p in (self._port, self._port + 1):  # FFmpeg binds RTCP on the port above
            probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                probe.bind(("0.0.0.0", p))
            except OSError:
                return True
            finally:
                probe.close()
        return False

    def _run_rtp(self) -> None:
        import av

        where = f"udp:{self._port}"
        if self._port_in_use():
            self.problem = (f"video port {where} is in use by another program: close it "
                            "or choose another port")
            self._stop.wait(1.0)
            return
        fd, sdp_path = tempfile.mkstemp(prefix="rov-video-", suffix=".sdp")
        try:
            with os.fdopen(fd, "w", encoding="ascii") as f:
                f.write(sdp_text(self._port))
            try:
                container = av.open(
                    sdp_path, format="sdp",
                    options={"protocol_whitelist": "file,udp,rtp",
                             # low latency: no reordering wait, no long probing of the stream
                             "reorder_queue_size": "0", "flags": "low_delay",
                             "probesize": "32", "analyzeduration": "100000",
                             "buffer_size": str(1 << 20)},
                    timeout=(READ_POLL_S, READ_POLL_S))
            except (av.ExitError, TimeoutError):  # nothing arrived while opening: try again
                if self._stale(0.0):
                    self.problem = f"no video arriving on {where}: is the camera streaming?"
                return
            except Exception as e:  # noqa: BLE001
                self.errors += 1
                self.problem = f"cannot receive video on {where}: {av_error_line(e)}"
                self._stop.wait(1.0)
                return
            try:
                self._decode_rtp(container, where)
            finally:
                container.close()
        finally:
            try:
                os.unlink(sdp_path)
            except OSError:
                pass

    def _decode_rtp(self, container, where: str) -> None:
        import av

        decoder = av.CodecContext.create("h264", "r")
        decoder.flags |= av.codec.context.Flags.low_delay  # hand each frame out at once
        decoder.thread_count = 1  # frame threads would hold frames back
        opened_s = time.time()
        errors_since_frame = 0
        while not self._stop.is_set():
            try:
                for packet in container.demux(video=0):
                    if packet.size == 0:
                        continue
                    try:
                        decoded = decoder.decode(packet)
                    except Exception:  # noqa: BLE001 - corrupt or joined mid-GOP: next one
                        self.errors += 1
                        self._bad_since_frame += 1
                        errors_since_frame += 1
                        decoded = []
                    for frame in decoded:
                        if frame.is_corrupt:  # FFmpeg conceals damage; count it all the same
                            self.errors += 1
                        self._publish(frame.to_ndarray(format="rgb24"), self._render_time(frame))
                        errors_since_frame = 0
                    if errors_since_frame >= 30:
                        self.problem = self._silent_problem(where)
                    if self._stop.is_set():
                        return
                    if self._stale(opened_s):
                        self.problem = self._silent_problem(where)
                        return  # reopen: a restarted sender is a new RTP session
            except (av.ExitError, TimeoutError):
                pass  # READ_POLL_S without data: look at the stop flag and the clock
            except Exception:  # noqa: BLE001 - a broken packet the demuxer choked on
                self.errors += 1  # (not "corrupt": a sender's goodbye (RTCP BYE) ends so too)
            if self._stale(opened_s):
                self.problem = self._silent_problem(where)
                return  # reopen: a restarted sender is a new RTP session

    def _silent_problem(self, where: str) -> str:
        """Why no frame comes: packets that do not decode, or none at all.  Fixed texts (no
        running count): the GCS logs each new problem text once, and a count would log a line
        per bad packet."""
        if self._bad_since_frame >= CORRUPT_PACKETS:
            return (f"corrupt video on {where}: packets arrive but do not decode; is something "
                    "else sending to this port?")
        return f"no video arriving on {where}: is the camera streaming?"

    def _stale(self, opened_s: float) -> bool:
        """Whether no frame came for STALE_S while this thread ran (since ``opened_s``, s)."""
        now = time.time()
        # The thread looks every READ_POLL_S at most; a longer gap means it stood still
        # itself, and so did the time it would count.
        if now - self._awake_s > STALE_S:
            self._resumed_s = now
        self._awake_s = now
        last = self._latest.t_received_s if self._latest is not None else 0.0
        return now - max(last, opened_s, self._resumed_s) > STALE_S

    @staticmethod
    def _render_time(frame) -> float | None:
        side_data = frame.side_data
        for i in range(len(side_data)):
            item = side_data[i]
            if item.type.name == "SEI_UNREGISTERED":
                t = render_time_of(bytes(item))
                if t is not None:
                    return t
        return None
