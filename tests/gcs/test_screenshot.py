"""``rov gcs --screenshot``: the real command in a subprocess, offscreen and on a real X server
(Xvfb, Qt's xcb plugin), against a synthetic vehicle streaming from this process."""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from rovtest.ports import free_udp_port

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

ROOT = Path(__file__).resolve().parents[2]
SIZE = (1280, 800)  # the window's default size


def png_size(path: Path) -> tuple[int, int]:
    """Width and height from a PNG's IHDR chunk."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    return struct.unpack(">II", data[16:24])


def distinct_colours(path: Path) -> int:
    from PySide6 import QtGui

    img = QtGui.QImage(str(path))
    seen = set()
    for y in range(0, img.height(), 7):
        for x in range(0, img.width(), 7):
            seen.add(img.pixel(x, y))
    return len(seen)


def gcs_command(*args: str) -> list[str]:
    """``rov gcs ARGS``, through rov's own dispatcher (what the console script runs)."""
    return [sys.executable, "-m", "autopilot.cli", "gcs", *args]


def run_screenshot(qtbot, env: dict, out: Path, port: int, after_s: float = 1.5):
    proc = subprocess.Popen(gcs_command("--screenshot", str(out), "--after", str(after_s),
                                        "--connect", f"udpin:127.0.0.1:{port}", "--no-gamepad"),
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        qtbot.waitUntil(lambda: proc.poll() is not None, timeout=30000)
    finally:
        if proc.poll() is None:
            proc.kill()
    stdout, stderr = proc.communicate()
    return proc.returncode, stdout, stderr


def test_screenshot_offscreen_writes_a_png_of_the_window(qtbot, make_vehicle, tmp_path):
    port = free_udp_port()
    make_vehicle(port)  # streams to the station as soon as it listens
    out = tmp_path / "shots" / "gcs.png"
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    rc, stdout, stderr = run_screenshot(qtbot, env, out, port)
    assert rc == 0, stderr
    assert "Traceback" not in stderr
    assert out.stat().st_size > 20_000
    assert png_size(out) == SIZE
    assert distinct_colours(out) > 40, "the PNG looks blank"
    assert stdout.strip() == str(out)


def test_screenshot_into_an_unwritable_place_is_a_clear_error(qtbot, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    rc, _, stderr = run_screenshot(qtbot, env, blocker / "x.png", free_udp_port(), after_s=0.2)
    assert rc != 0
    assert "cannot write" in stderr and "Traceback" not in stderr


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="needs Debian's xvfb")
def test_the_real_xcb_window_opens_under_xvfb(qtbot, make_vehicle, tmp_path):
    read_fd, write_fd = os.pipe()
    xvfb = subprocess.Popen(["Xvfb", "-displayfd", str(write_fd), "-screen", "0", "1600x1000x24",
                             "-nolisten", "tcp"], pass_fds=(write_fd,),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_fd)
    try:
        with os.fdopen(read_fd) as f:
            display = f.readline().strip()  # Xvfb writes the display number once it is ready
        assert display, "Xvfb did not start"
        port = free_udp_port()
        make_vehicle(port)
        out = tmp_path / "xcb.png"
        env = dict(os.environ, DISPLAY=f":{display}", QT_QPA_PLATFORM="xcb")
        rc, _, stderr = run_screenshot(qtbot, env, out, port)
        assert rc == 0, stderr
        assert "could not connect to display" not in stderr
        assert png_size(out) == SIZE
        assert distinct_colours(out) > 40
    finally:
        xvfb.terminate()
        xvfb.wait(10)
