"""Pluggable execution backends: ``imap(fn, items)`` yields ``fn(item)`` as each one finishes.

* ``local`` (default): ``workers`` processes (``forkserver`` or ``spawn``), one BLAS thread each;
  ``workers <= 1`` runs in this process. A dead worker is detected and its items rerun once.
* ``ray`` (optional extra ``pip install epsilon-gym[ray]``): one Ray task per item.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import threading
from collections import deque
from collections.abc import Callable, Generator, Iterator, Sequence
from concurrent.futures import ALL_COMPLETED, FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

BACKENDS = ("local", "ray")
_THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


class WorkerDied(RuntimeError):
    """A worker process died (SIGKILL, the out-of-memory killer) running the same item twice."""


def available_cores() -> int:
    """The CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _init_worker() -> None:
    for var in _THREAD_VARS:
        os.environ.setdefault(var, "1")


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM into ``KeyboardInterrupt`` while the body runs (main thread only), so the
    cleanup that stops worker processes runs on ``kill`` too."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and terminate the worker processes still alive."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)


def _run_pool(fn: Callable[[Any], Any], queue: deque, workers: int,
              ctx) -> Generator[Any, None, list]:
    """Yield ``fn(item)`` for the items of ``queue`` (at most ``workers`` in flight) in a fresh
    pool. Returns ``[]``, or the items in flight when a worker died (the pool is then gone)."""
    pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker)
    running: dict[Future, Any] = {}
    try:
        while queue or running:
            pool_broke = False
            while queue and len(running) < workers:
                item = queue.popleft()
                try:
                    running[pool.submit(fn, item)] = item
                except BrokenProcessPool:  # a worker died after the last wait: not started
                    queue.appendleft(item)
                    pool_broke = True
                    break
            done, _ = wait(running, return_when=ALL_COMPLETED if pool_broke else FIRST_COMPLETED)
            broken = []
            for fut in done:
                item = running.pop(fut)
                if isinstance(fut.exception(), BrokenProcessPool):
                    broken.append(item)
                else:
                    yield fut.result()
            if broken or pool_broke:
                return broken + list(running.values())
        return []
    finally:
        _stop(pool)


class LocalBackend:
    """Local processes (``workers`` <= 1: in this process). When a worker dies, the items it
    may have been running are rerun once, each alone in a fresh process; an item that kills
    its worker twice raises ``WorkerDied`` naming it (``describe(item)``)."""

    def __init__(self, workers: int | None = None):
        self.workers = max(1, int(workers or available_cores()))

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any],
             describe: Callable[[Any], str] = repr) -> Iterator[Any]:
        if self.workers == 1 or len(items) <= 1:
            for item in items:
                yield fn(item)
            return
        methods = mp.get_all_start_methods()
        ctx = mp.get_context("forkserver" if "forkserver" in methods else "spawn")
        queue = deque(items)
        while queue:
            suspects = yield from _run_pool(fn, queue, min(self.workers, len(queue)), ctx)
            for item in suspects:
                if (yield from _run_pool(fn, deque([item]), 1, ctx)):
                    raise WorkerDied(f"a worker process died twice (killed: out of memory, or "
                                     f"a signal) while running {describe(item)}")


class RayBackend:
    """One Ray task (1 CPU) per item."""

    def __init__(self, workers: int | None = None, address: str | None = None):
        try:
            import ray
        except ImportError:
            raise ValueError("--backend ray needs Ray, which is not installed; install the "
                             "optional extra: pip install 'epsilon-gym[ray]'") from None
        self.ray = ray
        if not ray.is_initialized():
            kwargs = {"ignore_reinit_error": True}
            address = address or os.environ.get("RAY_ADDRESS")
            if address:
                kwargs["address"] = address
            elif workers:
                kwargs["num_cpus"] = int(workers)
            ray.init(**kwargs)

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any],
             describe: Callable[[Any], str] = repr) -> Iterator[Any]:
        ray = self.ray
        remote = ray.remote(num_cpus=1)(fn)
        pending = [remote.remote(item) for item in items]
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                yield ray.get(done[0])
        finally:
            for ref in pending:
                ray.cancel(ref)


def make_backend(name: str = "local", workers: int | None = None):
    """The backend ``name`` (one of ``BACKENDS``) with ``workers`` parallel episodes."""
    if name == "local":
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(workers)
    raise ValueError(f"unknown backend {name!r}; available: {', '.join(BACKENDS)}")
