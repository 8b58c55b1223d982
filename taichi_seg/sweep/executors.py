"""Where sweep batches run: this process, local worker processes, or a dask.distributed cluster.

An executor maps :func:`taichi_seg.sweep.batch.run_batch` over task dicts and yields
``(index, result)`` as batches finish, so the sweep folder records each point as soon as it is
done (and a killed sweep keeps them).

- :class:`LocalExecutor` (default, ``workers=2``): one Simulation uses one core here (the serial
  engine mode is the fastest on a small CPU and Taichi's thread pool does not split a loop over a
  handful of replicas), so the way to use several cores is several processes. Workers are started
  with the "spawn" method (a fresh interpreter; Taichi must not be forked after ``ti.init``) and
  each initialises Taichi itself. ``workers=1`` runs in this process.
- :class:`DaskExecutor`: submits batches to the scheduler at ``address``, or to a
  ``LocalCluster`` (``workers`` processes, one thread each) when no address is given. CPU or GPU
  workers alike: the task names its arch. dask is an optional extra: ``pip install
  taichi-seg[cluster]``.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import time
import uuid
from typing import Callable, Iterator, Sequence

from ..errors import ConfigError, TaichiSegError


class LocalExecutor:
    """Batches in ``workers`` spawned processes (or in this process when ``workers <= 1``)."""

    name = "local"
    shares_files = True  #: its workers see this machine's files (a batch's checkpoint is found again)

    def __init__(self, workers: int = 2):
        if workers < 1:
            raise ConfigError(f"workers must be >= 1 (got {workers})", argument="workers")
        self.workers = int(workers)

    def map(self, fn: Callable[[dict], dict], tasks: Sequence[dict]) -> Iterator[tuple[int, dict]]:
        if self.workers == 1 or len(tasks) <= 1:
            for i, t in enumerate(tasks):
                yield i, fn(t)
            return
        ctx = multiprocessing.get_context("spawn")
        pool = cf.ProcessPoolExecutor(max_workers=min(self.workers, len(tasks)), mp_context=ctx)
        try:
            futures = {pool.submit(fn, t): i for i, t in enumerate(tasks)}
            for fut in cf.as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            _stop_workers(pool)
            raise
        pool.shutdown(wait=True)

    def describe(self) -> dict:
        return {"executor": self.name, "workers": self.workers}


def _stop_workers(pool, grace: float = 10.0) -> None:
    """Stop a process pool after an interrupt: the workers got Ctrl-C too (same process group) but
    not a SIGTERM sent to this process alone; give them ``grace`` seconds to mark their work
    interrupted, then terminate them."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.perf_counter() + grace
    for p in procs:
        p.join(timeout=max(0.0, deadline - time.perf_counter()))
    for p in procs:
        if p.is_alive():
            p.terminate()
            p.join(timeout=grace)


def dask_available() -> bool:
    """Whether dask.distributed can be imported."""
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        return False
    return True


class DaskExecutor:
    """Batches as dask.distributed tasks on ``address`` or on a fresh LocalCluster."""

    name = "dask"

    def __init__(self, address: str | None = None, workers: int = 2):
        if not dask_available():
            raise TaichiSegError("the dask executor needs dask.distributed: pip install 'taichi-seg[cluster]'")
        self.address = address
        self.workers = int(workers)

    @property
    def shares_files(self) -> bool:
        """Whether the workers see this machine's files: a LocalCluster's do; a remote cluster's
        batches are not checkpointed (their files would be written on the workers' machines)."""
        return not self.address

    def map(self, fn: Callable[[dict], dict], tasks: Sequence[dict]) -> Iterator[tuple[int, dict]]:
        from dask.distributed import Client, LocalCluster, as_completed

        cluster = None
        if self.address:
            client = Client(self.address)
        else:
            cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        try:
            run = uuid.uuid4().hex[:8]  # unique keys on a shared scheduler
            futures = [client.submit(fn, t, pure=False, key=f"taichi-seg-batch-{run}-{i}")
                       for i, t in enumerate(tasks)]
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                yield index[fut.key], fut.result()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()

    def describe(self) -> dict:
        return {"executor": self.name, "scheduler": self.address or "LocalCluster", "workers": self.workers}


def make_executor(kind: str = "local", workers: int = 2, scheduler: str | None = None):
    """``"local"`` -> :class:`LocalExecutor`, ``"dask"`` -> :class:`DaskExecutor`."""
    if kind == "local":
        if scheduler:
            raise ConfigError("`scheduler` goes with the dask executor (`kind` dask)", arguments=("scheduler", "kind"))
        return LocalExecutor(workers)
    if kind == "dask":
        return DaskExecutor(scheduler, workers)
    raise ConfigError(f"unknown executor '{kind}' (choose from local, dask)")


__all__ = ["DaskExecutor", "LocalExecutor", "dask_available", "make_executor"]
