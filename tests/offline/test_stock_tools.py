"""pymavlink's own log tools read our tlogs right: mavflightmodes.py and mavgraph.py name the
modes as `rov report` does (ArduSub's table, which pymavlink uses for any submarine), and
mavlogdump.py gives the depth `rov report` gives.  The commands are the README's."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from autopilot.lockstep import Lockstep
from logtools import dive_data
from rovlink.protocol import mavlink

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

BIN = Path(sys.executable).parent
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _tool(name: str, *args: str, cwd: Path) -> str:
    """Run one of pymavlink's scripts as a user would; return what it printed."""
    script = BIN / name
    assert script.exists(), f"{name} not beside {sys.executable}: pymavlink installs it"
    out = subprocess.run([sys.executable, str(script), *args], cwd=cwd, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, f"{name} failed:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}"
    return out.stdout


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """A tlog as `rov autopilot --tlog` writes it: 3 s MANUAL (disarmed), 5 s ALT_HOLD (LQ)
    diving to 1 m, 3 s SURFACE, 3 s STABILIZE, 3 s MANUAL."""
    path = tmp_path_factory.mktemp("stock") / "flight.tlog"
    loop = Lockstep(gcs_log=False, tlog=path)
    loop.run(3.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, ctl_type=1)
    loop.gcs.send(loop.gcs.mav.rov_lq_ref_encode(1, 1, math.nan, math.nan, 1.0, 0, 0, 0, 0))
    loop.run(5.0)
    for mode in (mavlink.ROV_MODE_SURFACE, mavlink.ROV_MODE_STABILIZE, mavlink.ROV_MODE_MANUAL):
        loop.ap.set_mode(mode)
        loop.run(3.0)
    loop.close()
    return path


def test_mavflightmodes_names_the_modes_as_rov_report_does(flight):
    out = _tool("mavflightmodes.py", str(flight), cwd=flight.parent)
    table = out.split("Time per mode:", 1)[1]
    stock = {name: int(h) * 3600 + int(m) * 60 + int(s)
             for name, h, m, s in re.findall(r"^(\w+)\s+(\d+):(\d\d):(\d\d)", table, re.M)}
    ours: dict[str, float] = {}
    for name, seconds in dive_data.extract(flight).time_in_modes().items():
        if name != "armed":  # "ALT_HOLD LQ" is ALT_HOLD to a stock tool
            base = name.split()[0]
            ours[base] = ours.get(base, 0.0) + seconds
    assert set(stock) == set(ours) == {"MANUAL", "ALT_HOLD", "SURFACE", "STABILIZE"}
    for name, seconds in ours.items():  # heartbeats come once a second: whole seconds there
        assert abs(stock[name] - seconds) <= 1.5, (name, stock[name], seconds)


def test_mavlogdump_gives_the_depth_rov_report_gives(flight):
    out = _tool("mavlogdump.py", "--types", "LOCAL_POSITION_NED", "--format", "json",
                str(flight), cwd=flight.parent)
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert len(rows) > 100
    d = dive_data.extract(flight)
    t = np.array([r["meta"]["timestamp"] for r in rows]) - d.start_unix_s
    z = np.array([r["data"]["z"] for r in rows])
    ours = np.interp(t, d.depth.t, d.depth.v)
    assert z.max() > 0.9, "the dive to 1 m is in the dump"
    np.testing.assert_allclose(z, ours, atol=0.01)  # the same estimate, 10 ms apart at most


def test_mavgraph_draws_the_depth_over_the_mode_bands(flight, tmp_path):
    png = tmp_path / "depth.png"
    _tool("mavgraph.py", "--flightmode", "apm", "--output", str(png), str(flight),
          "LOCAL_POSITION_NED.z", cwd=tmp_path)
    data = png.read_bytes()
    assert data[:8] == PNG_SIGNATURE and len(data) > 10_000
