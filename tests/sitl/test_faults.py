"""Every fault is visible in what the board sends."""

import numpy as np
import pytest

from sitl.faults import FaultError


def mean(frames, kind, field):
    return np.mean([np.asarray(getattr(m, field), float) for m in frames if m.get_type() == kind],
                   axis=0)


def baseline_and_faulted(harness, name, seconds=1.0, **kw):
    h = harness(seed=5, start_pos_ned=(0.0, 0.0, 2.0))
    before = h.run(seconds)
    h.sim.faults.inject(name, **kw)
    after = h.run(seconds)
    return h, before, after


def test_leak(harness):
    _, before, after = baseline_and_faulted(harness, "leak")
    assert mean(before, "ROV_BOARD_ANALOG", "leak") < 100 < mean(after, "ROV_BOARD_ANALOG", "leak")


def test_magnetometer_burst(harness):
    _, before, after = baseline_and_faulted(harness, "mag_burst", value=30.0, duration_s=0.5)
    b = np.array([mean(before, "RAW_IMU", f) for f in ("xmag", "ymag", "zmag")])
    a = np.array([mean(after[:50], "RAW_IMU", f) for f in ("xmag", "ymag", "zmag")])
    assert np.linalg.norm(a - b) / 10.9 == pytest.approx(30.0, rel=0.1)
    imu = [m for m in after if m.get_type() == "RAW_IMU"]
    assert len(imu) == 100
    tail = np.array([mean(imu[-40:], "RAW_IMU", f) for f in ("xmag", "ymag", "zmag")])
    assert np.linalg.norm(tail - b) / 10.9 < 2.0  # over after 0.5 s


def test_accelerometer_spikes(harness):
    _, before, after = baseline_and_faulted(harness, "acc_spike", value=20.0)
    spread = lambda frames: np.std([m.xacc for m in frames if m.get_type() == "RAW_IMU"])  # noqa: E731
    assert spread(after) > 10 * spread(before)


@pytest.mark.parametrize("name", ["pressure_stuck", "pressure_open"])
def test_pressure_faults(harness, name):
    h = harness(seed=2, start_pos_ned=(0.0, 0.0, 3.0))
    h.sim.faults.inject(name, index=0)
    frames = h.run(3.0, codes=(127, 127, 127, 84, 84))  # rising fast
    p0 = [m.pressure[0] for m in frames if m.get_type() == "ROV_BOARD_ANALOG"]
    p1 = [m.pressure[1] for m in frames if m.get_type() == "ROV_BOARD_ANALOG"]
    assert p1[0] - p1[-1] > 10  # the healthy channel sees the ascent
    assert (len(set(p0)) == 1) if name == "pressure_stuck" else (max(p0) == 0)


def test_dead_motor(harness):
    h = harness(start_pos_ned=(0.0, 0.0, 2.0))
    h.sim.faults.inject("motor_dead", index=0)
    h.run(3.0, codes=(255, 127, 127, 127, 127))
    assert abs(h.sim.truth().nu[0]) < 0.01


def test_battery_drop(harness):
    _, before, after = baseline_and_faulted(harness, "battery_drop", index=2, value=6.0)
    drop_counts = mean(before, "ROV_BOARD_ANALOG", "battery") - mean(after, "ROV_BOARD_ANALOG",
                                                                      "battery")
    assert drop_counts[2] == pytest.approx(6.0 / 6.0 / 5.0 * 1023, rel=0.1)
    assert abs(drop_counts[0]) < 3


def test_link_drops(harness):
    h = harness()
    h.run(0.5)
    h.sim.faults.inject("link_tx_drop", duration_s=0.5)
    assert h.run(0.5) == []  # the board sends nothing
    assert len(h.run(0.5)) > 0  # and resumes
    h.sim.faults.inject("link_rx_drop", duration_s=1.0)
    h.run(1.0)
    assert h.sim.board.tripped  # it heard nothing for 20 loops


def imu_si(frames, field_prefix, lsb):
    """RAW_IMU counts of one sensor (``"acc"``, ``"gyro"``) as an (n, 3) array in SI."""
    return np.array([[getattr(m, f"{ax}{field_prefix}") for ax in "xyz"]
                     for m in frames if m.get_type() == "RAW_IMU"], float) / lsb


def test_accelerometer_saturation_clips_at_the_full_scale_and_hides_gravity(harness):
    from rovcore.params import ParamRegistry

    lsb = ParamRegistry()["IMU_ACC_LSB_G"]  # counts per g: 8192, so 32767 is 4 g
    _, before, after = baseline_and_faulted(harness, "acc_saturation", value=6.0)
    acc_before, acc_after = imu_si(before, "acc", lsb), imu_si(after, "acc", lsb)
    assert np.abs(acc_before).max() < 1.5  # about 1 g on z at rest
    assert set(np.round(np.abs(acc_after).ravel(), 3)) == {round(32767 / lsb, 3), 4.0}
    assert abs(acc_after[:, 2].mean()) < 0.5  # the -1 g of gravity is lost in the rails


def test_vibration_is_band_limited_noise_of_the_rms_asked(harness):
    from sitl.faults import VIBRATION_BAND_HZ, VIBRATION_GYRO_PER_ACC, VIBRATION_HZ

    h = harness(seed=5, start_pos_ned=(0.0, 0.0, 2.0))
    before = h.run(1.0)
    h.sim.faults.inject("vibration", value=5.0, duration_s=20.0)
    after = h.run(20.0)
    from rovcore.params import ParamRegistry

    p = ParamRegistry()
    acc = imu_si(after, "acc", p["IMU_ACC_LSB_G"] / 9.81)
    gyro = imu_si(after, "gyro", p["IMU_GYR_LSB_DPS"] * 180 / np.pi)
    quiet = imu_si(before, "acc", p["IMU_ACC_LSB_G"] / 9.81)
    shake = acc - acc.mean(axis=0)
    assert shake.std(axis=0) == pytest.approx([5.0] * 3, rel=0.15)
    assert (gyro - gyro.mean(axis=0)).std(axis=0) == pytest.approx(
        [5.0 * VIBRATION_GYRO_PER_ACC] * 3, rel=0.15)
    assert np.linalg.norm(acc.mean(axis=0) - quiet.mean(axis=0)) < 0.3  # no net motion
    spectrum = np.abs(np.fft.rfft(shake[:, 0])) ** 2
    hz = np.fft.rfftfreq(len(shake), 1 / 100)
    in_band = np.abs(hz - VIBRATION_HZ) <= VIBRATION_BAND_HZ
    assert spectrum[in_band].sum() > 0.7 * spectrum.sum()
    assert abs(hz[np.argmax(spectrum)] - VIBRATION_HZ) < VIBRATION_BAND_HZ
    # The shaking averages out: the gyro's share integrates to a small wobble, not to a random
    # walk of the attitude: over these 20 s about 0.3° here, where a resonator that passes
    # 0 Hz gave 1.4-2.4°.
    angle_deg = np.degrees(np.cumsum(gyro - gyro.mean(axis=0), axis=0) / 100)
    assert np.abs(angle_deg).max() < 0.7


def test_a_shock_pushes_the_vehicle_and_the_accelerometer_feels_it(harness):
    h = harness(seed=5, sonar=False, start_pos_ned=(0.0, 0.0, 2.0))
    h.run(1.0)
    v0 = h.sim.truth().nu[1]
    h.sim.faults.inject("shock", value=20.0, direction=90.0)  # 0.05 s by default
    pushed = h.run(0.05)
    assert h.sim.truth().nu[1] - v0 == pytest.approx(20.0 * 0.05, rel=0.1)  # sway, m/s
    after = h.run(0.15)
    from rovcore.params import ParamRegistry

    lsb = ParamRegistry()["IMU_ACC_LSB_G"] / 9.81
    felt = imu_si(pushed, "acc", lsb)[:, 1]  # the push, less the sway drag as it speeds up
    assert len(felt) == 5 and felt[0] == pytest.approx(20.0, abs=1.0) and min(felt) > 16.0
    assert np.abs(imu_si(after, "acc", lsb)[1:, 1]).max() < 3.0  # and then only the drag
    assert "shock" not in h.sim.faults.active


def test_a_pressure_glitch_spikes_one_channel_by_the_value(harness):
    from sitl.faults import GLITCH_PROBABILITY

    h = harness(seed=3, sonar=False, start_pos_ned=(0.0, 0.0, 2.0))
    h.sim.plant.buoyancy_offset_N = h.sim.vehicle.W - h.sim.vehicle.B  # neutral: stays
    h.run(1.0)
    base = mean(h.frames, "ROV_BOARD_ANALOG", "pressure")
    h.sim.faults.inject("pressure_glitch", index=1, value=20.0)
    frames = h.run(20.0)
    p = np.array([m.pressure for m in frames if m.get_type() == "ROV_BOARD_ANALOG"], float)
    from rovcore.params import ParamRegistry

    prm = ParamRegistry()  # volts per Pa of the sensor, counts per volt of the ADC
    counts_per_kpa = ((prm["PRESS_V_FULL"] - prm["PRESS_V_ZERO"]) / prm["PRESS_P_FULL"] * 1000.0
                      * 1023.0 / prm["ADC_VREF"])
    off = np.abs(p[:, 1] - base[1])
    spikes = off > 10 * counts_per_kpa
    assert spikes.mean() == pytest.approx(GLITCH_PROBABILITY, abs=0.03)
    assert np.median(off[spikes]) == pytest.approx(20 * counts_per_kpa, abs=3)
    assert np.abs(p[:, 0] - base[0]).max() < 5  # the other channel is clean


def test_a_weak_thruster_gives_its_fraction_of_the_thrust(harness):
    def surge_after(fault):
        h = harness(seed=1, sonar=False, start_pos_ned=(0.0, 0.0, 2.0))
        if fault:
            h.sim.faults.inject("thruster_weak", index=0, value=0.25)
        h.run(0.5, codes=(200, 127, 127, 127, 127))
        return h.sim.plant.thrust_N()[0]

    # not exactly a quarter: the weaker motor draws less, so the packs sag less
    assert surge_after(True) == pytest.approx(0.25 * surge_after(False), rel=0.02)


def test_a_reversed_thruster_pushes_the_other_way(harness):
    h = harness(seed=1, sonar=False, start_pos_ned=(0.0, 0.0, 2.0))
    h.sim.faults.inject("thruster_reversed", index=0)
    h.run(3.0, codes=(200, 127, 127, 127, 127))  # full ahead...
    assert h.sim.truth().nu[0] < -0.1  # ...goes astern


def test_a_kidnap_moves_the_vehicle_once_without_the_imu_seeing_it(harness):
    h = harness(seed=5, sonar=False, start_pos_ned=(1.0, 0.0, 2.0))
    h.run(0.5)
    t0 = h.sim.truth()
    h.sim.faults.inject("kidnap", value=2.0, direction=90.0)  # 2 m east
    frames = h.run(0.5)
    t1 = h.sim.truth()
    assert t1.pos_ned[1] - t0.pos_ned[1] == pytest.approx(2.0, abs=0.01)
    assert t1.pos_ned[0] == pytest.approx(t0.pos_ned[0], abs=0.01)
    assert "kidnap" not in h.sim.faults.active  # done once
    from rovcore.params import ParamRegistry

    acc = imu_si(frames, "acc", ParamRegistry()["IMU_ACC_LSB_G"] / 9.81)
    assert np.abs(acc[:, :2]).max() < 0.5  # nothing to feel


def test_a_name_cut_at_16_characters_on_the_wire_is_known(harness):
    """ROV_SIM_FAULT.fault is char[16]: ``thruster_reversed`` travels as ``thruster_reverse``,
    and the SITL answers for the whole name."""
    from rovlink.endpoint import Endpoint
    from rovlink.links import MemoryTransport
    from sitl.faults import NAMES, WIRE_CHARS, by_wire_name

    assert len({n[:WIRE_CHARS] for n in NAMES}) == len(NAMES)  # the cut names are unique
    assert by_wire_name("thruster_reverse") == "thruster_reversed"
    assert by_wire_name("thruster_rever") is None
    sim = harness(seed=1, sonar=False).sim
    a, b = MemoryTransport.pair()
    gcs = Endpoint(a, 255, 190)
    gcs.send(gcs.mav.rov_sim_fault_encode(b"thruster_reversed", 2, 0.0, 0.0, 0.0))
    (msg,) = Endpoint(b, 1, 1).recv()
    assert msg.fault == "thruster_reverse"
    ok, text = sim.handle_control(msg)
    assert ok and text == "injected thruster_reversed 2"
    assert sim.faults.get("thruster_reversed").index == 2


def test_a_shock_is_short():
    from sitl.faults import Faults

    faults = Faults()
    with pytest.raises(FaultError, match="shock: lasts at most 1 s"):
        faults.inject("shock", value=10.0, duration_s=5.0)
    faults.inject("shock", value=10.0)
    assert faults.active["shock"].until_s == pytest.approx(0.05)


def test_unknown_fault_is_refused_with_the_list():
    from sitl.faults import Faults

    with pytest.raises(FaultError, match="faults are leak"):
        Faults().inject("gremlins")


@pytest.mark.parametrize("kw, words", [
    (dict(name="motor_dead", index=5), "bad index 5, use 0..4"),
    (dict(name="battery_drop", index=1), "needs a value"),
    (dict(name="current", value=float("nan")), "bad value nan"),
    (dict(name="buoyancy", value=500.0), "use -200..200"),
    (dict(name="link_tx_drop", index=2), "takes no index"),
])
def test_bad_index_or_value_is_refused_and_nothing_is_injected(kw, words):
    from sitl.faults import Faults

    faults = Faults()
    with pytest.raises(FaultError, match=words):
        faults.inject(**kw)
    assert faults.active == {}


def test_every_fault_is_in_the_docstring_table():
    import sitl.faults

    for name in sitl.faults.NAMES:
        assert f"``{name}``" in sitl.faults.__doc__


def test_leak_zero_clears_the_leak():
    from sitl.faults import Faults

    faults = Faults()
    faults.inject("leak", value=1)
    faults.inject("leak", value=0)
    assert "leak" not in faults.active


def test_buoyancy_loss_sinks_an_uncontrolled_vehicle(harness):
    """Motors stopped: the vehicle, ballasted 1.96 N light, rises; 10 N less buoyancy in g(η)
    and it sinks instead."""
    h = harness(seed=1, sonar=False, start_pos_ned=(0.0, 0.0, 1.5))
    h.run(5.0)
    rose = 1.5 - h.sim.truth().pos_ned[2]
    h.sim.faults.inject("buoyancy", value=-10.0)
    start = h.sim.truth().pos_ned[2]
    h.run(5.0)
    sank = h.sim.truth().pos_ned[2] - start
    assert rose > 0.05 and sank > 0.3, f"rose {rose:.3f} m, then sank {sank:.3f} m"
    assert h.sim.plant.buoyancy_offset_N == pytest.approx(-10.0)
    h.sim.faults.clear("buoyancy")
    h.run(0.1)
    assert h.sim.plant.buoyancy_offset_N == 0.0  # what it was before


def test_a_current_carries_the_vehicle_along_and_clearing_restores_the_old_one(harness):
    h = harness(seed=1, sonar=False, start_pos_ned=(0.0, 0.0, 2.0), current_ned=(0.05, 0, 0))
    h.sim.plant.buoyancy_offset_N = h.sim.vehicle.W - h.sim.vehicle.B  # neutral: stays at 2 m
    h.sim.faults.inject("current", value=0.3, direction=90.0)  # 0.3 m/s towards the east
    h.run(15.0)  # 4.5 m at most: the wall is 6 m east
    t = h.sim.truth()
    assert h.sim.plant.current_ned == pytest.approx((0.0, 0.3, 0.0), abs=1e-12)
    assert t.vel_ned[1] == pytest.approx(0.3, abs=0.03) and abs(t.vel_ned[0]) < 0.03
    assert t.pos_ned[1] > 3.0, f"drifted only {t.pos_ned[1]:.2f} m east"
    h.sim.faults.clear("current")
    h.run(0.1)
    assert h.sim.plant.current_ned == (0.05, 0.0, 0.0)


def test_the_depth_controller_compensates_a_buoyancy_loss():
    """ALT_HOLD (LQ) at 2 m: losing 15 N of buoyancy pulls the vehicle down, and the depth
    controller brings it back and holds it."""
    from rovtest.autotest import AutoTest

    t = AutoTest(seed=4)
    t.run(2.0)
    t.arm()
    assert t.hold_with(1) == 0  # LQ, ACCEPTED
    t.dive_to(2.0)
    t.wait_depth(2.0, tol=0.05, hold_s=2.0, timeout_s=20.0)
    t.sim.faults.inject("buoyancy", value=-15.0)
    deepest = 0.0

    def deeper():
        nonlocal deepest
        deepest = max(deepest, t.truth_depth())
        return False

    with pytest.raises(AssertionError):  # watch it for 3 s: the disturbance is felt
        t.wait(deeper, 3.0, "nothing")
    assert deepest > 2.02, f"the buoyancy loss moved the vehicle only to {deepest:.3f} m"
    t.wait_depth(2.0, tol=0.05, hold_s=5.0, timeout_s=30.0)


def test_a_rov_sim_fault_from_before_the_direction_field_still_decodes():
    """``direction`` is a MAVLink 2 extension: the CRC seed is as before and an old frame
    (sent by the bindings before it, leak for 0 s) decodes with direction 0."""
    from rovlink.endpoint import Endpoint
    from rovlink.links import MemoryTransport
    from rovlink.protocol import mavlink

    assert mavlink.MAVLink_rov_sim_fault_message.crc_extra == 201  # as before the extension
    old = bytes.fromhex("fd0c000000019eb6b3000000803f000000006c65616b0eb2")
    a, b = MemoryTransport.pair()
    a.write(old)
    (msg,) = Endpoint(b, 1, 1).recv()
    assert (msg.fault, msg.value, msg.duration, msg.direction) == ("leak", 1.0, 0.0, 0.0)
