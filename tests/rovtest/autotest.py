"""The whole vehicle in lockstep: SITL + autopilot + a test GCS, in the style of ArduPilot's
autotest (``Tools/autotest/ardusub.py``): small domain helpers that wait in *simulated* time with
an explicit tolerance and timeout, and fail saying what was expected and what was seen.

    t = AutoTest()
    t.arm()
    t.set_mode(STABILIZE_LQ)
    t.dive_to(2.0)                               # sets the reference, waits until within 10 cm
    t.wait_depth(2.0, tol=0.05, hold_s=10, timeout_s=30)
    t.stop_heartbeats()
    t.wait(lambda: t.truth_depth() < 0.2, timeout_s=60, what="surfaced")
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from autopilot.lockstep import Lockstep
from rovlink.kinematics import euler_from_quat
from rovlink.protocol import mavlink


class Timeout(AssertionError):
    """A wait ran out of simulated time; the message says what was expected and seen."""


class AutoTest(Lockstep):
    """SITL, autopilot and a GCS endpoint over in-memory links, with waits and GCS actions.

    Parameters
    ----------
    params : ParamRegistry, optional
    sim_config : keyword arguments for :class:`sitl.sim.SimConfig`.
    """

    def __init__(self, params=None, **sim_config) -> None:
        super().__init__(params, **sim_config)
        self.step()

    def wait(self, condition: Callable[[], bool], timeout_s: float, what: str,
             seen: Callable[[], object] | None = None) -> float:
        """Step until ``condition()`` holds; return the simulated time it took.

        Raises
        ------
        Timeout
            After ``timeout_s`` simulated seconds, saying ``what`` was expected and what was seen.
        """
        start = self.t
        while not condition():
            if self.t - start > timeout_s:
                got = f"; saw {seen()}" if seen else ""
                raise Timeout(f"expected {what} within {timeout_s:g} s{got}")
            self.step()
        return self.t - start

    def clear(self) -> None:
        """Forget the messages received so far."""
        self.received.clear()

    # ---- GCS actions -----------------------------------------------------------------------

    def command(self, command: int, *params: float) -> int:
        """Send a COMMAND_LONG and wait for its COMMAND_ACK; return the result."""
        p = list(params) + [0.0] * (7 - len(params))
        self.clear()
        self.gcs.send(self.gcs.mav.command_long_encode(1, 1, command, 0, *p))
        self.wait(lambda: any(m.get_type() == "COMMAND_ACK" and m.command == command
                              for m in self.received), 1.0, f"COMMAND_ACK for {command}")
        ack = next(m for m in self.received if m.get_type() == "COMMAND_ACK")
        return ack.result

    def arm(self) -> None:
        """Arm, and fail if it is refused."""
        result = self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert result == mavlink.MAV_RESULT_ACCEPTED, f"arming refused: {self.statustexts[-3:]}"

    def set_mode(self, mode: int) -> int:
        """Ask for ``mode`` with MAV_CMD_DO_SET_MODE; return the ACK result."""
        return self.command(mavlink.MAV_CMD_DO_SET_MODE,
                            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)

    def lq_ref(self, depth: float, pitch_deg: float = 0.0, yaw_deg: float | None = None) -> None:
        """Send a ROV_LQ_REF (yaw defaults to the current reference)."""
        yaw = self.ap.refi.refs.yaw if yaw_deg is None else math.radians(yaw_deg)
        self.gcs.send(self.gcs.mav.rov_lq_ref_encode(1, 1, math.nan, math.nan, depth,
                                                     math.radians(pitch_deg), yaw, 0.0, 0.0))

    def dec_ref(self, depth: float, pitch_deg: float = 0.0, yaw_deg: float | None = None) -> None:
        """Send a ROV_DEC_REF with angle references."""
        yaw = self.ap.refi.refs.yaw if yaw_deg is None else math.radians(yaw_deg)
        self.gcs.send(self.gcs.mav.rov_dec_ref_encode(1, 1, 0, math.radians(pitch_deg), yaw, 0.0,
                                                      0.0, 0.0, 0.0, 0.0, depth))

    def manual(self, x=0, y=0, z=500, r=0, s=0) -> None:
        """Send one MANUAL_CONTROL (ArduSub's scaling: z 500 = neutral)."""
        self.gcs.send(self.gcs.mav.manual_control_encode(1, x, y, z, r, 0, 0, 0x01, s))

    def stop_heartbeats(self) -> None:
        """The GCS goes quiet."""
        self.heartbeats = False

    def dive_to(self, depth: float, timeout_s: float = 40.0) -> float:
        """Set the depth reference of the current stabilised mode and wait until within 10 cm."""
        if self.ap.refi.mode == mavlink.ROV_MODE_STABILIZE_LQ:
            self.lq_ref(depth)
        else:
            self.dec_ref(depth)
        return self.wait(lambda: abs(self.truth_depth() - depth) < 0.1, timeout_s,
                         f"depth {depth:.2f} m", seen=lambda: f"{self.truth_depth():.2f} m")

    def wait_depth(self, target: float, tol: float, hold_s: float, timeout_s: float) -> None:
        """Wait until the true depth stays within ``tol`` of ``target`` for ``hold_s`` s."""
        start, held_from = self.t, None
        worst = 0.0
        while True:
            err = abs(self.truth_depth() - target)
            if err <= tol:
                held_from = self.t if held_from is None else held_from
                worst = max(worst, err)
                if self.t - held_from >= hold_s:
                    return
            else:
                held_from, worst = None, 0.0
            if self.t - start > timeout_s:
                raise Timeout(f"expected depth {target} ± {tol} m for {hold_s} s within "
                              f"{timeout_s} s; last {self.truth_depth():.3f} m")
            self.step()

    # ---- what is true ----------------------------------------------------------------------

    def truth_depth(self) -> float:
        """True depth of the CG, m."""
        return self.sim.truth().pos_ned[2]

    def truth_euler_deg(self) -> tuple[float, float, float]:
        """True roll, pitch, yaw, degrees."""
        return tuple(math.degrees(a) for a in euler_from_quat(np.array(self.sim.truth().q)))

    def last(self, kind: str):
        """The newest message of ``kind`` the GCS received, or None."""
        return next((m for m in reversed(self.received) if m.get_type() == kind), None)
