"""The run loop shared by all population optimisers.

An algorithm is an object with two methods:

* ``initialize(problem, rng, pop_size, max_iter) -> ndarray`` returns the initial
  ``(pop_size, d)`` population; the driver evaluates it and passes the fitness back
  through ``start(positions, fitness)``;
* ``iterate(t, evaluate)`` performs iteration ``t`` (0-based) and calls ``evaluate``
  (an :class:`~optimizer.evaluation.Evaluator`) on each batch of candidates it needs.

The driver owns everything that must behave the same for every algorithm: the random
generator, bounds/integrality checks, the evaluator (workers, cache, NaN handling), the
histories, the callback and the result object.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
from scipy.optimize import OptimizeResult

from optimizer.evaluation import Decoder, Evaluator, Objective, Workers
from optimizer.problem import BoundsLike, Problem, make_problem
from optimizer.validation import check_int

SeedLike = int | np.random.Generator | None
Callback = Callable[[OptimizeResult], object]


class Algorithm(Protocol):
    def initialize(
        self, problem: Problem, rng: np.random.Generator, pop_size: int, max_iter: int
    ) -> np.ndarray: ...

    def start(self, positions: np.ndarray, fitness: np.ndarray) -> None: ...

    def iterate(self, t: int, evaluate: Evaluator) -> None: ...


def run(
    algorithm: Algorithm,
    func: Objective,
    bounds: BoundsLike,
    *,
    pop_size: int,
    max_iter: int,
    seed: SeedLike,
    integrality: object,
    workers: Workers,
    callback: Callback | None,
    vectorized: bool,
    keep_population: bool,
    decode: Decoder | None = None,
) -> OptimizeResult:
    """Run ``algorithm`` on ``func`` over ``bounds``; see :func:`optimizer.issa` for fields.

    Histories are indexed by iteration ``t = 0 .. nit``; entry 0 is the initial
    population, so ``convergence`` and ``best_x_history`` have ``nit + 1`` rows. With a
    ``decode``, ``x``, ``best_x_history`` and ``population`` hold decoded points (the
    points ``func`` was evaluated at).
    """
    problem = make_problem(bounds, integrality)
    pop_size = check_int("pop_size", pop_size, 2)
    max_iter = check_int("max_iter", max_iter, 1)
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable or None; got {callback!r}")
    rng = np.random.default_rng(seed)

    convergence: list[float] = []
    best_x_history: list[np.ndarray] = []
    population: list[np.ndarray] = []
    population_fun: list[np.ndarray] = []
    stopped = False
    nit = 0

    with Evaluator(
        func, problem, workers=workers, vectorized=vectorized, decode=decode
    ) as evaluate:

        def record() -> None:
            points, fitness = evaluate.take_log()
            convergence.append(evaluate.best_f)
            best_x_history.append(evaluate.best_x.copy())
            if keep_population:
                population.append(points)
                population_fun.append(fitness)

        x0 = algorithm.initialize(problem, rng, pop_size, max_iter)
        f0 = evaluate(x0)
        algorithm.start(problem.clip(x0), f0)
        record()
        for t in range(max_iter):
            algorithm.iterate(t, evaluate)
            nit = t + 1
            record()
            if callback is not None and _callback_says_stop(
                callback, evaluate.best_x, evaluate.best_f, nit, evaluate.nfev
            ):
                stopped = True
                break

    result = OptimizeResult(
        x=evaluate.best_x.copy(),
        fun=evaluate.best_f,
        nit=nit,
        nfev=evaluate.nfev,
        success=not stopped,
        message=(
            f"Stopped by the callback after {nit} iterations."
            if stopped
            else f"Completed max_iter={max_iter} iterations."
        ),
        convergence=np.array(convergence),
        best_x_history=np.array(best_x_history),
    )
    if keep_population:
        result.population = np.array(population)
        result.population_fun = np.array(population_fun)
    return result


def _callback_says_stop(callback: Callback, x: np.ndarray, fun: float, nit: int, nfev: int) -> bool:
    intermediate = OptimizeResult(x=x.copy(), fun=fun, nit=nit, nfev=nfev)
    try:
        return bool(callback(intermediate))
    except StopIteration:
        return True
