"""Accuracy of the estimator against the SITL truth, beside the ahrs EKF and Madgwick filters.

Usage::

    .venv/bin/python bench/estimator_accuracy.py [--seed N] [--duration S] [--verbose]

Prints, one ``key=value`` per line: ``<filter>_<angle>_rms_deg`` for filter in ``ekf``,
``ahrs_ekf``, ``ahrs_madgwick`` and angle in ``roll``, ``pitch``, ``yaw``, then
``ekf_depth_rms_m``. RMS over every frame of the run, errors wrapped to ±180°. Then the share
of compass samples our EKF's gates rejected, ``ekf_mag_rejected_pct`` over the run (the
``mag_burst`` faults included) and ``ekf_mag_rejected_at_rest_pct`` over a minute at rest
(clean samples only: what the "mag rej" counter does while nothing happens).

The data
--------
A 10-minute SITL run (100 Hz board frames, the SITL's own sensor models: white noise, turn-on
biases, the gyro bias random walk, hard iron, the motor-current disturbance of the
magnetometer, quantization, 1 count of ADC noise, dynamic pressure ½ρu² and the ports' lever
arms). The vehicle is a finless torpedo, unstable in pitch and yaw at speed, so the data
generator steers it with PD loops on the *truth* (depth, pitch, yaw into the vertical and
lateral motors) along :data:`SEGMENTS`: cruising at 0.5-1.3 m/s, turns of 90-180° (through
±180°), depth changes between 0.8 and 3 m, pitch excursions of ±15-25°, full-thrust bursts
(high motor current, to about 2 m/s), braking in reverse, and four ``mag_burst`` faults.
Open water (the pool's walls are taken away: at these speeds it would be crossed in 20 s).

Our EKF gets what the autopilot gives it onboard: the board's counts and the surge and sway
forces of the motor codes sent (:class:`rovcore.model.Motors`), which drive its surge and sway
models; with
``--verbose`` also ``ekf_no_thrust_depth_rms_m``, the depth without that input.

Before the run, a 60 s calibration manoeuvre (slow turns at three pitch angles) is flown
and :func:`estimator.calibration.fit_hard_iron` fits the magnetometer's hard iron, and a 45 s
run of every motor at high and low power lets :func:`estimator.calibration.fit_motor_interference`
fit the motors' interference (ArduPilot's compassmot; the truth's attitude stands in for a
tied-down vehicle); every filter gets the field corrected with both fits (``EKF_MAG_H*``,
``EKF_MOTn_*``).

Fairness
--------
- The same samples: the ``ahrs`` filters get exactly the SI values our EKF's converter makes
  (gyro rad/s, accelerometer m/s², magnetometer µT, hard iron removed); they normalize the
  accelerometer and magnetometer themselves, so the field's unit does not matter to them.
- Conventions: ``ahrs`` expects the accelerometer to point *down* in NED (gravity, +g on z
  when level), so it gets −f (our f is specific force, −g on z when level); both are told
  ``frame='NED'`` (Madgwick is NED by construction: its objective is R(q)ᵀe_z = â). Their
  quaternions are body → NED like ours (checked on a static tilted sample: roll and pitch
  agree). ``ahrs.filters.EKF`` gets the same Earth field vector as ours (with declination);
  Madgwick's reference field has no east component, so its yaw is magnetic: it is rotated by
  the declination afterwards.
- The same initial attitude: both start from the attitude our EKF aligns at the first frame.
- Tuning: a grid search on two other seeds of this scenario (:data:`AHRS_TUNING` lists it)
  gave ``noises=[0.3², 0.1², 0.8²]`` (the variances of gyro, accelerometer, magnetometer)
  for the EKF and ``gain=0.02`` for Madgwick, the lowest mean RMS over both seeds; settings
  that did better on one seed did much worse on the other.
- Neither ``ahrs`` filter estimates gyro bias or rejects disturbed samples, and neither uses
  pressure. Our EKF also uses the two pressure ports (their difference measures pitch free
  of acceleration); ``--verbose`` adds the figures of our EKF without pressure, for the
  comparison on inertial and magnetic data alone.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from estimator import AttitudeDepthEKF, CountsConverter  # noqa: E402
from estimator.calibration import fit_hard_iron, fit_motor_interference  # noqa: E402
from estimator.config import EkfConfig  # noqa: E402
from rovcore.kinematics import R_nb_quat, euler_from_quat, quat_mul  # noqa: E402
from rovcore.model import Motors  # noqa: E402
from rovcore.params import ParamRegistry  # noqa: E402
from rovcore.vehicle import Vehicle  # noqa: E402
from rovlink.endpoint import Endpoint  # noqa: E402
from rovlink.links import MemoryTransport  # noqa: E402
from rovlink.protocol import COMP_AUTOPILOT, COMP_BOARD, motor_command  # noqa: E402
from sitl.sim import SimConfig, Simulation  # noqa: E402

SEED = 7
DURATION_S = 600.0

#: The manoeuvres: (start time s, main thrust N, yaw deg, depth m, pitch deg), held until the
#: next row. 45 N is the main thruster's full thrust (about 9 A).
SEGMENTS = [
    (0, 0, 0, 1.0, 0), (20, 5, 0, 1.0, 0), (40, 5, 90, 1.0, 0), (60, 8, 90, 2.0, 0),
    (80, 8, 180, 2.0, 0), (95, 45, 180, 2.0, 0), (98, 8, 180, 2.0, 0), (110, 0, 180, 2.0, 0),
    (125, 0, -90, 2.0, 15), (140, 3, -90, 3.0, -15), (160, 3, 0, 3.0, 0), (175, -20, 0, 3.0, 0),
    (179, 0, 0, 3.0, 0), (200, 8, 45, 1.5, 0), (225, 8, 135, 1.5, 10), (245, 45, -135, 1.5, 0),
    (249, 6, -135, 1.5, 0), (260, 3, -45, 2.5, -15), (280, 3, -45, 2.5, 0), (300, 0, 30, 2.5, 0),
    (320, 6, 30, 0.8, 0), (340, 6, 170, 0.8, 0), (355, 6, -170, 0.8, 0), (370, 45, 60, 1.2, 0),
    (373, 10, 60, 1.2, 0), (390, -25, 60, 1.2, 0), (394, 0, 60, 1.2, 25), (410, 0, 60, 2.0, 0),
    (430, 4, -60, 2.0, 0), (450, 8, 100, 3.0, 5), (475, 8, 100, 1.0, -5), (500, 0, 100, 1.0, 0),
    (520, 6, 0, 1.0, 0), (540, 6, -90, 2.0, 0), (560, 45, -90, 2.0, 0), (563, 6, -90, 2.0, 0),
    (575, 0, 180, 2.0, 0), (590, 0, 180, 1.5, 0),
]
#: Magnetic disturbance bursts: (start s, duration s, µT along body x and z).
FAULTS = [(70.0, 6.0, 25.0), (230.0, 4.0, -30.0), (330.0, 8.0, 12.0), (480.0, 5.0, 40.0)]
REST_S = 60.0  #: the run at rest (holding 1.5 m and north, no thrust) for the rejection rate, s
#: The calibration manoeuvre: slow turns (deg/s of yaw reference) at three pitch angles.
CALIBRATION = [(0, 0, 0.0), (20, 0, 20.0), (40, 0, -20.0)]  # (start s, thrust, pitch deg)
#: The compassmot run: every motor at high and low power, as SEGMENTS rows.
MOTOR_CALIBRATION = [(0, 45, 0, 1.5, 0), (8, -25, 90, 1.5, 0), (14, 45, 180, 3.0, 0),
                     (22, 10, -90, 1.0, 15), (30, 45, 0, 2.0, -15), (38, 0, 0, 2.0, 0)]

#: How the ahrs filters were tuned: this scenario on seeds 3 and 11 (not the benchmark's seed 7),
#: RMS roll / pitch / yaw in degrees; chosen is the lowest mean over the two seeds.
AHRS_TUNING = {
    "EKF noises (standard deviations of var_gyr, var_acc, var_mag)": {
        "0.3, 0.5, 0.8 (ahrs default)": "seed 3: 0.40/0.91/5.3, seed 11: 1.15/0.95/6.5",
        "0.3, 0.1, 0.8 (chosen)": "seed 3: 0.83/0.90/5.2, seed 11: 0.86/0.63/6.4",
        "0.1, 0.3, 0.8": "seed 3: 0.29/0.59/5.1, seed 11: 1.75/1.13/10.5",
        "0.1, 0.1, 0.8": "seed 3: 0.57/0.80/5.2, seed 11: 1.01/0.65/11.5",
        "0.3, 0.1, 0.2": "seed 3: 0.74/0.95/7.0",
        "0.3, 0.05, 0.8": "seed 3: 0.93/0.93/4.8",
    },
    "Madgwick gain": {
        "0.007": "seed 3: 0.59/0.75/2.3, seed 11: 1.60/1.38/10.1",
        "0.01": "seed 3: 0.68/0.86/2.3, seed 11: 0.75/0.93/3.6",
        "0.02 (chosen)": "seed 3: 0.87/1.10/2.7, seed 11: 0.65/1.06/2.7",
        "0.033": "seed 3: 0.99/1.21/3.1, seed 11: 0.73/1.09/3.0",
        "0.041 (ahrs MARG default)": "seed 3: 1.03/1.23/3.5, seed 11: 0.78/1.10/3.3",
        "0.1": "seed 3: 1.08/1.22/6.1",
    },
}
AHRS_EKF_NOISES = [0.3 ** 2, 0.1 ** 2, 0.8 ** 2]
AHRS_MADGWICK_GAIN = 0.02

_VEHICLE = Vehicle.load()
_C = float(_VEHICLE.thruster_C[0])


def _code(force_n: float, bus_v: float) -> int:
    """Motor code for a thrust (N), from F = C v|v| and the driver's code-to-volts map."""
    volts = math.copysign(math.sqrt(abs(force_n) / _C), force_n)
    code = 127 + volts / bus_v * (128 if volts >= 0 else 127)
    return int(max(0, min(255, round(code))))


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


class TruthPilot:
    """PD loops on the simulator's truth: depth, pitch and yaw into the five motor codes.

    This is data generation only (the vehicle is unstable in pitch and yaw at speed and
    needs steering); the estimator never sees the truth.
    """

    LIMIT_N = 45.0  # per motor

    def codes(self, truth, ref, bus_v: float) -> list[int]:
        """Codes (T, yf, yr, zf, zr) for the reference dict (thrust, yaw, depth, pitch)."""
        _, theta, psi = euler_from_quat(np.array(truth.q))
        _, _, _, _, q, r = truth.nu
        lim = self.LIMIT_N
        moment_pitch = 400.0 * float(_wrap(ref["pitch"] - theta)) - 120.0 * q
        moment_yaw = 400.0 * float(_wrap(ref["yaw"] - psi)) - 120.0 * r
        heave = 100.0 * (ref["depth"] - truth.pos_ned[2]) - 120.0 * truth.vel_ned[2]
        pitch_each = max(-lim, min(lim, moment_pitch / (2 * 0.565)))
        room = 2 * (lim - abs(pitch_each))  # pitch first: heave gets what is left
        heave = max(-room, min(room, max(-25.0, min(25.0, heave))))
        yaw_each = max(-lim, min(lim, moment_yaw / (2 * 0.615)))
        return [_code(ref["thrust"], bus_v), _code(yaw_each, bus_v), _code(-yaw_each, bus_v),
                _code(heave / 2 - pitch_each, bus_v), _code(heave / 2 + pitch_each, bus_v)]


def plan_from(segments):
    """A reference function t → dict(thrust N, yaw rad, depth m, pitch rad) of SEGMENTS rows."""
    starts = [s[0] for s in segments]

    def ref(t: float) -> dict:
        i = max(0, int(np.searchsorted(starts, t, side="right")) - 1)
        _, thrust, yaw, depth, pitch = segments[i]
        return {"thrust": float(thrust), "yaw": math.radians(yaw), "depth": float(depth),
                "pitch": math.radians(pitch)}

    return ref


def generate(duration_s: float = DURATION_S, seed: int = SEED, segments=None, faults=None,
             start_depth_m: float = 1.0, yaw_rate_deg_s: float = 0.0,
             params: ParamRegistry | None = None) -> dict[str, np.ndarray]:
    """Fly the SITL along ``segments`` and collect what the board sends, with the truth.

    Parameters
    ----------
    duration_s : float
        Simulated seconds (100 frames each).
    seed : int
        The simulation's seed (noise, biases).
    segments : list of tuple, optional
        Manoeuvres as in :data:`SEGMENTS` (default); rows of (start s, thrust N, yaw deg,
        depth m, pitch deg).
    faults : list of tuple, optional
        ``mag_burst`` faults as in :data:`FAULTS` (default; ``[]`` for none).
    start_depth_m : float
        CG depth at the start, m.
    yaw_rate_deg_s : float
        If not 0, the yaw reference turns at this rate on top of the segments' yaw (for the
        calibration manoeuvre).
    params : ParamRegistry, optional
        The simulator's sensor scales (default registry).

    Returns
    -------
    dict of ndarray
        Rows are frames. ``t`` (s, board time), ``acc``/``gyr``/``mag`` (RAW_IMU counts),
        ``prs`` (ROV_BOARD_ANALOG pressure counts); truth: ``q`` (w, x, y, z), ``depth``
        (m, CG), ``nu`` (u, v, w, p, q, r), ``amps`` (motor currents, A),
        ``gyro_bias``/``acc_bias`` (the sensors' true biases at the end).
    """
    segments = SEGMENTS if segments is None else segments
    faults = list(FAULTS if faults is None else faults)
    a, b = MemoryTransport.pair("board")
    sim = Simulation(Endpoint(a, 1, COMP_BOARD),
                     SimConfig(seed=seed, sonar=False, start_pos_ned=(0.0, 0.0, start_depth_m)),
                     params=params)
    sim.plant.world = None  # open water
    pilot_ep = Endpoint(b, 1, COMP_AUTOPILOT)
    pilot = TruthPilot()
    plan = plan_from(segments)
    n = int(round(duration_s * sim.config.loop_hz))
    cols = {k: [] for k in ("t", "acc", "gyr", "mag", "prs", "q", "depth", "nu", "amps",
                            "codes", "bus_v")}
    faults.sort()
    seq = 0
    for k in range(n):
        t = k / sim.config.loop_hz
        while faults and faults[0][0] <= t:
            _, dur, value = faults.pop(0)
            sim.faults.inject("mag_burst", duration_s=dur, value=value)
        ref = plan(t)
        if yaw_rate_deg_s:
            ref["yaw"] += math.radians(yaw_rate_deg_s * t)
        codes = pilot.codes(sim.truth(), ref, sim.battery.bus_volts)
        cols["codes"].append(codes)
        cols["bus_v"].append(sim.battery.bus_volts)
        seq = (seq + 1) & 0xFFFF
        pilot_ep.send(motor_command(pilot_ep.mav, seq, codes, 0b111, 0))
        sim.step()
        imu = analog = None
        for m in pilot_ep.recv():
            kind = m.get_type()
            if kind == "RAW_IMU":
                imu = m
            elif kind == "ROV_BOARD_ANALOG":
                analog = m
        truth = sim.truth()
        cols["t"].append(imu.time_usec * 1e-6)
        cols["acc"].append((imu.xacc, imu.yacc, imu.zacc))
        cols["gyr"].append((imu.xgyro, imu.ygyro, imu.zgyro))
        cols["mag"].append((imu.xmag, imu.ymag, imu.zmag))
        cols["prs"].append(tuple(analog.pressure))
        cols["q"].append(truth.q)
        cols["depth"].append(truth.pos_ned[2])
        cols["nu"].append(truth.nu)
        cols["amps"].append(tuple(sim.motor_amps))
    out = {k: np.array(v, dtype=float) for k, v in cols.items()}
    for k in ("acc", "gyr", "mag", "prs"):
        out[k] = out[k].astype(np.int64)
    out["gyro_bias"] = np.array(sim.sensors.gyro_bias)
    out["acc_bias"] = np.array(sim.sensors.acc_bias)
    return out


def calibrate_hard_iron(params: ParamRegistry, seed: int = SEED) -> tuple[float, float, float]:
    """Fly the calibration manoeuvre, fit the hard iron, write it into ``params``; return it."""
    segments = [(t0, thrust, 0.0, 1.5, pitch) for t0, thrust, pitch in CALIBRATION]
    data = generate(60.0, seed=seed + 1000, segments=segments, faults=[], start_depth_m=1.5,
                    yaw_rate_deg_s=18.0, params=params)
    k = 1.0 / params["MAG_LSB_UT"]
    fit = fit_hard_iron(data["mag"] * k, field_uT=params["EKF_MAG_B"])
    for name, value in zip(("EKF_MAG_HX", "EKF_MAG_HY", "EKF_MAG_HZ"), fit.hard_iron_uT,
                           strict=True):
        params.set(name, float(value))
    return tuple(float(v) for v in fit.hard_iron_uT)


def motor_efforts(data: dict) -> list[list[float]]:
    """Each motor's effort per frame from the codes sent, as the autopilot computes it."""
    motors = Motors(_VEHICLE)
    out = []
    for codes, v in zip(data["codes"].astype(int).tolist(), data["bus_v"].tolist(), strict=True):
        motors.update(codes, v, 0.01)
        out.append(list(motors.effort))
    return out


def calibrate_motor_interference(params: ParamRegistry, seed: int = SEED) -> float:
    """Run each motor hard, fit the compass interference, write ``EKF_MOTn_*``; return the
    residual RMS after the fit, µT. The truth's attitude stands in for the tied-down vehicle of
    ArduPilot's compassmot (a floating vehicle moves when its motors run)."""
    data = generate(45.0, seed=seed + 2000, segments=MOTOR_CALIBRATION, faults=[],
                    start_depth_m=1.5, params=params)
    cv = CountsConverter.from_params(params, _VEHICLE.g)
    mag = np.array([cv.mag(c) for c in data["mag"].tolist()])
    field = np.array(EkfConfig.from_params(params, _VEHICLE.g).mag_field_ned)  # the EKF's
    expected = np.array([R_nb_quat(q).T @ field for q in data["q"]])
    fit = fit_motor_interference(mag, motor_efforts(data), expected)
    for n, row in enumerate(fit.offsets_uT, 1):
        for axis, value in zip("XYZ", row, strict=True):
            params.set(f"EKF_MOT{n}_{axis}", float(value))
    return fit.residual_rms_after_uT


def run_ekf(data: dict, params: ParamRegistry, use_pressure: bool = True,
            use_thrust: bool = True):
    """Our EKF on the counts, frame by frame; returns (quaternions, depths, first attitude).

    With ``use_thrust`` the EKF also gets the surge and sway forces of the motor codes sent,
    as the autopilot gives them (:class:`rovcore.model.Motors`, from the commanded codes and the
    bus voltage — the autopilot measures the packs).
    """
    ekf = AttitudeDepthEKF(params)
    n = len(data["t"])
    quats = np.empty((n, 4))
    depth = np.empty(n)
    t, acc, gyr = data["t"].tolist(), data["acc"].tolist(), data["gyr"].tolist()
    mag, prs = data["mag"].tolist(), data["prs"].tolist()
    codes, bus_v = data["codes"].astype(int).tolist(), data["bus_v"].tolist()
    thrust = Motors(_VEHICLE)
    for k in range(n):
        x = thrust.update(codes[k], bus_v[k], 0.01)
        ekf.step_counts(t[k], acc[k], gyr[k], mag[k], prs[k] if use_pressure else None,
                        x if use_thrust else None, thrust.effort,
                        thrust.sway_force_N if use_thrust else None, thrust.lateral_thrust_N)
        quats[k] = ekf.quat_nb
        depth[k] = ekf.depth_m
        if k == 0:
            q0 = np.array(ekf.quat_nb)
    return quats, depth, q0, ekf


def si_samples(data: dict, params: ParamRegistry) -> dict[str, np.ndarray]:
    """The SI samples our converter makes (what the ahrs filters and the offline runner get),
    the compass's motor interference removed as for our EKF."""
    cv = CountsConverter.from_params(params, _VEHICLE.g)
    effort = motor_efforts(data)
    return {"t": data["t"],
            "gyr": np.array([cv.gyro(c) for c in data["gyr"].tolist()]),
            "acc": np.array([cv.acc(c) for c in data["acc"].tolist()]),
            "mag": np.array([cv.mag(c, e) for c, e in zip(data["mag"].tolist(), effort,
                                                          strict=True)]),
            "pressure": np.array([cv.pressure(c) for c in data["prs"].tolist()])}


def run_ahrs(si: dict, q0: np.ndarray, params: ParamRegistry) -> dict[str, np.ndarray]:
    """The ahrs package's EKF and Madgwick on the same samples (see the module docstring)."""
    from ahrs.filters import EKF, Madgwick

    incl, decl, b = params["EKF_MAG_INCL"], params["EKF_MAG_DECL"], params["EKF_MAG_B"]
    field_ned = np.array([b * math.cos(incl) * math.cos(decl), b * math.cos(incl) * math.sin(decl),
                          b * math.sin(incl)])
    gravity_down = -si["acc"]  # ahrs wants the accelerometer along +z when level in NED
    ekf = EKF(gyr=si["gyr"], acc=gravity_down, mag=si["mag"], frequency=100.0, frame="NED",
              magnetic_ref=field_ned, q0=q0.copy(), noises=AHRS_EKF_NOISES)
    madgwick = Madgwick(gyr=si["gyr"], acc=gravity_down, mag=si["mag"], frequency=100.0,
                        gain=AHRS_MADGWICK_GAIN, q0=q0.copy())
    to_true_north = np.array([math.cos(decl / 2), 0.0, 0.0, math.sin(decl / 2)])
    mad = np.array([quat_mul(to_true_north, q) for q in madgwick.Q])
    return {"ahrs_ekf": ekf.Q, "ahrs_madgwick": mad}


def euler_errors_deg(quats: np.ndarray, truth_q: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) errors, deg, wrapped to ±180°, one row per frame."""
    est = np.array([euler_from_quat(q) for q in quats])
    true = np.array([euler_from_quat(q) for q in truth_q])
    return np.degrees(_wrap(est - true))


def rms(x: np.ndarray, axis=0):
    """Root mean square, ignoring NaN."""
    return np.sqrt(np.nanmean(np.square(x), axis=axis))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--duration", type=float, default=DURATION_S, help="simulated seconds")
    ap.add_argument("--verbose", action="store_true", help="also print diagnostics")
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    params = ParamRegistry()
    hard_iron = calibrate_hard_iron(params, args.seed)
    motor_residual = calibrate_motor_interference(params, args.seed)
    data = generate(args.duration, seed=args.seed)
    t_gen = time.perf_counter() - t0
    quats, depth, q0, ekf = run_ekf(data, params)
    results = {"ekf": euler_errors_deg(quats, data["q"])}
    si = si_samples(data, params)
    for name, q in run_ahrs(si, q0, params).items():
        results[name] = euler_errors_deg(q, data["q"])
    for name in ("ekf", "ahrs_ekf", "ahrs_madgwick"):
        for angle, value in zip(("roll", "pitch", "yaw"), rms(results[name]), strict=True):
            print(f"{name}_{angle}_rms_deg={value:.3f}")
    print(f"ekf_depth_rms_m={rms(depth - data['depth']):.4f}")
    # What share of the compass samples the gates turn away: over the run (bursts included),
    # and at rest, where every sample is clean and a gate sized to the noise rejects < 1 %.
    print(f"ekf_mag_rejected_pct={100.0 * ekf.health.mag_rejected / len(data['t']):.2f}")
    rest = generate(REST_S, seed=args.seed + 3000, segments=[(0.0, 0.0, 0.0, 1.5, 0.0)],
                    faults=[], start_depth_m=1.5, params=params)
    rest_rejected = run_ekf(rest, params)[3].health.mag_rejected
    print(f"ekf_mag_rejected_at_rest_pct={100.0 * rest_rejected / len(rest['t']):.2f}")

    if args.verbose:
        q_np, _, _, _ = run_ekf(data, params, use_pressure=False)
        _, depth_nt, _, _ = run_ekf(data, params, use_thrust=False)
        print(f"ekf_no_thrust_depth_rms_m={rms(depth_nt - data['depth']):.4f}")
        for angle, value in zip(("roll", "pitch", "yaw"),
                                rms(euler_errors_deg(q_np, data["q"])), strict=True):
            print(f"ekf_no_pressure_{angle}_rms_deg={value:.3f}")
        dyn = np.clip(data["nu"][:, 0], 0, None) ** 2 / (2 * _VEHICLE.g)
        print(f"uncorrected_dynamic_depth_rms_m={rms(dyn):.4f}")
        print("hard_iron_fit_uT=" + ",".join(f"{v:.2f}" for v in hard_iron))
        print(f"motor_interference_residual_uT={motor_residual:.2f}")
        h = ekf.health
        print(f"ekf_acc_rejected={h.acc_rejected} ekf_mag_rejected={h.mag_rejected} "
              f"mag_gates={h.mag.rejected} acc_gates={h.acc.rejected} "
              f"covariance_resets={h.covariance_resets} yaw_resets={h.yaw_resets}")
        print(f"ekf_nis_acc={h.acc.mean_nis:.2f} ekf_nis_mag={h.mag.mean_nis:.2f} "
              f"ekf_nis_pressure={h.pressure.mean_nis:.2f}")
        print(f"max_speed_m_s={data['nu'][:, 0].max():.2f} data_s={t_gen:.1f} "
              f"total_s={time.perf_counter() - t0:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
