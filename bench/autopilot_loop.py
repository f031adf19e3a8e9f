"""Cost of the onboard loop, and the closed-loop speed of SITL + autopilot in lockstep.

Prints:

- ``frame_us_median``, ``frame_us_p99``  one board frame through the autopilot: decode the
  frame, estimator step, controller step, encode the motor command, telemetry (µs);
- ``imu_to_command_us_p99``  from the frame's RAW_IMU in the link to its ROV_MOTOR_COMMAND
  sent (µs): what the frame's real-time contract keeps short by sending the command before the
  telemetry and the parameter file;
- ``closed_loop_rtf``  simulated seconds per wall second of SITL + autopilot over in-memory
  links, at the 100 Hz board rate. A ground station beats once a second (or the vehicle would
  surface) and its link is drained, but what it receives is not decoded: that is the GCS's
  work, not the closed loop's.

The vehicle dives to 2 m in ALT_HOLD with LQ and holds it, with every telemetry stream on.
Run: ``.venv/bin/python bench/autopilot_loop.py``.
"""

from __future__ import annotations

import statistics
import time

from autopilot.lockstep import Lockstep
from rovlink.protocol import mavlink


def main(seconds: float = 30.0) -> None:
    loop = Lockstep(gcs_log=False, seed=2)
    loop.run(2.0)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, ctl_type=1)
    loop.ap.refi.refs.depth = 2.0
    ap, sim = loop.ap, loop.sim
    gcs_link = loop.gcs.transport
    frame_us, command_us = [], []
    send_command = ap.board.send_values

    def timed_send(*values):
        command_us.append((time.perf_counter() - t0) * 1e6)
        return send_command(*values)

    ap.board.send_values = timed_send
    frames = round(seconds * sim.config.loop_hz)
    wall = time.perf_counter()
    for _ in range(frames):
        sim.step()
        ap.process_gcs()
        t0 = time.perf_counter()
        ap.process_board()
        frame_us.append((time.perf_counter() - t0) * 1e6)
        gcs_link.read()  # drained, not decoded (see the module docstring)
        if sim.steps % 100 == 0:  # the GCS's heartbeat
            loop.gcs.send(loop.gcs.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, 8, 0, 0, 4))
    wall = time.perf_counter() - wall
    frame_us.sort()
    print(f"frame_us_median={statistics.median(frame_us):.1f}")
    print(f"frame_us_p99={frame_us[int(0.99 * len(frame_us))]:.1f}")
    command_us.sort()
    print(f"imu_to_command_us_p99={command_us[int(0.99 * len(command_us))]:.1f}")
    print(f"closed_loop_rtf={seconds / wall:.1f}")
    print(f"depth_m={sim.truth().pos_ned[2]:.2f}")


if __name__ == "__main__":
    main()
