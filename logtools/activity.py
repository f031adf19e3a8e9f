"""Thruster activity: how much the motor codes move, and the energy the thrusters draw.

One set of definitions for everyone who reports it: the hold manoeuvres of the evaluation
(:mod:`autopilot.evaluate.manoeuvres`, ``bench/control_eval.py``, ``rov evaluate``) and
``rov report`` (:mod:`logtools.report`).  Pure numpy on arrays, no MAVLink.

Per thruster (a column of ``codes``), over a window of n frames of ``dt_s`` each, whose
length is T = n · dt_s:

``code_std``            the population standard deviation of the codes (ddof 0), codes;
``code_step_mean``      the mean of |c[k] − c[k−1]| over the n − 1 steps inside the window,
                        codes per frame;
``reversals_per_min``   direction changes per minute of window.  A code's direction is the
                        sign of code − stop; a code within stop ± dead band (124 … 130 for
                        stop 127 and the vehicle's 3-code dead band) gives no thrust, so it
                        carries no sign and does not reset the last one.  A reversal is a
                        signed code whose sign differs from the last signed code before it
                        in the window (the window starts with no sign); the count is divided
                        by T / 60 s;
``energy_wh_per_min``   the electrical energy drawn, Σ I[k] · V[k] · dt[k] over the window
                        (motor current in A, bus voltage in V), in Wh, divided by T in min.

Why these: the standard deviation says how far the codes wander, the mean step how fast they
chatter frame to frame (what wears a driver and makes noise), the reversals how often a
propeller is braked and spun the other way, and the energy what the battery pays for it all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

S_PER_MIN = 60.0
S_PER_H = 3600.0


def _columns(codes) -> np.ndarray:
    """Codes as a float array of shape (n, k): one column per thruster."""
    a = np.asarray(codes, dtype=float)
    return a.reshape(-1, 1) if a.ndim == 1 else a


def code_std(codes) -> np.ndarray:
    """Population standard deviation of each column, codes (nan for no samples)."""
    a = _columns(codes)
    return a.std(axis=0) if len(a) else np.full(a.shape[1], np.nan)


def code_step_mean(codes) -> np.ndarray:
    """Mean |c[k] − c[k−1]| of each column over its n − 1 steps, codes per frame (nan: n < 2)."""
    a = _columns(codes)
    if len(a) < 2:
        return np.full(a.shape[1], np.nan)
    return np.abs(np.diff(a, axis=0)).mean(axis=0)


def reversal_counts(codes, stop: int, deadband: int) -> np.ndarray:
    """Direction changes of each column beyond the dead band (see the module docstring).

    Parameters
    ----------
    codes : array, shape (n,) or (n, k)
        Motor codes.
    stop : int
        The stop code (127).
    deadband : int
        Codes within ``stop ± deadband`` carry no sign, codes.

    Returns
    -------
    ndarray of int, shape (k,)
    """
    off = _columns(codes) - stop
    sign = np.where(off > deadband, 1, np.where(off < -deadband, -1, 0))
    out = np.zeros(sign.shape[1], dtype=int)
    for j in range(sign.shape[1]):
        signed = sign[:, j][sign[:, j] != 0]  # the dead band's codes drop out entirely
        out[j] = np.count_nonzero(signed[1:] != signed[:-1])
    return out


def energy_wh(amps, bus_volts, dt_s) -> np.ndarray:
    """Electrical energy each thruster drew, Σ I · V · dt, Wh.

    Parameters
    ----------
    amps : array, shape (n, k)
        Motor currents, A.
    bus_volts : array, shape (n,)
        Bus voltage at each sample, V.
    dt_s : float or array of shape (n,)
        How long each sample holds, s.
    """
    i = _columns(amps)
    v = np.asarray(bus_volts, dtype=float).reshape(-1, 1)
    dt = np.broadcast_to(np.asarray(dt_s, dtype=float), (len(i),)).reshape(-1, 1)
    return (i * v * dt).sum(axis=0) / S_PER_H


@dataclass(frozen=True)
class Activity:
    """The activity of k thrusters over one window; arrays of shape (k,).

    Attributes
    ----------
    code_std : ndarray
        Codes.
    code_step_mean : ndarray
        Codes per frame.
    reversals_per_min : ndarray
        1/min.
    energy_wh_per_min : ndarray or None
        Wh/min; None where the currents are not known (a log without them).
    minutes : float
        The window's length, min.
    """

    code_std: np.ndarray
    code_step_mean: np.ndarray
    reversals_per_min: np.ndarray
    energy_wh_per_min: np.ndarray | None
    minutes: float

    def named(self, names) -> dict[str, float]:
        """``{"code_std_<name>": …, "code_step_mean_<name>": …, "reversals_per_min_<name>": …,
        "energy_wh_per_min_<name>": …}`` for each thruster name (no energy keys without
        currents)."""
        out = {}
        for metric in ("code_std", "code_step_mean", "reversals_per_min", "energy_wh_per_min"):
            values = getattr(self, metric)
            if values is not None:
                out.update({f"{metric}_{n}": float(v) for n, v in zip(names, values,
                                                                       strict=True)})
        return out


def activity(codes, dt_s: float, stop: int, deadband: int, energy: np.ndarray | None = None
             ) -> Activity:
    """The activity of each thruster over a window of motor codes, one row per frame.

    Parameters
    ----------
    codes : array, shape (n, k)
        The window's codes, one row per frame of ``dt_s``.
    dt_s : float
        The frame period, s.
    stop, deadband : int
        The stop code and the dead band around it, codes (see :func:`reversal_counts`).
    energy : array of shape (k,), optional
        The energy each thruster drew over the same window, Wh (:func:`energy_wh`).
    """
    a = _columns(codes)
    minutes = len(a) * dt_s / S_PER_MIN
    if minutes <= 0:  # an empty window: no rate is defined
        nan = np.full(a.shape[1], np.nan)
        return Activity(nan, nan, nan, None if energy is None else nan, 0.0)
    per_min = reversal_counts(a, stop, deadband) / minutes
    energy_per_min = None if energy is None else np.asarray(energy, dtype=float) / minutes
    return Activity(code_std(a), code_step_mean(a), per_min, energy_per_min, minutes)
