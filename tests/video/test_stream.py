"""video.stream and video.receiver: the H.264/RTP stream as BlueOS sends it, decoded as
the GCS decodes it.

Every test streams on free ports found by binding port 0 (never 5600 itself).  Waits are on
conditions with a timeout, never fixed sleeps for synchronisation; the frame pacing sleeps
stand for a camera's frame rate.
"""

from __future__ import annotations

import random
import shutil
import socket
import subprocess
import threading
import time

import numpy as np
import pytest
from rovtest.ports import free_port_pair

from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport
from rovlink.protocol import mavlink
from video.receiver import VideoReceiver
from video.stream import (
    MAV_COMP_ID_CAMERA,
    RENDER_TIME_UUID,
    H264RtpSender,
    VideoError,
    open_v4l2,
    render_time_of,
    render_time_sei,
    sdp_text,
    video_port,
)

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

W, H, FPS = 320, 240, 15


def picture(n: int) -> np.ndarray:
    """A moving test card: diagonal ramps that shift by 4 pixels a frame."""
    y, x = np.mgrid[0:H, 0:W]
    rgb = np.empty((H, W, 3), np.uint8)
    rgb[..., 0] = (x + 4 * n) % 256
    rgb[..., 1] = (y * 255 // H).astype(np.uint8)
    rgb[..., 2] = ((x + y + 2 * n) // 2) % 256
    return rgb


class Camera:
    """A sender paced at FPS in a thread, remembering what it sent and when."""

    def __init__(self, port: int, host: str = "127.0.0.1") -> None:
        self.sender = H264RtpSender(host, port, W, H, FPS)
        self.sent_t: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        n = 0
        while not self._stop.is_set():
            t = time.time()
            self.sender.send(picture(n), t)
            self.sent_t.append(t)
            n += 1
            self._stop.wait(max(0.0, 1.0 / FPS - (time.time() - t)))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sender.close()


def wait_for(condition, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.01)
    raise AssertionError(f"waited {timeout_s} s for {what}")


@pytest.fixture
def port():
    return free_port_pair()


def test_ports_follow_blueos_numbering():
    assert [video_port(n) for n in (1, 2, 3)] == [5600, 5602, 5604]


def test_render_time_sei_round_trips_and_has_no_emulation_hazard():
    t = 1718000000.123456
    nal = render_time_sei(t)
    assert nal.startswith(b"\x00\x00\x00\x01\x06\x05") and nal.endswith(b"\x80")
    body = nal[4:]
    assert b"\x00\x00" not in body  # no start-code look-alike: no emulation prevention needed
    payload = body[3:-1]  # NAL header, payload type, size ... stop bit
    assert render_time_of(payload) == pytest.approx(t, abs=1e-6)
    assert render_time_of(RENDER_TIME_UUID + b"t_render_s=nan") is None
    assert render_time_of(b"x264 - core 164") is None


def test_sdp_names_payload_96_and_is_written_for_players(tmp_path, port):
    path = tmp_path / "bow.sdp"
    sender = H264RtpSender("127.0.0.1", port, W, H, FPS, sdp_path=str(path))
    try:
        text = path.read_bytes().decode()
        assert text == sender.sdp()
        assert f"m=video {port} RTP/AVP 96" in text
        assert "a=rtpmap:96 H264/90000" in text and "packetization-mode=1" in text
    finally:
        sender.close()
    assert "c=IN IP4 127.0.0.1" in sdp_text(5600)


def test_sender_refuses_bad_settings_and_frames_in_one_line(port):
    for args in ((321, 240, 15), (320, 240, 0), (0, 240, 15)):
        with pytest.raises(VideoError) as e:
            H264RtpSender("127.0.0.1", port, *args)
        assert "\n" not in str(e.value)
    sender = H264RtpSender("127.0.0.1", port, W, H, FPS)
    try:
        with pytest.raises(VideoError, match="expected uint8"):
            sender.send(np.zeros((H, W), np.uint8), time.time())
        sender.send(picture(0), time.time())  # nobody listening: no error either
        assert sender.errors == 0 and sender.frames_sent == 1
    finally:
        sender.close()


def test_frames_arrive_with_the_render_time_the_sender_gave(port):
    receiver = VideoReceiver(f"udp:{port}")
    sender = H264RtpSender("127.0.0.1", port, W, H, FPS)
    matched = []
    try:
        sent = {}
        for n in range(40):
            t = time.time()
            sender.send(picture(n), t)
            sent[n] = t
            time.sleep(1.0 / FPS)
            frame = receiver.latest()
            if frame is not None and frame.t_render_s is not None:
                nearest = min(sent.values(), key=lambda s: abs(s - frame.t_render_s))
                matched.append((abs(nearest - frame.t_render_s), frame))
        assert len(matched) >= 30, f"only {len(matched)} of 40 frames came with a stamp"
        worst = max(err for err, _ in matched)
        assert worst < 2e-3, f"render time off by {worst * 1e3:.3f} ms"
        last = matched[-1][1]
        assert last.t_received_s >= last.t_render_s
        assert last.rgb.shape == (H, W, 3) and last.rgb.dtype == np.uint8
        indices = [f.index for _, f in matched]
        assert indices == sorted(indices) and receiver.problem is None
        # The picture is the one sent (H.264 is lossy: compare the mean error).
        n = next(n for n, t in sent.items() if abs(t - last.t_render_s) < 2e-3)
        error = np.abs(last.rgb.astype(int) - picture(n).astype(int)).mean()
        assert error < 12, f"decoded picture differs from the sent one by {error:.1f} levels"
    finally:
        sender.close()
        receiver.close()


def test_late_viewer_decodes_within_a_second_of_stream_time(port):
    camera = Camera(port)
    try:
        wait_for(lambda: len(camera.sent_t) > int(1.5 * FPS), 5, "1.5 s of stream")
        receiver = VideoReceiver(f"udp:{port}")
        try:
            started_at = len(camera.sent_t)
            wait_for(receiver.latest, 5, "a first frame")
            # Frames sent from the viewer's start to its first picture: the stream's time.
            waited = len(camera.sent_t) - started_at
            assert waited <= FPS + 3, f"first picture after {waited} frames ({waited / FPS:.2f} s)"
        finally:
            receiver.close()
    finally:
        camera.close()


class Relay:
    """Forwards a stream's datagrams to the receiver, mangling them while ``garbage`` is set."""

    def __init__(self, to_port: int) -> None:
        self.inbound = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.inbound.bind(("127.0.0.1", 0))
        self.inbound.settimeout(0.05)
        self.port = self.inbound.getsockname()[1]
        self.out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.to = ("127.0.0.1", to_port)
        self.garbage = threading.Event()
        self.mangled = 0
        self._stop = threading.Event()
        self._rng = random.Random(16)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        rng = self._rng
        while not self._stop.is_set():
            try:
                data = self.inbound.recv(65535)
            except TimeoutError:
                continue
            if self.garbage.is_set():
                # Truncated, bit-flipped and random datagrams, in between the real ones.
                cut = data[: rng.randrange(1, max(2, len(data)))]
                flipped = bytearray(data)
                for _ in range(8):
                    i = rng.randrange(len(flipped))
                    flipped[i] ^= 1 << rng.randrange(8)
                rtp_like = bytes([0x80, 0x60]) + bytes(rng.randrange(256) for _ in range(60))
                for junk in (cut, bytes(flipped), rtp_like, rng.randbytes(rng.randrange(1, 1400))):
                    self.out.sendto(junk, self.to)
                    self.mangled += 1
                if rng.random() < 0.5:
                    continue  # and some real packets lost
            self.out.sendto(data, self.to)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        self.inbound.close()
        self.out.close()


def test_garbage_and_truncated_packets_are_counted_and_frames_keep_coming(port):
    relay = Relay(port)
    receiver = VideoReceiver(f"udp:{port}")
    camera = Camera(relay.port)
    try:
        wait_for(lambda: receiver.frames >= 5, 5, "frames before the garbage")
        relay.garbage.set()
        wait_for(lambda: relay.mangled >= 400, 10, "400 mangled datagrams")
        relay.garbage.clear()
        assert receiver.running, "the decoding thread died on garbage"
        assert receiver.errors > 0, "garbage went uncounted"
        after = receiver.frames
        wait_for(lambda: receiver.frames >= after + 15, 5, "15 frames after the garbage stopped")
        wait_for(lambda: receiver.problem is None, 3, "the problem to clear")
    finally:
        camera.close()
        receiver.close()
        relay.close()


def test_receiver_recovers_when_the_stream_stops_and_restarts(port):
    receiver = VideoReceiver(f"udp:{port}")
    try:
        camera = Camera(port)
        wait_for(lambda: receiver.frames >= 5, 5, "frames from the first camera")
        camera.close()
        problem = wait_for(lambda: receiver.problem, 4, "a problem once the stream stopped")
        assert "no video" in problem and "\n" not in problem
        before = receiver.frames
        camera = Camera(port)  # a new RTP session: new SSRC, sequence numbers, timestamps
        try:
            wait_for(lambda: receiver.frames >= before + 10, 6, "frames from the restarted camera")
            assert receiver.latest().t_render_s >= camera.sent_t[0]
            wait_for(lambda: receiver.problem is None, 2, "the problem to clear")
        finally:
            camera.close()
    finally:
        receiver.close()


def test_port_in_use_is_one_line_and_the_receiver_takes_it_when_freed(port):
    squatter = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    squatter.bind(("0.0.0.0", port))
    receiver = VideoReceiver(f"udp:{port}")
    camera = None
    try:
        problem = wait_for(lambda: receiver.problem, 3, "a problem for the busy port")
        assert "in use" in problem and str(port) in problem and "\n" not in problem
        assert receiver.running
        squatter.close()
        camera = Camera(port)
        wait_for(lambda: receiver.frames >= 3, 6, "frames once the port was freed")
    finally:
        squatter.close()
        if camera is not None:
            camera.close()
        receiver.close()


def test_bad_source_names_set_a_problem_and_never_raise():
    for source in ("udp:", "udp:99999", "tcp:5600", "", "udp:abc"):
        receiver = VideoReceiver(source)
        assert receiver.problem and "udp:PORT" in receiver.problem
        assert receiver.latest() is None and not receiver.running
        receiver.close()


def test_close_is_prompt_whether_waiting_or_streaming(port):
    receiver = VideoReceiver(f"udp:{port}")
    time.sleep(0.3)  # let it sit waiting in FFmpeg's open, the slowest place to stop from
    t0 = time.monotonic()
    receiver.close()
    assert not receiver.running and time.monotonic() - t0 < 0.5
    camera = Camera(port)
    try:
        receiver = VideoReceiver(f"udp://0.0.0.0:{port}")  # the URI the camera announces
        wait_for(lambda: receiver.frames >= 3, 5, "frames")
        t0 = time.monotonic()
        receiver.close()
        assert not receiver.running and time.monotonic() - t0 < 0.5
    finally:
        camera.close()


def test_missing_webcam_fails_in_one_clear_line():
    # This machine has no webcam; a busy one (EBUSY) is handled the same way but untested.
    with pytest.raises(VideoError) as e:
        open_v4l2("/dev/video97")
    assert str(e.value) == "no camera at /dev/video97: plug one in or give --device"
    receiver = VideoReceiver("/dev/video97")
    try:
        problem = wait_for(lambda: receiver.problem, 2, "a problem for the missing camera")
        assert problem.startswith("no camera at /dev/video97")
        assert receiver.running  # it keeps looking, so a camera plugged in later is used
    finally:
        receiver.close()


GST = shutil.which("gst-launch-1.0")


@pytest.mark.skipif(GST is None, reason="gst-launch-1.0 absent: install Debian's gstreamer1.0-"
                    "tools, -plugins-good, -plugins-bad and -libav (tools/run.sh does)")
def test_qgroundcontrols_default_gstreamer_pipeline_decodes_the_stream(port):
    """QGC's pipeline, udpsrc ! rtph264depay ! avdec_h264, decodes 20 frames (then exits 0)."""
    caps = "application/x-rtp,payload=96,media=video,encoding-name=H264,clock-rate=90000"
    gst = subprocess.Popen(
        [GST, "-q", "udpsrc", f"port={port}", f"caps={caps}", "!", "rtph264depay", "!",
         "avdec_h264", "!", "fakesink", "num-buffers=20", "sync=false"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    camera = None
    try:
        time.sleep(0.5)  # gst-launch gives no sign when udpsrc has bound its port
        camera = Camera(port)
        try:
            gst.wait(timeout=15)
        except subprocess.TimeoutExpired:
            pytest.fail(f"GStreamer decoded fewer than 20 frames of {len(camera.sent_t)} sent")
        output = gst.stdout.read().decode(errors="replace")
        assert gst.returncode == 0, f"gst-launch-1.0 failed: {output[-400:]}"
    finally:
        if camera is not None:
            camera.close()
        if gst.poll() is None:
            gst.kill()
            gst.wait()


def test_a_late_gstreamer_viewer_starts_from_the_inband_headers(port):
    """SPS/PPS come in-band before each keyframe: a pipeline started 1.5 s late decodes."""
    if GST is None:
        pytest.skip("gst-launch-1.0 absent (see the test above)")
    caps = "application/x-rtp,payload=96,media=video,encoding-name=H264,clock-rate=90000"
    camera = Camera(port)
    gst = None
    try:
        wait_for(lambda: len(camera.sent_t) > int(1.5 * FPS), 5, "1.5 s of stream")
        gst = subprocess.Popen(
            [GST, "-q", "udpsrc", f"port={port}", f"caps={caps}", "!", "rtph264depay", "!",
             "avdec_h264", "!", "fakesink", "num-buffers=10", "sync=false"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        gst.wait(timeout=15)
        assert gst.returncode == 0
    finally:
        camera.close()
        if gst is not None and gst.poll() is None:
            gst.kill()
            gst.wait()


# -- the camera as a MAVLink component --------------------------------------------------------

def camera_link(sysid: int = 2):
    from video.stream import CameraComponent

    cam_side, gcs_side = MemoryTransport.pair()
    cam_ep = Endpoint(cam_side, sysid, MAV_COMP_ID_CAMERA)
    gcs = Endpoint(gcs_side, 255, 190)
    return CameraComponent(cam_ep, video_port(sysid), W, H, FPS), gcs


def request(gcs, sysid, command, param1=0.0, param2=0.0, component=MAV_COMP_ID_CAMERA):
    gcs.send(gcs.mav.command_long_encode(sysid, component, command, 0, param1, param2,
                                         0, 0, 0, 0, 0))


def test_camera_component_heartbeats_at_1_hz_as_component_100():
    cam, gcs = camera_link()
    for t in np.arange(0.0, 3.0, 0.1):
        cam.poll(float(t))
    beats = [m for m in gcs.recv() if m.get_type() == "HEARTBEAT"]
    assert len(beats) == 3
    assert all(m.type == mavlink.MAV_TYPE_CAMERA and m.get_srcComponent() == 100
               and m.get_srcSystem() == 2 for m in beats)


def test_camera_component_answers_stream_and_camera_information():
    cam, gcs = camera_link(sysid=2)
    cam.poll(0.0)
    gcs.recv()
    stream_info = mavlink.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION
    request(gcs, 2, mavlink.MAV_CMD_REQUEST_MESSAGE, stream_info)
    request(gcs, 2, mavlink.MAV_CMD_REQUEST_CAMERA_INFORMATION, 1, component=0)
    request(gcs, 2, mavlink.MAV_CMD_REQUEST_VIDEO_STREAM_INFORMATION)
    cam.poll(0.2)
    got = gcs.recv()
    acks = [m for m in got if m.get_type() == "COMMAND_ACK"]
    assert len(acks) == 3 and all(a.result == mavlink.MAV_RESULT_ACCEPTED for a in acks)
    assert all(a.target_system == 255 and a.target_component == 190 for a in acks)
    streams = [m for m in got if m.get_type() == "VIDEO_STREAM_INFORMATION"]
    assert len(streams) == 2
    s = streams[0]
    assert s.uri == "udp://0.0.0.0:5602" and (s.resolution_h, s.resolution_v) == (W, H)
    assert s.framerate == FPS and s.encoding == mavlink.VIDEO_STREAM_ENCODING_H264
    assert s.type == mavlink.VIDEO_STREAM_TYPE_RTPUDP and s.name == "bow camera"
    assert s.hfov == 70 and s.flags & mavlink.VIDEO_STREAM_STATUS_FLAGS_RUNNING
    info = [m for m in got if m.get_type() == "CAMERA_INFORMATION"]
    assert len(info) == 1 and info[0].flags & mavlink.CAMERA_CAP_FLAGS_HAS_VIDEO_STREAM
    assert (info[0].resolution_h, info[0].resolution_v) == (W, H)


def test_camera_component_ignores_others_and_refuses_what_it_cannot_do():
    cam, gcs = camera_link(sysid=2)
    cam.poll(0.0)
    gcs.recv()
    request(gcs, 3, mavlink.MAV_CMD_REQUEST_CAMERA_INFORMATION)  # another vehicle
    request(gcs, 2, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, component=0)  # the autopilot's
    request(gcs, 2, mavlink.MAV_CMD_REQUEST_MESSAGE, float("nan"), component=0)
    cam.poll(0.1)
    assert [m for m in gcs.recv() if m.get_type() != "HEARTBEAT"] == []
    request(gcs, 2, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # to us: not ours to do
    cam.poll(0.2)
    acks = [m for m in gcs.recv() if m.get_type() == "COMMAND_ACK"]
    assert [a.result for a in acks] == [mavlink.MAV_RESULT_UNSUPPORTED]


def test_a_receiver_that_stood_still_itself_does_not_call_the_stream_silent(monkeypatch):
    """Its whole process stood still for 3 s (the station stopped or starved): the time the
    receiver's thread did not run is no silence of the stream (the socket kept what came), so
    no "no video arriving" and no reopening; a stream that stops while it runs still is
    silent after STALE_S."""
    import video.receiver as video_receiver

    now = [1000.0]
    monkeypatch.setattr(video_receiver.time, "time", lambda: now[0])
    receiver = VideoReceiver("udp:")  # a bad source: no thread, only the bookkeeping
    receiver._latest = video_receiver.VideoFrame(picture(0), 0, now[0], None)

    def run_for(seconds: float) -> bool:
        """The thread looking every READ_POLL_S for ``seconds``; whether it found it stale."""
        stale = False
        for _ in range(int(round(seconds / video_receiver.READ_POLL_S))):
            now[0] += video_receiver.READ_POLL_S
            stale = stale or receiver._stale(0.0)
        return stale

    assert not run_for(0.6)
    now[0] += 3.0  # the process stood still
    assert not receiver._stale(0.0), "its own standing still counted as the stream's silence"
    assert not run_for(video_receiver.STALE_S - 0.1)
    assert run_for(0.4), "a real silence after it is still found"
