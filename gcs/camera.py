"""Where each vehicle's video comes from: the command line, or its camera found over MAVLink.

No Qt here.  The video pane (:mod:`gcs.widgets.video`) shows whatever source this module
chooses; the decoding is :class:`video.receiver.VideoReceiver`'s.

**Sources** are the strings a receiver opens: ``udp:PORT`` (H.264 over RTP, as BlueOS sends
it; vehicle n's camera streams to 5600 + 2(n − 1)) or ``/dev/videoN`` (a webcam plugged into
this PC).  ``rov gcs --video`` gives them by hand (:func:`parse_video`); a source given there
wins over what the vehicle's camera says.

**Discovery**, as QGroundControl does it: the camera process is component 100
(MAV_COMP_ID_CAMERA) of its vehicle's system and sends a HEARTBEAT of its own.  When the
station first hears that heartbeat (or hears it again after a silence: the camera restarted),
it sends MAV_CMD_REQUEST_MESSAGE for VIDEO_STREAM_INFORMATION (message 269) to that component,
once a second until the answer comes (at most :data:`REQUEST_TRIES` times).  The answer's uri,
``udp://0.0.0.0:PORT``, becomes the source ``udp:PORT``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from urllib.parse import urlsplit

from gcs.vehicle import VehicleState
from rovcore import UserError
from rovlink.protocol import mavlink

CAMERA_COMPONENT = mavlink.MAV_COMP_ID_CAMERA  #: 100, the camera's MAVLink component id
VIDEO_STREAM_INFORMATION_ID = mavlink.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION  #: 269
REQUEST_RETRY_S = 1.0  #: ask again after this long without an answer, s
REQUEST_TRIES = 5  #: then wait for the camera to restart (a heartbeat after a silence)
CAMERA_BACK_S = 3.0  #: a camera heartbeat after a silence this long is a restarted camera, s


def check_source(text: str) -> str:
    """``text`` if it is a source a receiver can open (module docstring), else UserError.

    Raises
    ------
    UserError
        With one line that shows the accepted forms.
    """
    forms = "give udp:PORT (e.g. udp:5600) or /dev/videoN (a webcam)"
    if text.startswith("udp:"):
        port = text[4:]
        if not port.isdigit() or not 1 <= int(port) <= 65535:
            raise UserError(f"--video {text!r}: the port must be 1..65535; {forms}")
        return f"udp:{int(port)}"
    if text.startswith("/dev/") and len(text) > 5:
        return text  # whether it exists is the receiver's to say, in the pane
    raise UserError(f"--video {text!r}: {forms}")


def parse_video(values: Iterable[str] | None) -> dict[int, str]:
    """``rov gcs --video`` values → {system id: source}.

    ``SOURCE`` alone is vehicle 1's (one vehicle, one camera: the usual case); ``N=SOURCE`` is
    vehicle N's.  Repeat the option for several vehicles.

    Examples
    --------
    >>> parse_video(["udp:5600", "2=udp:5602"])
    {1: 'udp:5600', 2: 'udp:5602'}

    Raises
    ------
    UserError
        For a malformed source or system id, or two sources for one vehicle.
    """
    out: dict[int, str] = {}
    for value in values or []:
        sysid_text, sep, source = value.partition("=")
        if not sep:
            sysid, source = 1, value
        elif sysid_text.strip().isdigit() and 1 <= int(sysid_text) <= 254:
            sysid = int(sysid_text)
        else:
            raise UserError(f"--video {value!r}: write SYSID=SOURCE with a system id 1..254, "
                            "e.g. 2=udp:5602")
        source = check_source(source.strip())
        if sysid in out:
            raise UserError(f"--video: vehicle {sysid} has two sources ({out[sysid]} and "
                            f"{source}); give one")
        out[sysid] = source
    return out


def source_from_uri(uri: str) -> tuple[str | None, str | None]:
    """The receiver's source for a VIDEO_STREAM_INFORMATION uri, and a problem.

    ``"udp://0.0.0.0:5600"`` → ``("udp:5600", None)``.  Anything else (RTSP, TCP, no port) →
    ``(None, "one line saying what cannot be shown")``.
    """
    uri = uri.split("\x00", 1)[0].strip()  # MAVLink pads its strings with NULs
    try:
        parts = urlsplit(uri)
        port = parts.port
    except ValueError:
        port, parts = None, None
    if parts is None or parts.scheme != "udp" or port is None:
        return None, f"the camera streams to {uri!r}: only udp://HOST:PORT is shown here"
    return f"udp:{port}", None


def _text(value) -> str:
    if isinstance(value, bytes):
        value = value.decode("utf-8", errors="replace")
    return str(value).split("\x00", 1)[0]


@dataclass
class _Asking:
    """What the finder did about one vehicle's camera."""

    camera_s: float  #: the camera heartbeat that started the asking, s
    tries: int = 0
    sent_s: float = -math.inf


class CameraFinder:
    """Ask each vehicle's camera where its stream goes (module docstring, "Discovery").

    Parameters
    ----------
    endpoint : rovlink.endpoint.Endpoint
        The station's MAVLink endpoint (``GcsLink.endpoint``); requests go out through it.
    """

    def __init__(self, endpoint) -> None:
        self.endpoint = endpoint
        self._asking: dict[int, _Asking] = {}
        self._camera_seen_s: dict[int, float] = {}  #: sysid → the last camera heartbeat seen

    def poll(self, states: Iterable[VehicleState], now_s: float) -> None:
        """Send the requests that are due (call it a few times a second)."""
        for state in states:
            heard = state.camera_heartbeat_s
            if heard is None:
                continue
            before = self._camera_seen_s.get(state.sysid)
            self._camera_seen_s[state.sysid] = heard
            asking = self._asking.get(state.sysid)
            if asking is None or (before is not None and heard - before > CAMERA_BACK_S):
                asking = self._asking[state.sysid] = _Asking(heard)  # new or restarted camera
            answered = state.video_stream is not None and state.video_stream_t_s >= \
                asking.camera_s
            if answered or asking.tries >= REQUEST_TRIES or now_s - asking.sent_s < \
                    REQUEST_RETRY_S:
                continue
            asking.tries += 1
            asking.sent_s = now_s
            self.endpoint.send(self.endpoint.mav.command_long_encode(
                state.sysid, CAMERA_COMPONENT, mavlink.MAV_CMD_REQUEST_MESSAGE,
                asking.tries - 1, VIDEO_STREAM_INFORMATION_ID, 0, 0, 0, 0, 0, 0))

    @staticmethod
    def discovered(state: VehicleState) -> tuple[str | None, str | None]:
        """The source the vehicle's camera announced, and a problem (both None: none yet)."""
        info = state.video_stream
        if info is None:
            return None, None
        return source_from_uri(_text(info.uri))
