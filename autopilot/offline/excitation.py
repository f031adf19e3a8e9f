"""Logs to fit: the SITL, with the real autopilot in MANUAL, flown with rich excitation.

:func:`make_excitation_log` flies a truth vehicle (for a validation, the prior with its
hydrodynamics perturbed) so that the DOF ``rov sysid`` fits move, and writes the tlog the
onboard autopilot would: the recovery tests and ``bench/sysid_accuracy.py`` fit such logs and
compare with the truth. What each kind of motion can identify, and so how its log is flown:
:mod:`logtools.sysid`.
"""

from __future__ import annotations

import bisect
import math
from pathlib import Path

import numpy as np

from autopilot.lockstep import Lockstep
from autopilot.modes import MANUAL
from logtools.sysid.regressors import ROWS
from rovcore.kinematics import euler_from_quat
from rovcore.model import C_u
from rovcore.vehicle import Vehicle

__all__ = ["make_excitation_log"]


def _schedule(rng: np.random.Generator, seconds: float, hold_s: tuple[float, float],
              draw) -> tuple[list[float], list[float]]:
    """Piecewise-constant levels: switch times (s) and values from ``draw(n)``."""
    times = [0.0]
    while times[-1] < seconds:
        times.append(times[-1] + rng.uniform(*hold_s))
    return times, [float(v) for v in draw(len(times))]


def _level(schedule: tuple[list[float], list[float]], t: float) -> float:
    times, values = schedule
    return values[max(0, bisect.bisect_right(times, t) - 1)]


def make_excitation_log(path: str | Path, vehicle: Vehicle | None = None, seconds: float = 90.0,
                        seed: int = 0, motion: str = "truth", start_depth_m: float = 2.5) -> Path:
    """Fly the SITL (with the real autopilot in MANUAL) so that the DOF to fit move, into a tlog.

    The truth vehicle is ``vehicle`` (for a validation,
    :func:`logtools.sysid.regressors.perturb_hydrodynamics` of the prior). The data
    generator sends per-motor ROV_MOTOR_MANUAL commands, so the log's motor codes are the
    autopilot's as in a pool run. They come from PD loops on the simulator's
    **truth** (the finless hull is unstable in pitch and yaw at speed and must be steered;
    this is data generation, the fit never sees the loops) that follow random steps of yaw,
    pitch and depth, plus random steps of surge and sway force and a random dither on every
    DOF, held 0.3-5 s: speeds and accelerations of both signs and many sizes. Open water.

    Parameters
    ----------
    path : str or Path
        The tlog to write (replaced if it exists).
    vehicle : Vehicle, optional
        The truth model (default: the packaged vehicle file).
    seconds : float
        Simulated seconds after arming.
    seed : int
        Seed of the excitation and of the simulator's sensor noise.
    motion : {"truth", "estimate"}
        The fit the log is for. "truth": every DOF is excited at once. "estimate": the main
        thruster stays stopped, the laterals only turn the vehicle (no sway force), and heave,
        pitch (steps within +-10 deg) and yaw take turns of 10 s while the loops hold the
        others, so that the products like q w that drive surge and sway, whose speeds the
        estimator lacks, stay small (see :mod:`logtools.sysid`).
    start_depth_m : float
        CG depth at the start, m.

    Returns
    -------
    Path
    """
    path = Path(path)
    path.unlink(missing_ok=True)  # TlogWriter appends
    truth_vehicle = vehicle or Vehicle.load()
    pilot_model = Vehicle.load()  # the pilot's allocation uses the nominal model, not the truth
    ls = Lockstep(gcs_log=False, tlog=path, truth_vehicle=truth_vehicle, seed=seed,
                  start_pos_ned=(0.0, 0.0, start_depth_m))
    sim = ls.sim
    sim.plant.world = None  # open water: the excitation would run into the pool's walls

    if motion not in ROWS:
        raise ValueError(f"motion must be 'truth' or 'estimate', got {motion!r}")
    surge = motion == "truth"
    rng = np.random.default_rng(seed + 7919)
    total = seconds + 40.0
    pitch_max = math.radians(15.0 if surge else 10.0)

    def signed(scale, zero_share=0.15, reverse_share=0.5):
        def draw(n):
            mag = rng.uniform(0.0, 1.0, n) ** 1.5  # many small levels: low speeds matter
            sign = np.where(rng.uniform(size=n) < reverse_share, -1.0, 1.0)
            return scale * mag * sign * (rng.uniform(size=n) > zero_share)
        return draw

    surge_force = _schedule(rng, total, (2.0, 6.0),
                            signed(45.0 if surge else 0.0, reverse_share=0.3))
    sway_force = _schedule(rng, total, (1.0, 4.0), signed(30.0 if surge else 0.0))
    yaw_steps = _schedule(rng, total, (2.0, 5.0), signed(math.radians(60.0), zero_share=0.0))
    pitch_ref = _schedule(rng, total, (1.5, 4.0), lambda n: rng.uniform(-1, 1, n) * pitch_max)
    depth_ref = _schedule(rng, total, (4.0, 8.0), lambda n: rng.uniform(1.5, 4.0, n))
    dither = [_schedule(rng, total, (0.3, 1.5), lambda n, a=a: rng.uniform(-a, a, n))
              for a in (15.0, 10.0, 10.0)]  # heave N, pitch N m, yaw N m
    yaw_ref = (yaw_steps[0], np.cumsum(yaw_steps[1]).tolist())  # steps add up: a heading

    B5_inv = np.linalg.inv(C_u(pilot_model))  # (X, Y, Z, M, N) = C_u u~
    mc = ls.gcs.mav

    phase_s = 10.0  # estimate logs: heave, pitch and yaw take turns, 10 s each

    def active(t: float, phase: int) -> tuple[float, bool]:
        """The time a reference of ``phase`` has reached at t (frozen between its turns)."""
        if surge:
            return t, True
        cycle = 3 * phase_s
        k, within = divmod(t, cycle)
        start, end = phase * phase_s, (phase + 1) * phase_s
        if start <= within < end:
            return t, True
        if within >= end:
            return k * cycle + end - 1e-6, False
        return max(0.0, (k - 1) * cycle + end - 1e-6), False

    def fractions(t: float) -> list[float]:
        tr = sim.truth()
        _, theta, psi = euler_from_quat(np.array(tr.q))
        _, _, _, _, q, r = tr.nu
        (t_heave, on_heave), (t_pitch, on_pitch), (t_yaw, on_yaw) = (active(t, i) for i in range(3))
        e_yaw = (_level(yaw_ref, t_yaw) - psi + math.pi) % (2 * math.pi) - math.pi
        tau = np.array([
            _level(surge_force, t),
            _level(sway_force, t),
            60.0 * (_level(depth_ref, t_heave) - tr.pos_ned[2]) - 60.0 * tr.vel_ned[2]
            + on_heave * _level(dither[0], t),
            300.0 * (on_pitch * _level(pitch_ref, t) - theta) - 80.0 * q
            + on_pitch * _level(dither[1], t),
            300.0 * e_yaw - 80.0 * r + on_yaw * _level(dither[2], t),
        ])
        u_tilde = B5_inv @ tau
        v_bus = max(sim.battery.bus_volts, 1.0)
        return np.clip(u_tilde / v_bus ** 2, -1.0, 1.0).tolist()

    try:
        # Let the estimator align (arming needs it healthy), then arm in MANUAL.
        for _ in range(round(30.0 * sim.config.loop_hz)):
            ls.step()
            if ls.ap.frame is not None and ls.ap.frame.healthy and ls.t > 1.0:
                break
        ls.arm_now(MANUAL)
        t0 = ls.t
        next_pilot = 0.0
        for _ in range(round(seconds * sim.config.loop_hz)):
            t = ls.t - t0
            if t >= next_pilot:  # neutral sticks keep the pilot-input failsafe quiet
                next_pilot = t + 0.5
                ls.gcs.send(mc.manual_control_encode(1, 0, 0, 500, 0, 0))
            ls.gcs.send(mc.rov_motor_manual_encode(1, 1, fractions(t)))
            ls.step()
    finally:
        ls.close()
    return path
