"""`rov camera --sim` announces the field of view it renders with (the vehicle file's)."""

from __future__ import annotations

import dataclasses
import math
import threading
import time

import pytest

pytest.importorskip("av")

from rovtest.ports import free_udp_port

from autopilot.cli import main  # noqa: E402
from rovlink.endpoint import Endpoint  # noqa: E402
from rovlink.links import UdpTransport  # noqa: E402
from rovlink.protocol import COMP_GCS, mavlink  # noqa: E402

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load


def test_sim_camera_announces_the_vehicle_files_hfov(monkeypatch):
    """A vehicle file with a 90° lens: VIDEO_STREAM_INFORMATION.hfov says 90, not the
    component's 70° default."""
    import sitl.camera

    wide = dataclasses.replace(sitl.camera.CameraConfig(), hfov=math.radians(90.0))
    monkeypatch.setattr(sitl.camera.CameraConfig, "load", classmethod(lambda cls, p=None: wide))
    station = Endpoint(UdpTransport("127.0.0.1", 0, listen=True), 255, COMP_GCS)
    gcs_port = station.transport.local_address[1]
    args = ["camera", "--sim", "--truth", f"udpin:127.0.0.1:{free_udp_port()}",
            "--gcs", f"udpout:127.0.0.1:{gcs_port}", "--port", str(free_udp_port() & ~1),
            "--size", "64x48", "--duration", "3"]
    run = threading.Thread(target=main, args=(args,), daemon=True)
    run.start()
    try:
        info, deadline = None, time.monotonic() + 3.0
        while info is None and time.monotonic() < deadline:
            for msg in station.recv(0.1):
                if msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 100:
                    station.send(station.mav.command_long_encode(
                        1, 100, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                        mavlink.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION, 0, 0, 0, 0, 0, 0))
                elif msg.get_type() == "VIDEO_STREAM_INFORMATION":
                    info = msg
        assert info is not None, "no VIDEO_STREAM_INFORMATION from rov camera --sim"
        assert info.hfov == 90, f"announced hfov {info.hfov}°, the vehicle file says 90°"
    finally:
        run.join(5.0)
        station.close()
