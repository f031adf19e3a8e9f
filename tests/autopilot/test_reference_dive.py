"""The reference dive: a lockstep dive through every mode, pinned to the bit.

A refactoring of the node (modes as classes, one rule in one place) must not change what the
vehicle does. This dive flies MANUAL on the sticks, STABILIZE, ALT_HOLD with the decentralized
controller, a switch to the LQ in flight, a turn, MANUAL again and SURFACE; every
frame's motor codes and estimate are hashed, and every 20th frame is kept in
``reference_dive.npz`` so that a change says how far it moved them.

Where a change is meant to move the numbers, re-baseline in a commit of its own, saying the
largest difference printed: ``ROV_REBASELINE=1 pytest tests/autopilot/test_reference_dive.py``.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numpy as np

from autopilot.lockstep import Lockstep
from rovlink.protocol import mavlink

PINNED = Path(__file__).with_name("reference_dive.npz")
KEEP_EVERY = 20  #: frames: the kept rows (all of them are hashed)


def _row(loop: Lockstep) -> list[float]:
    e = loop.ap.est
    return [float(c) for c in loop.ap.out.codes] + [
        e.roll_rad, e.pitch_rad, e.yaw_rad, e.p_rad_s, e.q_rad_s, e.r_rad_s, e.depth_m,
        e.depth_rate_m_s, e.surge_m_s, e.roll_sd_rad, e.depth_sd_m, float(loop.ap.refi.mode)]


def fly_reference_dive() -> np.ndarray:
    """Fly the dive (module docstring); one row a frame: 5 codes, the estimate, the mode."""
    loop = Lockstep(gcs_log=False, seed=11)
    gcs, rows = loop.gcs, []

    def run(seconds: float, sticks=None) -> None:
        for _ in range(round(seconds * loop.sim.config.loop_hz)):
            if sticks is not None and len(rows) % 10 == 0:  # 10 Hz, as a station sends
                gcs.send(gcs.mav.manual_control_encode(1, *sticks, 0))
            loop.step()
            rows.append(_row(loop))

    def mode(number: int) -> None:
        loop.send_command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                          number)

    def ctl_type(value: float) -> None:
        gcs.send(gcs.mav.param_set_encode(1, 1, b"CTL_TYPE", value,
                                          mavlink.MAV_PARAM_TYPE_REAL32))

    run(1.0)
    loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
    run(2.5)
    ctl_type(0.0)
    loop.send_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    run(3.0, sticks=(300, 0, 300, 200))  # MANUAL: forward, down, turning
    mode(mavlink.ROV_MODE_STABILIZE)
    run(5.0, sticks=(0, 200, 350, 0))
    mode(mavlink.ROV_MODE_ALT_HOLD)
    gcs.send(gcs.mav.rov_dec_ref_encode(1, 1, 0, 0.0, 0.5, 0, 0, 0, 0, 0, 1.5))
    run(8.0)
    ctl_type(1.0)  # the LQ takes over in flight
    gcs.send(gcs.mav.rov_lq_ref_encode(1, 1, math.nan, math.nan, 2.0, 0.0, math.radians(90),
                                       0, 0))
    run(10.0)
    mode(mavlink.ROV_MODE_MANUAL)
    run(2.0, sticks=(0, 0, 500, 0))
    mode(mavlink.ROV_MODE_ALT_HOLD)
    run(3.0, sticks=(0, 0, 500, 0))
    loop.send_command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)  # SURFACE
    run(10.0)
    loop.close()
    return np.array(rows, dtype=np.float64)


def _digest(rows: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(rows).tobytes()).hexdigest()


def test_the_reference_dive_is_bit_identical():
    rows = fly_reference_dive()
    modes = set(rows[:, -1].astype(int))
    assert modes == {mavlink.ROV_MODE_MANUAL, mavlink.ROV_MODE_STABILIZE,
                     mavlink.ROV_MODE_ALT_HOLD, mavlink.ROV_MODE_SURFACE}  # each was flown
    if os.environ.get("ROV_REBASELINE"):
        np.savez_compressed(PINNED, kept=rows[::KEEP_EVERY], digest=_digest(rows))
    pinned = np.load(PINNED)
    kept = rows[::KEEP_EVERY]
    assert kept.shape == pinned["kept"].shape, (kept.shape, pinned["kept"].shape)
    worst = np.nanmax(np.abs(kept - pinned["kept"]), axis=0)
    assert _digest(rows) == str(pinned["digest"]), f"largest difference per column: {worst}"
