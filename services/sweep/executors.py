"""Where the runs go: a pool of local processes, or a Dask cluster (the `distributed` package).

Both hand every finished row to `on_row` on the calling thread, call `idle` at least every half
second while they wait (the results writer flushes then), and stop taking new runs once
`should_stop` says so: runs not yet started are cancelled, and only finished runs give rows.

- `LocalPool`: `concurrent.futures.ProcessPoolExecutor` over spawned processes, which ignore
  SIGINT (a Ctrl-C in the terminal reaches the whole process group; the sweep decides) and
  leave a run early through a shared stop event. A worker that dies breaks the pool: the runs
  it held go to a new pool; a run whose pool broke `MAX_ATTEMPTS` times becomes an error row.
- `DaskCluster`: a `distributed.Client` on a running scheduler (`--cluster tcp://HOST:PORT`) or
  on a `LocalCluster` of N one-thread worker processes bound to 127.0.0.1. The scheduler retries
  a run whose worker died on another worker (its `allowed-failures`, 3 by default, then
  `KilledWorker`, which becomes the row's error).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import signal
import threading
from collections import Counter, deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from pursuit_msgs.errors import PursuitError
from services.sweep.cases import Case
from services.sweep.run_case import Row, case_row, run_case

MAX_ATTEMPTS = 3
CONNECT_TIMEOUT = "10s"
WORKER_PRELOAD = "services.sweep.dask_worker"
WAIT_S = 0.25
LOOPBACK = "127.0.0.1"

RowCallback = Callable[[Row], None]


class ClusterError(PursuitError):
    """The cluster to run on cannot be used."""


class Executor(Protocol):
    def describe(self) -> str: ...

    def run(
        self,
        cases: Sequence[Case],
        on_row: RowCallback,
        should_stop: Callable[[], bool],
        idle: Callable[[], None],
    ) -> None: ...


# -- local processes --------------------------------------------------------------------------

_worker_stopped = threading.Event()
"""In a pool process: set once the pool's stop event is. The run asks it every tick, and the
shared event itself costs a lock on a semaphore each time (~8 % of a run, measured), so a
thread of the worker waits on the shared event and sets this plain one."""


def _init_worker(stop: Any) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        stop.wait()
        _worker_stopped.set()

    threading.Thread(target=watch, name="sweep-stop", daemon=True).start()


def _pool_run(case: Case) -> Row | None:
    return run_case(case, should_stop=_worker_stopped.is_set)


class LocalPool:
    def __init__(self, workers: int) -> None:
        self.workers = workers

    def describe(self) -> str:
        return f"{self.workers} local process{'es' if self.workers != 1 else ''}"

    def run(
        self,
        cases: Sequence[Case],
        on_row: RowCallback,
        should_stop: Callable[[], bool],
        idle: Callable[[], None],
    ) -> None:
        todo = deque(cases)
        attempts: Counter[str] = Counter()
        context = multiprocessing.get_context("spawn")
        while todo and not should_stop():
            stop = context.Event()
            with ProcessPoolExecutor(
                self.workers, mp_context=context, initializer=_init_worker, initargs=(stop,)
            ) as pool:
                self._drain(pool, stop, todo, attempts, on_row, should_stop, idle)

    def _drain(
        self,
        pool: ProcessPoolExecutor,
        stop: Any,
        todo: deque[Case],
        attempts: Counter[str],
        on_row: RowCallback,
        should_stop: Callable[[], bool],
        idle: Callable[[], None],
    ) -> None:
        """Feed `pool` until `todo` is empty, the pool breaks or the sweep stops. At most two
        runs per worker are in flight, so a broken pool costs only those few."""
        in_flight: dict[Future[Row | None], Case] = {}
        broken = False
        while todo or in_flight:
            stopping = should_stop()
            if stopping:
                stop.set()
                for future in [f for f in in_flight if f.cancel()]:
                    todo.appendleft(in_flight.pop(future))
            while todo and not broken and not stopping and len(in_flight) < 2 * self.workers:
                case = todo.popleft()
                in_flight[pool.submit(_pool_run, case)] = case
            if not in_flight:
                return
            done, _ = wait(in_flight, timeout=WAIT_S, return_when=FIRST_COMPLETED)
            for future in done:
                case = in_flight.pop(future)
                try:
                    row = future.result()
                except BrokenProcessPool:
                    broken = True
                    attempts[case.run_id] += 1
                    if attempts[case.run_id] >= MAX_ATTEMPTS:
                        on_row(case_row(case, f"WorkerDied: its process died {MAX_ATTEMPTS} times"))
                    else:
                        todo.appendleft(case)
                    continue
                if row is not None:
                    on_row(row)
            idle()
            if broken and not in_flight:
                return


# -- Dask -------------------------------------------------------------------------------------


class DaskCluster:
    """`address` of a running scheduler, or None for a LocalCluster of `local_workers`."""

    def __init__(self, address: str | None, local_workers: int = 2) -> None:
        self.address = address
        self.local_workers = local_workers

    def describe(self) -> str:
        if self.address is not None:
            return f"the Dask cluster at {self.address}"
        return f"a local Dask cluster of {self.local_workers} workers on {LOOPBACK}"

    def run(
        self,
        cases: Sequence[Case],
        on_row: RowCallback,
        should_stop: Callable[[], bool],
        idle: Callable[[], None],
    ) -> None:
        from distributed import Client, LocalCluster

        with contextlib.ExitStack() as stack:
            if self.address is not None:
                try:
                    client = stack.enter_context(Client(self.address, timeout=CONNECT_TIMEOUT))
                except (OSError, ValueError, TimeoutError) as exc:
                    message = " ".join(str(exc).split()) or type(exc).__name__
                    raise ClusterError(
                        f"cannot reach the Dask scheduler at {self.address}: {message}"
                    ) from None
            else:
                cluster = stack.enter_context(
                    LocalCluster(
                        n_workers=self.local_workers,
                        threads_per_worker=1,
                        processes=True,
                        host=LOOPBACK,
                        scheduler_port=0,
                        # None would still open an HTTP server on port 8787: pick a free one
                        dashboard_address=f"{LOOPBACK}:0",
                        # A run's error comes back with its row; below CRITICAL the workers
                        # would also print, as tracebacks, the heartbeats that race the
                        # scheduler's shutdown on Ctrl-C.
                        silence_logs=logging.CRITICAL,
                        preload=[WORKER_PRELOAD],
                    )
                )
                client = stack.enter_context(Client(cluster))
            self._drain(client, cases, on_row, should_stop, idle)

    @staticmethod
    def _drain(
        client: Any,
        cases: Sequence[Case],
        on_row: RowCallback,
        should_stop: Callable[[], bool],
        idle: Callable[[], None],
    ) -> None:
        from distributed import wait as dask_wait

        futures = client.map(run_case, list(cases), pure=False)
        case_of = dict(zip((f.key for f in futures), cases, strict=True))
        pending = set(futures)
        try:
            while pending:
                if should_stop():
                    return
                try:
                    done, pending = dask_wait(
                        pending, timeout=WAIT_S, return_when="FIRST_COMPLETED"
                    )
                except TimeoutError:
                    idle()
                    continue
                for future in done:
                    case = case_of[future.key]
                    if future.status == "finished":
                        row = future.result()
                        if row is not None:
                            on_row(row)
                    elif future.status == "error":
                        exc = future.exception()
                        on_row(case_row(case, f"{type(exc).__name__}: {exc}"))
                    else:
                        on_row(
                            case_row(
                                case, f"Cancelled: the cluster dropped the run ({future.status})"
                            )
                        )
                idle()
        finally:
            if pending:
                client.cancel(list(pending))
