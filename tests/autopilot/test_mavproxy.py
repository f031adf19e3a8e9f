"""MAVProxy drives the vehicle as a user would: `rov sitl` and `rov autopilot` as processes in
real time, MAVProxy 1.8.75 typed at through a pipe, the simulator's ground truth as the judge.

MAVProxy names a submarine's modes by ArduSub's table (pymavlink's ``mode_mapping_sub``), so
what it prints is what any stock ground station would show.  It sends no MANUAL_CONTROL: the
depth hold in ALT_HOLD is the vehicle's own doing.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from rovtest.ports import free_udp_port

from rovlink.endpoint import Endpoint
from rovlink.links import UdpTransport
from rovlink.protocol import COMP_GCS, mavlink
from rovlink.tlog import TlogReader

MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent))
pytestmark = [pytest.mark.realtime, pytest.mark.skipif(
    MAVPROXY is None, reason="MAVProxy is not installed: bash tools/run.sh test installs it")]
ROV = [sys.executable, "-m", "autopilot.cli"]
START_DEPTH_M = 1.5


class Console:
    """A MAVProxy process whose output is read line by line, and typed at through its stdin."""

    def __init__(self, master: str, cwd: Path) -> None:
        env = dict(os.environ, HOME=str(cwd))  # no user's ~/.mavinit.scr
        self.proc = subprocess.Popen([sys.executable, MAVPROXY, f"--master={master}"],
                                     cwd=cwd, env=env, stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     bufsize=1)
        self.lines: list[str] = []
        self._changed = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self._changed:
                self.lines.append(line.rstrip("\n"))
                self._changed.notify_all()

    def type(self, command: str) -> int:
        """Type ``command``; return the output position to look for its answer from."""
        with self._changed:
            mark = len(self.lines)
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return mark

    def expect(self, pattern: str, since: int, timeout_s: float) -> re.Match:
        """The first line from ``since`` on that matches ``pattern``, waiting up to
        ``timeout_s`` wall seconds for it."""
        regex, deadline = re.compile(pattern), time.monotonic() + timeout_s
        with self._changed:
            while True:
                for line in self.lines[since:]:
                    if m := regex.search(line):
                        return m
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    tail = "\n".join(self.lines[-15:])
                    raise AssertionError(f"MAVProxy never printed /{pattern}/; last lines:\n{tail}")
                self._changed.wait(left)

    def ask_until(self, command: str, pattern: str, timeout_s: float) -> re.Match:
        """Type ``command`` again every half second until its answer matches ``pattern`` (what
        an operator does with ``param show`` while a PARAM_SET is on its way)."""
        deadline = time.monotonic() + timeout_s
        while True:
            mark = self.type(command)
            try:
                return self.expect(pattern, mark, min(0.5, max(0.0, deadline - time.monotonic())))
            except AssertionError:
                if time.monotonic() >= deadline:
                    raise

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.write("exit\n")
            self.proc.stdin.flush()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()


@pytest.fixture
def vehicle(tmp_path):
    """A simulated vehicle at START_DEPTH_M with its autopilot (logging a tlog), in real time;
    yields (MAVProxy console, truth endpoint, autopilot tlog path, a function that stops all)."""
    board, gcs = free_udp_port(), free_udp_port()
    truth = Endpoint(UdpTransport("127.0.0.1", 0, listen=True), 250, COMP_GCS)
    tlog = tmp_path / "autopilot.tlog"
    children = [
        subprocess.Popen(ROV + ["autopilot", "--board", f"udpin:127.0.0.1:{board}",
                                "--gcs", f"udpout:127.0.0.1:{gcs}", "--tlog", str(tlog)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT),
        subprocess.Popen(ROV + ["sitl", "--board-link", f"udpout:127.0.0.1:{board}", "--truth",
                                f"udpout:127.0.0.1:{truth.transport.local_address[1]}",
                                "--depth", str(START_DEPTH_M), "--seed", "3"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)]
    console = Console(f"udpin:127.0.0.1:{gcs}", tmp_path)

    def stop():
        console.close()
        for child in children:
            child.terminate()
        for child in children:
            try:
                child.wait(timeout=5)
            except subprocess.TimeoutExpired:
                child.kill()

    try:
        yield console, truth, tlog, stop
    finally:
        stop()
        truth.close()


def _truth(truth: Endpoint, seconds: float, of) -> list[float]:
    """``of(ROV_STATE)`` for each of the simulator's truth messages over ``seconds`` wall s."""
    values, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        values += [of(m) for m in truth.recv(0.05) if m.get_type() == "ROV_STATE"
                   and m.source == mavlink.ROV_STATE_TRUTH]
    return values


def _true_depths(truth: Endpoint, seconds: float) -> list[float]:
    """The true depths, m, over ``seconds`` wall seconds."""
    return _truth(truth, seconds, lambda m: m.pos_ned[2])


def _true_speeds(truth: Endpoint, seconds: float) -> list[float]:
    """The true horizontal speeds, m/s, over ``seconds`` wall seconds."""
    return _truth(truth, seconds, lambda m: math.hypot(m.vel_ned[0], m.vel_ned[1]))


def _drain(truth: Endpoint) -> None:
    """Forget the truth samples queued so far (the socket kept them since the start)."""
    while truth.recv(0.0):
        pass


def test_mavproxy_switches_modes_arms_sets_parameters_and_the_vehicle_holds_depth(vehicle):
    mp, truth, tlog, stop = vehicle
    mp.expect(r"online system 1", 0, 30)
    mp.expect(r"Mode MANUAL", 0, 10)  # our MANUAL is 19, ArduSub's: named right at once

    # ALT_HOLD with MAVProxy alone, first, while the vehicle is still deep: it is buoyant and
    # rises when nothing holds it.  No sticks: the depth is held where it was armed.
    mark = mp.type("mode ALT_HOLD")
    mp.expect(r"Mode ALT_HOLD|^ALT_HOLD> ", mark, 10)
    deadline = time.monotonic() + 20
    while True:  # the estimator aligns in its first second of board frames: until then, no
        mark = mp.type("arm throttle")
        result = mp.expect(r"COMPONENT_ARM_DISARM: (\w+)", mark, 10).group(1)
        if result == "ACCEPTED" or time.monotonic() > deadline:
            break
        mp.expect(r"arming refused: estimator unhealthy", mark, 10)  # the reason, then again
    assert result == "ACCEPTED", mp.lines[-10:]
    mp.expect(r"ARMED", mark, 10)
    _true_depths(truth, 1.0)  # the hand-over from rest settles
    _drain(truth)
    depths = _true_depths(truth, 10.0)
    assert len(depths) > 300, f"{len(depths)} truth samples in 10 s"
    start = depths[0]
    worst = max(abs(d - start) for d in depths)
    assert start > 0.8, f"armed at {start:.2f} m: floating, not held (started at 1.5 m)"
    assert worst < 0.10, f"depth wandered {worst * 100:.1f} cm from {start:.2f} m in ALT_HOLD"
    mark = mp.type("disarm")
    mp.expect(r"DISARMED", mark, 10)

    for mode in ("ALT_HOLD", "SURFACE", "MANUAL", "STABILIZE"):
        mark = mp.type(f"mode {mode}")
        mp.expect(r"DO_SET_MODE: ACCEPTED", mark, 10)
        mp.expect(rf"^{mode}> |Mode {mode}$", mark, 10)  # its prompt follows the HEARTBEAT
    mark = mp.type("mode ACRO")  # ArduSub's, not ours: refused with the reason
    mp.expect(r"no mode 1: use STABILIZE ALT_HOLD SURFACE MANUAL", mark, 10)

    # TIMESYNC, in real time: MAVProxy's ping sends a request and prints the round trip of
    # the vehicle's answer (its own ts1 back), on its own clock.
    mark = mp.type("link ping")
    rtt_ms = float(mp.expect(r"ping response: ([\d.]+)ms from=1/1", mark, 10).group(1))
    assert math.isfinite(rtt_ms) and rtt_ms > 0, mp.lines[-5:]  # (how fast: not a test's)

    # Parameters: MAVProxy fetches the list first (MAVLink FTP is refused at once, then
    # PARAM_REQUEST_LIST).
    mp.expect(r"Received \d+ parameters", 0, 60)
    mp.type("param set DEC_DEPTH_KP 1.25")
    mp.ask_until("param show DEC_DEPTH_KP", r"DEC_DEPTH_KP\s+1\.25", 10)
    mark = mp.type("param set DEC_DEPTH_KP 500")
    mp.expect(r"refused: DEC_DEPTH_KP=500 out of range", mark, 10)
    mp.expect(r"Failed to set DEC_DEPTH_KP to 500", mark, 10)
    mark = mp.type("param show DEC_DEPTH_KP")
    mp.expect(r"DEC_DEPTH_KP\s+1\.25", mark, 10)
    mp.type("param set BTN3_FUNCTION 7")  # the README's remap: y to ALT_HOLD
    mp.ask_until("param show BTN3_FUNCTION", r"BTN3_FUNCTION\s+7", 10)
    mark = mp.type("param set BTN3_FUNCTION 22")
    mp.expect(r"refused: BTN3_FUNCTION=22: mount_tilt_up", mark, 10)

    # MANUAL, driven as MAVProxy's joystick module drives ArduSub: RC overrides (channel 5 is
    # forward), 10 a second while set.
    mark = mp.type("mode MANUAL")
    mp.expect(r"Mode MANUAL|^MANUAL> ", mark, 10)
    mark = mp.type("arm throttle")
    mp.expect(r"ARMED", mark, 10)
    _drain(truth)
    mp.type("rc 5 1900")
    forward = _true_speeds(truth, 4.0)
    mp.type("rc 5 0")  # released: neutral
    mark = mp.type("disarm")
    mp.expect(r"DISARMED", mark, 10)
    assert max(forward) > 0.1, f"at most {max(forward):.2f} m/s ahead on RC override"

    stop()  # the autopilot's tlog is whole once it has stopped
    kinds = {m.get_type() for _, m in TlogReader(tlog)}
    assert "MANUAL_CONTROL" not in kinds and {"COMMAND_LONG", "RC_CHANNELS_OVERRIDE"} <= kinds
