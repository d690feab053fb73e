"""Pluggable execution backends: ``imap(fn, items)`` yields ``fn(item)`` as each one finishes.

* ``local`` (default): ``workers`` processes from a ``forkserver`` (or ``spawn``) context, safe
  with torch; one worker runs in this process. Workers use one BLAS/OpenMP thread each.
* ``ray`` (optional extra ``pip install epsilon-gym[ray]``): one Ray task per item, on the
  cluster at ``RAY_ADDRESS`` or a local one. ``ray`` is imported only when this backend is used.

Records are the same whatever the backend: each episode is deterministic in its seed and the
reports sort episodes before aggregating.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any

BACKENDS = ("local", "ray")
_THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def _init_worker() -> None:
    for var in _THREAD_VARS:
        os.environ.setdefault(var, "1")


class LocalBackend:
    """Local processes (``workers`` <= 1: in this process)."""

    def __init__(self, workers: int | None = None):
        self.workers = max(1, int(workers or os.cpu_count() or 1))

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        if self.workers == 1 or len(items) <= 1:
            for item in items:
                yield fn(item)
            return
        methods = mp.get_all_start_methods()
        ctx = mp.get_context("forkserver" if "forkserver" in methods else "spawn")
        with ctx.Pool(min(self.workers, len(items)), initializer=_init_worker) as pool:
            yield from pool.imap_unordered(fn, items, chunksize=1)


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

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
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
