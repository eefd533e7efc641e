"""The result of one evaluation, how failures are scored, and how scenarios are combined.

Penalty rule
------------
A candidate whose run fails (an exception, a diverged vehicle, a worker process that died)
must score worse than every completed run, yet the optimizers still profit from knowing which
failures got further.  A failed evaluation therefore scores::

    penalty = base * (2 - progress)        with progress in [0, 1]

where ``progress`` is ``metrics["progress"]`` (the fraction of the scenario's simulated time
reached before the failure; a task that detects divergence should set it) and 0 when it is
unknown (exceptions, dead workers).  Failures thus lie in ``[base, 2 * base]``: a run that
diverged at 90 % of the manoeuvre ranks better than one that diverged at 10 %, which gives the
sparrow, particle and whale updates a direction to move in where a constant would leave a
population of failures tied.  Every completed run must score below ``base`` (default 1e6);
:class:`~cosim.tuning.objective.StoredObjective` checks it and stops with a clear error
otherwise, because the ordering "failure worse than any completed run" would be lost.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import PurePath
from typing import Any

import numpy as np

from cosim.common.validators import check_real
from cosim.tuning.errors import TuningInputError

DEFAULT_PENALTY_BASE = 1e6


@dataclass(frozen=True)
class Evaluation:
    """Outcome of one closed-loop evaluation of one candidate.

    ``fitness`` is the value the optimizer minimises; for a failed run it is the penalty and
    ``reason`` says what went wrong.  ``metrics`` holds JSON-able summary numbers (errors,
    peak steering, ``progress`` for failed runs).  ``wall_time_s`` is the time the worker spent
    on the task.
    """

    fitness: float
    completed: bool
    reason: str | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    wall_time_s: float = 0.0


@dataclass(frozen=True)
class Penalty:
    """Fitness of failed runs: ``base * (2 - progress)``; see the module docstring."""

    base: float = DEFAULT_PENALTY_BASE

    def __post_init__(self) -> None:
        check_real("penalty base", self.base, positive=True, error=TuningInputError)

    def __call__(self, progress: float | None = None) -> float:
        """Penalty fitness of a failed run that reached ``progress`` (0..1, None = unknown)."""
        p = 0.0
        if progress is not None:
            try:
                p = float(progress)
            except (TypeError, ValueError):
                p = 0.0
            p = min(max(p, 0.0), 1.0) if math.isfinite(p) else 0.0
        return self.base * (2.0 - p)

    def score(self, evaluation: Evaluation) -> float:
        """The fitness to use for ``evaluation``: its own if completed, else the penalty."""
        if evaluation.completed:
            return float(evaluation.fitness)
        return self(evaluation.metrics.get("progress"))

    def apply(self, evaluation: Evaluation) -> Evaluation:
        """``evaluation`` with the fitness of a failed run replaced by this rule's penalty."""
        if evaluation.completed:
            return evaluation
        return replace(evaluation, fitness=self.score(evaluation))


def failed(reason: str, penalty: Penalty, wall_time_s: float = 0.0, **metrics: Any) -> Evaluation:
    """A failed :class:`Evaluation` scored with ``penalty``."""
    metrics = dict(metrics)
    return Evaluation(
        fitness=penalty(metrics.get("progress")),
        completed=False,
        reason=reason,
        metrics=metrics,
        wall_time_s=wall_time_s,
    )


COMBINE_MODES = ("sum", "max", "mean+std")


def combine(
    evaluations: Mapping[str, Evaluation],
    mode: str = "sum",
    penalty: Penalty | None = None,
    k: float = 1.0,
) -> Evaluation:
    """Combine the evaluations of one candidate on several named scenarios into one.

    ``mode="sum"`` adds the fitness values, ``mode="max"`` keeps the worst (largest) one,
    ``mode="mean+std"`` scores ``mean + k * std`` (population standard deviation): a robust
    fitness over a set of perturbed scenarios that rewards a good average and a small spread.
    If any scenario failed the result fails: its reason names every failed scenario and its
    fitness is the penalty with ``progress`` = the mean over scenarios (a completed scenario
    counts 1, a failed one its own progress), so a candidate that completes more of the
    scenarios ranks better.  Per-scenario fitness, status and metrics are kept in
    ``metrics["scenarios"]``.
    """
    if mode not in COMBINE_MODES:
        raise TuningInputError(
            f"combine mode must be one of {', '.join(COMBINE_MODES)}, got {mode!r}"
        )
    check_real("combine k", k, nonnegative=True, error=TuningInputError)
    if not evaluations:
        raise TuningInputError("combine needs at least one scenario evaluation, got none")
    penalty = penalty or Penalty()
    per_scenario = {
        name: {
            "fitness": float(ev.fitness),
            "completed": bool(ev.completed),
            "reason": ev.reason,
            "metrics": dict(ev.metrics),
        }
        for name, ev in evaluations.items()
    }
    wall = float(sum(ev.wall_time_s for ev in evaluations.values()))
    failures = {name: ev for name, ev in evaluations.items() if not ev.completed}
    if failures:
        return _failed_combination(evaluations, failures, penalty, per_scenario, wall)
    fitness = combined_fitness([float(ev.fitness) for ev in evaluations.values()], mode, k)
    how = {"combine": mode, **({"k": float(k)} if mode == "mean+std" else {})}
    return Evaluation(
        fitness=fitness,
        completed=True,
        reason=None,
        metrics={**how, "scenarios": per_scenario},
        wall_time_s=wall,
    )


def _failed_combination(
    evaluations: Mapping[str, Evaluation], failures: Mapping[str, Evaluation], penalty: Penalty,
    per_scenario: dict[str, Any], wall: float,
) -> Evaluation:  # fmt: skip
    """The penalty at the scenarios' mean progress, the reason naming every failed one."""
    progress = [1.0 if ev.completed else _progress_of(ev) for ev in evaluations.values()]
    mean_progress = sum(progress) / len(progress)
    reason = "; ".join(f"scenario {name!r}: {ev.reason}" for name, ev in failures.items())
    return Evaluation(
        fitness=penalty(mean_progress),
        completed=False,
        reason=reason,
        metrics={"progress": mean_progress, "scenarios": per_scenario},
        wall_time_s=wall,
    )


def combined_fitness(values: list[float], mode: str, k: float = 1.0) -> float:
    """``sum``, ``max`` or ``mean + k * std`` (population standard deviation) of ``values``."""
    if mode == "sum":
        return sum(values)
    if mode == "max":
        return max(values)
    mean = sum(values) / len(values)
    return mean + k * math.sqrt(sum((v - mean) ** 2 for v in values) / len(values))


def _progress_of(evaluation: Evaluation) -> float:
    value = evaluation.metrics.get("progress")
    try:
        p = float(value) if value is not None else 0.0
    except (TypeError, ValueError):
        return 0.0
    return min(max(p, 0.0), 1.0) if math.isfinite(p) else 0.0


def to_jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars/arrays, tuples and paths turned into plain JSON types.

    Raises ``TypeError`` naming the offending type for anything else that JSON cannot hold.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, float)):
        return obj
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, PurePath):
        return str(obj)
    if isinstance(obj, Mapping):
        out = {}
        for key, value in obj.items():
            if not isinstance(key, str):
                raise TypeError(f"JSON object keys must be strings, got {key!r}")
            out[key] = to_jsonable(value)
        return out
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    raise TypeError(f"cannot store a {type(obj).__name__} as JSON: {obj!r:.80}")


def canonical_json(obj: Any) -> str:
    """Deterministic JSON text of ``obj`` used for store keys.

    Keys are sorted, separators fixed, and floats with an integral value are written as
    integers, so ``{"speed_kmh": 36}`` and ``{"speed_kmh": 36.0}`` give the same key. An
    infinite value (a setting that is off, such as the linear tyres' ``mu = inf``) is
    written as the string ``"inf"`` (``"-inf"``); NaN is rejected (it would not compare
    equal to itself).
    """
    return json.dumps(
        _integral_floats_to_int(to_jsonable(obj)),
        sort_keys=True,
        separators=(",", ":"),
        ensure_ascii=False,
        allow_nan=False,
    )


def _integral_floats_to_int(obj: Any) -> Any:
    if isinstance(obj, bool):
        return obj
    if isinstance(obj, float) and math.isinf(obj):
        return "inf" if obj > 0 else "-inf"
    if isinstance(obj, float) and math.isfinite(obj) and obj.is_integer():
        return int(obj)
    if isinstance(obj, dict):
        return {k: _integral_floats_to_int(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_integral_floats_to_int(v) for v in obj]
    return obj
