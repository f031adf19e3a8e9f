"""Who flies a campaign's runs: in this process, a process pool, or Dask.

Every executor calls the same pure :func:`~autopilot.evaluate.campaign.fly_run` on the same
(campaign, run id), and the caller sorts rows by run id, so the results are identical whichever
runs them.  Scheduling is Dask's or concurrent.futures' business, none of ours.

The same three run any other task too (``rov reestimate --sweep``): :func:`map_serial`,
:func:`map_pool` and :func:`map_dask` call a picklable function on each of a list of
argument tuples and hand each result, with its index in the list, to a callback as it
finishes; :func:`map_tasks` picks one of them as ``--workers`` and ``--dask`` say.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import signal
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

from autopilot.evaluate.campaign import Campaign, fly_run
from rovcore import UserError

DASK_CONNECT_TIMEOUT_S = 5.0  #: how long to wait for an existing scheduler, s


class Progress:
    """One line on stderr: runs done of all, failed, and the ETA from the mean so far
    (``what``: what is counted, "runs" by default)."""

    def __init__(self, total: int, done: int = 0, stream=None, what: str = "runs") -> None:
        self.total, self.done, self.failed, self.what = total, done, 0, what
        self._start_done, self._t0 = done, time.monotonic()
        self.stream = stream or sys.stderr

    def update(self, row: dict) -> None:
        """Count one finished row and redraw the line."""
        self.done += 1
        self.failed += row["status"] != "ok"
        flown = self.done - self._start_done
        rate = flown / max(time.monotonic() - self._t0, 1e-9)  # runs/s this session
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        self.stream.write(f"\r{self.what} {self.done}/{self.total}, failed {self.failed}, "
                          f"ETA {_hms(eta)}, {rate * 60:.1f} {self.what}/min ")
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


@contextlib.contextmanager
def _sigint_ignored():
    """Ignore SIGINT while child processes start (they inherit it), then restore it."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: nothing to inherit from us
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def map_serial(fn: Callable, tasks: Sequence[tuple], on_result: Callable[[int, object], None]
               ) -> None:
    """Call ``fn(*args)`` for each ``args`` of ``tasks`` in this process, in order, handing
    ``(index, result)`` to ``on_result``."""
    for i, args in enumerate(tasks):
        on_result(i, fn(*args))


def map_pool(fn: Callable, tasks: Sequence[tuple], on_result: Callable[[int, object], None],
             workers: int, pool: ProcessPoolExecutor | None = None) -> None:
    """Call ``fn(*args)`` for each ``args`` of ``tasks`` on a pool of ``workers`` fresh
    processes (spawned: no state forked from this one), handing ``(index, result)`` to
    ``on_result`` as each finishes; ``fn`` and the arguments must pickle.

    ``pool``, if given, is an already started pool to use instead (``workers`` is then its own
    business), left running afterwards: ``bench/campaign_scale.py`` times runs without the
    pool's start-up.
    """
    own = pool is None
    if own:
        pool = ProcessPoolExecutor(max_workers=workers,
                                   mp_context=multiprocessing.get_context("spawn"))
    futures = {}
    try:
        # The workers are spawned as the tasks are submitted: with Ctrl-C ignored, which they
        # inherit, since it is this process's to handle (else a worker caught unpickling its
        # task prints a KeyboardInterrupt traceback).
        with _sigint_ignored():
            futures = {pool.submit(fn, *args): i for i, args in enumerate(tasks)}
        for f in as_completed(futures):
            on_result(futures[f], f.result())
    except BaseException:  # Ctrl-C: drop what has not started; the finished results are kept
        if own:
            pool.shutdown(wait=False, cancel_futures=True)
        else:  # not ours to shut down: only our tasks go
            for f in futures:
                f.cancel()
        raise
    if own:
        pool.shutdown()


#: Dask settings for the LocalCluster's workers: its sampling profiler (a stack walk of the
#: task's thread every 10 ms) and its GIL monitor cost a pure-Python run dearly, and nobody
#: looks at a dashboard here.
LOCAL_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False,
                        "distributed.admin.system-monitor.gil.enabled": False}


def start_local_cluster(workers: int):
    """Start a ``dask.distributed`` LocalCluster of ``workers`` processes (one thread each)
    and its client; return ``(cluster, client)``.

    The workers start with Ctrl-C ignored (it is this process's to handle: it closes the
    cluster, else each worker prints its own KeyboardInterrupt traceback), their logs quiet
    below CRITICAL, and :data:`LOCAL_CLUSTER_CONFIG`.  Not ERROR: a worker whose heartbeat
    meets the scheduler closing under it (Ctrl-C on a busy machine) logs an ERROR with a
    traceback for what is a normal end; a run's own error comes back as its row anyway.
    """
    import dask
    from dask.distributed import Client, LocalCluster

    with _sigint_ignored(), dask.config.set(LOCAL_CLUSTER_CONFIG):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.CRITICAL)
        client = Client(cluster)
        client.wait_for_workers(workers)
    return cluster, client


def map_dask(fn: Callable, tasks: Sequence[tuple], on_result: Callable[[int, object], None],
             address: str, workers: int, keys: Sequence[str] | None = None,
             client=None) -> None:
    """Call ``fn(*args)`` for each ``args`` of ``tasks`` on Dask, handing ``(index, result)``
    to ``on_result`` as each finishes.

    Parameters
    ----------
    fn : callable
        Importable by the workers (a module-level function).
    tasks : sequence of tuples
        The positional arguments of each call.
    on_result : callable
        Called as ``on_result(index, result)`` in this process.
    address : str
        "local" starts a LocalCluster of ``workers`` processes (one thread each), else an
        existing scheduler's address (``tcp://HOST:PORT``).
    workers : int
    keys : sequence of str, optional
        Dask's key of each task (what its dashboard shows; unique per scheduler); default
        ``<fn name>-<index>`` after a random token.
    client : dask.distributed.Client, optional
        A connected client to use instead (``address`` and ``workers`` are then ignored),
        left open afterwards: ``bench/campaign_scale.py`` times runs without the cluster's
        start-up.

    Raises
    ------
    UserError
        The scheduler did not answer within :data:`DASK_CONNECT_TIMEOUT_S`.
    """
    from dask.distributed import Client
    from dask.distributed import as_completed as dask_completed

    if keys is None:
        import uuid

        token = uuid.uuid4().hex[:12]
        keys = [f"{getattr(fn, '__name__', 'task')}-{token}-{i}" for i in range(len(tasks))]
    cluster, own = None, client is None
    if own and address == "local":
        cluster, client = start_local_cluster(workers)
    elif own:
        try:
            client = Client(address, timeout=DASK_CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as e:
            raise UserError(f"no Dask scheduler at {address} "
                            f"({type(e).__name__}, {DASK_CONNECT_TIMEOUT_S:g} s): start one "
                            "with `dask scheduler` or use --dask local") from None
    try:
        # pure=False: a task is work to do, not a cached value; each key says which it is.
        futures = {client.submit(fn, *args, pure=False, key=key): i
                   for i, (args, key) in enumerate(zip(tasks, keys, strict=True))}
        for f in dask_completed(list(futures)):
            on_result(futures[f], f.result())
    finally:
        if own:
            client.close()
        if cluster is not None:
            cluster.close()


def map_tasks(fn: Callable, tasks: Sequence[tuple], on_result: Callable[[int, object], None],
              workers: int = 1, dask: str | None = None) -> None:
    """:func:`map_dask` if ``dask`` is given, else :func:`map_serial` for ``workers`` 1 and
    :func:`map_pool` for more."""
    if dask:
        map_dask(fn, tasks, on_result, dask, workers)
    elif workers == 1:
        map_serial(fn, tasks, on_result)
    else:
        map_pool(fn, tasks, on_result, workers)


# ---- a campaign's runs ------------------------------------------------------------------------

def run_serial(campaign: Campaign, run_ids: Iterable[int], on_row: Callable[[dict], None]):
    """Fly each run in this process, in order."""
    for run_id in run_ids:
        on_row(fly_run(campaign, run_id))


def run_pool(campaign: Campaign, run_ids: Iterable[int], on_row: Callable[[dict], None],
             workers: int, pool: ProcessPoolExecutor | None = None) -> None:
    """Fly the runs on a pool of ``workers`` fresh processes (spawned: no state forked from
    this one), handing each row to ``on_row`` as it finishes; on ``pool`` if given (see
    :func:`map_pool`)."""
    map_pool(fly_run, [(campaign, run_id) for run_id in run_ids],
             lambda _, row: on_row(row), workers, pool=pool)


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
    run_ids = list(run_ids)
    map_dask(fly_run, [(campaign, run_id) for run_id in run_ids], lambda _, row: on_row(row),
             address, workers, keys=[f"run-{campaign.hash}-{run_id}" for run_id in run_ids],
             client=client)
