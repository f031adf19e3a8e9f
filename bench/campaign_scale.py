"""How a campaign scales: runs per minute on a process pool and on Dask, and one run's speed.

Prints ``key=value`` lines:

- ``runs_per_min_1w``   runs per wall minute on the process pool of
                        :func:`autopilot.evaluate.executors.run_pool` with one worker (a pool,
                        not serial in this process, so both pool figures pay the same pickling
                        and process hand-over per run);
- ``runs_per_min_2w``   the same with two workers;
- ``scaling_2w``        ``runs_per_min_2w / (2 × runs_per_min_1w)``: 1.0 is perfect, what is
                        missing is lost to the pool or to a machine that does not give two
                        cores to two processes.  Goal: ≥ 0.9;
- ``dask_startup_s``    starting a ``dask.distributed`` LocalCluster of two worker processes
                        (one thread each) and its client, s: paid once per campaign, so kept
                        out of the rate below;
- ``runs_per_min_dask_2w``  runs per wall minute on that cluster through
                        :func:`~autopilot.evaluate.executors.run_dask`;
- ``dask_overhead_pct`` ``(runs_per_min_2w / runs_per_min_dask_2w − 1) × 100``: what Dask costs
                        against the pool for the same runs.  Goal: ≤ 10;
- ``closed_loop_rtf``   simulated seconds per wall second of one campaign run, the whole stack
                        as a run flies it (perturbed plant, the campaign's effects, every
                        default telemetry stream on), timed in this process around
                        :func:`autopilot.evaluate.manoeuvres.fly` of a 30 s depth step with LQ:
                        3 s of calibration and 30 s after arming over the wall time of the whole
                        call, building the stack included; the median of three.  Goal: ≥ 45.

The campaign is built here: both controllers × four manoeuvres (a depth step, a heading step,
the GCS-loss failsafe, a dead thruster) × six perturbed plants (±25 %, with the robustness
campaign's effects), 48 runs of 12 s after arming (15 s simulated, ~1–2 s of wall each), and
every executor flies the same 48.  Start-up is kept out of every rate: each pool and the
cluster are started and warmed first (every worker has flown one short run, so it has imported
the stack and built its caches) and only then timed.  The four measurements run one after the
other, never together, so each has the machine to itself — as far as nothing else runs on it:
the figures mean something only on an otherwise idle machine with at least two cores.

It prints ``load_1m`` first, the machine's one-minute load average as it starts: near 0 the
figures are the machine's; near or above its cores, something else was running.

Run: ``.venv/bin/python bench/campaign_scale.py`` (about three minutes).
"""

from __future__ import annotations

import multiprocessing
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

from autopilot.evaluate import executors
from autopilot.evaluate import manoeuvres as mv
from autopilot.evaluate.campaign import Campaign, fly_run, run_spec

WORKERS = 2
CAMPAIGN = Campaign(
    name="scale", seed=17, controllers=("lq", "dec"),
    manoeuvres=("depth_step", "heading_step", "gcs_loss_surface", "thruster_dead"),
    plants=6, perturb=0.25, seconds=12.0,
    effects={"actuation_delay_frames": (0, 10), "current_speed": (0.0, 0.3),
             "pressure_lag_frames": (0, 10), "reverse_thrust_ratio": (0.6, 1.0),
             "tether_drag_coeff": (0.0, 5.0)})
#: what each worker flies before the clock starts: a short run of the same kind
WARM_CAMPAIGN = Campaign(name="scale-warm", seed=1, controllers=("lq",),
                         manoeuvres=("depth_step",), plants=1, perturb=0.25, seconds=0.5)
RTF_SECONDS = 30.0  #: the closed_loop_rtf flight after arming, s
CALIBRATION_S = 3.0  #: what manoeuvres.fly flies before arming, s


def _warm() -> int:
    """Fly one short run in this worker (imports, generated codecs, caches); its pid."""
    row = fly_run(WARM_CAMPAIGN, 0)
    if row["status"] != "ok":
        raise RuntimeError(f"warm-up run failed: {row['error']}")
    time.sleep(0.2)  # long enough that the other workers take the other warm-ups
    return os.getpid()


def _timed(run, runs: list[int]) -> float:
    """Runs per wall minute of ``run(campaign, run_ids, on_row)``; every run must fly."""
    rows = []
    t0 = time.perf_counter()
    run(CAMPAIGN, runs, rows.append)
    wall = time.perf_counter() - t0
    failed = [r["error"] for r in rows if r["status"] != "ok"]
    if len(rows) != len(runs) or failed:
        raise RuntimeError(f"{len(rows)} rows of {len(runs)}, failed: {failed[:3]}")
    return len(runs) / wall * 60.0


def pool_rate(workers: int, runs: list[int]) -> float:
    """Runs per minute on a warmed spawn pool of ``workers`` processes."""
    pool = ProcessPoolExecutor(max_workers=workers,
                               mp_context=multiprocessing.get_context("spawn"))
    try:
        pids: set[int] = set()
        while len(pids) < workers:  # every worker warmed (a worker may take two warm-ups)
            pids.update(f.result() for f in [pool.submit(_warm) for _ in range(workers)])
        return _timed(lambda c, r, on_row: executors.run_pool(c, r, on_row, workers, pool=pool),
                      runs)
    finally:
        pool.shutdown()


def dask_rate(workers: int, runs: list[int]) -> tuple[float, float]:
    """(start-up s, runs per minute) on a LocalCluster of ``workers`` processes."""
    t0 = time.perf_counter()
    cluster, client = executors.start_local_cluster(workers)  # as rov evaluate --dask local
    startup = time.perf_counter() - t0
    try:
        client.run(_warm)  # on every worker
        rate = _timed(lambda c, r, on_row: executors.run_dask(c, r, on_row, "local", workers,
                                                              client=client), runs)
    finally:
        client.close()
        cluster.close()
    return startup, rate


def closed_loop_rtf(repeat: int = 3) -> float:
    """Simulated s per wall s of one campaign run's flight (module docstring), the median."""
    spec = run_spec(CAMPAIGN, 0)  # lq, depth_step, plant 0 with its effects
    assert (spec.controller, spec.manoeuvre) == ("lq", "depth_step")
    m = mv.with_seconds(mv.by_name(spec.manoeuvre), RTF_SECONDS)
    rtfs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        mv.fly(spec.controller, m, **spec.sim_config(CAMPAIGN.perturb))
        rtfs.append((CALIBRATION_S + RTF_SECONDS) / (time.perf_counter() - t0))
    return statistics.median(rtfs)


def main() -> None:
    runs = list(range(CAMPAIGN.n_runs))
    print(f"load_1m={os.getloadavg()[0]:.2f}")
    print(f"runs={len(runs)}")
    one = pool_rate(1, runs)
    print(f"runs_per_min_1w={one:.1f}")
    two = pool_rate(WORKERS, runs)
    print(f"runs_per_min_2w={two:.1f}")
    print(f"scaling_2w={two / (WORKERS * one):.3f}")
    startup, dask = dask_rate(WORKERS, runs)
    print(f"dask_startup_s={startup:.2f}")
    print(f"runs_per_min_dask_2w={dask:.1f}")
    print(f"dask_overhead_pct={(two / dask - 1.0) * 100.0:.1f}")
    print(f"closed_loop_rtf={closed_loop_rtf():.1f}")


if __name__ == "__main__":
    main()
