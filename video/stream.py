"""Video shared by the simulated camera, ``rov camera`` and the ground station: H.264 over RTP.

Everything that touches a codec, RTP or a device goes through PyAV (FFmpeg in the ``av``
wheel): libx264 encodes, FFmpeg's ``rtp`` muxer packetises, its ``sdp`` demuxer depacketises,
its h264 decoder decodes and its ``video4linux2`` input reads a webcam.  This module (the
stream's format and the camera's end) and :mod:`video.receiver` (the station's end)
only wire them together, as BlueOS sends video and as QGroundControl receives it:

- :class:`H264RtpSender` streams RGB frames to ``udp HOST:PORT`` (127.0.0.1:5600 by default,
  vehicle n on :func:`video_port` ``(n)``), payload type 96, packetization-mode 1, SPS/PPS
  repeated before every keyframe and a keyframe every second, so that QGroundControl's
  default pipeline ``udpsrc port=5600 ! application/x-rtp,payload=96 ! rtph264depay !
  avdec_h264`` shows it and a viewer that starts late has a picture within a second.
- :class:`~video.receiver.VideoReceiver` decodes such a stream (or a local webcam) in
  a thread of its own and keeps only the newest frame, so a slow GUI never builds up latency.
- :func:`open_v4l2` reads a USB webcam.
- :class:`CameraComponent` lets a ground station find the stream over MAVLink, as a BlueOS
  camera is found: component 100 with its own HEARTBEAT, CAMERA_INFORMATION and
  VIDEO_STREAM_INFORMATION.

How the render time travels with each frame
-------------------------------------------
Every access unit starts with an H.264 SEI message of type *user data unregistered*
(payload type 5): the 16-byte :data:`RENDER_TIME_UUID` followed by ASCII text
``t_render_s=1718000000.123456`` (``time.time()`` when the frame was rendered, s).  Decoders
that do not know the UUID skip it, as the standard says, so GStreamer, QGroundControl and
ffplay show the stream unchanged; FFmpeg's h264 decoder hands it back as the decoded frame's
``SEI_UNREGISTERED`` side data, which PyAV exposes, so the stamp arrives on the very frame it
belongs to, whatever was lost or reordered before.  ASCII holds no zero bytes, so the
payload needs no emulation-prevention bytes.  The alternatives were weighed and dropped:

- RTP timestamps with RTCP sender reports: FFmpeg's rtp muxer maps RTP time to its own
  wall clock *when it sends the report*, not to the render time, and PyAV's sdp demuxer
  does not expose the mapping it receives (only the RTSP client fills
  ``start_time_realtime``);
- a MAVLink side message: it needs the MAVLink link at the receiver and a rule to pair
  messages with frames, which breaks as soon as a frame is lost.

PyAV cannot attach SEI side data to a frame before encoding, so the SEI NAL unit (about 50
bytes: start code, NAL header, payload type and size, UUID, text, stop bit) is put in front
of each encoded packet before muxing, and an access unit delimiter after it (see
:data:`ACCESS_UNIT_DELIMITER`: it saves the receiver one frame time of latency).  Both
ends must share a clock (the same machine, or NTP/PTP-synchronised machines) for the stamp
to measure latency.
"""

from __future__ import annotations

import errno
import os
import time
import uuid
from collections.abc import Iterator
from fractions import Fraction

import numpy as np

VIDEO_PORT = 5600  #: QGroundControl's and BlueOS's default UDP port for the first vehicle
RTP_PAYLOAD_TYPE = 96  #: the dynamic payload type QGroundControl's pipeline expects
RTP_PACKET_BYTES = 1200  #: largest RTP packet, bytes: under any Ethernet/VPN MTU, no IP fragments
#: Identifies our render-time SEI among others (x264 writes its own, with its version).
RENDER_TIME_UUID = uuid.UUID("6f5d0c3e-8a4b-4c1e-9b7a-0d2c5e1f3a77").bytes
_STAMP_PREFIX = b"t_render_s="
#: An access unit delimiter (NAL type 9) sent after each frame.  It opens the next access
#: unit, as the standard puts it first there, and it lets FFmpeg's H.264 parser (which the
#: sdp demuxer runs on RTP input) see at once that the frame before it is complete; without
#: it the parser holds every frame until the next one arrives, one frame time (67 ms) late.
ACCESS_UNIT_DELIMITER = b"\x00\x00\x00\x01\x09\xf0"
MAV_COMP_ID_CAMERA = 100  #: MAVLink component id of the (first) camera


class VideoError(Exception):
    """Video could not be set up; the message is one line that says what to do."""


def video_port(sysid: int) -> int:
    """UDP port of vehicle ``sysid``'s video: 5600 + 2 (sysid - 1), as BlueOS and QGC number them.

    Parameters
    ----------
    sysid : int
        MAVLink system id of the vehicle, 1 and up.

    Returns
    -------
    int
        The RTP port; RTCP uses the odd port above it, hence the step of 2.
    """
    return VIDEO_PORT + 2 * (int(sysid) - 1)


def sdp_text(port: int, host: str = "127.0.0.1", width: int | None = None,
             height: int | None = None, fps: float | None = None,
             name: str = "ROV camera") -> str:
    """The SDP description a player (ffplay, VLC, PyAV) opens to receive our stream.

    Parameters
    ----------
    port : int
        UDP port the stream is sent to (the player listens there).
    host : str
        Address the stream is sent to.
    width, height : int, optional
        Picture size, pixels; informative only (the decoder reads it from the SPS).
    fps : float, optional
        Frame rate, frames/s; informative only.
    name : str
        Session name shown by players.

    Returns
    -------
    str
        SDP text (RFC 4566) with CRLF line ends.
    """
    lines = ["v=0", f"o=- 0 0 IN IP4 {host}", f"s={name}", f"c=IN IP4 {host}", "t=0 0",
             f"m=video {int(port)} RTP/AVP {RTP_PAYLOAD_TYPE}",
             f"a=rtpmap:{RTP_PAYLOAD_TYPE} H264/90000",
             f"a=fmtp:{RTP_PAYLOAD_TYPE} packetization-mode=1"]
    if fps:
        lines.append(f"a=framerate:{float(fps):g}")
    if width and height:
        lines.append(f"a=x-dimensions:{int(width)},{int(height)}")
    return "\r\n".join(lines) + "\r\n"


def render_time_sei(t_render_s: float) -> bytes:
    """The Annex-B SEI NAL unit that carries ``t_render_s`` (see the module docstring).

    Parameters
    ----------
    t_render_s : float
        ``time.time()`` when the frame was rendered, s.

    Returns
    -------
    bytes
        Start code, NAL header (type 6), payload type 5, size, UUID, ASCII stamp, stop bit.
    """
    payload = RENDER_TIME_UUID + _STAMP_PREFIX + f"{t_render_s:.6f}".encode()
    # The payload size is coded in 255-steps; ours is ~40 bytes, one byte.
    size = len(payload)
    size_bytes = b"\xff" * (size // 255) + bytes([size % 255])
    return b"\x00\x00\x00\x01\x06\x05" + size_bytes + payload + b"\x80"


def render_time_of(sei_payload: bytes) -> float | None:
    """The render time in a user-data-unregistered SEI payload, or None if it is not ours.

    Parameters
    ----------
    sei_payload : bytes
        The payload as FFmpeg's decoder gives it in ``SEI_UNREGISTERED`` side data:
        16-byte UUID, then the user data.

    Returns
    -------
    float or None
        ``t_render_s``, s since the epoch.
    """
    if not sei_payload.startswith(RENDER_TIME_UUID + _STAMP_PREFIX):
        return None
    text = sei_payload[len(RENDER_TIME_UUID) + len(_STAMP_PREFIX):].split(b"\x00")[0]
    try:
        value = float(text)
    except ValueError:
        return None
    return value if np.isfinite(value) else None


def av_error_line(e: BaseException) -> str:
    """A PyAV/OS error as a short phrase ("Address already in use")."""
    return getattr(e, "strerror", None) or str(e) or type(e).__name__


class H264RtpSender:
    """Encode RGB frames with libx264 and stream them as H.264 over RTP/UDP.

    Parameters
    ----------
    host : str
        Where to send, normally ``"127.0.0.1"`` (the GCS on the same PC).
    port : int
        UDP port, normally :func:`video_port` of the vehicle; RTCP goes to ``port + 1``.
    width, height : int
        Picture size, pixels; both even (the encoder works in 4:2:0).
    fps : float
        Frame rate the frames are sent at, frames/s; sets the keyframe interval (one per
        second) and the RTP clock step.
    sdp_path : str, optional
        Also write :meth:`sdp` to this file, for players.

    Raises
    ------
    VideoError
        Bad size or rate, or FFmpeg could not open the RTP output (bad host, no network).

    Notes
    -----
    x264 runs with ``preset=ultrafast, tune=zerolatency``: no B-frames, no lookahead, one
    slice per frame, so each :meth:`send` puts the whole frame on the wire at once.
    """

    def __init__(self, host: str, port: int, width: int, height: int, fps: float,
                 sdp_path: str | None = None) -> None:
        import av

        if not (0 < int(port) < 65536):
            raise VideoError(f"video port {port} is not a UDP port: give 1..65535")
        if width <= 0 or height <= 0 or width % 2 or height % 2:
            raise VideoError(f"video size {width}x{height} must be positive and even: "
                             "choose e.g. 320x240")
        if not (np.isfinite(fps) and 0 < fps <= 240):
            raise VideoError(f"video rate {fps} frames/s must be in (0, 240]")
        self.host, self.port = host, int(port)
        self.width, self.height, self.fps = int(width), int(height), float(fps)
        self.frames_sent = 0  #: frames handed to the muxer
        self.errors = 0  #: frames that could not be encoded or sent (counted, not raised)
        self.encode_ms = 0.0  #: wall time of the last :meth:`send`'s encode+mux, ms
        try:
            self._out = av.open(f"rtp://{host}:{self.port}?pkt_size={RTP_PACKET_BYTES}",
                                mode="w", format="rtp")
        except Exception as e:  # noqa: BLE001 - FFmpeg's errors come in many classes
            raise VideoError(f"cannot stream video to udp {host}:{port}: "
                             f"{av_error_line(e)}; check the address") from e
        keyint = max(1, round(self.fps))  # one keyframe a second: a late viewer starts in 1 s
        rate = Fraction(self.fps).limit_denominator(1001)  # 29.97 stays 30000/1001
        self._stream = self._out.add_stream("libx264", rate=rate)
        self._stream.width, self._stream.height = self.width, self.height
        self._stream.pix_fmt = "yuv420p"
        self._stream.codec_context.options = {
            "preset": "ultrafast", "tune": "zerolatency",
            # repeat-headers: SPS/PPS in-band before each keyframe (the SDP carries none);
            # scenecut=0: keyframes only on the 1 s beat, so the bit rate stays even.
            "x264-params": f"keyint={keyint}:min-keyint={keyint}:scenecut=0:repeat-headers=1",
        }
        self._closed = False
        try:
            self._stream.codec_context.open()
        except Exception as e:  # noqa: BLE001
            self.close()
            raise VideoError(f"cannot start the H.264 encoder: {av_error_line(e)}") from e
        self._sdp = sdp_text(self.port, host, self.width, self.height, self.fps)
        if sdp_path:
            try:
                with open(sdp_path, "w", encoding="ascii", newline="") as f:
                    f.write(self._sdp)
            except OSError as e:
                self.close()
                raise VideoError(f"cannot write the SDP file {sdp_path}: {e.strerror}") from e

    def sdp(self) -> str:
        """The SDP text a player opens (``ffplay -protocol_whitelist file,udp,rtp x.sdp``)."""
        return self._sdp

    def send(self, rgb: np.ndarray, t_render_s: float) -> None:
        """Encode one frame and send it, stamped with its render time.

        Parameters
        ----------
        rgb : ndarray, shape (height, width, 3), uint8
            The picture, RGB.
        t_render_s : float
            ``time.time()`` when the picture was rendered (or captured), s.

        Raises
        ------
        VideoError
            ``rgb`` has the wrong shape or type (a programming error, said in one line).
            Encoding and network errors are counted in :attr:`errors`, never raised: a lost
            frame must not stop a camera.
        """
        import av

        if self._closed:
            return
        rgb = np.asarray(rgb)
        if rgb.shape != (self.height, self.width, 3) or rgb.dtype != np.uint8:
            raise VideoError(f"frame is {rgb.dtype} {rgb.shape}, expected uint8 "
                             f"({self.height}, {self.width}, 3)")
        t0 = time.perf_counter()
        try:
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
            frame = frame.reformat(format="yuv420p")
            frame.pts = self.frames_sent
            frame.time_base = self._stream.codec_context.time_base
            sei = render_time_sei(float(t_render_s))
            for packet in self._stream.encode(frame):
                self._mux_with_sei(packet, sei)
            self.frames_sent += 1
        except Exception:  # noqa: BLE001 - counted; the next frame is tried afresh
            self.errors += 1
        self.encode_ms = (time.perf_counter() - t0) * 1e3

    def _mux_with_sei(self, packet, sei: bytes) -> None:
        import av

        stamped = av.Packet(sei + bytes(packet) + ACCESS_UNIT_DELIMITER)
        stamped.pts, stamped.dts = packet.pts, packet.dts
        stamped.time_base = packet.time_base
        stamped.is_keyframe = packet.is_keyframe
        stamped.stream = self._stream
        self._out.mux(stamped)

    def close(self) -> None:
        """Flush the encoder and close the socket (idempotent)."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        try:
            self._out.close()
        except Exception:  # noqa: BLE001 - closing must not raise on a dead peer
            pass

    def __enter__(self) -> H264RtpSender:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _open_error(device: str, e: BaseException) -> VideoError:
    """One clear line for a webcam that cannot be opened."""
    code = getattr(e, "errno", None)
    if code == errno.ENOENT or not os.path.exists(device):
        return VideoError(f"no camera at {device}: plug one in or give --device")
    if code == errno.EBUSY:
        return VideoError(f"camera {device} is busy: close the program using it "
                          f"(fuser -v {device})")
    if code == errno.EACCES:
        return VideoError(f"no permission to open {device}: add yourself to the 'video' group")
    return VideoError(f"cannot open camera {device}: {av_error_line(e)}")


def open_v4l2(device: str, width: int = 320, height: int = 240,
              fps: float = 15) -> Iterator[np.ndarray]:
    """Open a V4L2 webcam and return an iterator over its frames as RGB.

    Parameters
    ----------
    device : str
        The device node, ``/dev/video0``.
    width, height : int
        Requested size, pixels (the camera may give the nearest it has).
    fps : float
        Requested rate, frames/s.

    Returns
    -------
    iterator of ndarray, shape (H, W, 3), uint8
        Frames as they come; it ends when the camera goes away (unplugged).

    Raises
    ------
    VideoError
        At once, when the device is missing, busy or not permitted (one line).
    """
    import av

    if not os.path.exists(device):
        raise VideoError(f"no camera at {device}: plug one in or give --device")
    try:
        container = av.open(device, format="video4linux2",
                            options={"video_size": f"{int(width)}x{int(height)}",
                                     "framerate": f"{float(fps):g}"},
                            timeout=(2.0, 2.0))
    except Exception as e:  # noqa: BLE001
        raise _open_error(device, e) from e

    def frames() -> Iterator[np.ndarray]:
        try:
            for frame in container.decode(video=0):
                yield frame.to_ndarray(format="rgb24")
        except Exception:  # noqa: BLE001 - unplugged or timed out: the iterator just ends
            return
        finally:
            container.close()

    return frames()


class CameraComponent:
    """The camera as a MAVLink component (id 100, MAV_COMP_ID_CAMERA) of a vehicle.

    It sends its own HEARTBEAT (MAV_TYPE_CAMERA) at 1 Hz and answers COMMAND_LONG
    MAV_CMD_REQUEST_MESSAGE for CAMERA_INFORMATION (259) or VIDEO_STREAM_INFORMATION (269),
    and the older MAV_CMD_REQUEST_CAMERA_INFORMATION and
    MAV_CMD_REQUEST_VIDEO_STREAM_INFORMATION, with the message and a COMMAND_ACK, so a ground
    station finds the stream as it finds a BlueOS camera.

    Parameters
    ----------
    endpoint : rovlink.endpoint.Endpoint
        The link to the ground station; its system id is the vehicle's.  Frames go out with
        component id 100 whatever the endpoint's own is.
    port : int
        UDP port of the stream (the URI says ``udp://0.0.0.0:PORT``, as BlueOS does).
    width, height : int
        Stream size, pixels.
    fps : float
        Stream rate, frames/s.
    name : str
        Stream and model name shown by ground stations (≤ 32 characters are sent).
    hfov_deg : float
        Horizontal field of view, degrees (VIDEO_STREAM_INFORMATION.hfov).
    """

    HEARTBEAT_PERIOD_S = 1.0

    def __init__(self, endpoint, port: int, width: int, height: int, fps: float,
                 name: str = "bow camera", hfov_deg: float = 70.0) -> None:
        self.endpoint = endpoint
        self.hfov_deg = hfov_deg
        self.port, self.width, self.height, self.fps = int(port), int(width), int(height), fps
        self.name = name
        self.uri = f"udp://0.0.0.0:{self.port}"
        self._next_heartbeat_s: float | None = None
        self._started_s: float | None = None
        self.requests = 0  #: requests answered

    def poll(self, now_s: float) -> None:
        """Send the heartbeat when due and answer the requests that have arrived.

        Parameters
        ----------
        now_s : float
            The caller's clock, s (monotonic or simulated; only differences matter).
        """
        if self._started_s is None:
            self._started_s = now_s
        if self._next_heartbeat_s is None or now_s >= self._next_heartbeat_s:
            self._send_heartbeat()
            self._next_heartbeat_s = now_s + self.HEARTBEAT_PERIOD_S
        for msg in self.endpoint.recv(0.0):
            self.handle(msg, now_s)

    def handle(self, msg, now_s: float) -> None:
        """Answer one received message if it is a request to us (for a shared endpoint).

        Parameters
        ----------
        msg : MAVLink message
            Anything received; all but COMMAND_LONG to our system and component (or to
            all) is ignored.
        now_s : float
            The caller's clock, s.
        """
        from rovlink.protocol import mavlink

        if self._started_s is None:
            self._started_s = now_s
        if msg.get_type() != "COMMAND_LONG":
            return
        if msg.target_system not in (0, self.endpoint.system_id):
            return
        if msg.target_component not in (0, MAV_COMP_ID_CAMERA):
            return
        wanted = None
        if msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            wanted = int(msg.param1) if np.isfinite(msg.param1) else None
        elif msg.command == mavlink.MAV_CMD_REQUEST_CAMERA_INFORMATION:
            wanted = mavlink.MAVLINK_MSG_ID_CAMERA_INFORMATION
        elif msg.command == mavlink.MAV_CMD_REQUEST_VIDEO_STREAM_INFORMATION:
            wanted = mavlink.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION
        if wanted == mavlink.MAVLINK_MSG_ID_CAMERA_INFORMATION:
            self._ack(msg, mavlink.MAV_RESULT_ACCEPTED)
            self._send(self._camera_information(now_s))
        elif wanted == mavlink.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION:
            self._ack(msg, mavlink.MAV_RESULT_ACCEPTED)
            self._send(self._video_stream_information())
        elif msg.target_component == MAV_COMP_ID_CAMERA:
            # Addressed to us and not ours to do; a broadcast is left to the other components.
            self._ack(msg, mavlink.MAV_RESULT_UNSUPPORTED)
            return
        else:
            return
        self.requests += 1

    def _send(self, message) -> None:
        mav = self.endpoint.mav
        own = mav.srcComponent
        mav.srcComponent = MAV_COMP_ID_CAMERA
        try:
            self.endpoint.send(message)
        finally:
            mav.srcComponent = own

    def _send_heartbeat(self) -> None:
        from rovlink.protocol import mavlink

        self._send(self.endpoint.mav.heartbeat_encode(
            mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
            mavlink.MAV_STATE_ACTIVE))

    def _ack(self, msg, result: int) -> None:
        self._send(self.endpoint.mav.command_ack_encode(
            msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))

    def _camera_information(self, now_s: float):
        from rovlink.protocol import mavlink

        vendor = list(b"rov-stack".ljust(32, b"\x00"))
        model = list(self.name.encode()[:32].ljust(32, b"\x00"))
        flags = mavlink.CAMERA_CAP_FLAGS_HAS_VIDEO_STREAM
        boot_ms = int(max(0.0, now_s - (self._started_s or now_s)) * 1e3) & 0xFFFFFFFF
        # Focal length and sensor size unknown (NaN, as the message allows).
        return self.endpoint.mav.camera_information_encode(
            boot_ms, vendor, model, 0, float("nan"), float("nan"), float("nan"),
            self.width, self.height, 0, flags, 0, b"")

    def _video_stream_information(self):
        from rovlink.protocol import mavlink

        return self.endpoint.mav.video_stream_information_encode(
            1, 1, mavlink.VIDEO_STREAM_TYPE_RTPUDP, mavlink.VIDEO_STREAM_STATUS_FLAGS_RUNNING,
            float(self.fps), self.width, self.height, 0, 0,
            int(round(self.hfov_deg)) if np.isfinite(self.hfov_deg) else 0, self.name.encode()[:32],
            self.uri.encode()[:160], mavlink.VIDEO_STREAM_ENCODING_H264)
