"""The station's SONAR: a scanning head's ranges (DISTANCE_SENSOR, orientation CUSTOM, the
bearing in its quaternion) beside the fixed beams, in the model and in the view."""

from __future__ import annotations

import math

import pytest
from PySide6 import QtGui

from gcs.sonar_beams import SONAR_BEAMS, SonarBeam, beam_bearing_deg
from gcs.vehicle import VehicleState
from rovcore.kinematics import quat_from_euler
from rovlink.protocol import mavlink

MAV = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
CUSTOM = mavlink.MAV_SENSOR_ROTATION_CUSTOM


def arrived(encoded):
    """A message as it arrives: packed and decoded."""
    out = MAV.parse_char(encoded.pack(MAV))
    MAV.seq = (MAV.seq + 1) % 256
    return out


def ping(cm: int, bearing_deg: float, pitch_deg: float = 0.0):
    q = [float(x) for x in quat_from_euler(0.0, math.radians(pitch_deg),
                                           math.radians(bearing_deg))]
    return arrived(MAV.distance_sensor_encode(0, 30, 2000, cm, 1, 9, CUSTOM, 255,
                                              math.radians(2.0), math.radians(25.0), q, 100))


def test_a_scanning_heads_ranges_are_kept_by_the_bearing_of_their_quaternion():
    s = VehicleState(1)
    s.apply(arrived(MAV.distance_sensor_encode(0, 30, 2000, 345, 1, 2,
                                               mavlink.MAV_SENSOR_ROTATION_YAW_90, 255, 0.1,
                                               0.1, [0.0] * 4, 100)), 0.0)
    for bearing, cm in ((90.0, 500), (271.8, 2001), (91.8, 480), (90.0, 510)):
        s.apply(ping(cm, bearing), 1.0)
    s.apply(ping(200, 0.0, pitch_deg=-90.0), 1.0)  # looking down: nothing to draw from above
    assert s.sonar_pings == 4 and set(s.sonar_scan) == {900, 918, 2718}
    assert s.sonar_scan[900].range_m == pytest.approx(5.10)  # the latest at that bearing
    assert s.sonar_scan[918].bearing_deg == pytest.approx(91.8, abs=1e-4)
    assert s.sonar_scan[918].width_deg == pytest.approx(2.0, abs=1e-5)
    assert math.isinf(s.sonar_scan[2718].range_m)
    # The fixed beams are where they were, and the head is none of them.
    assert set(s.sonar) == {mavlink.MAV_SENSOR_ROTATION_YAW_90}
    assert s.sonar[mavlink.MAV_SENSOR_ROTATION_YAW_90].range_m == pytest.approx(3.45)


def test_a_beams_bearing_is_read_from_its_quaternion():
    for bearing in (0.0, 45.0, 135.0, 200.0, 359.0):
        q = quat_from_euler(0.0, math.radians(10.0), math.radians(bearing))
        assert beam_bearing_deg(q) == pytest.approx(bearing, abs=1e-9)
    assert beam_bearing_deg(quat_from_euler(0.0, math.radians(-60.0), 0.0)) is None
    assert beam_bearing_deg([0.0] * 4) is None  # "invalid", as fixed beams send it


def test_the_view_draws_the_scanning_heads_hits_where_they_were_seen(qtbot):
    from gcs.widgets.sonar import SCAN_KEEP_S, SonarView

    view = SonarView()
    qtbot.addWidget(view)
    view.resize(240, 240)
    view.scale_m = 10.0
    scan = {900: SonarBeam(5.0, 20.0, 1.0, 90.0, 2.0), 0: SonarBeam(2.5, 20.0, 1.0, 0.0, 2.0),
            1800: SonarBeam(math.inf, 20.0, 1.0, 180.0, 2.0),
            2700: SonarBeam(15.0, 20.0, 1.0, 270.0, 2.0)}  # beyond the scale
    fixed = {o: SonarBeam(6.0, 20.0, 1.0) for o in SONAR_BEAMS}
    view.set_state(fixed, 1.0, scan, 4)
    cx, cy, r_px, _ = view._geometry()
    points = {hit.bearing_deg: (p.x(), p.y()) for p, hit in view.scan_points()}
    assert set(points) == {0.0, 90.0}
    assert points[90.0] == pytest.approx((cx + r_px / 2, cy))  # 5 m starboard at 10 m scale
    assert points[0.0] == pytest.approx((cx, cy - r_px / 4))  # 2.5 m ahead
    # Drawn: a hit at 3.7 m (off the rings) colours the view there, and only the hit does.
    background = QtGui.QColor(12, 22, 30)
    at = (round(cx + 0.37 * r_px), round(cy))
    for shown in ({}, {900: SonarBeam(3.7, 20.0, 1.0, 90.0, 2.0)}):
        view.set_state({}, 1.0, shown, len(shown))
        colour = view.grab().toImage().pixelColor(*at)
        assert (colour != background) == bool(shown), colour.name()
    view.set_state(fixed, 1.0, scan, 5)
    # ... beside the fixed beams, whose labels are all still there
    assert sum(kind == "beam" for _, _, kind in view.label_layout()) == len(SONAR_BEAMS)
    # and once they are old, the head's hits go
    view.set_state(fixed, 1.0 + SCAN_KEEP_S + 1.0, scan, 4)
    assert view.scan_points() == []
