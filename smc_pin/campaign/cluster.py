"""The Dask side campaigns and tuning share: the client, and tasks retried past lost workers.

`run_tasks` submits tasks and yields their outcomes as they finish. A task that fails because
of the machinery (a lost or killed worker, a cancelled future, a closed connection, an
out-of-memory kill, a timeout) is submitted again, at most `retries` times; any other
exception is the task's own and is handed back at once. On exit, however it happens (the
last outcome, an exception, Ctrl-C, the caller stopping early), every pending future is
cancelled.
"""

from __future__ import annotations

import logging
import os
import uuid
from collections.abc import Callable, Generator, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

if TYPE_CHECKING:
    from distributed import Client

__all__ = [
    "INFRASTRUCTURE_ERRORS",
    "TaskOutcome",
    "client_for",
    "is_infrastructure_error",
    "run_tasks",
    "worker_threads",
]

#: the exception names that mean the machinery failed, not the task's code
INFRASTRUCTURE_ERRORS = (
    "KilledWorker",
    "CancelledError",
    "FutureCancelledError",
    "CommClosedError",
    "StreamClosedError",
    "MemoryError",
    "TimeoutError",
    "ConnectionError",
    "ConnectionResetError",
    "BrokenPipeError",
    "WorkerLost",
)
#: how many times an infrastructure failure is retried, by default
RETRIES = 2


def is_infrastructure_error(exc: BaseException) -> bool:
    """True when `exc` (or a class it derives from) is one of `INFRASTRUCTURE_ERRORS`."""
    return any(cls.__name__ in INFRASTRUCTURE_ERRORS for cls in type(exc).__mro__)


class TaskOutcome(NamedTuple):
    """One task's end.

    Attributes:
        task: the task's position in the list given to `run_tasks`.
        value: its result (None when it failed).
        error: the exception of its last attempt, or None.
        attempts: how many times it was submitted.
    """

    task: int
    value: Any
    error: BaseException | None
    attempts: int

    @property
    def infrastructure(self) -> bool:
        """The task failed because of the machinery (after its retries)."""
        return self.error is not None and is_infrastructure_error(self.error)


def run_tasks(
    client: Client,
    fn: Callable[..., Any],
    tasks: Sequence[tuple[Any, ...]],
    *,
    keys: Sequence[str] | None = None,
    retries: int = RETRIES,
) -> Generator[TaskOutcome, None, None]:
    """Submit `fn(*args)` for every `args` of `tasks`; yield outcomes as they finish.

    Args:
        client: the Dask client.
        fn: the task function (importable: the workers unpickle it by name).
        tasks: the arguments of each task.
        keys: optional Dask keys, one per task (a retry appends `-retry<n>-<random>`, a key
            the cluster has not seen); default random keys (`pure=False`).
        retries: how many times an infrastructure failure is resubmitted.
    """
    from distributed import as_completed

    def submit(i: int, attempt: int) -> Any:
        if keys is None:
            return client.submit(fn, *tasks[i], pure=False)
        key = keys[i] if attempt == 1 else f"{keys[i]}-retry{attempt - 1}-{uuid.uuid4().hex[:6]}"
        return client.submit(fn, *tasks[i], key=key)

    pending: dict[Any, tuple[int, int]] = {}
    try:
        for i in range(len(tasks)):
            pending[submit(i, 1)] = (i, 1)
        queue = as_completed(list(pending))  # type: ignore[no-untyped-call]
        for future in queue:
            i, attempt = pending.pop(future)
            try:
                value = future.result()
            except BaseException as exc:
                if isinstance(exc, KeyboardInterrupt | GeneratorExit):
                    raise
                if is_infrastructure_error(exc) and attempt <= retries:
                    again = submit(i, attempt + 1)
                    pending[again] = (i, attempt + 1)
                    queue.add(again)  # type: ignore[no-untyped-call]
                    continue
                yield TaskOutcome(i, None, exc, attempt)
                continue
            yield TaskOutcome(i, value, None, attempt)
    finally:
        if pending:
            client.cancel(list(pending))  # type: ignore[no-untyped-call]


def client_for(
    scheduler: str | None,
    workers: int | None,
    dashboard: bool,
    say: Callable[[str], None],
    own: list[Any],
) -> Client:
    """A client of `scheduler`, of DASK_SCHEDULER_ADDRESS, or of a new loopback LocalCluster.

    What this call starts is appended to `own` (close it in reverse order).
    """
    from distributed import Client, LocalCluster

    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    if address:
        client = Client(address)  # type: ignore[no-untyped-call]
        own.append(client)
        return client
    cluster = LocalCluster(  # type: ignore[no-untyped-call]
        n_workers=workers or os.cpu_count() or 1,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        # dashboard_address=None would serve on port 8787: the scheduler always runs an HTTP
        # server (health routes); keep it on loopback, on a free port, dashboard or not
        dashboard_address="127.0.0.1:0",
        scheduler_kwargs={"dashboard": dashboard},
        silence_logs=logging.ERROR,
    )
    own.append(cluster)
    client = Client(cluster)  # type: ignore[no-untyped-call]
    own.append(client)
    if dashboard:
        import importlib.util

        pages = "" if importlib.util.find_spec("bokeh") else " (install bokeh>=3.1 for its pages)"
        say(f"dashboard: {cluster.dashboard_link}{pages}")
    return client


def worker_threads(client: Client) -> int:
    """The cluster's worker threads (at least 1)."""
    info = client.scheduler_info()
    return int(sum(w.get("nthreads", 1) for w in info.get("workers", {}).values())) or 1
