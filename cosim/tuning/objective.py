"""The tuning objective: optimizer points -> stored or freshly simulated fitness values.

:class:`StoredObjective` is the bridge between an optimizer and the evaluation engines.  It is
a map-like callable ``objective(func, xs) -> fitness list`` that the optimizers accept as their
``workers=`` argument.  For each batch it

1. maps every point to a candidate (rounding and Nc <= Np repair, see
   :mod:`cosim.tuning.space`),
2. looks every distinct candidate up in the :class:`~cosim.tuning.store.EvaluationStore`
   (a stored candidate costs nothing: no simulation, no worker),
3. sends only the missing ones to the executor, and writes each result to the store the
   moment it arrives,
4. returns the fitness values in the order of the points, failures scored by the
   :class:`~cosim.tuning.evaluation.Penalty` rule.

A ``KeyboardInterrupt`` stops the executor and propagates; every evaluation that finished
before it is already committed, so running the same command again resumes where it stopped.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from cosim.tuning.errors import TuningError
from cosim.tuning.evaluation import Evaluation, Penalty, canonical_json, combine
from cosim.tuning.executors import Executor
from cosim.tuning.store import EvaluationStore

__all__ = ["ScenarioStoredObjective", "StoredObjective", "combine"]

Candidate = dict[str, Any]
ProgressHook = Callable[[int, int, float], None]


class StoredObjective:
    """Fitness of optimizer points through the store and an executor; see the module docstring.

    Parameters
    ----------
    store, context
        Where evaluations are kept, and the settings (plant hash, scenarios, controller)
        that together with the candidate identify an evaluation.
    executor
        A :class:`~cosim.tuning.local_pool.LocalExecutor` or
        :class:`~cosim.tuning.dask_engine.DaskExecutor` (anything with ``map_unordered``).
    to_candidate
        Maps an optimizer point to a candidate dict, e.g. ``HorizonSpace.to_candidate``.
    penalty
        Scores failed evaluations (default :class:`Penalty` with base 1e6).  Completed runs
        must score below ``penalty.base``; a completed run at or above it raises
        :class:`TuningError` (after it is stored), because failures would no longer rank
        below every completed run.
    cost
        A sort key of a candidate's expected run time (e.g. :meth:`HorizonSpace.run_cost`);
        the missing candidates of a batch go to the executor dearest first, so the runs that
        finish last are short and no worker idles long at the end of a batch.  ``None``
        keeps the batch order.
    progress
        Called after the store look-up of each batch and after every finished simulation as
        ``progress(done, total, best_fitness)``; ``done`` and ``total`` count the distinct
        candidates of the current batch, ``best_fitness`` is the best of the whole run.

    Counters: ``n_simulated`` (real simulations run), ``n_store_hits`` (distinct candidates
    found already stored), ``n_points`` (points asked for), ``unique_evaluations`` (distinct
    candidates resolved in this run).  ``best_candidate``/``best_fitness``/``best_evaluation``
    track the best seen.
    """

    def __init__(
        self,
        store: EvaluationStore,
        context: dict[str, Any],
        executor: Executor,
        to_candidate: Callable[[np.ndarray], Candidate],
        penalty: Penalty | None = None,
        progress: ProgressHook | None = None,
        cost: Callable[[Candidate], Any] | None = None,
    ) -> None:
        if not callable(to_candidate):
            raise TypeError(f"to_candidate must be callable, got {type(to_candidate).__name__}")
        self.store = store
        self.context = dict(context)
        self.executor = executor
        self.to_candidate = to_candidate
        self.penalty = penalty or Penalty()
        self.progress = progress
        self.cost = cost
        self.n_simulated = 0
        self.n_store_hits = 0
        self.n_points = 0
        self.best_candidate: Candidate | None = None
        self.best_fitness = float("inf")
        self.best_evaluation: Evaluation | None = None
        self._resolved: dict[str, tuple[Candidate, Evaluation]] = {}
        canonical_json(self.context)  # a context that cannot be keyed fails here, not later

    @property
    def unique_evaluations(self) -> int:
        """Distinct candidates whose fitness was obtained (stored or simulated) in this run."""
        return len(self._resolved)

    def resolved(self) -> list[tuple[Candidate, Evaluation]]:
        """Distinct candidates resolved in this run with their evaluations, first-seen order."""
        return list(self._resolved.values())

    # -- the optimizer interface ------------------------------------------------------------

    def __call__(self, func: object, xs: Sequence[np.ndarray]) -> list[float]:
        """Map-like ``workers=`` interface: fitness of each point, in order (``func`` unused)."""
        return self.fitness_of([self.to_candidate(np.asarray(x, dtype=float)) for x in xs])

    def fitness_of(self, candidates: Sequence[Candidate]) -> list[float]:
        """Fitness of each candidate, in order, counted as points asked for."""
        self.n_points += len(candidates)
        return [ev.fitness for ev in self.evaluate(candidates)]

    def evaluate_one(self, x: np.ndarray) -> float:
        """Fitness of one point through the same store and executor (the optimizers' ``func``)."""
        return self(None, [x])[0]

    # -- candidates -------------------------------------------------------------------------

    def evaluate(self, candidates: Sequence[Candidate]) -> list[Evaluation]:
        """Evaluations of ``candidates`` (in order), simulating only those not yet stored.

        Failed evaluations carry this objective's penalty as fitness.
        """
        keys = [canonical_json(c) for c in candidates]
        batch: dict[str, Evaluation] = {}
        missing: dict[str, Candidate] = {}
        for key, candidate in zip(keys, candidates, strict=True):
            if key in batch or key in missing:
                continue
            stored = self.store.get(self.context, candidate)
            if stored is None:
                missing[key] = dict(candidate)
                continue
            stored = self.penalty.apply(stored)
            if key not in self._resolved:
                self.n_store_hits += 1
            batch[key] = stored
            self._record(key, candidate, stored)
        total = len(batch) + len(missing)
        self._report(len(batch), total)
        if missing:
            for candidate, evaluation in self.executor.map_unordered(self._dearest_first(missing)):
                evaluation = self.penalty.apply(evaluation)
                self.store.put(self.context, candidate, evaluation)
                self.n_simulated += 1
                key = canonical_json(candidate)
                batch[key] = evaluation
                self._record(key, candidate, evaluation)
                self._report(len(batch), total)
        missed = [c for k, c in missing.items() if k not in batch]
        if missed:
            raise TuningError(f"the executor returned no result for {len(missed)} candidates")
        return [batch[key] for key in keys]

    def _dearest_first(self, missing: dict[str, Candidate] | list[Candidate]) -> list[Candidate]:
        jobs = list(missing.values() if isinstance(missing, dict) else missing)
        return jobs if self.cost is None else sorted(jobs, key=self.cost, reverse=True)

    def _record(self, key: str, candidate: Candidate, evaluation: Evaluation) -> None:
        self._resolved[key] = (dict(candidate), evaluation)
        if evaluation.completed and evaluation.fitness >= self.penalty.base:
            raise TuningError(
                f"candidate {candidate} completed with fitness {evaluation.fitness:g}, not below "
                f"the penalty base {self.penalty.base:g}: failed runs would no longer rank below "
                "every completed run; use a larger penalty base"
            )
        if evaluation.fitness < self.best_fitness:
            self.best_fitness = float(evaluation.fitness)
            self.best_candidate = dict(candidate)
            self.best_evaluation = evaluation

    def _report(self, done: int, total: int) -> None:
        if self.progress is not None:
            self.progress(done, total, self.best_fitness)


class ScenarioStoredObjective(StoredObjective):
    """A :class:`StoredObjective` over several scenarios, stored one scenario at a time.

    Each (scenario, candidate) evaluation is kept under that scenario's own context, the
    context a single-scenario study of it uses, so a study of scenarios A + B reuses what
    studies of A alone and of B alone simulated, and the other way round.  The executor
    receives ``{"np": .., "nc": .., "scenario": label}`` and its task evaluates that one
    scenario; the scenario evaluations of a candidate are then combined with ``combine``.
    The combined evaluation is also stored under ``context`` (the study's own context).

    ``n_simulated`` counts closed-loop simulations (scenario runs), ``n_store_hits`` the
    scenario evaluations found stored.
    """

    def __init__(
        self,
        store: EvaluationStore,
        context: dict[str, Any],
        scenario_contexts: dict[str, dict[str, Any]],
        executor: Executor,
        to_candidate: Callable[[np.ndarray], Candidate],
        combine_mode: str = "sum",
        penalty: Penalty | None = None,
        progress: ProgressHook | None = None,
        k: float = 1.0,
        cost: Callable[[Candidate], Any] | None = None,
    ) -> None:
        super().__init__(store, context, executor, to_candidate, penalty, progress, cost)
        self.k = k
        if not scenario_contexts:
            raise TuningError("a multi-scenario objective needs at least one scenario")
        self.scenario_contexts = {k: dict(v) for k, v in scenario_contexts.items()}
        self.combine_mode = combine_mode
        for ctx in self.scenario_contexts.values():
            canonical_json(ctx)

    def evaluate(self, candidates: Sequence[Candidate]) -> list[Evaluation]:
        """Combined evaluations of ``candidates``, simulating only missing scenario runs."""
        keys = [canonical_json(c) for c in candidates]
        distinct = {k: dict(c) for k, c in zip(keys, candidates, strict=True)}
        parts: dict[str, dict[str, Evaluation]] = {k: {} for k in distinct}
        missing: list[Candidate] = []
        for key, candidate in distinct.items():
            for label, ctx in self.scenario_contexts.items():
                stored = self.store.get(ctx, candidate)
                if stored is None:
                    missing.append({**candidate, "scenario": label})
                else:
                    parts[key][label] = self.penalty.apply(stored)
                    if key not in self._resolved:
                        self.n_store_hits += 1
        total = len(distinct)
        done = {k for k, p in parts.items() if len(p) == len(self.scenario_contexts)}
        batch = {k: self._combined(k, distinct[k], parts[k]) for k in done}
        self._report(len(batch), total)
        jobs = self._dearest_first(missing)
        for job, evaluation in self.executor.map_unordered(jobs) if jobs else ():
            candidate = {k: v for k, v in job.items() if k != "scenario"}
            evaluation = self.penalty.apply(evaluation)
            self.store.put(self.scenario_contexts[job["scenario"]], candidate, evaluation)
            self.n_simulated += 1
            key = canonical_json(candidate)
            parts[key][job["scenario"]] = evaluation
            if len(parts[key]) == len(self.scenario_contexts):
                batch[key] = self._combined(key, candidate, parts[key])
                self._report(len(batch), total)
        if len(batch) != total:
            raise TuningError(
                f"the executor returned no result for {total - len(batch)} candidates"
            )
        return [batch[key] for key in keys]

    def _combined(self, key: str, candidate: Candidate, parts: dict[str, Evaluation]) -> Evaluation:
        ordered = {label: parts[label] for label in self.scenario_contexts}
        evaluation = combine(ordered, self.combine_mode, self.penalty, self.k)
        if self.store.get(self.context, candidate) is None:
            self.store.put(self.context, candidate, evaluation)
        self._record(key, candidate, evaluation)
        return evaluation
