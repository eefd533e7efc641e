"""What every engine runs inside its worker: the task built once, each candidate run safely.

A *factory* is a picklable zero-argument callable whose result is the *task*,
``task(candidate: dict) -> Evaluation | float``. :func:`build_task` builds it (a failure is
an :class:`InitFailure`, a setup error reported to the main process, never a candidate's
failure); :func:`run_task` turns whatever one call does into a clean, picklable
:class:`Evaluation`. This module imports only numpy and the evaluation record, so a worker
starts light.
"""

from __future__ import annotations

import pickle
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, TypeVar

import numpy as np

from cosim.tuning.errors import TuningError, TuningInputError
from cosim.tuning.evaluation import Evaluation, Penalty, failed, to_jsonable

Candidate = dict[str, Any]
Task = Callable[[Candidate], "Evaluation | float"]
TaskFactory = Callable[[], Task]

_MAX_REASON = 2000
T = TypeVar("T")


@dataclass(frozen=True)
class InitFailure:
    """Returned by a worker whose task factory raised: a setup error, not a candidate's."""

    message: str


def describe_exception(exc: BaseException) -> str:
    """``"ExceptionType: message"``, robust to exceptions whose ``str`` itself fails."""
    try:
        text = str(exc)
    except Exception:  # a broken __str__ must not hide the type
        text = "<message unavailable>"
    reason = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return reason if len(reason) <= _MAX_REASON else reason[: _MAX_REASON - 3] + "..."


def run_task(task: Task, candidate: Candidate, penalty: Penalty) -> Evaluation:
    """Run ``task(candidate)`` and turn whatever happens into a clean, picklable Evaluation.

    A number returned by the task means a completed run with that fitness.  Exceptions
    (``SystemExit`` included) and malformed results become failed evaluations.  The wall time
    is measured here.  Metrics are converted to plain JSON types inside the worker, so the
    main process can always store them.
    """
    start = time.perf_counter()
    try:
        out = task(dict(candidate))
    except (Exception, SystemExit) as exc:
        return failed(describe_exception(exc), penalty, time.perf_counter() - start)
    wall = time.perf_counter() - start
    if isinstance(out, Evaluation):
        evaluation = out
    elif isinstance(out, (int, float, np.integer, np.floating)) and not isinstance(
        out, (bool, np.bool_)
    ):
        evaluation = Evaluation(fitness=float(out), completed=True)
    else:
        return failed(
            f"TypeError: the task returned a {type(out).__name__}, expected an Evaluation or "
            "a number",
            penalty,
            wall,
        )
    try:
        metrics = to_jsonable(dict(evaluation.metrics))
        fitness = float(evaluation.fitness)
    except (TypeError, ValueError) as exc:
        return failed(f"TypeError: the task returned bad metrics: {exc}", penalty, wall)
    if evaluation.completed and not np.isfinite(fitness):
        return failed(f"the task returned a non-finite fitness {fitness!r}", penalty, wall)
    reason = None if evaluation.reason is None else str(evaluation.reason)[:_MAX_REASON]
    if not evaluation.completed and not reason:
        reason = "the task reported a failed run without a reason"
    result = replace(
        evaluation,
        fitness=fitness,
        completed=bool(evaluation.completed),
        reason=reason,
        metrics=metrics,
        wall_time_s=wall,
    )
    return penalty.apply(result)


def check_factory(factory: object, picklable: bool = True) -> None:
    if not callable(factory):
        raise TuningInputError(
            f"the task factory must be a zero-argument callable, got {type(factory).__name__}"
        )
    if not picklable:
        return
    try:
        pickle.dumps(factory)
    except Exception as exc:  # any pickling failure means the same thing
        raise TuningInputError(
            "the task factory must be picklable to reach worker processes (use a "
            f"functools.partial of a module-level function): {describe_exception(exc)}"
        ) from None


def build_task(factory: TaskFactory) -> Task | InitFailure:
    """The factory's task, or the :class:`InitFailure` that says why it could not be built."""
    try:
        return factory()
    except Exception as exc:  # reported to the main process as a setup error
        return InitFailure(describe_exception(exc))


def checked(result: T | InitFailure, where: str = "") -> T:
    """``result`` unless it is a setup failure, which raises :class:`TuningError`
    (``where``, e.g. ``" in a worker"``, completes its message)."""
    if isinstance(result, InitFailure):
        raise TuningError(f"building the evaluation task failed{where}: {result.message}")
    return result


def close_task(task: object) -> None:
    """Release what the task holds (an FMU instance and its extracted files), if it can."""
    close = getattr(task, "close", None)
    if callable(close):
        try:
            close()
        except Exception:  # the worker is ending; nothing left to report to
            pass
