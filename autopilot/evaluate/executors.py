"""Who flies a campaign's runs: in this process, a process pool, or Dask.

Every executor calls the same pure :func:`~autopilot.evaluate.campaign.fly_run` on the same
(campaign, run id), and the caller sorts rows by run id, so the results are identical whichever
runs them.  Scheduling is Dask's or concurrent.futures' business, none of ours.
"""

from __future__ import annotations

import multiprocessing
import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed

from autopilot.evaluate.campaign import Campaign, fly_run
from rovlink import UserError

DASK_CONNECT_TIMEOUT_S = 5.0  #: how long to wait for an existing scheduler, s


class Progress:
    """One line on stderr: runs done of all, failed, and the ETA from the mean so far."""

    def __init__(self, total: int, done: int = 0, stream=None) -> None:
        self.total, self.done, self.failed = total, done, 0
        self._start_done, self._t0 = done, time.monotonic()
        self.stream = stream or sys.stderr

    def update(self, row: dict) -> None:
        """Count one finished row and redraw the line."""
        self.done += 1
        self.failed += row["status"] != "ok"
        flown = self.done - self._start_done
        rate = flown / max(time.monotonic() - self._t0, 1e-9)  # runs/s this session
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        self.stream.write(f"\rruns {self.done}/{self.total}, failed {self.failed}, "
                          f"ETA {_hms(eta)}, {rate * 60:.1f} runs/min ")
        self.stream.flush()

    def close(self) -> None:
        """End the line."""
        self.stream.write("\n")
        self.stream.flush()


def _hms(seconds: float) -> str:
    if seconds == float("inf"):
        return "?"
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def run_serial(campaign: Campaign, run_ids: Iterable[int], on_row: Callable[[dict], None]):
    """Fly each run in this process, in order."""
    for run_id in run_ids:
        on_row(fly_run(campaign, run_id))


def run_pool(campaign: Campaign, run_ids: Iterable[int], on_row: Callable[[dict], None],
             workers: int, pool: ProcessPoolExecutor | None = None) -> None:
    """Fly the runs on a pool of ``workers`` fresh processes (spawned: no state forked from
    this one), handing each row to ``on_row`` as it finishes.

    ``pool``, if given, is an already started pool to fly on instead (``workers`` is then its
    own business), left running afterwards: ``bench/campaign_scale.py`` times runs without
    the pool's start-up.
    """
    own = pool is None
    if own:
        pool = ProcessPoolExecutor(max_workers=workers,
                                   mp_context=multiprocessing.get_context("spawn"))
    futures = []
    try:
        futures = [pool.submit(fly_run, campaign, run_id) for run_id in run_ids]
        for f in as_completed(futures):
            on_row(f.result())
    except BaseException:  # Ctrl-C: drop what has not started; the finished rows are saved
        if own:
            pool.shutdown(wait=False, cancel_futures=True)
        else:  # not ours to shut down: only our runs go
            for f in futures:
                f.cancel()
        raise
    if own:
        pool.shutdown()


def run_dask(campaign: Campaign, run_ids: Iterable[int], on_row: Callable[[dict], None],
             address: str, workers: int, client=None) -> None:
    """Fly the runs on Dask: ``address`` "local" starts a LocalCluster of ``workers``
    processes (one thread each), else it is an existing scheduler's (``tcp://HOST:PORT``).

    ``client``, if given, is a connected ``dask.distributed.Client`` to fly on instead
    (``address`` and ``workers`` are then ignored), left open afterwards:
    ``bench/campaign_scale.py`` times runs without the cluster's start-up.

    Raises
    ------
    UserError
        The scheduler did not answer within :data:`DASK_CONNECT_TIMEOUT_S`.
    """
    from dask.distributed import Client, LocalCluster
    from dask.distributed import as_completed as dask_completed

    cluster, own = None, client is None
    if own and address == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    elif own:
        try:
            client = Client(address, timeout=DASK_CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as e:
            raise UserError(f"no Dask scheduler at {address} "
                            f"({type(e).__name__}, {DASK_CONNECT_TIMEOUT_S:g} s): start one "
                            "with `dask scheduler` or use --dask local") from None
    try:
        # pure=False: a run is a flight, not a cached value; each key says which run it is.
        futures = [client.submit(fly_run, campaign, run_id, pure=False,
                                 key=f"run-{campaign.hash}-{run_id}") for run_id in run_ids]
        for f in dask_completed(futures):
            on_row(f.result())
    finally:
        if own:
            client.close()
        if cluster is not None:
            cluster.close()
