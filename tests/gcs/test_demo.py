"""`rov demo`: two simulated vehicles, their autopilots and the ground station together."""

import os
import subprocess
import sys

from PySide6 import QtGui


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


def test_demo_without_a_display_runs_the_headless_dive():
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    out = subprocess.run([sys.executable, "-m", "autopilot.cli", "demo"], capture_output=True,
                         text=True, timeout=180, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "no display" in out.stdout and "surface" in out.stdout
