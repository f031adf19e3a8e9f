"""`rov gcs` and `rov demo` end on Ctrl+C (SIGINT) and SIGTERM, and the demo takes every process
it started with it.  Real processes, offscreen; generous deadlines, since a loaded 2-core
machine takes seconds to start a Qt station."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rovtest.signals import default_sigint

from rovlink.endpoint import Endpoint
from rovlink.links import UdpTransport

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

ROV = [sys.executable, "-m", "autopilot.cli"]
ENV = dict(os.environ, QT_QPA_PLATFORM="offscreen", SDL_VIDEODRIVER="dummy")


def _until(condition, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"no {what} within {timeout_s} s"
        time.sleep(0.05)  # polling a process or a socket: there is nothing to wait on


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_rov_gcs_ends_on_a_signal(sig):
    """The station is up when its heartbeat reaches the vehicle it sends to; then a signal
    ends it, with exit code 0."""
    vehicle = Endpoint(UdpTransport("127.0.0.1", 0, listen=True), 1, 1)
    port = vehicle.transport.local_address[1]
    gcs = subprocess.Popen(ROV + ["gcs", "--connect", f"udpout:127.0.0.1:{port}",
                                  "--no-gamepad"], env=ENV, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, preexec_fn=default_sigint)
    try:
        heard = []
        _until(lambda: heard.extend(m for m in vehicle.recv(0.05)
                                    if m.get_type() == "HEARTBEAT") or heard, 60,
               "heartbeat from rov gcs")
        gcs.send_signal(sig)
        assert gcs.wait(timeout=15) == 0, gcs.stdout.read()[-2000:]
    finally:
        if gcs.poll() is None:
            gcs.kill()
        vehicle.close()


# A station whose window sends itself SIGTERM at an awkward moment: WHEN is "build" (while the
# window is still being built, before Qt's loop runs) or "tlog" (while the main thread holds the
# tlog's lock, as it does for every frame it logs: a station catching up after a stall).
_AWKWARD_SIGNAL = """
import os, signal, sys
from PySide6 import QtCore
import gcs.app as station

when, tlog_path = sys.argv[1], sys.argv[2]

class SignalOnWrite:
    def __init__(self, file):
        self.file = file
    def __getattr__(self, name):
        return getattr(self.file, name)
    def write(self, data):
        n = self.file.write(data)
        os.kill(os.getpid(), signal.SIGTERM)  # its handler runs before the lock is let go
        return n

class Window(station.MainWindow):
    def __init__(self, options):
        if when == "build":
            os.kill(os.getpid(), signal.SIGTERM)
        super().__init__(options)
        if when == "tlog":
            tlog = self.link.endpoint.tlog
            tlog._file = SignalOnWrite(tlog._file)
            QtCore.QTimer.singleShot(300, lambda: tlog.write(bytes(12)))

station.MainWindow = Window
sys.exit(station.run_station(station.GcsOptions(
    connect=["udpin:127.0.0.1:0"], gamepad=False, tlog=tlog_path)))
"""


@pytest.mark.parametrize("when", ["build", "tlog"])
def test_rov_gcs_ends_on_a_signal_at_an_awkward_moment(when, tmp_path):
    """SIGTERM while the window is still being built, or while the station is inside its
    tlog's lock, ends it with exit code 0 and a whole tlog: the handler only notes the signal,
    and the loop ends at its next wake.  Before, quit() from the handler did nothing before
    the loop ran, and inside the lock it closed the window there and then: the tlog's close
    waited on that lock for ever (tests/gcs/test_stall.py hung so under two CPU hogs)."""
    tlog = tmp_path / "gcs.tlog"
    gcs = subprocess.Popen([sys.executable, "-c", _AWKWARD_SIGNAL, when, str(tlog)], env=ENV,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = gcs.communicate(timeout=60)  # a hung station fails here
        assert gcs.returncode == 0, out[-2000:]
        assert tlog.exists(), out[-2000:]
    finally:
        if gcs.poll() is None:
            gcs.kill()
            gcs.wait()


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(c) for c in path.read_text().split()] if path.exists() else []


def _udp_bound(port: int) -> bool:
    """Whether some socket of this machine is bound to UDP ``port`` (/proc/net/udp)."""
    rows = Path("/proc/net/udp").read_text().splitlines()[1:]
    return any(int(r.split()[1].split(":")[1], 16) == port for r in rows)


def _gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state == "Z"  # a zombie has ended; its parent reaps it


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_rov_demo_ends_with_every_process_it_started(sig):
    demo = subprocess.Popen(ROV + ["demo", "--vehicles", "1"], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            preexec_fn=default_sigint)
    try:
        started = []
        _until(lambda: len(started := _children(demo.pid)) >= 2 and all(
            "autopilot.cli" in Path(f"/proc/{c}/cmdline").read_text(errors="replace")
            for c in started), 60, "simulator and autopilot of rov demo")
        started = _children(demo.pid)
        # the station is up when it listens where the autopilot sends (udpin:0.0.0.0:14550)
        _until(lambda: _udp_bound(14550), 60, "the demo's station on UDP 14550")
        demo.send_signal(sig)
        demo.wait(timeout=20)
        _until(lambda: all(_gone(c) for c in started), 15, "end of the demo's processes")
    finally:
        left = set(started) | set(_children(demo.pid))  # before the kill: then they are
        if demo.poll() is None:                           # reparented, no longer its own
            demo.kill()
        for child in left:
            if not _gone(child):  # a failed run leaves no simulator or camera spinning
                os.kill(child, signal.SIGKILL)
