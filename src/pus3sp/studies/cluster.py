"""The package's one parallel engine: Dask distributed, from one process on a laptop to a cluster.

:func:`connect` gives an :class:`Engine`, a context manager that runs tasks:

* ``workers == 1`` (and no scheduler): in this process, one task after the other, without Dask;
* ``workers == N > 1``: an embedded ``LocalCluster`` of N worker processes with one thread each,
  every socket on the loopback interface (127.0.0.1) only;
* ``scheduler="tcp://host:8786"``: an existing cluster (``dask scheduler`` and ``dask worker ADDRESS``),
  reached within ``timeout_s`` or refused with an :class:`~pus3sp.errors.InputError`.

Tasks are plain module-level functions of picklable arguments; their results come back to this
process. :meth:`Engine.imap` yields results in submission order, :meth:`Engine.imap_unordered` as
they finish; both keep at most ``in_flight`` tasks submitted at a time, so memory stays bounded
however many tasks there are. Neither depends on the number of workers: each task is the same
deterministic function of its arguments (Dask's workers run numpy with one BLAS thread each).
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from types import TracebackType
from typing import Any, TypeVar

from pus3sp.errors import InputError

R = TypeVar("R")

DEFAULT_TIMEOUT_S = 10.0


def core_count() -> int:
    """The number of cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def capped_workers(requested: int | None, option: str = "--workers", say: Callable[[str], None] | None = None) -> int:
    """``requested`` worker processes (default: one per core), capped at the core count with a message.

    Raises:
        InputError: ``requested`` < 1.
    """
    cores = core_count()
    if requested is None:
        return cores
    if requested < 1:
        raise InputError(f"{option} {requested}: must be >= 1")
    if requested > cores:
        if say is not None:
            say(
                f"{option} {requested} capped at {cores}: this machine has {cores} cores (more worker processes "
                "would only compete for them)"
            )
        return cores
    return requested


#: Seconds from starting a local cluster of two workers to a first task's result, measured by
#: ``scripts/benchmark_jobs.py`` on a 2-core machine at load average 4.6 (4.8 s; 3.9 - 9.3 s over runs,
#: docs/sweeps.md): a run that a cluster would shorten by less than this is faster in one process.
LOCAL_CLUSTER_STARTUP_S = 4.8
#: Fewest cores on which local workers can pay off: this process runs the scheduler and gathers and writes
#: every result itself, so on 2 cores two workers compete with it and with each other (``--jobs 2`` measured
#: 1.56x slower there).
MIN_CORES_FOR_LOCAL_CLUSTER = 3


@dataclass(frozen=True)
class WorkerPlan:
    """Where a run's tasks go: ``workers`` local worker processes (1: this process, no Dask), for
    ``requested``, and why (one sentence)."""

    requested: int
    workers: int
    reason: str

    def as_dict(self) -> dict[str, Any]:
        """The plan as recorded in summary.json."""
        return {"requested": self.requested, "worker_processes": self.workers, "reason": self.reason}


def plan_local_workers(
    requested: int,
    serial_s: float,
    cores: int | None = None,
    startup_s: float = LOCAL_CLUSTER_STARTUP_S,
    here_s: float = 0.0,
) -> WorkerPlan:
    """Use ``requested`` local workers only where they can pay off.

    ``serial_s``: the estimated time of the run's parallel part in this process [s]; ``here_s``: the time
    this process itself spends per run on the cluster's behalf (its scheduler, receiving the results),
    which no number of workers takes over. ``W`` workers take at least ``max(serial_s / W, here_s)``, so
    they save at most ``serial_s - max(serial_s / W, here_s)``; that has to exceed the cluster's start-up
    ``startup_s``, and the machine needs at least :data:`MIN_CORES_FOR_LOCAL_CLUSTER` cores. Otherwise
    the plan is this process.
    """
    if requested <= 1:
        return WorkerPlan(requested, 1, "one job requested: this process")
    cores = core_count() if cores is None else cores
    workers = min(requested, cores)
    if cores < MIN_CORES_FOR_LOCAL_CLUSTER:
        return WorkerPlan(
            requested,
            1,
            f"this machine has {cores} core{'s' if cores != 1 else ''}: local workers would compete with this "
            "process, which runs their scheduler and gathers and writes their results, so the run goes faster "
            "in this process",
        )
    saved = serial_s - max(serial_s / workers, here_s)
    if saved <= startup_s:
        return WorkerPlan(
            requested,
            1,
            f"the run takes about {serial_s:.2g} s in this process; {workers} workers would save at most "
            f"{max(saved, 0.0):.2g} s, less than the {startup_s:g} s a local cluster takes to start",
        )
    return WorkerPlan(
        requested,
        workers,
        f"{workers} local workers save up to {saved:.2g} s of about {serial_s:.2g} s, more than the "
        f"{startup_s:g} s start-up of the cluster",
    )


class Engine:
    """Runs tasks in this process (``client is None``) or on a Dask cluster; see the module docstring.

    Attributes:
        client: the ``distributed.Client``, or None for one process.
        slots: how many tasks run at once (worker threads of the cluster, 1 in one process).
        dashboard: the address of the Dask dashboard, or None where it is not available.
        description: e.g. ``"2 local worker processes"`` or ``"the cluster at tcp://..."``.
    """

    def __init__(self, client: Any = None, cluster: Any = None, description: str = "this process") -> None:
        self.client = client
        self._cluster = cluster
        self.description = description
        self.slots = 1
        self.dashboard: str | None = None
        if client is not None:
            self.slots = max(1, sum(client.nthreads().values()))
            services = client.scheduler_info().get("services", {})
            self.dashboard = client.dashboard_link if "dashboard" in services and _dashboard_available() else None

    def __enter__(self) -> Engine:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect; an embedded cluster's worker processes end."""
        if self.client is not None:
            self.client.close()
            self.client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def imap(self, fn: Callable[..., R], args: Iterable[tuple[Any, ...]], in_flight: int | None = None) -> Iterator[R]:
        """``fn(*a)`` for each ``a`` in ``args``, yielded in order, at most ``in_flight`` tasks submitted
        (default: twice the slots)."""
        if self.client is None:
            for a in args:
                yield fn(*a)
            return
        limit = in_flight or 2 * self.slots
        pending: deque[Any] = deque()
        todo = iter(args)
        try:
            for a in todo:
                pending.append(self.client.submit(fn, *a, pure=False))
                if len(pending) >= limit:
                    break
            while pending:
                result = pending.popleft().result()
                nxt = next(todo, None)
                if nxt is not None:
                    pending.append(self.client.submit(fn, *nxt, pure=False))
                yield result
        finally:
            for f in pending:
                f.cancel()

    def imap_unordered(
        self, fn: Callable[..., R], args: Iterable[tuple[Any, ...]], in_flight: int | None = None
    ) -> Iterator[tuple[int, R]]:
        """``(k, fn(*args[k]))`` as the tasks finish, at most ``in_flight`` submitted (default: twice the slots)."""
        if self.client is None:
            for k, a in enumerate(args):
                yield k, fn(*a)
            return
        from distributed import as_completed

        limit = in_flight or 2 * self.slots
        todo = enumerate(args)
        submitted: dict[Any, tuple[int, Any]] = {}
        running = as_completed(with_results=True)  # results gathered as tasks finish: no round trip each

        def submit(k: int, a: tuple[Any, ...]) -> None:
            assert self.client is not None
            f = self.client.submit(fn, *a, pure=False)
            submitted[f.key] = (k, f)
            running.add(f)

        try:
            for k, a in todo:
                submit(k, a)
                if len(submitted) >= limit:
                    break
            for f, result in running:
                k, _ = submitted.pop(f.key)
                nxt = next(todo, None)
                if nxt is not None:
                    submit(*nxt)
                yield k, result
        finally:
            running.clear()
            for _, f in submitted.values():
                f.cancel()


def connect(
    workers: int | None = 1,
    scheduler: str | None = None,
    *,
    timeout_s: float = DEFAULT_TIMEOUT_S,
) -> Engine:
    """The engine for ``workers`` local processes (None: one per core) or an existing ``scheduler``.

    Raises:
        InputError: both given, ``workers`` < 1, a malformed address, or no scheduler answering at
            ``scheduler`` within ``timeout_s`` seconds.
    """
    if scheduler is not None:
        if workers not in (None, 1):
            raise InputError("give either --workers (a local cluster) or --scheduler (an existing one), not both")
        return _connect_scheduler(scheduler, timeout_s)
    n = core_count() if workers is None else int(workers)
    if n < 1:
        raise InputError(f"workers = {n}: must be >= 1")
    if n == 1:
        return Engine()
    import logging

    from distributed import Client, LocalCluster

    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address="127.0.0.1:0",  # a free port: two runs at once never collide
        silence_logs=logging.ERROR,
    )
    try:
        client = Client(cluster, timeout=timeout_s)
    except BaseException:
        cluster.close()
        raise
    return Engine(client, cluster, f"{n} local worker processes")


def _dashboard_available() -> bool:
    """The dashboard's pages need bokeh (without it the scheduler serves only /health and /metrics)."""
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def _connect_scheduler(address: str, timeout_s: float) -> Engine:
    if not (timeout_s > 0):
        raise InputError(f"connection timeout {timeout_s!r} s must be > 0")
    from distributed import Client

    try:
        client = Client(address, timeout=timeout_s)
    except (OSError, TimeoutError) as exc:
        raise InputError(
            f"no Dask scheduler answered at {address!r} within {timeout_s:g} s ({type(exc).__name__}: {exc}); "
            "start one with `dask scheduler` and workers with `dask worker ADDRESS`"
        ) from None
    except (ValueError, TypeError) as exc:
        raise InputError(f"--scheduler {address!r} is not a scheduler address such as tcp://host:8786: {exc}") from None
    except Exception as exc:  # something answered, but not a Dask scheduler (e.g. a garbled handshake)
        raise InputError(
            f"the server at {address!r} did not answer as a Dask scheduler ({type(exc).__name__}: {exc})"
        ) from None
    try:
        _check_workers(client, address)
    except BaseException:
        client.close()
        raise
    return Engine(client, None, f"the cluster at {address}")


def _check_workers(client: Any, address: str) -> None:
    """The cluster has workers, and each has the same pus3sp as this process."""
    from pus3sp._version import __version__

    if not client.nthreads():
        raise InputError(f"the Dask scheduler at {address!r} has no workers: start some with `dask worker {address}`")
    from importlib.metadata import version

    try:
        versions = client.run(version, "pus3sp")
    except Exception as exc:
        raise InputError(
            f"workers of {address!r} cannot run pus3sp ({type(exc).__name__}: {exc}): install it on every worker"
        ) from None
    wrong = {w: v for w, v in versions.items() if v != __version__}
    if wrong:
        raise InputError(
            f"workers of {address!r} run another pus3sp than this one ({__version__}): {wrong}; install the same "
            "version on every worker"
        )
