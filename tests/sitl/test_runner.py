"""Determinism, the truth channel, the lockstep runner and `rov sitl`."""

import math
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from rovcore.world import DEFAULT_WORLD
from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport, UdpTransport
from rovlink.protocol import mavlink, motor_command
from sitl.runner import LockstepRunner, TruthChannel
from sitl.sim import SimConfig, Simulation

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load


def trajectory(harness, seed):
    h = harness(seed=seed, perturb=0.2, current_ned=(0.1, 0.05, 0.0))
    frames = h.run(3.0, codes=(170, 140, 120, 160, 150))
    return [bytes(m.get_msgbuf()) for m in frames], h.sim.truth()


def test_same_seed_gives_a_bit_identical_run(harness):
    a_frames, a = trajectory(harness, 11)
    b_frames, b = trajectory(harness, 11)
    c_frames, c = trajectory(harness, 12)
    assert a_frames == b_frames and a == b
    assert a_frames != c_frames and a.pos_ned != c.pos_ned


def test_truth_message_carries_the_plant_state(harness):
    h = harness()
    h.run(1.0, codes=(160, 127, 127, 150, 150))
    t = h.sim.truth()
    msg = h.sim.truth_message(h.pilot.mav)
    assert msg.source == mavlink.ROV_STATE_TRUTH
    assert list(msg.q) == list(t.q) and list(msg.pos_ned) == list(t.pos_ned)
    assert list(msg.vel_body) == list(t.nu[:3]) and list(msg.rates) == list(t.nu[3:])


def test_the_truth_channel_carries_the_power_the_motors_draw(harness):
    """ROV_SIM_POWER beside each truth message: the motors' currents and the bus voltage they
    were drawn at, whose product is the electrical power the battery model charges for."""
    h = harness()
    h.run(1.0, codes=(160, 127, 127, 150, 150))
    a, b = MemoryTransport.pair("truth")
    truth = TruthChannel(Endpoint(a, 1, 158), every=1)
    listener = Endpoint(b, 255, 190)
    h.command((160, 127, 127, 150, 150))
    h.sim.step()
    truth.serve(h.sim)
    got = [m for m in listener.recv() if m.get_type() == "ROV_SIM_POWER"]
    assert len(got) == 1 and got[0].time_usec == round(h.sim.t_s * 1e6)
    amps, volts = list(got[0].motor_current), got[0].bus_voltage
    assert amps == pytest.approx(h.sim.motor_amps, rel=1e-6)  # float32 on the wire
    assert amps[1] == amps[2] == 0.0 and min(amps[0], amps[3], amps[4]) > 0.01  # stopped: none
    c = h.sim.battery.config
    disk_w = np.abs(h.sim.plant.thrust_N()) ** 1.5 / math.sqrt(2 * c.rho * c.disk_area)
    np.testing.assert_allclose(np.array(amps) * volts, disk_w / c.efficiency, rtol=1e-5)


def test_fault_commands_on_the_truth_channel(harness):
    h = harness()
    a, b = MemoryTransport.pair("truth")
    truth = TruthChannel(Endpoint(a, 1, 158), every=1)
    ctl = Endpoint(b, 255, 190)
    ctl.send(ctl.mav.rov_sim_fault_encode(b"leak", 0, 1.0, 0.0))
    ctl.send(ctl.mav.rov_sim_fault_encode(b"gremlins", 0, 1.0, 0.0))
    ctl.send(ctl.mav.rov_sim_fault_encode(b"motor_dead", 7, 0.0, 0.0))
    h.sim.step()
    truth.serve(h.sim)
    replies = ctl.recv()
    assert set(h.sim.faults.active) == {"leak"} and truth.refused == 2
    assert [m.get_type() for m in replies] == ["ROV_STATE", "ROV_SIM_POWER"] + ["STATUSTEXT"] * 3
    assert [(m.severity, m.text) for m in replies[2:]] == [
        (mavlink.MAV_SEVERITY_INFO, "injected leak"),
        (mavlink.MAV_SEVERITY_WARNING, "unknown fault 'gremlins'"),
        (mavlink.MAV_SEVERITY_WARNING, "motor_dead: bad index 7, use 0..4")]
    ctl.send(ctl.mav.rov_sim_fault_encode(b"current", 0, 0.5, 0.0, 90.0))
    truth.serve(h.sim)
    assert ctl.recv()[-1].text == "injected current: 0.5 m/s to 90 deg"
    ctl.send(ctl.mav.rov_sim_fault_encode(b"leak", 0, 0.0, -1.0))
    truth.serve(h.sim)
    assert set(h.sim.faults.active) == {"current"} and ctl.recv()[-1].text == "cleared leak"
    ctl.send(ctl.mav.rov_sim_fault_encode(b"all", 0, 0.0, -1.0))
    truth.serve(h.sim)
    assert not h.sim.faults.active and ctl.recv()[-1].text == "cleared all faults"


def test_garbage_and_bad_numbers_on_the_truth_channel_change_nothing(harness):
    """Noise, a NaN duration (not an order to clear) or an infinite value is refused with a
    STATUSTEXT a receiver can read (ASCII: pymavlink decodes it so), and nothing moves."""
    import random

    h = harness()
    a, b = MemoryTransport.pair()
    truth = TruthChannel(Endpoint(a, 1, 158), every=1000)
    ctl = Endpoint(b, 255, 190)
    ctl.send(ctl.mav.rov_sim_fault_encode(b"motor_dead", 2, 0.0, 0.0))
    truth.serve(h.sim)
    noise = random.Random(4)
    for _ in range(50):
        b.write(bytes(noise.randrange(256) for _ in range(noise.randrange(1, 300))))
    nan, inf = float("nan"), float("inf")
    for fault, value, duration, direction in [
            (b"motor_dead", 0.0, nan, 0.0), (b"all", 0.0, nan, 0.0),
            (b"mag_burst", -inf, 0.0, 0.0), (b"current", 1.0, 0.0, nan),
            (b"buoyancy", 1e38, 0.0, 0.0), (b"\xff\xfe", 1.0, 0.0, 0.0)]:
        ctl.send(ctl.mav.rov_sim_fault_encode(fault, 0, value, duration, direction))
    h.sim.step()
    truth.serve(h.sim)
    texts = [m.text for m in ctl.recv() if m.get_type() == "STATUSTEXT"]
    assert texts[0] == "injected motor_dead 2" and truth.refused == 6
    assert all(t.isascii() and "\ufffd" not in t for t in texts[1:6]), texts
    assert texts[6].startswith("unknown fault") and len(texts) == 7
    assert set(h.sim.faults.active) == {"motor_dead"}
    assert h.sim.plant.current_ned == (0.0, 0.0, 0.0) and h.sim.plant.buoyancy_offset_N == 0.0


def test_two_listeners_both_hear_the_truth_and_both_can_inject(harness):
    """The truth channel on udpin: each peer that said hello gets every truth message."""
    from rovlink.links import open_transport

    h = harness()
    server = UdpTransport("127.0.0.1", 0, listen=True, peer_timeout_s=5.0)
    truth = TruthChannel(Endpoint(server, 1, 158), every=1)
    port = server.local_address[1]
    a = Endpoint(open_transport(f"udpout:127.0.0.1:{port}"), 255, 190)
    b = Endpoint(open_transport(f"udpout:127.0.0.1:{port}"), 254, 190)
    try:
        a.send(a.mav.heartbeat_encode(6, 8, 0, 0, 4))  # hello
        b.send(b.mav.rov_sim_fault_encode(b"leak", 0, 1.0, 0.0))  # a fault is a hello too
        heard = {id(a): [], id(b): []}

        def both_heard(kind):
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                h.sim.step()
                truth.serve(h.sim)
                for ep in (a, b):
                    heard[id(ep)] += ep.recv(timeout_s=0.01)
                if all(any(kind(m) for m in ms) for ms in heard.values()):
                    return True
            return False

        assert both_heard(lambda m: m.get_type() == "ROV_STATE"
                          and m.source == mavlink.ROV_STATE_TRUTH)
        assert both_heard(lambda m: m.get_type() == "STATUSTEXT" and m.text == "injected leak")
        a.send(a.mav.rov_sim_fault_encode(b"motor_dead", 2, 0.0, 0.0))
        assert both_heard(lambda m: m.get_type() == "STATUSTEXT" and "motor_dead 2" in m.text)
        assert set(h.sim.faults.active) == {"leak", "motor_dead"}
        assert len(server.peers) == 2
    finally:
        for ep in (a, b, truth.endpoint):
            ep.close()


def test_a_listener_that_stops_saying_hello_is_forgotten():
    from rovlink.links import UdpTransport

    server = UdpTransport("127.0.0.1", 0, listen=True, peer_timeout_s=0.2)
    client = UdpTransport(*server.local_address, listen=False)
    try:
        client.write(b"hello")
        assert server.read(timeout_s=2.0) == b"hello"
        server.write(b"truth")
        assert client.read(timeout_s=2.0) == b"truth"
        start = time.monotonic()
        while server.peers:  # silent: forgotten after 0.2 s (the writes prune it)
            assert time.monotonic() - start < 5.0, "a silent peer was never forgotten"
            server.write(b"truth")
            client.read(timeout_s=0.05)
        assert time.monotonic() - start >= 0.2
    finally:
        server.close()
        client.close()


def test_lockstep_waits_for_each_answer_over_udp():
    """The runner integrates frame k+1 only after the command answering frame k arrived."""
    pilot_sock = UdpTransport("127.0.0.1", 0, listen=True)
    board_sock = UdpTransport(*pilot_sock.local_address, listen=False)
    sim = Simulation(Endpoint(board_sock, 1, 158), SimConfig(sonar=False))
    pilot = Endpoint(pilot_sock, 1, 1)
    answered = []

    def autopilot():
        while len(answered) < 100:
            for m in pilot.recv(timeout_s=1.0):
                if m.get_type() == "RAW_IMU":  # the end of a frame: answer it
                    answered.append(m.time_usec)
                    pilot.send(motor_command(pilot.mav, len(answered), [127] * 5, 7, 0))

    thread = threading.Thread(target=autopilot)
    thread.start()
    runner = LockstepRunner(sim, answer_timeout_s=2.0)
    runner.run(1.0)
    thread.join(timeout=10)
    pilot_sock.close()
    board_sock.close()
    assert runner.unanswered == 0 and sim.board.cmd_received == 99
    assert answered == [10_000 * k for k in range(1, 101)]
    assert not sim.board.tripped


def rov(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "autopilot.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_rov_sitl_help_explains_the_endpoints():
    out = rov("sitl", "--help")
    assert out.returncode == 0
    assert "udpout:127.0.0.1:14601" in out.stdout and "--lockstep" in out.stdout
    assert "udpin:127.0.0.1:14602" in out.stdout and "says hello" in out.stdout


def test_rov_sitl_runs_without_an_autopilot_and_refuses_bad_input(tmp_path):
    out = rov("sitl", "--lockstep", "--duration", "0.2", "--answer-timeout", "0.001",
              "--board-link", "udpout:127.0.0.1:9", "--truth", "none")
    assert out.returncode == 0, out.stderr
    l_pool = DEFAULT_WORLD.with_name("l_pool.toml")
    out = rov("sitl", "--world", str(l_pool), "--lockstep", "--duration", "0.2",
              "--answer-timeout", "0.001", "--board-link", "udpout:127.0.0.1:9", "--truth", "none")
    assert out.returncode == 0, out.stderr  # the L, its step, slope and ladder
    bad = tmp_path / "w.toml"
    bad.write_text("[pool]\ndepth = -3\n")
    out = rov("sitl", "--world", str(bad), "--duration", "0.1", "--truth", "none")
    assert out.returncode == 2 and f"{bad}:2" in out.stderr and "Traceback" not in out.stderr
    out = rov("sitl", "--board-link", "carrier-pigeon", "--duration", "0.1")
    assert out.returncode == 2 and "unknown link address" in out.stderr


def test_the_truth_channel_carries_the_lamps(harness):
    """ROV_BOARD_STATUS on the truth channel: at once when a lamp changes, and at 10 Hz."""
    h = harness()
    a, b = MemoryTransport.pair("truth")
    truth = TruthChannel(Endpoint(a, 1, 158), every=2)
    listener = Endpoint(b, 255, 190)
    h.sim.step()
    truth.serve(h.sim)
    assert [m.get_type() for m in listener.recv()] == [], "nothing due at loop 1, lamps off"
    h.command(lamps=mavlink.ROV_LAMP_2)  # the autopilot's motor command: lamp 2 on
    h.sim.step()
    truth.serve(h.sim)
    got = [m for m in listener.recv() if m.get_type() == "ROV_BOARD_STATUS"]
    assert [m.lamps for m in got] == [mavlink.ROV_LAMP_2], "a lamp change is sent at once"
    for _ in range(20):  # 0.2 s at 100 Hz: two periodic statuses, nothing else changed
        h.command(lamps=mavlink.ROV_LAMP_2)
        h.sim.step()
        truth.serve(h.sim)
    got = [m for m in listener.recv() if m.get_type() == "ROV_BOARD_STATUS"]
    assert len(got) == 2 and all(m.lamps == mavlink.ROV_LAMP_2 for m in got)
