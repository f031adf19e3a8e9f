"""The video beside a tlog: recorded with ``rov gcs --tlog``, played with ``--playback``.

Recording (:class:`VideoRecorders`): every receiver the station opens for a live vehicle
hands each decoded frame, in its own thread, to a :class:`video.recording.Mp4Recorder`
writing ``FILE.vehicleN.mp4`` beside ``FILE.tlog``, stamped with the clock the tlog stamps
telemetry with (:attr:`gcs.link.GcsLink.clock`).  The recorder's writer thread encodes; the
GUI thread does no video work for it at all, so recording cannot slow telemetry.  A receiver
opened again for the same vehicle (a new source) goes on into the same file.

Playback (:class:`PlaybackVideo`): a playback tab's video pane gets a source that, asked for
its newest frame, shows the recorded frame whose tlog time is the latest at or before the
playback's position; play, pause, seek and speed move the position, so they move the video
with the telemetry.  The frame's ``t_received_s`` is its tlog time and the pane's clock is
the playback's, so a gap in the recording shows "NO VIDEO" as it did live.  Decoding is in
the GUI thread, on the frame tick of the tab on screen only: forward one or two frames a tick
at normal speed, and after a seek the keyframe before it (one a second) and the frames up to
the one wanted (a few milliseconds at 320×240).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from video.receiver import VideoFrame


class VideoRecorders:
    """One MP4 recorder per vehicle, beside the station's tlog (module docstring).

    Parameters
    ----------
    tlog : path
        The tlog being written (``rov gcs --tlog``).
    clock : callable
        The tlog's clock, s since the epoch.
    """

    def __init__(self, tlog: str | Path, clock: Callable[[], float]) -> None:
        self.tlog = Path(tlog)
        self.clock = clock
        self.recorders: dict[int, object] = {}  #: sysid → video.recording.Mp4Recorder
        self.problems: list[str] = []  #: why a vehicle's video is not recorded (one line each)

    def attach(self, sysid: int, receiver) -> None:
        """Record what ``receiver`` decodes as vehicle ``sysid``'s video."""
        recorder = self.recorders.get(sysid)
        if recorder is None:
            try:
                from video.recording import Mp4Recorder, recording_path
            except ImportError as e:
                self.problems.append(f"video not recorded: {e} (pip install av)")
                return
            recorder = self.recorders[sysid] = Mp4Recorder(recording_path(self.tlog, sysid),
                                                           clock=self.clock)
        if hasattr(receiver, "on_frame"):
            receiver.on_frame = recorder.offer

    def close(self) -> None:
        """Finish every file (what is queued is written first)."""
        for recorder in self.recorders.values():
            recorder.close()


class PlaybackVideo:
    """A recording as a video pane's receiver, at the playback's position (module docstring).

    Parameters
    ----------
    video : video.recording.RecordedVideo
        The opened recording.
    clock : callable
        The playback's position on the tlog's clock, s since the epoch.

    Attributes
    ----------
    problem : str or None
        Always None: the recording's damage is said once, when it is opened.
    """

    def __init__(self, video, clock: Callable[[], float]) -> None:
        self.video = video
        self.clock = clock
        self.problem: str | None = None
        self._shown: VideoFrame | None = None

    def latest(self) -> VideoFrame | None:
        """The frame recorded latest at or before the playback's position; None before the
        first.  Its ``index`` is its number in the file, ``t_received_s`` its tlog time, s."""
        index = self.video.index_at(self.clock())
        if index is None:
            return None
        if self._shown is not None and self._shown.index == index:
            return self._shown
        rgb = self.video.frame(index)
        if rgb is None:  # cannot be decoded: keep showing the last one
            return self._shown
        self._shown = VideoFrame(rgb, index, self.video.times_s[index], None)
        return self._shown

    def close(self) -> None:
        """Close the file."""
        self.video.close()


def attach_playback_video(pane, tlog: str | Path, sysid: int,
                          clock: Callable[[], float]) -> None:
    """Give a playback tab's ``pane`` the recording beside ``tlog`` for vehicle ``sysid``.

    Parameters
    ----------
    pane : gcs.widgets.video.VideoPane
        The playback tab's pane.
    tlog : path
        The tlog played.
    sysid : int
        The tab's vehicle.
    clock : callable
        The playback's position on the tlog's clock, s since the epoch.

    Notes
    -----
    Without a recording, or with one that cannot be read, the pane shows one line, also
    written once in the vehicle's status log: ``no video beside FILE.tlog (looked for …)``
    or ``cannot play video …``; the telemetry plays on as it would without video.  A damaged
    recording plays what can be read, and says so in one line.
    """
    pane.close_receiver()
    try:
        from video.recording import RecordedVideo, VideoFileError, find_recording
    except ImportError as e:
        pane.attach(None, None, f"video unavailable: {e} (pip install av)")
        return
    path, problem = find_recording(tlog, sysid)
    if path is None:
        pane.attach(None, None, problem)
        return
    try:
        video = RecordedVideo(path)
    except VideoFileError as e:
        pane.attach(None, None, str(e))
        return
    except Exception as e:  # noqa: BLE001 - a surprise from FFmpeg is one line, not a crash
        pane.attach(None, None, f"cannot play video {path.name}: {type(e).__name__}: {e}")
        return
    pane.attach(path.name, PlaybackVideo(video, clock), video.damage)
    pane.clock = clock
