"""Engines that run evaluations on worker processes, and the one the command line asks for.

- :class:`~cosim.tuning.local_pool.LocalExecutor` - spawned local processes, robust to
  workers that die (:mod:`cosim.tuning.local_pool`);
- :class:`~cosim.tuning.dask_engine.DaskExecutor` - an existing Dask cluster
  (:mod:`cosim.tuning.dask_engine`, imported only when asked for);
- what runs inside any worker: :mod:`cosim.tuning.worker`.

Both take a *factory*, a picklable zero-argument callable (e.g. a ``functools.partial`` of a
module-level function) whose result is the *task*, ``task(candidate: dict) -> Evaluation |
float``; each worker builds the task once. Results are yielded by ``map_unordered`` as each
evaluation finishes, so the caller can store each one at once. A task factory that fails
raises :class:`TuningError`: a setup problem, not a property of any candidate.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Protocol

from cosim.tuning.evaluation import Evaluation, Penalty
from cosim.tuning.local_pool import LocalExecutor
from cosim.tuning.worker import Candidate, TaskFactory, describe_exception, run_task

__all__ = ["Executor", "LocalExecutor", "describe_exception", "make_executor", "run_task"]


class Executor(Protocol):
    """What :class:`~cosim.tuning.objective.StoredObjective` needs from an engine."""

    def map_unordered(self, candidates: list[Candidate]) -> Iterator[tuple[Candidate, Evaluation]]:
        """Evaluate every candidate; yield ``(candidate, evaluation)`` as each finishes."""
        ...

    def close(self) -> None:
        """Release the workers."""
        ...

    def __enter__(self) -> Executor: ...

    def __exit__(self, *exc: object) -> None: ...


def make_executor(
    factory: TaskFactory,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    penalty: Penalty | None = None,
) -> Executor:
    """The engine the command line asks for: Dask if ``scheduler`` is given, else local."""
    if scheduler is not None:
        from cosim.tuning.dask_engine import DaskExecutor

        return DaskExecutor(factory, scheduler, penalty=penalty)
    return LocalExecutor(factory, workers, penalty=penalty)
