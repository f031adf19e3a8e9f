"""The SONAR's beams against the pool (the pool itself: tests/rovcore/test_world.py)."""

import dataclasses
import math

import numpy as np
import pytest

from rovcore.kinematics import R_nb_euler, R_nb_flat
from rovcore.vehicle import DEFAULT_VEHICLE_FILE, VehicleFileError
from rovcore.world import RING_RAYS, World, cone_rays, rectangle
from rovlink.protocol import mavlink
from sitl.sonar import ALTIMETER_ID, BEAMS, SCAN_ID, Sonar, SonarConfig

LEVEL = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
POOL = World(4.0, rectangle((-10.0, 10.0), (-5.0, 5.0)))


def config(**changes) -> SonarConfig:
    """The vehicle file's SONAR at the CG, without outliers unless ``changes`` says so."""
    changes = {"position": (0.0, 0.0, 0.0), "short_return_prob": 0.0,
               "long_return_prob": 0.0} | changes
    return dataclasses.replace(SonarConfig.load(), **changes)


def flat(phi: float, theta: float, psi: float) -> tuple[float, ...]:
    return tuple(R_nb_euler(phi, theta, psi).ravel())


def test_sonar_ranges_match_the_geometry_within_noise():
    sonar = Sonar(POOL, config(noise=0.02, noise_frac=0.0), np.random.default_rng(0))
    ranges = np.array([sonar.measure((0.0, 0.0, 2.0), LEVEL) for _ in range(200)])
    expected = {0: 10.0, 2: 5.0, 4: 10.0, 6: 5.0, 8: 2.0}  # ahead, starboard, astern, port, down
    for beam, r in expected.items():
        assert ranges[:, beam].mean() == pytest.approx(r, abs=0.02), BEAMS[beam]
        assert ranges[:, beam].std() == pytest.approx(0.02, rel=0.25)


def test_a_cone_is_its_axis_and_a_ring_at_its_half_widths():
    yaw, pitch = math.radians(135.0), math.radians(20.0)
    rays = cone_rays(yaw, pitch, math.radians(6.0), math.radians(6.0))
    assert rays.shape == (1 + RING_RAYS, 3)
    assert np.linalg.norm(rays, axis=1) == pytest.approx(np.ones(1 + RING_RAYS))
    axis = R_nb_euler(0.0, pitch, yaw)[:, 0]
    assert rays[0] == pytest.approx(axis)
    assert np.degrees(np.arccos(rays[1:] @ axis)) == pytest.approx([3.0] * RING_RAYS)
    fan = cone_rays(0.0, 0.0, math.radians(2.0), math.radians(25.0))  # a scanning head's
    assert math.degrees(math.atan2(fan[1, 1], fan[1, 0])) == pytest.approx(1.0)  # starboard
    assert math.degrees(math.asin(-fan[3, 2])) == pytest.approx(12.5)  # the upper edge
    assert math.degrees(math.asin(-fan[7, 2])) == pytest.approx(-12.5)  # the lower


def test_a_beam_at_45_deg_to_a_wall_reads_the_nearest_point_of_its_cone():
    """The east wall 5 m away: the 45° beam's axis meets it at 5/cos 45° = 7.07 m, but the
    edge of its 6° cone nearest the wall's normal, 42° from it, at 5/cos 42° = 6.728 m (4.8 %
    short); the beam square to it reads 5 m, as its axis does."""
    sonar = Sonar(POOL, config(noise=0.0, noise_frac=0.0), np.random.default_rng(0))
    r = sonar.measure((0.0, 0.0, 2.0), LEVEL)
    assert sonar.c.beam_width == pytest.approx(math.radians(6.0))
    assert r[1] == pytest.approx(5.0 / math.cos(math.radians(42.0)), rel=1e-9)
    assert r[1] < 0.96 * 5.0 / math.cos(math.radians(45.0))
    assert r[2] == pytest.approx(5.0, rel=1e-12)


def test_the_cones_ring_misses_the_nearest_point_by_less_than_the_noise():
    """The bow beam heading 45° to the east wall, the vehicle rolled 22.5° about it: the
    ring's rays lie farthest from the plane of the axis and the wall's normal.  The nearest
    of them, 22.5° round the edge from that plane, is at cos γ = cos α cos θ + sin α sin θ
    cos 22.5° to the normal (α the half width, θ the axis's angle to the normal)."""
    sonar = Sonar(POOL, config(noise=0.0, noise_frac=0.0), np.random.default_rng(0))
    level = sonar.measure((0.0, 0.0, 2.0), flat(0.0, 0.0, math.radians(45.0)))[0]
    r = sonar.measure((0.0, 0.0, 2.0), flat(math.radians(22.5), 0.0, math.radians(45.0)))[0]
    theta, alpha = math.radians(45.0), math.radians(3.0)
    nearest = 5.0 / math.cos(theta - alpha)
    ring = 5.0 / (math.cos(alpha) * math.cos(theta)
                  + math.sin(alpha) * math.sin(theta) * math.cos(math.radians(22.5)))
    assert level == pytest.approx(nearest, rel=1e-9)
    assert r == pytest.approx(ring, rel=1e-9)
    assert 0.003 < r / nearest - 1 < 0.004  # 0.38 %, below the range noise's 0.5 %


def test_sonar_turns_with_the_vehicle_and_reports_out_of_range():
    sonar = Sonar(POOL, config(noise=0.0, noise_frac=0.0, max_range=8.0),
                  np.random.default_rng(0))
    yaw90 = (0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)  # heading east
    readings = sonar.update(sonar._every, (0.0, 0.0, 2.0), yaw90)
    r = [x.range_m for x in readings]
    assert r[0] == pytest.approx(5.0) and r[2] == math.inf  # ahead is east now; south is far
    msgs = sonar.messages(mavlink.MAVLink(None), 0, readings)
    assert msgs[0].current_distance == 500 and msgs[2].current_distance == 801
    assert msgs[8].orientation == mavlink.MAV_SENSOR_ROTATION_PITCH_270
    assert [m.id for m in msgs] == list(range(9)) and msgs[1].quaternion == [0.0] * 4


def test_outliers_come_at_their_rates_and_leave_the_sensors_draws_alone():
    probs = {"short_return_prob": 0.1, "long_return_prob": 0.2}
    sensors_rng = np.random.default_rng(3)
    sonar = Sonar(POOL, config(noise=0.0, noise_frac=0.0, **probs), sensors_rng, seed=3)
    pings = 2000
    r = np.array([sonar.measure((0.0, 0.0, 2.0), LEVEL) for _ in range(pings)])[:, 2]
    short, long_ = r[r < 4.999], r[r > 5.001]
    assert len(short) / pings == pytest.approx(0.1, abs=0.02)
    assert len(long_) / pings == pytest.approx(0.2, abs=0.025)
    assert short.min() >= sonar.c.min_range and short.max() < 5.0
    assert long_.max() <= 10.0 and np.median(long_) == pytest.approx(7.5, abs=0.4)
    # The sensors' generator gave nine normals a ping, as it did before outliers existed.
    fresh = np.random.default_rng(3)
    fresh.standard_normal((pings, len(BEAMS)))
    assert sensors_rng.random() == fresh.random()


def test_a_short_false_return_appears_where_nothing_was_in_range():
    sonar = Sonar(POOL, config(noise=0.0, noise_frac=0.0, max_range=3.0,
                               short_return_prob=0.5), np.random.default_rng(0))
    r = np.array([sonar.measure((0.0, 0.0, 2.0), LEVEL)[0] for _ in range(400)])
    seen = r[np.isfinite(r)]  # ahead is 10 m: nothing, but for the false returns
    assert len(seen) / len(r) == pytest.approx(0.5, abs=0.08)
    assert seen.min() >= 0.3 and seen.max() <= 3.0


def test_the_scanning_head_steps_round_at_its_ping_rate():
    c = config(noise=0.0, noise_frac=0.0)
    sonar = Sonar(POOL, c, np.random.default_rng(0), head="scanning", loop_hz=100)
    period = 2 * c.scan_max_range / 1500.0 + c.scan_processing_s
    assert period == pytest.approx(0.03667, abs=1e-5) and c.scan_steps == 200
    scan = []
    altimeter = []
    for frame in range(1, 800):
        for rd in sonar.update(frame, (0.0, 0.0, 2.0), LEVEL):
            (scan if rd.sensor_id == SCAN_ID else altimeter).append(rd)
    assert {rd.sensor_id for rd in altimeter} == {ALTIMETER_ID}
    assert [rd.range_m for rd in altimeter] == pytest.approx([2.0] * len(altimeter))
    assert len(scan) == int(7.99 / period)  # one range a ping
    assert scan[0].t_s == pytest.approx(math.ceil(period * 100) / 100)
    bearings = [math.degrees(2 * math.atan2(rd.quaternion[3], rd.quaternion[0])) % 360
                for rd in scan]
    assert bearings[:3] == pytest.approx([0.0, 1.8, 3.6])
    assert bearings[200] == pytest.approx(0.0, abs=1e-9)  # a turn is 200 pings
    assert scan[200].t_s - scan[0].t_s == pytest.approx(200 * period, abs=0.011)
    by_bearing = {round(b, 1): rd.range_m for b, rd in zip(bearings, scan, strict=True)}
    # Ahead, the floor 2 m below at the lower edge, 12.5° down (2/sin 12.5° = 9.24 m), is
    # nearer than the wall at 10 m; starboard 5 m; at 45° the beam is 2° wide across.
    assert by_bearing[0.0] == pytest.approx(2.0 / math.sin(math.radians(12.5)), rel=1e-9)
    assert by_bearing[90.0] == pytest.approx(5.0)
    assert by_bearing[45.0] == pytest.approx(5.0 / math.cos(math.radians(44.0)), rel=1e-9)
    m = sonar.messages(mavlink.MAVLink(None), 0, scan[50:51])[0]
    assert m.orientation == mavlink.MAV_SENSOR_ROTATION_CUSTOM and m.id == SCAN_ID
    assert m.current_distance == 500 and m.max_distance == 2000
    assert m.horizontal_fov == pytest.approx(math.radians(2.0))
    assert m.vertical_fov == pytest.approx(math.radians(25.0))
    R = R_nb_flat(*m.quaternion)
    assert (R[0], R[3], R[6]) == pytest.approx((0.0, 1.0, 0.0), abs=1e-6)  # body x → starboard


@pytest.mark.parametrize("step, why", [(5.0, "in [0.9, 3.6]"), (1.7, "must divide 360")])
def test_a_vehicle_file_with_an_impossible_step_is_refused(tmp_path, step, why):
    text = DEFAULT_VEHICLE_FILE.read_text().replace("step_deg = 1.8", f"step_deg = {step}")
    (tmp_path / "v.toml").write_text(text)
    with pytest.raises(VehicleFileError, match=r"sonar\.scanning\.step_deg") as e:
        SonarConfig.load(tmp_path / "v.toml")
    assert why in str(e.value)


def test_the_scanning_heads_ranges_reach_a_station_through_the_node():
    """In lockstep, every ping of the scanning head arrives at the station as the SITL sent
    it (CUSTOM, its quaternion, its widths), and a turn covers 360° in the documented
    SonarConfig.scan_period_s (7.3 s)."""
    from autopilot.lockstep import Lockstep

    loop = Lockstep(sonar=True, sonar_head="scanning", start_pos_ned=(0.0, 0.0, 2.0))
    c = loop.sim.sonar.c
    sent = []
    send = loop.sim.board.ep.send
    loop.sim.board.ep.send = lambda m: (sent.append(m) if m.get_type() == "DISTANCE_SENSOR"
                                        else None, send(m))[1]
    loop.run(c.scan_period_s + 0.5)
    got = [m for m in loop.received if m.get_type() == "DISTANCE_SENSOR"]
    fields = ("time_boot_ms", "min_distance", "max_distance", "current_distance", "type", "id",
              "orientation", "horizontal_fov", "vertical_fov", "quaternion")
    assert len(got) == len(sent) > c.scan_steps
    def values(m) -> list:  # as the wire carries them: the floats in float32
        return [np.float32(v).tolist() for v in (getattr(m, f) for f in fields)]

    assert [values(m) for m in got] == [values(m) for m in sent]
    scan = [m for m in got if m.orientation == mavlink.MAV_SENSOR_ROTATION_CUSTOM]
    assert {m.id for m in got if m not in scan} == {ALTIMETER_ID}
    bearings = [math.degrees(2 * math.atan2(m.quaternion[3], m.quaternion[0])) % 360
                for m in scan]
    turn = scan[c.scan_steps - 1].time_boot_ms - scan[0].time_boot_ms
    assert sorted(round(b / 1.8) for b in bearings[:c.scan_steps]) == list(range(200))
    # From the first ping to the last of the turn: 199 ping periods, to a frame.
    assert turn / 1000 == pytest.approx(c.scan_period_s * 199 / 200, abs=0.011)
    assert c.scan_period_s == pytest.approx(7.33, abs=0.01)


@pytest.mark.parametrize("args, head", [([], "fixed"), (["--sonar", "scanning"], "scanning"),
                                        (["--sonar", "fixed"], "fixed")])
def test_rov_sitl_chooses_the_sonar_head(monkeypatch, args, head):
    import sitl.sim
    from autopilot.cli import main

    class Built(Exception):
        pass

    def simulation(endpoint, config, **_):
        raise Built(config.sonar_head)

    monkeypatch.setattr(sitl.sim, "Simulation", simulation)
    with pytest.raises(Built, match=f"^{head}$"):
        main(["sitl", *args, "--truth", "none", "--board-link", "udpout:127.0.0.1:9"])
