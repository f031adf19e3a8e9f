"""Closed-loop depth and heading steps in lockstep SITL (controllers fed the simulator's truth;
bench/control_eval.py runs the same with the estimator in the loop)."""

import math

import numpy as np
import pytest

from control.decentralized import DecentralizedController
from control.lq import LQController
from control.surface import SurfaceController
from control.types import Pilot, References
from rovcore.kinematics import euler_from_quat
from rovcore.model import floating_depth
from rovcore.params import ParamRegistry
from rovcore.state import Estimate
from rovcore.vehicle import Vehicle


def truth_estimate(sim) -> Estimate:
    t = sim.truth()
    phi, theta, psi = euler_from_quat(np.array(t.q))
    return Estimate.of(phi, theta, psi, *t.nu[3:], t.pos_ned[2], t.vel_ned[2],
                       sim.battery.bus_volts)


def fly(harness, kind, refs, seconds, depth0=0.3):
    h = harness(sonar=False, start_pos_ned=(0.0, 0.0, depth0))
    params = ParamRegistry()
    veh = h.sim.vehicle
    ctrl = {"lq": LQController, "dec": DecentralizedController,
            "surface": SurfaceController}[kind].from_params(params, veh)
    log = []
    for _ in range(round(seconds * 100)):
        est = truth_estimate(h.sim)
        if kind == "lq":
            out = ctrl.step(est, refs, 0.01)
        elif kind == "dec":
            out = ctrl.step(est, refs, Pilot(), 0.01)
        else:
            out = ctrl.step(est, 0.01)
        h.command(out.codes)
        h.sim.step()
        h.pilot.recv()
        log.append((h.sim.t_s, est.depth_m, math.degrees(est.pitch_rad), math.degrees(est.yaw_rad)))
    return np.array(log)


@pytest.mark.parametrize("kind, overshoot_m, settle_s", [("lq", 0.1, 8.0), ("dec", 0.1, 12.0)])
def test_depth_step(harness, kind, overshoot_m, settle_s):
    log = fly(harness, kind, References(depth=2.0), 20.0)
    t, depth = log[:, 0], log[:, 1]
    assert depth.max() < 2.0 + overshoot_m, f"overshoot to {depth.max():.2f} m"
    outside = np.nonzero(np.abs(depth - 2.0) > 0.05)[0]
    settled_at = t[outside[-1]] if len(outside) else 0.0
    assert settled_at < settle_s, f"not within 5 cm of 2 m until {settled_at:.1f} s"
    assert np.abs(log[:, 2]).max() < 5.0  # pitch stays near level


@pytest.mark.parametrize("kind", ["lq", "dec"])
def test_heading_step(harness, kind):
    log = fly(harness, kind, References(depth=2.0, yaw=math.radians(90)), 15.0, depth0=2.0)
    yaw = log[:, 3]
    assert yaw.max() < 93.0, f"overshoot to {yaw.max():.1f} deg"
    assert np.abs(yaw[-200:] - 90.0).max() < 1.0
    assert np.abs(log[:, 1] - 2.0).max() < 0.2  # depth held through the turn


def test_emergency_surfacing_rises_level_and_floats(harness):
    log = fly(harness, "surface", None, 30.0, depth0=3.0)
    d_f = floating_depth(Vehicle.load())
    assert abs(log[-1, 1] - d_f) < 0.01, f"at {log[-1, 1]:.3f} m, floats at {d_f:.3f} m"
    rising = log[log[:, 1] > 0.3]
    assert np.abs(rising[:, 2]).max() < 5.0
