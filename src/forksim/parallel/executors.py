"""Where independent tasks run: in this process, in local worker processes, or on a Dask cluster.

A task is `(key, function, args)`: `function` is a module-level (picklable) callable and
`args` a tuple of picklable arguments. Every executor runs `function(*args)` for each task
and yields `(key, result)` as tasks finish, in any order; the caller puts them back in its
own order. Workers only compute: the driver (the process that submitted the tasks) writes
any files, so a Dask cluster needs forksim installed on its workers but no shared
filesystem. The sweep (forksim.sweep.runner) and the comparison (forksim.compare.suite)
both run their rides here.

    ex = make_executor(workers=2)                 # or dask_address="tcp://host:8786"
    for key, result in ex.run([("a", f, (1,)), ("b", f, (2,))]):
        ...
    ex.close()

This module imports nothing from forksim but its errors and extras, so any stage may use it.
"""

from __future__ import annotations

import os
import re
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Callable, Hashable, Iterable, Iterator

from forksim.errors import ParameterError

Task = tuple[Hashable, Callable[..., Any], tuple]


def call(function: Callable[..., Any], args: tuple) -> Any:
    """Run one task's function (the one entry point every executor submits)."""
    return function(*args)


class SerialExecutor:
    """One task after another in this process (--workers 1)."""

    name = "serial"
    workers = 1

    def run(self, tasks: Iterable[Task]) -> Iterator[tuple[Hashable, Any]]:
        for key, function, args in tasks:
            yield key, call(function, args)

    def close(self) -> None:
        pass


#: How often a worker process checks that the process driving it is still alive (chosen: 0.5 s,
#: negligible CPU, and an orphan stops within a ride's typical duration).
_PARENT_POLL_S = 0.5


def _exit_with_parent(parent_pid: int) -> None:
    """Worker initializer: leave when the driver dies (a SIGKILLed sweep must not leave orphans).

    A killed driver cannot shut its pool down, and its workers would otherwise
    wait on the task queue forever; a daemon thread notices the re-parenting.
    """
    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(_PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="forksim-parent-watch", daemon=True).start()


#: Most local worker processes per core, chosen: a ride or a case is CPU-bound, so processes beyond
#: the cores only take turns on them (and each holds its own MuJoCo and compiled kernels in memory);
#: 4 per core leaves room for the time a worker waits on its files, and refuses a typo (--workers 1000).
WORKERS_PER_CORE = 4
WORKERS_WHY = f"chosen: {WORKERS_PER_CORE} per core; a ride is CPU-bound, more processes only take turns"


def max_workers() -> int:
    """The most local worker processes a sweep or comparison may start on this machine."""
    return WORKERS_PER_CORE * (os.cpu_count() or 1)


def _check_workers(workers) -> None:
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= max_workers():
        raise ParameterError(f"--workers must be in 1..{max_workers()} ({WORKERS_WHY}), got {workers}")


class ProcessExecutor:
    """`workers` local processes (concurrent.futures.ProcessPoolExecutor) that die with their driver."""

    name = "processes"

    def __init__(self, workers: int):
        _check_workers(workers)
        self.workers = workers

    def run(self, tasks: Iterable[Task]) -> Iterator[tuple[Hashable, Any]]:
        with ProcessPoolExecutor(max_workers=self.workers, initializer=_exit_with_parent,
                                 initargs=(os.getpid(),)) as pool:
            futs = {pool.submit(call, function, args): key for key, function, args in tasks}
            try:
                for f in as_completed(futs):
                    yield futs[f], f.result()
            except BaseException:
                for f in futs:
                    f.cancel()
                raise

    def close(self) -> None:
        pass


#: A Dask scheduler address as `distributed.Client` takes one: a URL with a scheme
#: (tcp://host:8786, tls://..., inproc://..., ws://...), or host:port, the port 1..65535.
_SCHEME_URL = re.compile(r"[A-Za-z][A-Za-z0-9+.-]*://\S+")
_HOST_PORT = re.compile(r"(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):([0-9]{1,5})")


def address_problem(address: str) -> str | None:
    """Why `address` is no Dask scheduler address (see _SCHEME_URL), or None. Checked before any
    connection, so a typo is refused at once rather than after the connection's timeout."""
    if _SCHEME_URL.fullmatch(address):
        return None
    m = _HOST_PORT.fullmatch(address)
    if m and 1 <= int(m.group(1)) <= 65535:
        return None
    return f"expected a scheduler address, host:port or a URL such as tcp://host:8786, got {address!r}"


class DaskExecutor:
    """A Dask distributed cluster: `distributed.Client(address)` (or a Client you made)."""

    name = "dask"

    def __init__(self, address: str | None = None, client: Any = None):
        from forksim import extras

        Client = extras.require("cluster", "distributed", "--dask").Client
        self._own = client is None
        if client is None:
            try:
                client = Client(address, timeout="10s")
            except (OSError, TimeoutError, ValueError) as e:
                raise ParameterError(f"--dask {address}: cannot connect to the scheduler ({type(e).__name__}: "
                                     f"{e})") from None
        self.client = client
        try:
            self.workers = max(1, sum(client.nthreads().values()))
        except Exception:  # noqa: BLE001 -- only used for the summary
            self.workers = 0

    def run(self, tasks: Iterable[Task]) -> Iterator[tuple[Hashable, Any]]:
        from distributed import as_completed as dask_completed

        tasks = list(tasks)
        if not tasks:
            return
        futs = self.client.map(call, [t[1] for t in tasks], [t[2] for t in tasks],
                               key=[f"forksim-task-{i}-{t[0]}" for i, t in enumerate(tasks)], pure=False)
        by_key = {f.key: t[0] for f, t in zip(futs, tasks)}
        try:
            for f in dask_completed(futs):
                yield by_key[f.key], f.result()
        except BaseException:
            self.client.cancel(futs)
            raise

    def close(self) -> None:
        if self._own:
            self.client.close()


def make_executor(workers: int = 1, dask_address: str | None = None, client: Any = None):
    """Dask when an address or client is given, else `workers` local processes (1: this process)."""
    if client is not None or dask_address:
        return DaskExecutor(dask_address, client)
    _check_workers(workers)
    if workers == 1:
        return SerialExecutor()
    return ProcessExecutor(workers)
