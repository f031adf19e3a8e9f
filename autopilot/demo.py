"""The headless demo: a scripted dive of the whole vehicle in lockstep, printed as a table.

The simulated vehicle, the real autopilot (estimator, LQ controller, failsafes) and a
scripted ground station talk MAVLink over in-memory links: calibrate level (as an operator
does before a dive), choose the LQ controller (CTL_TYPE 1), arm, ALT_HOLD, dive to 2 m, turn
90°, hold, then SURFACE (the emergency action) until the vehicle floats.  The table shows the
ground truth and the estimate at the end of each phase.
"""

from __future__ import annotations

import math

from autopilot.lockstep import Lockstep
from rovcore.kinematics import euler_from_quat
from rovlink.protocol import mavlink, mode_name

#: (phase, seconds, what the ground station does at the start of the phase)
SCRIPT = (
    ("level", 2.5, "calibrate level"),
    ("stabilise", 3.0, "CTL_TYPE 1 (LQ), arm, ALT_HOLD"),
    ("dive to 2 m", 15.0, "depth 2 m"),
    ("turn 90 deg", 12.0, "heading 90"),
    ("hold", 5.0, ""),
    ("surface", 25.0, "SURFACE"),
)


def run_demo(seed: int = 0) -> str:
    """Run the scripted dive and return the table as text."""
    loop = Lockstep(gcs_log=False, seed=seed)
    loop.run(1.0)  # the estimator aligns
    gcs = loop.gcs
    rows = [f"{'phase':<12} {'t s':>6} {'depth m':>8} {'est m':>7} {'pitch deg':>10} "
            f"{'yaw deg':>8} {'mode':<14}"]
    for phase, seconds, action in SCRIPT:
        if action == "calibrate level":
            loop.send_command(mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 0, 0, 2)
        elif action.startswith("CTL_TYPE"):
            gcs.send(gcs.mav.param_set_encode(1, 1, b"CTL_TYPE", 1.0,
                                              mavlink.MAV_PARAM_TYPE_REAL32))
            loop.send_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            loop.send_command(mavlink.MAV_CMD_DO_SET_MODE,
                              mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                              mavlink.ROV_MODE_ALT_HOLD)
        elif action.startswith("depth"):
            gcs.send(gcs.mav.rov_lq_ref_encode(1, 1, math.nan, math.nan, 2.0, 0.0, 0.0, 0, 0))
        elif action.startswith("heading"):
            gcs.send(gcs.mav.rov_lq_ref_encode(1, 1, math.nan, math.nan, 2.0, 0.0,
                                               math.radians(90), 0, 0))
        elif action == "SURFACE":
            loop.send_command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        loop.run(seconds)
        t = loop.sim.truth()
        _, pitch, yaw = (math.degrees(a) for a in euler_from_quat(t.q))
        mode = mode_name(loop.ap.refi.mode, loop.ap.refi.controller)
        rows.append(f"{phase:<12} {loop.t:6.1f} {t.pos_ned[2]:8.2f} {loop.ap.est.depth_m:7.2f} "
                    f"{pitch:10.1f} {yaw:8.1f} {mode:<14}")
    board = loop.sim.board
    rows.append(f"autopilot: {loop.ap.counters.frames} frames, armed={loop.ap.armed}; board: "
                f"{board.cmd_received} commands, {board.cmd_dropped} dropped, watchdog "
                f"{'tripped' if board.tripped else 'ok'}")
    return "\n".join(rows)


def run_live_demo(vehicles: int = 1, seed: int = 0, screenshot: str | None = None,
                  after_s: float = 5.0, cameras: int = 1) -> int:
    """Start ``vehicles`` simulated vehicles and their autopilots as processes, in real time,
    and open the ground station on them; stop the processes when it closes.

    Vehicle n's board link is UDP port 14601 + 10 (n - 1) and its SITL's truth channel the
    next port (14602 for vehicle 1, ``rov sitl``'s default), which the station is given, so
    each tab has a Simulation page for faults (``rov sitl-fault --truth`` reaches it too).
    The first ``cameras`` vehicles also get a simulated bow camera (``rov camera --sim``, its
    own process) streaming H.264/RTP to 127.0.0.1:5600 + 2 (n - 1).

    Returns the ground station's exit code.
    """
    import signal
    import subprocess
    import sys

    rov = [sys.executable, "-m", "autopilot.cli"]
    children = []
    truths = []  # each SITL's truth channel, for the station's Simulation page
    # SIGTERM before the station is up (it takes over SIGINT and SIGTERM while it runs) ends
    # the demo through `finally`, so no simulator or autopilot is left behind.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))
    try:
        for sysid in range(1, vehicles + 1):
            port = 14601 + 10 * (sysid - 1)  # vehicle 1 on the defaults, the others beside
            truths.append(f"udpin:127.0.0.1:{port + 1}")  # 14602 for vehicle 1, as rov sitl's
            children.append(subprocess.Popen(rov + [
                "autopilot", "--board", f"udpin:127.0.0.1:{port}", "--sysid", str(sysid)]))
            children.append(subprocess.Popen(rov + [
                "sitl", "--board-link", f"udpout:127.0.0.1:{port}", "--truth", truths[-1],
                "--sysid", str(sysid), "--seed", str(seed + sysid)]))
            if sysid <= cameras:
                children.append(subprocess.Popen(rov + [
                    "camera", "--sim", "--truth", truths[-1], "--sysid", str(sysid),
                    "--seed", str(seed + sysid)]))
        print(f"rov demo: {vehicles} simulated vehicle(s) with autopilots, "
              f"{min(cameras, vehicles)} with a camera; opening the GCS")
        from gcs.app import GcsOptions, run_station

        return run_station(GcsOptions(vehicles=list(range(1, vehicles + 1)), sim_truth=truths),
                           screenshot=screenshot, after_s=after_s)
    finally:
        for child in children:
            child.terminate()
        for child in children:
            try:
                child.wait(timeout=5)
            except subprocess.TimeoutExpired:
                child.kill()
