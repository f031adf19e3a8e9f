"""How well ``rov sysid`` recovers known coefficients from SITL logs of a perturbed vehicle.

Usage::

    .venv/bin/python bench/sysid_accuracy.py [--seeds 1,2,3] [--seconds 90] [--verbose]

For each seed the truth is the packaged vehicle with every coefficient that sysid fits (added
mass, linear and quadratic damping, each thruster's C, C_Mt) scaled by its own random factor
in [0.8, 1.2] (:func:`logtools.sysid.regressors.perturb_hydrodynamics`; mass, volume,
inertia and geometry stay, since sysid takes them as known). The SITL, with the real autopilot in
MANUAL, flies that truth through :func:`autopilot.offline.excitation.make_excitation_log`; the
log is read by :func:`autopilot.offline.sysid_log.read_log` (the motor state from the node's
frame stepper) and the fit starts from the unperturbed vehicle file.

Prints one ``key=value`` per line, relative errors |fit/truth - 1| as fractions, the worst
over the seeds:

- ``sysid_max_rel_err``: fit on the SITL's ground-truth motion (``--motion truth``), worst
  over every fitted coefficient; ``sysid_rel_err_<coefficient>`` for each of them.
- ``sysid_prior_max_rel_err``: how far the starting vehicle file was from the truth (the
  fit has to move this far).
- ``sysid_estimate_max_rel_err``: fit on the onboard estimate (``--motion estimate``) of a
  log flown for it (main thruster stopped, heave, pitch and yaw in turn), with the thrust
  coefficients known (as from a bollard-pull test: the prior gets the truth's C); worst over
  the coefficients it fitted, each also as ``sysid_estimate_rel_err_<coefficient>``.
  ``sysid_estimate_undetermined_n``: how many of its nine the logs left undetermined (kept at
  the prior's value; which ones: ``--verbose``; on these logs it is heave's linear damping
  Z_w, from the estimator's noisy, lagging depth rate); ``sysid_undetermined_n`` the same for
  the truth fit.
- ``sysid_savgol_max_rel_err``: the truth fit again with Savitzky-Golay differentiation
  (0.21 s window) instead of the Hann kernel, to show why the kernel is the default.
- ``sysid_fit_s``: median wall time of one truth fit (read + filter + solve), s.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from autopilot.offline.excitation import make_excitation_log  # noqa: E402
from autopilot.offline.sysid_log import read_log  # noqa: E402
from logtools.sysid.fit import SysidResult, fit  # noqa: E402
from logtools.sysid.regressors import (  # noqa: E402
    parameter_vector,
    perturb_hydrodynamics,
    with_parameters,
)
from rovcore.vehicle import Vehicle  # noqa: E402

PERTURBATION = 0.2


def rel_errors(result: SysidResult, truth: np.ndarray) -> dict[str, float]:
    """|fit / truth - 1| of every fitted coefficient."""
    return {name: abs(result.value[i] / truth[i] - 1.0)
            for i, name in enumerate(result.names) if result.fitted[i]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3", help="comma-separated seeds (default 1,2,3)")
    ap.add_argument("--seconds", type=float, default=90.0, help="simulated seconds per log")
    ap.add_argument("--verbose", action="store_true", help="also print per-seed figures")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]

    base = Vehicle.load()
    worst: dict[str, dict[str, float]] = {"truth": {}, "estimate": {}, "savgol": {}, "prior": {}}
    fit_s = []
    undetermined: dict[str, set[str]] = {"truth": set(), "estimate": set()}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            truth = perturb_hydrodynamics(base, PERTURBATION, seed)
            theta = parameter_vector(truth)

            path = Path(tmp) / f"truth-{seed}.tlog"
            make_excitation_log(path, truth, args.seconds, seed=seed, motion="truth")
            t0 = time.perf_counter()
            log = read_log(path)
            result = fit(base, [log], "truth")
            fit_s.append(time.perf_counter() - t0)
            savgol = fit(base, [log], "truth", window_s=0.21, method="savgol")
            prior = {n: abs(base_value / theta[i] - 1.0) for i, (n, base_value) in enumerate(
                zip(result.names, parameter_vector(base), strict=True)) if result.fitted[i]}

            # Estimate logs: the thrust coefficients come from a bench test (here: the truth's).
            path = Path(tmp) / f"estimate-{seed}.tlog"
            make_excitation_log(path, truth, args.seconds, seed=seed, motion="estimate")
            known_thrust = with_parameters(
                base, np.where(np.arange(theta.size) >= 18, theta, parameter_vector(base)),
                "vehicle.toml with bench-tested thrust coefficients")
            estimate = fit(known_thrust, [read_log(path)], "estimate")
            undetermined["truth"] |= set(result.undetermined)
            undetermined["estimate"] |= set(estimate.undetermined)

            for kind, errors in (("truth", rel_errors(result, theta)),
                                 ("estimate", rel_errors(estimate, theta)),
                                 ("savgol", rel_errors(savgol, theta)), ("prior", prior)):
                for name, e in errors.items():
                    worst[kind][name] = max(e, worst[kind].get(name, 0.0))
                if args.verbose:
                    print(f"seed_{seed}_{kind}_max_rel_err={max(errors.values()):.4f}")
            if args.verbose:
                for s in result.dof + estimate.dof:
                    print(f"seed_{seed}_{s.dof}_r2={s.r2:.6f}")

    print(f"sysid_max_rel_err={max(worst['truth'].values()):.4f}")
    for name, e in worst["truth"].items():
        print(f"sysid_rel_err_{name}={e:.4f}")
    print(f"sysid_prior_max_rel_err={max(worst['prior'].values()):.4f}")
    print(f"sysid_estimate_max_rel_err={max(worst['estimate'].values()):.4f}")
    for name, e in worst["estimate"].items():
        print(f"sysid_estimate_rel_err_{name}={e:.4f}")
    for kind, key in (("truth", "sysid"), ("estimate", "sysid_estimate")):
        print(f"{key}_undetermined_n={len(undetermined[kind])}")
        if args.verbose:
            print(f"{key}_undetermined={','.join(sorted(undetermined[kind])) or 'none'}")
    print(f"sysid_savgol_max_rel_err={max(worst['savgol'].values()):.4f}")
    print(f"sysid_fit_s={statistics.median(fit_s):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
