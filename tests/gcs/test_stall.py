"""No lost messages under a stall: ``rov gcs`` stands still for 3 s (SIGSTOP, then SIGCONT)
while the vehicle it watches loses it and surfaces; once it runs again it shows why, and its
tlog has every frame the vehicle sent.

Real processes in real time: ``rov sitl``, ``rov autopilot`` and ``rov gcs`` (offscreen, no
gamepad, ``--log`` and ``--tlog``), on free local ports.  A second ground station — this test,
system id 250, on the autopilot's second GCS link — sets ALT_HOLD and arms; the GCS failsafe
still follows the station under test alone, since only SYSID_MYGCS's (255) heartbeats count
(``autopilot/failsafe_actions.py``), and it counts only after that station was heard
(ArduSub's rule), which the station's "arm/disarm: accepted" line proves: it heard the
vehicle, so its 1 Hz heartbeat was going back.  Every wait polls with a deadline; the 3 s
stop is the stimulus, not a synchronisation.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rovtest.ports import free_udp_port

from rovlink.endpoint import Endpoint
from rovlink.links import UdpTransport
from rovlink.protocol import COMP_AUTOPILOT, COMP_GCS, mavlink
from rovlink.tlog import TlogReader

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

ROV = [sys.executable, "-m", "autopilot.cli"]
ENV = dict(os.environ, QT_QPA_PLATFORM="offscreen", SDL_VIDEODRIVER="dummy",
           SDL_AUDIODRIVER="dummy")
STALL_S = 3.0  #: longer than FS_GCS_TIMEOUT (2 s), shorter than the receive buffer (5 s)
SURFACE_REASON = "FAILSAFE GCS lost"  #: what the autopilot latches (autopilot/failsafe.py)


def _text(path: Path) -> str:
    return path.read_text(errors="replace") if path.exists() else ""


def _await_line(path: Path, since: int, words: tuple[str, ...], timeout_s: float,
                procs: list[subprocess.Popen]) -> str:
    """The first line of ``path`` after character ``since`` holding every one of ``words``."""
    deadline = time.monotonic() + timeout_s
    while True:
        for line in _text(path)[since:].splitlines():
            if all(w in line for w in words):
                return line
        ended = [p.args[3] for p in procs if p.poll() is not None]
        if time.monotonic() > deadline or ended:
            tail = "\n".join(_text(path)[since:].splitlines()[-25:])
            raise AssertionError(f"no line with {words} in {path.name} within {timeout_s} s"
                                 f"{f' (ended: {ended})' if ended else ''}; it ends:\n{tail}")
        time.sleep(0.1)  # polling a file another process writes: nothing to wait on


def _command(client: Endpoint, command: int, *params: float, timeout_s: float) -> int:
    """Send a COMMAND_LONG to vehicle 1 once a second until its COMMAND_ACK; its result."""
    deadline = time.monotonic() + timeout_s
    p = tuple(params) + (0.0,) * (7 - len(params))
    while time.monotonic() < deadline:
        client.send(client.mav.command_long_encode(1, COMP_AUTOPILOT, command, 0, *p))
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            for m in client.recv(0.1):
                if m.get_type() == "COMMAND_ACK" and m.command == command:
                    return m.result
    raise AssertionError(f"no COMMAND_ACK for command {command} within {timeout_s} s")


@pytest.fixture
def stack(tmp_path):
    """SITL, autopilot and rov gcs as processes; yields (gcs process, its --log, its --tlog,
    the second station's endpoint)."""
    board, gcs_port = free_udp_port(), free_udp_port()
    client = Endpoint(UdpTransport("127.0.0.1", 0, listen=True), 250, COMP_GCS)
    log, tlog = tmp_path / "gcs-status.log", tmp_path / "gcs.tlog"
    procs = [
        subprocess.Popen(ROV + ["gcs", "--connect", f"udpin:127.0.0.1:{gcs_port}",
                                "--no-gamepad", "--log", str(log), "--tlog", str(tlog)],
                         env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
        subprocess.Popen(ROV + ["autopilot", "--board", f"udpin:127.0.0.1:{board}",
                                "--gcs", f"udpout:127.0.0.1:{gcs_port}",
                                "--gcs", f"udpout:127.0.0.1:{client.transport.local_address[1]}"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
        subprocess.Popen(ROV + ["sitl", "--board-link", f"udpout:127.0.0.1:{board}",
                                "--truth", "none", "--depth", "1.5", "--seed", "5"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        yield procs, log, tlog, client
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGCONT)  # a stopped process cannot end
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        client.close()


def _sequence_gaps(tlog: Path) -> int:
    """Frames of the vehicle's autopilot missing from ``tlog`` by their sequence numbers."""
    gaps, last = 0, None
    for _, m in TlogReader(tlog):
        if m.get_srcSystem() != 1 or m.get_srcComponent() != COMP_AUTOPILOT:
            continue
        seq = m.get_seq()
        if last is not None:
            gaps += (seq - last - 1) % 256
        last = seq
    return gaps


def test_a_stalled_station_shows_why_the_vehicle_surfaced_and_loses_nothing(stack):
    procs, log, tlog, client = stack
    gcs = procs[0]
    _await_line(log, 0, ("vehicle 1 in MANUAL",), 90, procs)  # up, hearing the vehicle
    assert _command(client, mavlink.MAV_CMD_DO_SET_MODE,
                    mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mavlink.ROV_MODE_ALT_HOLD,
                    timeout_s=30) == mavlink.MAV_RESULT_ACCEPTED
    deadline = time.monotonic() + 30  # the estimator aligns in its first second: until then,
    while _command(client, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1,  # arming is refused
                   timeout_s=30) != mavlink.MAV_RESULT_ACCEPTED:
        assert time.monotonic() < deadline, "the vehicle would not arm"
        time.sleep(0.5)
    # the station under test saw the same answer: it hears the vehicle, and beats back
    _await_line(log, 0, ("vehicle 1", "arm/disarm: accepted"), 30, procs)
    _await_line(log, 0, ("vehicle 1 in ALT_HOLD",), 30, procs)

    stopped_at = len(_text(log))
    gcs.send_signal(signal.SIGSTOP)
    try:
        time.sleep(STALL_S)  # the stimulus: the station stands still, its heartbeats stop
    finally:
        gcs.send_signal(signal.SIGCONT)

    # after it resumes: the failsafe the vehicle announced, its mode change, and the mode
    # with the reason the vehicle latched, as the station says it
    _await_line(log, stopped_at, ("vehicle ", "CRITICAL", SURFACE_REASON), 30, procs)
    _await_line(log, stopped_at, ("vehicle ", f"mode SURFACE: {SURFACE_REASON}"), 30, procs)
    shown = _await_line(log, stopped_at, ("gcs", f"vehicle 1 in SURFACE: {SURFACE_REASON}"),
                        30, procs)
    assert "CRITICAL" in shown, shown

    gcs.send_signal(signal.SIGTERM)  # its tlog is whole once it has ended
    assert gcs.wait(timeout=30) == 0
    after = _text(log)[stopped_at:]
    assert "this station stood still" in after
    # the silence was the station's own: the vehicle was not lost, nor did it come back
    assert "LINK LOST" not in after and "heard again" not in after, after
    assert _sequence_gaps(tlog) == 0, "frames lost while the station stood still"
