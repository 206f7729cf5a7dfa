"""Where evaluations run: this process, local worker processes, or a Dask distributed cluster.

All three offer ``imap_unordered(fn, items)``, yielding ``(item_number, result)`` as tasks
finish, so scans and optimisers do not care which one they use.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from wormsim.errors import ConfigError


class Executor:
    """Base class: runs ``fn(item)`` for many items."""

    workers: int = 1
    description: str = ""

    def imap_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[int, Any]]:
        """Yield ``(position of the item, fn(item))`` in order of completion."""
        raise NotImplementedError

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        """``[fn(item) for item in items]``, computed in parallel."""
        items = list(items)
        out: list[Any] = [None] * len(items)
        for i, value in self.imap_unordered(fn, items):
            out[i] = value
        return out

    def close(self) -> None:
        """Release the workers."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialExecutor(Executor):
    """Everything in this process, in order."""

    description = "this process"

    def imap_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[int, Any]]:
        for i, item in enumerate(items):
            yield i, fn(item)


class ProcessExecutor(Executor):
    """Local worker processes (started fresh with ``spawn``; each loads the cached kernels once).

    Parameters
    ----------
    workers : int
        Processes to start.
    """

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.description = f"{workers} local processes"
        self._pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))

    def imap_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[int, Any]]:
        futures = {self._pool.submit(fn, item): i for i, item in enumerate(items)}
        pending = set(futures)
        try:
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in finished:
                    yield futures[future], future.result()
        finally:
            for future in pending:
                future.cancel()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor(Executor):
    """Tasks on an existing Dask distributed cluster.

    Tasks lost with a worker are rerun elsewhere by the scheduler; results come back to this
    process, which alone writes them, so nothing is lost or written twice.

    Parameters
    ----------
    address : str
        The scheduler, e.g. ``tcp://10.0.0.5:8786``.
    timeout : float
        Seconds to wait for the connection and for a first worker.

    Raises
    ------
    ConfigError
        The distributed package is missing, the scheduler cannot be reached, or it has no workers.
    """

    def __init__(self, address: str, timeout: float = 5.0) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError("--scheduler needs dask.distributed: pip install 'wormsim[dask]'") from None
        address = scheduler_address(address)
        try:
            self._client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ConfigError(f"--scheduler {address!r}: cannot reach the Dask scheduler ({reason})") from None
        try:
            self._client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, OSError):
            self._client.close()
            raise ConfigError(f"--scheduler {address!r}: the cluster has no workers") from None
        self.workers = max(1, sum(self._client.nthreads().values()))
        self.description = f"Dask cluster at {address} ({self.workers} worker threads)"

    def imap_unordered(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[int, Any]]:
        from distributed import as_completed

        items = list(items)
        futures = self._client.map(fn, items, pure=False)
        position = {f.key: i for i, f in enumerate(futures)}
        try:
            for future, value in as_completed(futures, loop=self._client.loop, with_results=True):
                yield position[future.key], value
        finally:
            self._client.cancel([f for f in futures if not f.done()])

    def close(self) -> None:
        self._client.close()


SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


def scheduler_address(address: str) -> str:
    """``address`` as ``SCHEME://HOST:PORT`` (``tcp://`` if none is given), checked before any connection.

    Raises
    ------
    ConfigError
        Not of the form ``[SCHEME://]HOST:PORT`` with a known scheme and a port number.
    """
    text = address.strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    host, colon, port = rest.rpartition(":")
    if scheme not in SCHEMES or not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(
            f"--scheduler {address!r}: expected [SCHEME://]HOST:PORT, e.g. tcp://10.0.0.5:8786 "
            f"(schemes: {', '.join(SCHEMES)})"
        )
    return f"{scheme}://{host}:{port}"


def make_executor(workers: int | None = None, scheduler: str | None = None) -> Executor:
    """The executor for ``--workers N`` (default: one process per core) or ``--scheduler ADDRESS``.

    ``workers = 1`` runs in this process.
    """
    if scheduler is not None:
        return DaskExecutor(scheduler)
    if workers is None:
        workers = os.cpu_count() or 1
    if workers < 1:
        raise ConfigError(f"--workers {workers}: must be >= 1")
    if workers == 1:
        return SerialExecutor()
    return ProcessExecutor(workers)
