"""`rov demo`: two simulated vehicles, their autopilots and the ground station together."""

import os
import subprocess
import sys

import pytest
from PySide6 import QtGui

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load


def test_demo_with_two_vehicles_opens_the_station(tmp_path):
    png = tmp_path / "demo.png"
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    out = subprocess.run([sys.executable, "-m", "autopilot.cli", "demo", "--vehicles", "2",
                          # 10 s: room for both autopilots to start on a loaded 2-core
                          # machine (each takes about 3 s to import and bind) before it ends
                          "--screenshot", str(png), "--after", "10"],
                         capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "system 1" in out.stdout and "system 2" in out.stdout  # both autopilots started
    image = QtGui.QImage(str(png))
    assert not image.isNull() and image.width() >= 800 and image.height() >= 600


def test_demo_without_a_display_runs_the_headless_dive_and_prints_it():
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    out = subprocess.run([sys.executable, "-m", "autopilot.cli", "demo"], capture_output=True,
                         text=True, timeout=180, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "no display" in out.stdout and "surface" in out.stdout
    lines = out.stdout.splitlines()
    dive = next(ln for ln in lines if ln.startswith("hold"))
    assert 1.8 < float(dive.split()[2]) < 2.3  # at about 2 m after the dive
    assert "watchdog ok" in lines[-1]


@pytest.fixture
def wiring(monkeypatch):
    """`rov demo` with no process started: returns (the argv of each child it would start,
    what the station was given); the station returns at once."""
    import signal

    import gcs.app

    started, station = [], {}

    class FakeChild:
        def __init__(self, argv):
            started.append(argv)

        def terminate(self):
            pass

        def wait(self, timeout=None):
            return 0

    monkeypatch.setattr(subprocess, "Popen", FakeChild)
    monkeypatch.setattr(signal, "signal", lambda *args: None)  # not this test process's SIGTERM
    monkeypatch.setattr(gcs.app, "run_station",
                        lambda options, **kw: station.setdefault("options", options) and 0)
    return started, station


def test_demo_gives_each_sitl_a_truth_channel_and_the_station_its_address(wiring):
    """The wiring alone (no process started): vehicle n's SITL serves its truth on 14602 +
    10 (n - 1), and the station is told, so each tab gets its Simulation page."""
    import autopilot.demo as demo

    started, station = wiring
    assert demo.run_live_demo(vehicles=2) == 0
    sitls = [argv for argv in started if "sitl" in argv]
    truths = [argv[argv.index("--truth") + 1] for argv in sitls]
    assert truths == ["udpin:127.0.0.1:14602", "udpin:127.0.0.1:14612"]
    assert station["options"].sim_truth == truths


def test_demo_gives_vehicle_1_a_camera_and_cameras_asks_for_more(wiring):
    """The wiring alone: `rov camera --sim` on vehicle n's truth channel, as system n, for the
    first --cameras vehicles (one by default)."""
    import autopilot.demo as demo

    started, _ = wiring

    def cameras() -> list[tuple[str, str]]:
        return [(a[a.index("--truth") + 1], a[a.index("--sysid") + 1])
                for a in started if "camera" in a]

    assert demo.run_live_demo(vehicles=2) == 0
    assert cameras() == [("udpin:127.0.0.1:14602", "1")]
    started.clear()
    assert demo.run_live_demo(vehicles=3, cameras=2) == 0
    assert cameras() == [("udpin:127.0.0.1:14602", "1"), ("udpin:127.0.0.1:14612", "2")]
    started.clear()
    assert demo.run_live_demo(vehicles=2, cameras=0) == 0 and cameras() == []
