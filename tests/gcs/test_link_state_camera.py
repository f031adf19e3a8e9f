"""Only the autopilot's messages keep a vehicle's link alive.

The camera process is component 100 of the vehicle's system and beats its own HEARTBEAT (for
discovery, gcs/camera.py).  If its messages refreshed the vehicle's last-heard time, a camera
still streaming would hide a dead autopilot: no NO LINK greying, no link alarm.
"""

from __future__ import annotations

import pytest
from PySide6 import QtCore

from gcs.vehicle import LINK_LOST_S, VehicleState
from rovlink.endpoint import Endpoint
from rovlink.links import UdpTransport
from rovlink.protocol import COMP_AUTOPILOT, mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

CAMERA = mavlink.MAV_COMP_ID_CAMERA


def heartbeat(comp: int, mav_type: int):
    """A HEARTBEAT of system 1 from component ``comp``, packed and parsed as received."""
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=comp)
    msg = mav.heartbeat_encode(mav_type, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                               mavlink.MAV_STATE_ACTIVE)
    frame = msg.pack(mav)
    return mavlink.MAVLink(None).parse_char(frame)


def test_camera_heartbeats_are_for_discovery_not_for_the_link():
    s = VehicleState(1)
    s.apply(heartbeat(COMP_AUTOPILOT, mavlink.MAV_TYPE_SUBMARINE), 0.0)
    for k in range(1, 11):  # the autopilot dies at 0 s; the camera beats on, 10 Hz for 1 s
        s.apply(heartbeat(CAMERA, mavlink.MAV_TYPE_CAMERA), 2.0 + 0.1 * k)
    assert s.camera_heartbeat_s == 3.0, "the camera's beat must still be seen (discovery)"
    assert s.t_last_s == 0.0 and s.t_heartbeat_s == 0.0
    assert s.silent_s(3.0) == 3.0 > LINK_LOST_S
    assert "link" in s.alarm_conditions(3.0), "a live camera hid a dead autopilot"
    s.apply(heartbeat(COMP_AUTOPILOT, mavlink.MAV_TYPE_SUBMARINE), 3.1)
    assert "link" not in s.alarm_conditions(3.2)


def test_a_live_camera_does_not_keep_the_tab_from_no_link(window, vehicle, qtbot):
    """The autopilot falls silent while its camera keeps beating: the tab greys and says
    NO LINK, and the banner's link alarm comes up."""
    tab = window.tab(1)
    camera = Endpoint(UdpTransport("127.0.0.1", window.port, listen=False), 1, CAMERA)
    beat = QtCore.QTimer()
    beat.timeout.connect(lambda: camera.send(camera.mav.heartbeat_encode(
        mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)))
    beat.start(100)
    try:
        qtbot.waitUntil(lambda: tab.state.camera_heartbeat_s is not None, timeout=2000)
        assert not tab.stale
        vehicle.timer.stop()  # the autopilot dies; the camera does not
        qtbot.waitUntil(lambda: tab.stale and "NO LINK" in tab.waiting.text(), timeout=4000)
        qtbot.waitUntil(lambda: "link" in tab.state.alarm_conditions(window.link.now()),
                        timeout=1000)
        seen = tab.state.camera_heartbeat_s
        qtbot.waitUntil(lambda: tab.state.camera_heartbeat_s > seen, timeout=1000)
        assert tab.stale, "the camera's heartbeat brought the tab back"
    finally:
        beat.stop()
        camera.close()
