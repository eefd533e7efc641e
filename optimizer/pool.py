"""The project's one local process pool (here, as the optimizer package stands alone and the
co-simulation's tuning engine builds on it).

Three ways of using it: :meth:`ProcessPool.map` returns results in submission order (the
optimizers' ``workers=N``, scipy's semantics), :meth:`ProcessPool.as_completed` yields them as
they finish with a bounded number in flight (``bench-optimizers``, which writes every finished
run at once so that an interrupted benchmark keeps them), and :meth:`ProcessPool.submit` with
:meth:`ProcessPool.worker_processes` and :meth:`ProcessPool.terminate` for an engine that
watches its workers (``cosim.tuning.local_pool``: a worker that dies is blamed and retried).
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing.context import BaseContext
from typing import Any

__all__ = ["ProcessPool"]


def _init_worker(
    ignore_sigint: bool, initializer: Callable[..., None] | None, initargs: tuple
) -> None:
    if ignore_sigint:  # workers leave Ctrl-C to the main process, which keeps the results
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    if initializer is not None:
        initializer(*initargs)


class ProcessPool:
    """A pool of ``processes`` local worker processes; use as a context manager or
    :meth:`close` it.

    Args:
        processes: number of worker processes (>= 1).
        ignore_sigint: workers ignore Ctrl-C, so that only the main process sees it.
        mp_context: a :mod:`multiprocessing` context (e.g. ``get_context("spawn")``).
        initializer, initargs: run once in every worker as it starts.
    """

    def __init__(
        self,
        processes: int,
        *,
        ignore_sigint: bool = False,
        mp_context: BaseContext | None = None,
        initializer: Callable[..., None] | None = None,
        initargs: tuple = (),
    ) -> None:
        self.processes = int(processes)
        self._executor = ProcessPoolExecutor(
            max_workers=self.processes,
            mp_context=mp_context,
            initializer=_init_worker,
            initargs=(ignore_sigint, initializer, tuple(initargs)),
        )

    def submit(self, func: Callable[..., Any], *args: Any) -> Future:
        """``func(*args)`` on a worker; a ``BrokenProcessPool`` once a worker has died."""
        return self._executor.submit(func, *args)

    def worker_processes(self) -> list[Any]:
        """The worker processes started so far (their exit codes tell how a dead one ended)."""
        return list((getattr(self._executor, "_processes", None) or {}).values())

    def terminate(self) -> None:
        """Stop the running tasks now: terminate the workers (then :meth:`close`)."""
        terminate_workers = getattr(self._executor, "terminate_workers", None)  # Python 3.14
        if terminate_workers is not None:
            terminate_workers()
            return
        for process in self.worker_processes():
            if process.is_alive():
                process.terminate()

    def map(self, func: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        """``[func(x) for x in items]`` on the workers, in chunks, in submission order."""
        items = list(items)
        chunksize = max(1, len(items) // (4 * self.processes))
        return list(self._executor.map(func, items, chunksize=chunksize))

    def as_completed(
        self, func: Callable[[Any], Any], items: Iterable[Any], window: int = 4
    ) -> Iterator[Any]:
        """``func(x)`` for every item, yielded as each finishes; at most ``window`` tasks per
        worker are queued at a time. Leaving the loop early (an exception, Ctrl-C) cancels
        what has not started."""
        queue = iter(items)
        pending: set[Future] = set()
        try:
            for item in queue:
                pending.add(self._executor.submit(func, item))
                if len(pending) >= window * self.processes:
                    break
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in finished:
                    yield future.result()
                    nxt = next(queue, _END)
                    if nxt is not _END:
                        pending.add(self._executor.submit(func, nxt))
        finally:
            for future in pending:
                future.cancel()

    def close(self) -> None:
        """Stop the workers (queued tasks are cancelled, running ones finish)."""
        self._executor.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> ProcessPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_END = object()
