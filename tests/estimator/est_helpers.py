"""Helpers for the estimator tests: SITL data steered on truth, and noise-free samples.

:class:`SitlRun` is the ``tests/sitl`` Harness pattern (a Simulation and the autopilot's end of
its board link) plus a PD pilot on the simulator's *truth* — the finless torpedo is unstable in
pitch and yaw at speed, so data generation has to steer it. It records what the board sends
(RAW_IMU and ROV_BOARD_ANALOG counts) beside the truth.
"""

from __future__ import annotations

import math

import numpy as np

from estimator import AttitudeDepthEKF
from rovcore.kinematics import euler_from_quat
from rovcore.params import ParamRegistry
from rovcore.vehicle import Vehicle
from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport
from rovlink.protocol import COMP_AUTOPILOT, COMP_BOARD, motor_command
from sitl.sim import SimConfig, Simulation

VEHICLE = Vehicle.load()
_C = float(VEHICLE.thruster_C[0])


def wrap_deg(a):
    """Angles in degrees wrapped to (-180, 180]."""
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def _code(force_n: float, bus_v: float) -> int:
    volts = math.copysign(math.sqrt(abs(force_n) / _C), force_n)
    return int(max(0, min(255, round(127 + volts / bus_v * (128 if volts >= 0 else 127)))))


class SitlRun:
    """A simulated vehicle flown by PD loops on truth; collects the board's frames.

    Parameters are :class:`sitl.sim.SimConfig` fields (seed, start_pos_ned, start_euler, ...).
    """

    def __init__(self, **config) -> None:
        config.setdefault("sonar", False)
        a, b = MemoryTransport.pair("board")
        self.sim = Simulation(Endpoint(a, 1, COMP_BOARD), SimConfig(**config))
        self.sim.plant.world = None  # open water: no walls to run into
        self.pilot = Endpoint(b, 1, COMP_AUTOPILOT)
        self.seq = 0
        self.rows: dict[str, list] = {k: [] for k in
                                      ("t", "acc", "gyr", "mag", "prs", "q", "depth", "nu",
                                       "codes", "bus_v")}

    def fly(self, seconds: float, thrust_n: float = 0.0, yaw_deg: float | None = None,
            depth_m: float | None = None, pitch_deg: float = 0.0,
            heave_n: float | None = None) -> SitlRun:
        """Hold a yaw, depth and pitch (truth PD) with a main thrust, for ``seconds``.

        ``yaw_deg``/``depth_m`` default to the values at the start of the call; ``heave_n``
        replaces the depth loop with a fixed vertical force (N, + down).
        """
        truth = self.sim.truth()
        if yaw_deg is None:
            yaw_deg = math.degrees(euler_from_quat(np.array(truth.q))[2])
        if depth_m is None:
            depth_m = truth.pos_ned[2]
        yaw, pitch = math.radians(yaw_deg), math.radians(pitch_deg)
        for _ in range(round(seconds * self.sim.config.loop_hz)):
            tr = self.sim.truth()
            _, th, psi = euler_from_quat(np.array(tr.q))
            q, r = tr.nu[4], tr.nu[5]
            pitch_each = max(-45.0, min(45.0, (400 * (pitch - th) - 120 * q) / 1.13))
            heave = heave_n if heave_n is not None else max(-25.0, min(25.0, 100 * (
                depth_m - tr.pos_ned[2]) - 120 * tr.vel_ned[2]))
            dpsi = (yaw - psi + math.pi) % (2 * math.pi) - math.pi
            yaw_each = max(-45.0, min(45.0, (400 * dpsi - 120 * r) / 1.23))
            v = self.sim.battery.bus_volts
            codes = [_code(thrust_n, v), _code(yaw_each, v), _code(-yaw_each, v),
                     _code(heave / 2 - pitch_each, v), _code(heave / 2 + pitch_each, v)]
            self.seq = (self.seq + 1) & 0xFFFF
            self.pilot.send(motor_command(self.pilot.mav, self.seq, codes, 0b111, 0))
            self.sim.step()
            imu = analog = None
            for m in self.pilot.recv():
                if m.get_type() == "RAW_IMU":
                    imu = m
                elif m.get_type() == "ROV_BOARD_ANALOG":
                    analog = m
            tr = self.sim.truth()
            rows = self.rows
            rows["codes"].append(codes)
            rows["bus_v"].append(v)
            rows["t"].append(imu.time_usec * 1e-6)
            rows["acc"].append((imu.xacc, imu.yacc, imu.zacc))
            rows["gyr"].append((imu.xgyro, imu.ygyro, imu.zgyro))
            rows["mag"].append((imu.xmag, imu.ymag, imu.zmag))
            rows["prs"].append(tuple(analog.pressure))
            rows["q"].append(tr.q)
            rows["depth"].append(tr.pos_ned[2])
            rows["nu"].append(tr.nu)
        return self

    def fault(self, name: str, duration_s: float | None, value: float = 0.0,
              **kwargs) -> SitlRun:
        """Inject a SITL fault starting with the next frame (``kwargs``: its other arguments,
        as ``direction``)."""
        self.sim.faults.inject(name, duration_s=duration_s, value=value, **kwargs)
        return self

    def data(self) -> dict[str, np.ndarray]:
        """Everything recorded so far; counts as int, truth as float."""
        out = {k: np.array(v) for k, v in self.rows.items()}
        out["euler_deg"] = np.degrees([euler_from_quat(np.array(q)) for q in self.rows["q"]])
        out["gyro_bias"] = np.array(self.sim.sensors.gyro_bias)
        return out


def run_ekf(data: dict, params: ParamRegistry | None = None, q0=None, pressure=True,
            ekf: AttitudeDepthEKF | None = None) -> dict:
    """Feed recorded counts to a filter frame by frame; estimates as arrays (degrees, m)."""
    ekf = ekf or AttitudeDepthEKF(params, q0=q0)
    n = len(data["t"])
    euler = np.empty((n, 3))
    depth = np.empty(n)
    t, acc, gyr = data["t"].tolist(), data["acc"].tolist(), data["gyr"].tolist()
    mag, prs = data["mag"].tolist(), data["prs"].tolist()
    for k in range(n):
        ekf.step_counts(t[k], acc[k], gyr[k], mag[k], prs[k] if pressure else None)
        e = ekf.estimate()
        euler[k] = (e.roll_rad, e.pitch_rad, e.yaw_rad)
        depth[k] = e.depth_m
    euler = np.degrees(euler)
    return {"ekf": ekf, "euler_deg": euler, "depth": depth,
            "err_deg": wrap_deg(euler - data["euler_deg"]), "depth_err": depth - data["depth"]}


# ---- synthetic samples --------------------------------------------------------------------

G = 9.81
FIELD_NED = (15.45, 1.71, 49.0)  # µT, Linköping: what the default EKF_MAG_* describe


_DEFAULTS: list = []


def _default_params() -> ParamRegistry:
    """A registry of defaults, read once (reading the TOML costs milliseconds)."""
    if not _DEFAULTS:
        _DEFAULTS.append(ParamRegistry())
    return _DEFAULTS[0]


def perfect_sample(euler_deg, depth_m=1.0, params: ParamRegistry | None = None,
                   u_m_s: float = 0.0, rho: float = 998.0, p_atm: float = 101325.0):
    """Noise-free SI samples of a vehicle at rest at an attitude: (acc, gyro, mag, pressures),
    the order of :meth:`AttitudeDepthEKF.step`.

    The pressure at each port follows the SITL's model: p_atm + ρg (d + R₃·r) + ½ρu²; the
    port positions come from ``params`` (default: the registry's defaults).
    """
    from rovcore.kinematics import R_nb_euler

    p = params or _default_params()
    R = R_nb_euler(*np.radians(euler_deg))
    acc = tuple(-R.T @ np.array([0.0, 0.0, G]))
    mag = tuple(R.T @ np.array(FIELD_NED))
    ports = ((p["PRESS0_X"], 0.0, p["PRESS0_Z"]), (p["PRESS1_X"], 0.0, p["PRESS1_Z"]))
    press = tuple(p_atm + rho * G * (depth_m + R[2] @ np.array(r))
                  + 0.5 * rho * max(u_m_s, 0.0) ** 2 for r in ports)
    return acc, (0.0, 0.0, 0.0), mag, press
