"""Fit the model's added mass, damping and thrust coefficients to tlogs by least squares.

``rov sysid LOG.tlog [LOG2.tlog ...] -o OUT.toml`` reads the motor codes the autopilot sent and
the motion that followed, fits the hydrodynamic coefficients of Fossen's model to them and
writes a vehicle file in the layout of ``rovcore/vehicle.toml`` with the fitted numbers in
place and, beside each of them, where it came from and how well it is determined.

This module is the command: its options (:func:`add_arguments`) and :func:`run`. The work is
done by

- :func:`autopilot.offline.sysid_log.read_log` — each log's motor state, by the node's frame
  stepper, and its ROV_STATEs;
- :mod:`logtools.sysid` — the equation, the filter and what each kind of motion can
  identify (its docstring explains them), the fit and the vehicle-file output;
- :func:`autopilot.offline.excitation.make_excitation_log` — SITL logs to fit, for tests and
  ``bench/sysid_accuracy.py``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from logtools.sysid.regressors import FILTERS
from rovcore import UserError
from rovcore.params import ParamError, ParamRegistry
from rovcore.vehicle import Vehicle, VehicleFileError

__all__ = ["MOTIONS", "add_arguments", "run"]

MOTIONS = ("auto", "truth", "estimate")  #: --motion; auto: truth where every log has it


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``rov sysid``."""
    parser.add_argument("logs", nargs="+", metavar="LOG.tlog", help="tlogs to fit (one or more)")
    parser.add_argument("-o", "--output", metavar="OUT.toml",
                        help="vehicle file to write (default: <first log>-sysid.toml beside it)")
    parser.add_argument("--motion", choices=MOTIONS, default="auto",
                        help="motion to fit to: truth (SITL ground truth: every coefficient), "
                             "estimate (the onboard estimate: added mass and damping of heave, "
                             "pitch and yaw, against the vehicle file's thrust coefficients), or "
                             "auto: truth where the logs have it (default)")
    parser.add_argument("--vehicle", metavar="FILE",
                        help="prior vehicle file: known mass, inertia, buoyancy, geometry, "
                             "motors (default: the packaged rovcore/vehicle.toml)")
    parser.add_argument("--params", metavar="FILE",
                        help=".param file (a full dump, or the vehicle's own; ADC_VREF, "
                             "BATT_DIVIDER and MOTn_DIRECTION are what the motor model reads): "
                             "the parameters each log's replay starts with, in place of its "
                             "start values; the changes logged during the dive are still made "
                             "(default: the logs' own start, or the registry's defaults)")
    parser.add_argument("--window", type=float, default=None, metavar="S",
                        help="filter window, s (default 0.11 truth, 0.81 estimate)")
    parser.add_argument("--filter", choices=FILTERS, default="hann",
                        help="hann (default): the same kernel on both sides, exact; savgol: "
                             "Savitzky-Golay, for comparison")
    parser.add_argument("--skip", type=float, default=2.0, metavar="S",
                        help="seconds at the start of each log to leave out (default 2)")
    parser.add_argument("--hold", default="", metavar="NAMES",
                        help="comma-separated coefficients to keep at the prior, e.g. X_u,K_p")


def run(args: argparse.Namespace) -> int:
    """Run ``rov sysid``: read the logs, fit, print the summary, write the vehicle file."""
    from autopilot.offline.sysid_log import read_log  # here: `rov --help` stays quick
    from logtools.sysid.fit import fit, summary_lines
    from logtools.sysid.vehicle_file import write_vehicle_file

    try:
        vehicle = Vehicle.load(args.vehicle)
        params = ParamRegistry()
    except (VehicleFileError, ParamError) as e:
        raise UserError(str(e)) from None
    start: dict[str, float] = {}  # what the file sets: the start, in place of the logs'
    params.listeners.append(start.__setitem__)
    if args.params:
        if not Path(args.params).is_file():
            raise UserError(f"{args.params}: no such .param file")
        for problem in params.load(args.params):
            print(f"{args.params}: {problem}")
    if args.window is not None and not (math.isfinite(args.window) and args.window > 0):
        raise UserError("--window must be a positive number of seconds")
    logs = []
    for path in args.logs:
        log = read_log(path, None, vehicle, start=start)
        for d in log.damage:
            print(f"{path}: damaged at {d} - carried on after it")
        for note in log.notes:
            print(f"{path}: {note}")
        print(f"{path}: {log.t_motor.size} board frames with the motors commanded, "
              f"{log.truth['t'].size} truth and {log.estimate['t'].size} estimate states")
        logs.append(log)
    motion = args.motion
    if motion == "auto":
        motion = "truth" if all(log.truth["t"].size for log in logs) else "estimate"
    if all(not (log.truth if motion == "truth" else log.estimate)["t"].size for log in logs):
        raise UserError(f"the logs hold no ROV_STATE of source {motion.upper()}")
    hold = tuple(h.strip() for h in args.hold.split(",") if h.strip())
    result = fit(vehicle, logs, motion, args.window, args.skip, hold, args.filter)
    for line in summary_lines(result):
        print(line)
    print(f"{'coefficient':<12} {'prior':>11} {'fitted':>11} {'1-sigma':>9}  unit")
    for i, name in enumerate(result.names):
        if result.fitted[i]:
            flag = "  at sign bound" if result.at_bound[i] else ""
            print(f"{name:<12} {result.prior[i]:>11.5g} {result.value[i]:>11.5g} "
                  f"{result.std[i]:>9.2g}  {result.units[i]}{flag}")
    out = Path(args.output) if args.output else Path(args.logs[0]).with_name(
        Path(args.logs[0]).stem + "-sysid.toml")
    write_vehicle_file(result, out, args.vehicle)
    try:
        Vehicle.load(out)
    except VehicleFileError as e:  # a bug, not the user's doing; say so plainly
        raise UserError(f"the written file does not load: {e}") from None
    print(f"wrote {out}")
    return 0
