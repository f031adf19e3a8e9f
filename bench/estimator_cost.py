"""Cost of one estimator step, and of the ahrs package's EKF update, on the same SITL frames.

Usage::

    .venv/bin/python bench/estimator_cost.py [--frames N] [--repeats R] [--verbose]

Prints ``ekf_step_us=`` — the median wall time of one ``AttitudeDepthEKF.step_counts`` call
(counts to SI, predict, and the one update of a 100 Hz board frame: the accelerometer every
other frame, the magnetometer and the pressure ports every fourth, each from the mean of its
samples since, plus the bookkeeping and health checks) — and ``ahrs_ekf_step_us=``, the median of
``ahrs.filters.EKF.update`` (predict and accelerometer+magnetometer correction) on the same
samples in SI. Medians over ``--repeats`` passes of ``--frames`` frames of the accuracy
benchmark's scenario, garbage collection off while timing.

Goal: at most 150 µs, and no slower than the ahrs EKF. The onboard Atom D525 is
about ten times slower than this machine; 100 Hz at 150 µs here is about 15 % of it.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "bench"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from estimator_accuracy import AHRS_EKF_NOISES, generate, si_samples  # noqa: E402

from estimator import AttitudeDepthEKF  # noqa: E402
from rovcore.params import ParamRegistry  # noqa: E402

WARMUP = 200  # frames not timed (alignment, first depth)


def time_ekf(data: dict, params: ParamRegistry) -> np.ndarray:
    """Seconds per ``step_counts`` call, one per frame after the warm-up."""
    ekf = AttitudeDepthEKF(params)
    t, acc, gyr = data["t"].tolist(), data["acc"].tolist(), data["gyr"].tolist()
    mag, prs = data["mag"].tolist(), data["prs"].tolist()
    clock = time.perf_counter
    out = np.empty(len(t))
    step = ekf.step_counts
    for k in range(len(t)):
        t0 = clock()
        step(t[k], acc[k], gyr[k], mag[k], prs[k])
        out[k] = clock() - t0
    return out[WARMUP:]


def time_ahrs_ekf(si: dict, params: ParamRegistry) -> np.ndarray:
    """Seconds per ``ahrs.filters.EKF.update`` call on the same SI samples."""
    from ahrs.filters import EKF

    b, incl, decl = params["EKF_MAG_B"], params["EKF_MAG_INCL"], params["EKF_MAG_DECL"]
    field = np.array([b * np.cos(incl) * np.cos(decl), b * np.cos(incl) * np.sin(decl),
                      b * np.sin(incl)])
    ekf = EKF(frequency=100.0, frame="NED", magnetic_ref=field, noises=AHRS_EKF_NOISES)
    ekf.mag = np.zeros((1, 3))  # update() takes its measurement model from this attribute
    gyr, acc, mag = si["gyr"], -si["acc"], si["mag"]
    q = np.array([1.0, 0.0, 0.0, 0.0])
    clock = time.perf_counter
    out = np.empty(len(gyr))
    for k in range(len(gyr)):
        a = acc[k].copy()  # update() normalizes its argument in place
        t0 = clock()
        q = ekf.update(q, gyr[k], a, mag[k])
        out[k] = clock() - t0
    return out[WARMUP:]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=4000, help="frames per pass (100 per s)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args(argv)
    params = ParamRegistry()
    data = generate(args.frames / 100.0, seed=7)
    si = si_samples(data, params)
    gc.disable()
    try:
        ours = np.concatenate([time_ekf(data, params) for _ in range(args.repeats)])
        theirs = np.concatenate([time_ahrs_ekf(si, params) for _ in range(args.repeats)])
    finally:
        gc.enable()
    print(f"ekf_step_us={np.median(ours) * 1e6:.1f}")
    print(f"ahrs_ekf_step_us={np.median(theirs) * 1e6:.1f}")
    if args.verbose:
        for name, x in (("ekf", ours), ("ahrs_ekf", theirs)):
            p90, p99 = np.percentile(x, [90, 99]) * 1e6
            print(f"{name}_mean_us={x.mean() * 1e6:.1f} {name}_p90_us={p90:.1f} "
                  f"{name}_p99_us={p99:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
