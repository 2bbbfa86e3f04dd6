"""Where the chunks run: in this process, or on a Dask cluster (strategies, passed as objects).

An engine maps a chunk function over ``(task id, args)`` tasks, calling
``fn(payload, *args)``, and yields ``(task id, result)`` pairs as they finish, in any order;
the study puts them in order and checks them. Neither engine changes a result: the chunk
function is deterministic and gets the same inputs everywhere.
"""

from __future__ import annotations

import logging
import os
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import InputError

Task = tuple[Any, tuple]


class AbstractEngine:
    """Runs ``fn(payload, *args)`` for every ``(task id, args)``; yields ``(task id, result)``."""

    def map(self, fn: Callable, payload: Any, tasks: Sequence[Task]) -> Iterator[tuple[int, Any]]:
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError


@dataclass(frozen=True)
class InProcess(AbstractEngine):
    """Every chunk in this process, one after another (no Dask)."""

    def map(self, fn, payload, tasks):
        for i, a in tasks:
            yield i, fn(payload, *a)

    def describe(self) -> str:
        return "in process"


@dataclass(frozen=True)
class DaskCluster(AbstractEngine):
    """Chunks as ``dask.distributed`` tasks.

    Args:
        address: a running scheduler (``tcp://host:port``); ``None`` starts a ``LocalCluster``
            of ``workers`` processes (one thread each) listening on 127.0.0.1 only, closed when
            the study ends.
        workers: local worker processes (default: the cores); ignored with ``address``.
        connect_timeout: seconds to wait for the scheduler at ``address``.
        label: the prefix of the task keys (what the scheduler's dashboard shows); the
            research scripts (``experiments/``) that run on this engine name theirs.

    The scene goes to the cluster once, as a task of its own that every chunk depends on;
    each chunk task carries only its suns. A worker that dies mid-task is replaced (the local
    cluster's nannies restart it) and the scheduler reruns its tasks elsewhere; results are
    yielded as tasks complete. The scene is a task, not scattered data, so that it survives
    the death of every worker that holds it: the scheduler keeps the task and computes it
    again, where scattered data would be lost and the chunks that need it cancelled (seen
    when a worker died while its replacement had not yet received a broadcast copy).
    """

    address: str | None = None
    workers: int | None = None
    connect_timeout: float = 30.0
    label: str = "sun-study"

    def n_local_workers(self) -> int:
        return int(self.workers) if self.workers else (os.cpu_count() or 1)

    def describe(self) -> str:
        if self.address:
            return f"dask scheduler {self.address}"
        return f"local dask cluster of {self.n_local_workers()} worker process(es) on 127.0.0.1"

    def _client(self):
        from distributed import Client, LocalCluster

        if self.address:
            try:
                return Client(self.address, timeout=self.connect_timeout), None
            except (OSError, TimeoutError) as e:
                raise InputError(f"--scheduler {self.address}: cannot connect ({e})") from None
        cluster = LocalCluster(n_workers=self.n_local_workers(), threads_per_worker=1,
                               processes=True, host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.ERROR)
        return Client(cluster), cluster

    def map(self, fn, payload, tasks):
        import dask
        from distributed import as_completed

        if not tasks:
            return
        client, cluster = self._client()
        try:
            run = uuid.uuid4().hex[:12]
            # one copy in the graph, on purpose: no "large graph" warning for a big scene
            with dask.config.set({"distributed.admin.large-graph-warning-threshold": "64GiB"}):
                shared = client.submit(_the_payload, payload, key=f"{self.label}-{run}-scene",
                                       pure=False)
            futures = {client.submit(fn, shared, *a, key=f"{self.label}-{run}-{i}", pure=False): i
                       for i, a in tasks}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def _the_payload(payload: Any) -> Any:
    """The study's scene as a Dask task's result (:meth:`DaskCluster.map`)."""
    return payload
