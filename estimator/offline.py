"""Run the estimator on a file of samples: ``python -m estimator.offline IN.npz OUT.npz``.

So anyone can compare this filter with others on the same data.

IN (``numpy.savez``), rows are samples, NaN marks a missing sample of that sensor:

- ``t`` (N,) — time, s, increasing;
- ``gyr`` (N, 3) — body rates, rad/s, body frame x forward, y right, z down (FRD);
- ``acc`` (N, 3) — specific force, m/s², FRD (a level vehicle at rest reads z = −9.81);
- ``mag`` (N, 3) — magnetic field, µT, FRD, hard and soft iron already removed;
- ``pressure`` (N,) or (N, 2), optional — absolute pressure, Pa, at the sensor: one column is
  the aft/main port (``PRESS0_*``; with ``EKF_PRESS_USE`` = 2, the bow port), two columns are
  the aft and the bow port;
- ``surge_force`` (N,), optional — the thrusters' surge force, N, for the surge model (what the
  autopilot gives the filter: :class:`rovcore.model.Motors` of its motor codes);
- ``sway_force`` and ``lateral_thrust`` (N,), optional — the thrusters' sway force and their
  sway forces' summed magnitude, N, for the sway model (``Motors.sway_force_N`` and
  ``Motors.lateral_thrust_N``; without them a strafe reads as roll).

OUT: ``t`` (N,), ``q`` (N, 4) — attitude (w, x, y, z) rotating body vectors into NED (NaN
until the filter has aligned on its first accelerometer sample) — and, when ``pressure`` was
given, ``depth`` (N,) — depth of the centre of gravity, m (NaN until the first pressure).

Options: ``--param NAME=VALUE`` (repeatable) and ``--params FILE`` (a ``.param`` file) set
estimator parameters, e.g. the Earth field (``EKF_MAG_B``, ``EKF_MAG_INCL``, ``EKF_MAG_DECL``)
of where the data were recorded. The SI samples are used as given: the counts calibrations
(``EKF_ACC_B*``, ``EKF_MAG_H*`` …) do not apply to them.

Mistakes in the input (a missing file or array, a wrong shape, text where numbers belong)
give one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import math
import sys
import zipfile
from pathlib import Path

import numpy as np

from estimator.ekf import AttitudeDepthEKF
from rovcore.params import ParamError, ParamRegistry

__all__ = ["OfflineInputError", "load_input", "run", "main"]

_FORCES = ("surge_force", "sway_force", "lateral_thrust")  #: the optional thrust inputs, N

USAGE_EXIT = 2


class OfflineInputError(ValueError):
    """A problem with the input file or the options; the message says what to fix."""


def load_input(path: str | Path) -> dict[str, np.ndarray]:
    """Read and check an IN file (see the module docstring).

    Returns
    -------
    dict of ndarray
        ``t``, ``gyr``, ``acc``, ``mag`` as float arrays, and ``pressure`` as (N, 1) or
        (N, 2) when present.

    Raises
    ------
    OfflineInputError
        If the file cannot be read or an array is missing or malformed.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
    except FileNotFoundError:
        raise OfflineInputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise OfflineInputError(f"{path}: is a directory, not an .npz file") from None
    except PermissionError:
        raise OfflineInputError(f"{path}: cannot read it (permission denied)") from None
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as e:
        raise OfflineInputError(f"{path}: not a numpy .npz file ({e})") from None
    if not isinstance(arrays, dict):
        raise OfflineInputError(f"{path}: a single array, expected an .npz archive")
    missing = [k for k in ("t", "gyr", "acc", "mag") if k not in arrays]
    if missing:
        have = ", ".join(sorted(arrays)) or "none"
        raise OfflineInputError(f"{path}: missing array(s) {', '.join(missing)} "
                                f"(has: {have}); need t, gyr, acc, mag and optionally pressure")
    out = {}
    for name, arr in arrays.items():
        if name not in ("t", "gyr", "acc", "mag", "pressure") + _FORCES:
            continue
        if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
            raise OfflineInputError(f"{path}: array {name!r} holds {arr.dtype}, not numbers")
        out[name] = np.asarray(arr, dtype=float)
    t = out["t"]
    if t.ndim != 1 or len(t) == 0:
        raise OfflineInputError(f"{path}: 't' must have shape (N,) with N > 0, got {t.shape}")
    n = len(t)
    for name in ("gyr", "acc", "mag"):
        if out[name].shape != (n, 3):
            raise OfflineInputError(f"{path}: {name!r} must have shape ({n}, 3) like t, "
                                    f"got {out[name].shape}")
    if "pressure" in out:
        p = out["pressure"]
        if p.ndim == 1:
            p = p[:, None]
        if p.ndim != 2 or p.shape[0] != n or p.shape[1] not in (1, 2):
            raise OfflineInputError(f"{path}: 'pressure' must have shape ({n},), ({n}, 1) or "
                                    f"({n}, 2), got {out['pressure'].shape}")
        out["pressure"] = p
    for name in _FORCES:
        if name in out and out[name].shape != (n,):
            raise OfflineInputError(f"{path}: {name!r} must have shape ({n},) like t, "
                                    f"got {out[name].shape}")
    return out


def run(data: dict[str, np.ndarray], params: ParamRegistry | None = None,
        ekf: AttitudeDepthEKF | None = None) -> dict[str, np.ndarray]:
    """Filter the samples of :func:`load_input`; return the OUT arrays.

    Parameters
    ----------
    data : dict of ndarray
    params : ParamRegistry, optional
    ekf : AttitudeDepthEKF, optional
        A filter to use (for example to read its health afterwards).
    """
    ekf = ekf or AttitudeDepthEKF(params)
    t = data["t"]
    n = len(t)
    q = np.full((n, 4), np.nan)
    press = data.get("pressure")
    depth = np.full(n, np.nan) if press is not None else None
    gyr, acc, mag = data["gyr"].tolist(), data["acc"].tolist(), data["mag"].tolist()
    pr = press.tolist() if press is not None else None
    one_port = press is not None and press.shape[1] == 1
    tl = t.tolist()
    force = data["surge_force"].tolist() if "surge_force" in data else [None] * n
    sway = data["sway_force"].tolist() if "sway_force" in data else [None] * n
    lateral = data["lateral_thrust"].tolist() if "lateral_thrust" in data else [0.0] * n
    for k in range(n):
        p = None
        if pr is not None:
            p = pr[k][0] if one_port else tuple(pr[k])
        ekf.step(tl[k], _row(acc[k]), _row(gyr[k]), _row(mag[k]), p, force[k], sway[k],
                 lateral[k])
        if ekf.health.aligned:
            q[k] = ekf.quat_nb
        if depth is not None:
            depth[k] = ekf.depth_m
    out = {"t": t, "q": q}
    if depth is not None:
        out["depth"] = depth
    return out


def _row(values):
    """A sensor's row, or None when any component is NaN (a missing sample, not bad input)."""
    a, b, c = values
    if a != a or b != b or c != c:
        return None
    return values


def _params_from(args) -> ParamRegistry:
    reg = ParamRegistry()
    if args.params:
        if not Path(args.params).is_file():
            raise OfflineInputError(f"{args.params}: no such parameter file")
        problems = reg.load(args.params)
        if problems:
            raise OfflineInputError(problems[0])
    for item in args.param or []:
        name, sep, value = item.partition("=")
        if not sep:
            raise OfflineInputError(f"--param {item!r}: write NAME=VALUE")
        try:
            reg.set(name.strip(), value.strip())
        except ParamError as e:
            raise OfflineInputError(f"--param: {e}") from None
    return reg


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring); returns the exit status."""
    ap = argparse.ArgumentParser(
        prog="python -m estimator.offline",
        description="Run the ROV estimator on IN.npz (t, gyr, acc, mag[, pressure, "
                    "surge_force]) and write OUT.npz (t, q[, depth]).")
    ap.add_argument("input", metavar="IN.npz")
    ap.add_argument("output", metavar="OUT.npz")
    ap.add_argument("--param", action="append", metavar="NAME=VALUE",
                    help="set an estimator parameter (repeatable)")
    ap.add_argument("--params", metavar="FILE", help="a .param file of NAME VALUE lines")
    ap.add_argument("-q", "--quiet", action="store_true", help="no summary line")
    args = ap.parse_args(argv)
    try:
        params = _params_from(args)
        data = load_input(args.input)
        if not Path(args.output).resolve().parent.is_dir():
            raise OfflineInputError(f"{args.output}: its directory does not exist")
    except OfflineInputError as e:
        print(f"estimator.offline: {e}", file=sys.stderr)
        return USAGE_EXIT
    ekf = AttitudeDepthEKF(params)
    out = run(data, ekf=ekf)
    try:
        with open(args.output, "wb") as f:
            np.savez(f, **out)
    except OSError as e:
        print(f"estimator.offline: cannot write {args.output} ({e.strerror})", file=sys.stderr)
        return USAGE_EXIT
    if not args.quiet:
        h = ekf.health
        aligned = np.flatnonzero(np.isfinite(out["q"][:, 0]))
        first = int(aligned[0]) if len(aligned) else math.nan
        print(f"wrote {args.output}: {len(out['t'])} rows, aligned from row {first}; "
              f"accelerometer {h.acc.fused} fused / {h.acc_rejected} gated / "
              f"{h.acc.invalid} invalid, magnetometer {h.mag.fused} / {h.mag_rejected} / "
              f"{h.mag.invalid}, refused times {h.bad_time}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
