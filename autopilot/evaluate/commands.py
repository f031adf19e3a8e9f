"""``rov evaluate``: fly a campaign (or re-fly one of its runs) with the whole stack, or report
on a results folder."""

from __future__ import annotations

import argparse
import math
import os
import sys

from rovcore import UserError


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``evaluate`` to ``rov``."""
    p = sub.add_parser(
        "evaluate", help="fly a campaign: controllers x manoeuvres x perturbed plants",
        description="Fly every run of CAMPAIGN.toml with the whole stack in lockstep and keep "
                    "one row per run in DIR (results.parquet, results.csv). Re-running the "
                    "same command resumes. `rov evaluate --report DIR` writes DIR/report.html: "
                    "pass rates, distributions, sensitivities and the worst runs.")
    p.add_argument("campaign", metavar="CAMPAIGN.toml", nargs="?",
                   help="the campaign file (with --report: optional, then checked against DIR)")
    p.add_argument("-o", "--out", metavar="DIR", help="the results folder")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes (default: all cores; 1: serially in this process)")
    p.add_argument("--dask", metavar="local|tcp://HOST:PORT",
                   help="run on Dask: a LocalCluster of --workers, or an existing scheduler")
    p.add_argument("--rerun", type=int, metavar="RUN_ID",
                   help="re-fly this one run (and compare with its row in -o DIR, if given)")
    p.add_argument("--tlog", metavar="FILE", help="with --rerun: write the run's tlog here")
    p.add_argument("--sweep", action="append", default=[], metavar="NAME=v1,v2,...",
                   help="cross these values of an autopilot parameter with the campaign "
                        "(repeatable; replaces the file's [sweep] NAME) and rank the settings "
                        "by pass rate, then by the mean of metric/bound capped at 10 "
                        "(lower first), into DIR/sweep.csv")
    p.add_argument("--report", metavar="DIR",
                   help="write DIR/report.html and DIR/report/*.png from the results in DIR "
                        "(also while the campaign flies), and print the pass rates")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Run ``rov evaluate``; return the exit code (0: every run flew, 1: some failed)."""
    from autopilot.evaluate import campaign as cp

    if args.report:
        alone = {"-o": args.out, "--rerun": args.rerun, "--tlog": args.tlog,
                 "--workers": args.workers, "--dask": args.dask, "--sweep": args.sweep or None}
        extra = [k for k, v in alone.items() if v is not None]
        if extra:
            raise UserError(f"--report DIR reads the results in DIR and flies nothing: drop "
                            f"{', '.join(extra)}")
        return report(args.report, cp.load(args.campaign) if args.campaign else None)
    if not args.campaign:
        raise UserError("give the campaign file: rov evaluate CAMPAIGN.toml -o DIR (or "
                        "--report DIR for the report of a results folder)")
    campaign = cp.load(args.campaign)
    if args.sweep:
        from autopilot.evaluate import sweep

        campaign = sweep.apply(campaign, args.sweep)
    if args.rerun is not None:
        return rerun(campaign, args.rerun, args.tlog, args.out)
    if args.tlog:
        raise UserError("--tlog goes with --rerun RUN_ID")
    if not args.out:
        raise UserError("say where the results go: -o DIR")
    workers = args.workers or os.cpu_count() or 1
    if workers < 1:
        raise UserError("--workers must be at least 1")
    try:
        rows = evaluate(campaign, args.out, workers=workers, dask=args.dask)
    except KeyboardInterrupt:
        from autopilot.evaluate.results import ResultsDir

        kept = len(ResultsDir(args.out, campaign).rows())
        print(f"interrupted: {kept} of {campaign.n_runs} runs kept in {args.out}; the same "
              "command resumes", file=sys.stderr)
        return 130
    failed = sum(r["status"] != "ok" for r in rows)
    passed = sum(bool(r["passed"]) for r in rows)
    print(f"runs={len(rows)} passed={passed} failed_runs={failed} "
          f"results={os.path.join(args.out, 'results.parquet')}")
    if campaign.sweep:
        from autopilot.evaluate import sweep

        sweep.report_campaign(campaign, rows, args.out)
    return 1 if failed else 0


def evaluate(campaign, out: str, workers: int = 1, dask: str | None = None,
             stream=None) -> list[dict]:
    """Fly every run of ``campaign`` not yet in ``out``; return all its rows by run id.

    Parameters
    ----------
    campaign : Campaign
    out : path
        The results folder (created; resumed when it holds this campaign's rows).
    workers : int
        Processes; 1 flies serially in this process (unless ``dask``).
    dask : str, optional
        ``"local"`` or a scheduler's address.
    stream : file, optional
        Where the progress line goes (default stderr).

    Raises
    ------
    UserError
        ``out`` holds another campaign's results, or the scheduler is unreachable.
    """
    from autopilot.evaluate import executors as ex
    from autopilot.evaluate.results import ResultsDir

    results = ResultsDir(out, campaign)
    done = results.open()
    todo = [i for i in range(campaign.n_runs) if i not in done]
    progress = ex.Progress(campaign.n_runs, len(done), stream)

    def on_row(row: dict) -> None:
        results.append(row)
        progress.update(row)

    try:
        if dask:
            ex.run_dask(campaign, todo, on_row, dask, workers)
        elif workers == 1:
            ex.run_serial(campaign, todo, on_row)
        else:
            ex.run_pool(campaign, todo, on_row, workers)
    finally:  # also on Ctrl-C: the table holds every row finished
        progress.close()
        results.write_tables()
    return results.rows()


def report(folder: str, campaign=None) -> int:
    """Write the report of a results folder; print its headline table and where it went."""
    import time

    from autopilot.evaluate.report import write_report
    from autopilot.evaluate.summary import headline_text

    t0 = time.monotonic()
    page, res = write_report(folder, campaign)
    print(headline_text(res))
    print(f"report={page} ({time.monotonic() - t0:.1f} s)")
    return 0


def rerun(campaign, run_id: int, tlog: str | None, out: str | None) -> int:
    """Re-fly one run, print its row's metrics, write its tlog; with ``out``, compare with the
    row stored there (exit 1 if any metric differs)."""
    from autopilot.evaluate import manoeuvres as mv
    from autopilot.evaluate.campaign import fly_run
    from autopilot.evaluate.results import ResultsDir

    if not 0 <= run_id < campaign.n_runs:
        raise UserError(f"run {run_id} is not in this campaign (0..{campaign.n_runs - 1})")
    stored = None
    if out:
        results = ResultsDir(out, campaign)
        results.check()
        stored = {r["run_id"]: r for r in results.rows()}.get(run_id) if os.path.isdir(
            out) else None
    row = fly_run(campaign, run_id, tlog=tlog)
    for key in mv.metrics_of(row["manoeuvre"]):
        print(f"run{run_id}.{key}={row[key]:.6g}")
    print(f"run{run_id}.status={row['status']} passed={row['passed']} {row['error']}".rstrip())
    if tlog:
        print(f"tlog={tlog}")
    if stored is None:
        return 0
    # A row stored by an older version lacks the metrics added since: compare the rest.
    newer = [k for k in mv.ALL_METRICS if k not in stored]
    differ = [k for k in mv.ALL_METRICS if k in stored and not _same(row[k], stored[k])]
    if differ:
        print(f"differs from the stored row: {', '.join(differ)}", file=sys.stderr)
        return 1
    if newer:
        print(f"reproduces the stored row exactly (it predates {len(newer)} metrics, not "
              f"compared: {', '.join(newer[:3])}{', ...' if len(newer) > 3 else ''})")
        return 0
    print("reproduces the stored row exactly")
    return 0


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))
