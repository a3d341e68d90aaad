"""Where a campaign's flights run: this process, local worker processes, or a Dask cluster.

One small interface, chosen once at the edge from :class:`ExecutorOptions`:
``executor.imap_unordered(fn, items)`` yields ``(i, fn(item_i))`` as each task
finishes, in whatever order they finish. The caller never sees which backend ran a task; the
flights themselves are pure functions of their inputs, so the results do not depend on it.

- ``ExecutorOptions(workers=1)``: in this process, one after another.
- ``ExecutorOptions(workers=K)``: K local processes (``concurrent.futures``, spawned).
- ``ExecutorOptions(backend="dask-local", workers=K)``: a Dask ``LocalCluster`` of K worker
  processes with one thread each, on 127.0.0.1, started and stopped here.
- ``ExecutorOptions(backend="dask", address="tcp://host:8786")``: an existing Dask scheduler
  (``dask scheduler`` on one machine, ``dask worker ADDRESS`` on each, or dask-jobqueue). Dask
  re-runs the tasks of a worker that is lost; each task's result is taken once, here.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any, Protocol

from quadavoid.errors import DependencyError, OptionsError, QuadavoidError

BACKENDS = ("processes", "dask-local", "dask")
_ADDRESS = re.compile(r"^(tcp|tls|inproc|ucx|ws|wss)://\S+$")


class ExecutorError(QuadavoidError):
    """The executor could not be started or reached (no scheduler, no worker joined)."""


@dataclass(frozen=True)
class ExecutorOptions:
    """Which executor runs the tasks, and how big it is."""

    backend: str = "processes"  # processes (1: this process), dask-local or dask
    workers: int = 1  # processes / dask-local: worker processes (one thread each)
    address: str | None = None  # dask: the scheduler, e.g. tcp://10.0.0.5:8786
    connect_timeout_s: float = 60.0  # dask: wait this long for the scheduler and a first worker

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            known = ", ".join(BACKENDS)
            raise OptionsError("backend", f"must be one of {known}, got {self.backend!r}")
        if not isinstance(self.workers, int) or self.workers < 1:
            raise OptionsError("workers", f"must be a whole number ≥ 1, got {self.workers!r}")
        if self.backend == "dask":
            if self.address is None or not _ADDRESS.match(self.address):
                raise OptionsError(
                    "address",
                    f"must be a Dask scheduler address like tcp://host:8786, got {self.address!r}",
                )
        elif self.address is not None:
            raise OptionsError("address", f"is only used by the dask backend, not {self.backend}")
        if not self.connect_timeout_s > 0:
            raise OptionsError("connect_timeout_s", f"must be > 0, got {self.connect_timeout_s}")

    @classmethod
    def from_cluster(cls, cluster: str, **kwargs: Any) -> ExecutorOptions:
        """Options for a cluster named as users write it: ``local:K`` (a Dask LocalCluster of
        K workers) or a scheduler address (``tcp://host:8786``)."""
        text = cluster.strip()
        if text.startswith("local:") or text == "local":
            k = text.partition(":")[2] or "1"
            if not k.isdigit() or int(k) < 1:
                raise OptionsError("cluster", f"local:K needs a whole K ≥ 1, got {cluster!r}")
            return cls(backend="dask-local", workers=int(k), **kwargs)
        if not _ADDRESS.match(text):
            raise OptionsError(
                "cluster",
                f"must be local:K or a scheduler address like tcp://host:8786, got {cluster!r}",
            )
        return cls(backend="dask", address=text, **kwargs)

    def describe(self) -> str:
        if self.backend == "dask":
            return f"dask scheduler {self.address}"
        if self.backend == "dask-local":
            return f"dask local cluster, {self.workers} worker(s) × 1 thread"
        return "this process" if self.workers == 1 else f"{self.workers} local processes"


class Executor(Protocol):
    def imap_unordered(
        self, fn: Callable[[Any], Any], items: Iterable[Any]
    ) -> Iterator[tuple[int, Any]]:
        """Yield ``(i, fn(item_i))`` for the i-th item, each once, as the tasks finish; the
        items are consumed lazily (a bounded number ahead of the results)."""
        ...


@contextlib.contextmanager
def open_executor(options: ExecutorOptions) -> Iterator[Executor]:
    """The executor ``options`` describe; everything it started is stopped on exit, also when
    the caller is interrupted."""
    if options.backend == "processes":
        if options.workers == 1:
            yield _Serial()
        else:
            yield from _processes(options.workers)
    else:
        yield from _dask(options)


class _Serial:
    def imap_unordered(self, fn, items):
        for i, item in enumerate(items):
            yield i, fn(item)


def _processes(workers: int) -> Iterator[Executor]:
    # spawn, not fork: the parent may hold open3d/numba threads that fork does not copy.
    # The workers ignore SIGINT: Ctrl-C reaches the whole process group, and only this process
    # should handle it (stop submitting, keep what has finished), not every worker at once.
    pool = ProcessPoolExecutor(
        workers,
        mp_context=get_context("spawn"),
        initializer=_init_worker,
        initargs=(max(1, (os.cpu_count() or 1) // workers),),
    )
    try:
        yield _Pool(pool, workers)
    finally:
        # On an interruption nothing more is started; the running tasks are abandoned.
        pool.shutdown(wait=True, cancel_futures=True)


def _init_worker(threads: int) -> None:
    """A worker ignores SIGINT (see :func:`_processes`) and gives OpenCV ``threads`` threads:
    its share of the cores, not a pool of its own per worker that would oversubscribe them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import cv2

    cv2.setNumThreads(threads)


class _Pool:
    def __init__(self, pool: ProcessPoolExecutor, workers: int):
        self.pool, self.workers = pool, workers

    def imap_unordered(self, fn, items):
        # A bounded window of submitted tasks keeps the queue short (an interruption cancels
        # little) while every worker always has the next task waiting.
        pending: dict[Any, int] = {}
        todo = iter(enumerate(items))
        window = 4 * self.workers
        for i, item in todo:
            pending[self.pool.submit(fn, item)] = i
            if len(pending) >= window:
                break
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                i = pending.pop(fut)
                yield i, fut.result()
                nxt = next(todo, None)
                if nxt is not None:
                    pending[self.pool.submit(fn, nxt[1])] = nxt[0]


def _dask(options: ExecutorOptions) -> Iterator[Executor]:
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:
        raise DependencyError(
            "Dask executors need dask[distributed]: pip install 'quadavoid[dask]'"
        ) from exc
    with contextlib.ExitStack() as stack:
        if options.backend == "dask-local":
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=options.workers,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                )
            )
            address: Any = cluster
        else:
            address = options.address
        try:
            client = stack.enter_context(
                Client(address, timeout=options.connect_timeout_s, set_as_default=False)
            )
        except OSError as exc:  # includes the connect timeout
            where = options.describe()
            raise ExecutorError(f"cannot reach the Dask scheduler ({where}): {exc}") from exc
        try:
            client.wait_for_workers(1, timeout=options.connect_timeout_s)
        except TimeoutError as exc:
            raise ExecutorError(
                f"no Dask worker joined {options.describe()} within {options.connect_timeout_s:g} s"
            ) from exc
        yield _Dask(client)


class _Dask:
    def __init__(self, client: Any):
        self.client = client

    def imap_unordered(self, fn, items):
        from distributed import as_completed

        # Tasks are submitted as a bounded window ahead of the results, as items come (the
        # caller may still be drawing them), never all at once: a campaign of 100 000 scenes
        # does not hold 100 000 futures. pure=False: two equal tasks are two flights. The
        # scheduler re-runs a task whose worker is lost; as_completed yields each future once.
        todo = iter(enumerate(items))
        window = max(64, 4 * sum(self.client.nthreads().values()))
        live: dict[Any, tuple[int, Any]] = {}
        done = as_completed(loop=self.client.loop, with_results=True)

        def submit_next() -> None:
            nxt = next(todo, None)
            if nxt is not None:
                fut = self.client.submit(fn, nxt[1], pure=False)
                live[fut.key] = (nxt[0], fut)
                done.add(fut)

        for _ in range(window):
            submit_next()
        try:
            for fut, result in done:
                i, _ = live.pop(fut.key)
                submit_next()
                yield i, result
                fut.release()
        finally:
            if live:
                self.client.cancel([f for _, f in live.values()])
