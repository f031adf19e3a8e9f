"""The SONAR's beams against the pool (the pool itself: tests/rovcore/test_world.py)."""

import math

import numpy as np
import pytest

from rovcore.world import World, rectangle
from sitl.sonar import BEAMS, Sonar, SonarConfig

LEVEL = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


def test_sonar_ranges_match_the_geometry_within_noise():
    w = World(4.0, rectangle((-10.0, 10.0), (-5.0, 5.0)))
    sonar = Sonar(w, SonarConfig(position=(0.0, 0.0, 0.0), noise=0.02, noise_frac=0.0),
                  np.random.default_rng(0))
    ranges = np.array([sonar.measure((0.0, 0.0, 2.0), LEVEL) for _ in range(200)])
    expected = {0: 10.0, 2: 5.0, 4: 10.0, 6: 5.0, 8: 2.0}  # ahead, starboard, astern, port, down
    for beam, r in expected.items():
        assert ranges[:, beam].mean() == pytest.approx(r, abs=0.02), BEAMS[beam]
        assert ranges[:, beam].std() == pytest.approx(0.02, rel=0.25)
    # A diagonal beam sees the east wall 5 m away at 45 deg.
    assert ranges[:, 1].mean() == pytest.approx(5 * math.sqrt(2), abs=0.03)


def test_sonar_turns_with_the_vehicle_and_reports_out_of_range():
    w = World(4.0, rectangle((-10.0, 10.0), (-5.0, 5.0)))
    sonar = Sonar(w, SonarConfig(position=(0.0, 0.0, 0.0), noise=0.0, noise_frac=0.0,
                                 max_range=8.0), np.random.default_rng(0))
    yaw90 = (0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)  # heading east
    r = sonar.measure((0.0, 0.0, 2.0), yaw90)
    assert r[0] == pytest.approx(5.0) and r[2] == math.inf  # ahead is east now; south is far
    from rovlink.protocol import mavlink

    msgs = sonar.messages(mavlink.MAVLink(None), 0, r)
    assert msgs[0].current_distance == 500 and msgs[2].current_distance == 801
    assert msgs[8].orientation == mavlink.MAV_SENSOR_ROTATION_PITCH_270
