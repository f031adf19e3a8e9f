"""`rov camera`: its options, a missing webcam, and the simulated camera streaming RTP."""

import importlib.util
import socket
import subprocess
import sys
import time
import types

import pytest
from rovtest.ports import free_udp_port

import rovlink
from autopilot.cli import main

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

ROV = [sys.executable, "-m", "autopilot.cli"]
HAVE_VIDEO = importlib.util.find_spec("video.stream") is not None


@pytest.mark.parametrize("args, says", [
    (["--sim", "--size", "320"], "--size must be WxH"),
    (["--sim", "--size", "321x240"], "must be even"),
    (["--sim", "--fps", "0"], "--fps must be 1..60"),
    (["--sim", "--sysid", "0"], "--sysid must be 1..255"),
    (["--sim", "--port", "70000"], "--port must be a UDP port"),
    (["--sim", "--duration", "-1"], "--duration must be > 0"),
])
def test_bad_options_are_refused_in_one_line(capsys, args, says):
    assert main(["camera", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rov camera: ") and says in err, err


def test_sim_or_device_must_be_given_and_not_both(capsys):
    for args in ([], ["--sim", "--device", "/dev/video0"]):
        with pytest.raises(SystemExit) as e:
            main(["camera", *args])
        assert e.value.code == 2
    assert "--sim" in capsys.readouterr().err


def stand_in_video() -> types.ModuleType:
    """The names of video.stream this command uses, until that module merges: open_v4l2
    refuses a missing device as the real one does (a VideoError with one line)."""
    video = types.ModuleType("video.stream")

    class VideoError(Exception):
        pass

    def open_v4l2(device, width=320, height=240, fps=15):
        raise VideoError(f"no camera at {device}: plug one in or give --device")

    video.VideoError, video.open_v4l2 = VideoError, open_v4l2
    video.video_port = lambda sysid: 5600 + 2 * (sysid - 1)
    return video


def test_a_missing_webcam_exits_2_in_one_line(capsys, monkeypatch):
    if not HAVE_VIDEO:
        fake = stand_in_video()
        monkeypatch.setitem(sys.modules, "video.stream", fake)
        monkeypatch.setattr(rovlink, "video", fake, raising=False)
    assert main(["camera", "--device", "/dev/video-that-is-not-there", "--gcs",
                 f"udpout:127.0.0.1:{free_udp_port()}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "/dev/video-that-is-not-there" in err, err


def rtp_datagrams(sock: socket.socket, seconds: float) -> list[bytes]:
    sock.settimeout(0.2)
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end and len(out) < 5:
        try:
            out.append(sock.recv(65536))
        except TimeoutError:
            pass
    return out


@pytest.mark.skipif(not HAVE_VIDEO, reason="video.stream (H264RtpSender, CameraComponent) is "
                    "on the video branch; this runs once it merges")
@pytest.mark.parametrize("how", ["two processes", "rov sitl --camera"])
def test_sitl_and_the_simulated_camera_stream_rtp_h264(how):
    """`rov sitl` and `rov camera --sim` on free ports: RTP version 2, payload type 96."""
    video = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    video.bind(("127.0.0.1", 0))
    video_port = video.getsockname()[1]
    truth = f"udpin:127.0.0.1:{free_udp_port()}"
    gcs = f"udpout:127.0.0.1:{free_udp_port()}"  # nobody there: no station of another test
    sitl = [*ROV, "sitl", "--board-link", f"udpout:127.0.0.1:{free_udp_port()}",
            "--truth", truth, "--duration", "120"]
    camera = [*ROV, "camera", "--sim", "--truth", truth, "--port", str(video_port),
              "--gcs", gcs, "--duration", "120"]
    if how == "rov sitl --camera":
        procs = [subprocess.Popen(sitl + ["--camera", "--video-port", str(video_port),
                                          "--camera-gcs", gcs])]
    else:
        procs = [subprocess.Popen(sitl), subprocess.Popen(camera)]
    try:
        got = rtp_datagrams(video, 60.0)  # two interpreters start on a loaded machine
        assert got, f"no datagram on the video port {video_port} within 60 s"
        for d in got:
            assert len(d) > 12 and d[0] >> 6 == 2, f"not RTP version 2: {d[:4].hex()}"
            assert d[1] & 0x7F == 96, f"payload type {d[1] & 0x7F}, expected 96"
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        video.close()
    if how == "rov sitl --camera":  # the SITL ended its camera: the stream stops
        time.sleep(0.5)  # let datagrams already in flight land, then drain them
        video = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        video.bind(("127.0.0.1", video_port))
        try:
            assert rtp_datagrams(video, 1.5) == [], "the camera outlived its SITL"
        finally:
            video.close()


def test_the_follower_says_hello_and_takes_the_pose_and_lamps_from_the_truth(harness):
    """What `rov camera --sim` reads from the truth channel: the pose η and the lamp bits."""
    import math

    from rovcore.kinematics import euler_from_quat
    from rovlink.endpoint import Endpoint
    from rovlink.links import MemoryTransport
    from rovlink.protocol import mavlink
    from sitl.camera_process import SimFollower
    from sitl.runner import TruthChannel

    h = harness()
    a, b = MemoryTransport.pair("truth")
    truth = TruthChannel(Endpoint(a, 1, 158), every=1)
    follower = SimFollower(Endpoint(b, 1, 100), 64, 48)
    follower.poll()
    assert [m.get_type() for m in truth.endpoint.recv()] == ["HEARTBEAT"], "no hello"
    for _ in range(50):  # every loop, as the autopilot does (else the watchdog trips)
        h.command(codes=(200, 127, 127, 180, 180), lamps=mavlink.ROV_LAMP_1)
        h.sim.step()
        truth.serve(h.sim)
    follower.poll()
    t = h.sim.truth()
    assert follower.eta[:3] == pytest.approx(tuple(t.pos_ned), abs=1e-5)
    assert follower.eta[3:] == pytest.approx(tuple(euler_from_quat(t.q)), abs=1e-5)
    assert follower.lamps == (True, False) and math.isfinite(follower.heard_s)
