"""Sparrow search: SSA (Xue and Shen, 2020) and the paper's improved ISSA (Eqs. 19-29).

Each iteration ranks the sparrows by the fitness of their remembered positions and
splits them into roles:

* producers: the best ``PD * n`` (Eq. 19 / Eq. 27),
* scroungers: the others (Eq. 20),
* vigilantes: ``SD * n`` sparrows drawn at random from the whole flock (Eq. 21 / Eq. 29).

Xue and Shen's reference code first moves every sparrow as producer/scrounger, then
overwrites the position of the vigilantes and only keeps the last move; the first
evaluation of a vigilante is thrown away. Here a vigilante makes only its vigilante move,
so an iteration costs exactly ``n`` evaluations, the same budget per iteration as PSO and
WOA. The scroungers' Eq. 20 needs ``X_p(t+1)``, the best producer after this iteration's
move, so an iteration evaluates two batches: the producers, then scroungers plus
vigilantes (the vigilantes only use the state at the start of the iteration). A sparrow
keeps its new position only if it is better (greedy selection, as in the reference code).

Details fixed after Xue and Shen's paper and reference code: the alarm value ``AV`` is
drawn once per iteration; ``alpha`` in Eq. 19 is drawn per producer in ``(0, 1]``; ``Q``
is one N(0, 1) number per sparrow and ``L`` a row of ones; ``A^+ L`` with ``A`` in
``{-1, 1}^d`` is ``(sum_j A_j |X_j - X_p,j| / d)`` added to every coordinate; ``beta``
is N(0, 1) per coordinate; ``K`` is uniform in ``[-1, 1]``; the vigilante's Eq. 21 second
case uses ``|X - X_w|`` (Xue and Shen's Eq. 5; the ISSA paper's Eq. 21 lost the bars);
the small constant there is 1e-50; positions are clipped to the bounds after every move.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from scipy.optimize import OptimizeResult

from optimizer.driver import Callback, SeedLike, run
from optimizer.evaluation import Decoder, Evaluator, Objective, Workers
from optimizer.good_point_set import P_RULES, PRule, good_point_population
from optimizer.problem import BoundsLike, Problem
from optimizer.validation import check_fraction, check_real

Variant = Literal["interpreted", "paper"]
VARIANTS: tuple[str, ...] = ("interpreted", "paper")
KReading = Literal["text", "equation"]
K_READINGS: tuple[str, ...] = ("text", "equation")
VIGILANTE_EPS = 1e-50


def issa_alpha(t: float, max_iter: int, eps: float = 1e-8) -> float:
    """Eq. 26: ``alpha = 1 - t / I_max + eps``."""
    return 1.0 - t / max_iter + eps


def issa_producer_factor(rank: np.ndarray, alpha: float, max_iter: int) -> np.ndarray:
    """Eq. 27 (``AV < ST``): the factor ``[exp(-i / (alpha I_max))] ** exp(1 / i)``.

    The exponent ``exp(1/i)`` applies to the exponential (LaTeX attaches it to the closing
    bracket); applying it to ``X`` would be undefined for negative coordinates.
    """
    rank = np.asarray(rank, dtype=float)
    with np.errstate(over="ignore", under="ignore"):
        return np.exp(-rank * np.exp(1.0 / rank) / (alpha * max_iter))


def issa_vigilante_k(
    t: float, max_iter: int, upper: object = 1.0, lower: object = -1.0
) -> np.ndarray:
    """Eq. 28: ``K = b + (a - b) / (1 + exp(-0.05 * 2t / (T - 1)))``, ``a`` upper, ``b`` lower.

    ``T - 1`` is taken as at least 1 so a one-iteration run is defined.
    """
    a = np.asarray(upper, dtype=float)
    b = np.asarray(lower, dtype=float)
    s = 1.0 / (1.0 + np.exp(-0.05 * (2.0 * t / max(max_iter - 1, 1))))
    return b + (a - b) * s


def issa_vigilante_step(t: float, max_iter: int, upper: float = 1.0, lower: float = 0.0) -> float:
    """Eq. 28 as the text describes it: a step length that decreases over the run.

    ``|K| = b + (a - b) / (1 + exp(0.05 (2t - (T - 1))))``: the paper's sigmoid and
    constant, centred on the middle of the run and with the sign that makes it fall, from
    ``b + 0.924 (a - b)`` to ``b + 0.076 (a - b)`` over ``T = 50`` iterations. ``a = 1`` and
    ``b = 0`` are the limits of the step length (Eq. 21's ``K`` lies in ``[-1, 1]``).
    """
    z = 0.05 * (2.0 * t - (max_iter - 1))
    return float(lower + (upper - lower) / (1.0 + np.exp(z)))


class SparrowSearch:
    """SSA, or ISSA when ``improved``; see the module docstring and :func:`issa`."""

    def __init__(
        self,
        *,
        producer_fraction: float = 0.2,
        vigilante_fraction: float = 0.1,
        safety_threshold: float = 0.8,
        improved: bool = False,
        variant: Variant = "interpreted",
        good_point_rule: PRule | None = None,
        k_upper: float | None = None,
        k_lower: float | None = None,
        alpha_eps: float = 1e-8,
        vigilante_k: KReading | None = None,
        good_point_shift: bool | None = None,
    ) -> None:
        self.producer_fraction = check_fraction("producer_fraction", producer_fraction)
        self.vigilante_fraction = check_fraction(
            "vigilante_fraction", vigilante_fraction, closed=True
        )
        self.safety_threshold = check_fraction("safety_threshold", safety_threshold, closed=True)
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}; got {variant!r}")
        if good_point_rule is not None and good_point_rule not in P_RULES:
            raise ValueError(f"good_point_rule must be one of {P_RULES}; got {good_point_rule!r}")
        alpha_eps = check_real("alpha_eps", alpha_eps, positive=True)
        self.improved = improved
        self.variant = variant
        paper = variant == "paper"
        self.good_point_rule = good_point_rule or ("paper" if paper else "paper-prime")
        self.k_upper = k_upper
        self.k_lower = k_lower
        self.alpha_eps = float(alpha_eps)
        self.abs_in_vigilante = not (improved and paper)
        self.vigilante_k = vigilante_k or ("equation" if paper else "text")
        if self.vigilante_k not in K_READINGS:
            raise ValueError(f"vigilante_k must be one of {K_READINGS}; got {vigilante_k!r}")
        self.good_point_shift = (not paper) if good_point_shift is None else bool(good_point_shift)

    def initialize(
        self, problem: Problem, rng: np.random.Generator, pop_size: int, max_iter: int
    ) -> np.ndarray:
        self.problem = problem
        self.rng = rng
        self.max_iter = max_iter
        self.n_producers = max(1, int(self.producer_fraction * pop_size + 0.5))
        self.n_vigilantes = min(pop_size, int(self.vigilante_fraction * pop_size + 0.5))
        if self.improved and self.vigilante_k == "text":
            default_upper, default_lower = 1.0, 0.0
        elif self.improved and self.variant == "paper":
            default_upper, default_lower = problem.upper, problem.lower
        else:
            default_upper, default_lower = 1.0, -1.0
        self.k_a = default_upper if self.k_upper is None else float(self.k_upper)
        self.k_b = default_lower if self.k_lower is None else float(self.k_lower)
        if self.improved:
            shift = rng if self.good_point_shift else None
            return good_point_population(problem, pop_size, self.good_point_rule, shift)
        return problem.lower + rng.random((pop_size, problem.dim)) * problem.width

    def start(self, positions: np.ndarray, fitness: np.ndarray) -> None:
        self.X = positions.copy()
        self.f = fitness.copy()

    def _time(self, t: int) -> int:
        """The iteration counter of Eqs. 26-28: completed iterations, or 1-based if literal."""
        return t + 1 if (self.improved and self.variant == "paper") else t

    def iterate(self, t: int, evaluate: Evaluator) -> None:
        rng, X, f = self.rng, self.X, self.f
        n, d = X.shape
        order = np.argsort(f, kind="stable")
        rank = np.empty(n)
        rank[order] = np.arange(1, n + 1)
        x_best, f_best = X[order[0]].copy(), f[order[0]]
        x_worst, f_worst = X[order[-1]].copy(), f[order[-1]]

        vigilant = np.zeros(n, dtype=bool)
        vigilant[rng.permutation(n)[: self.n_vigilantes]] = True
        free = order[~vigilant[order]]  # the non-vigilant sparrows, best first
        producers = free[rank[free] <= self.n_producers]
        scroungers = free[rank[free] > self.n_producers]
        vigilantes = np.flatnonzero(vigilant)

        new_p = self._producer_moves(X[producers], rank[producers], t)
        f_p = evaluate(new_p) if producers.size else np.empty(0)
        x_lead = new_p[int(np.argmin(f_p))] if producers.size else x_best

        new_s = self._scrounger_moves(X[scroungers], rank[scroungers], x_lead, x_worst, n)
        new_v = self._vigilante_moves(
            X[vigilantes], f[vigilantes], x_best, f_best, x_worst, f_worst, t
        )
        stage2 = np.vstack([new_s, new_v])
        f_2 = evaluate(stage2) if stage2.shape[0] else np.empty(0)

        idx = np.concatenate([producers, scroungers, vigilantes])
        new_x = np.vstack([new_p, stage2])
        new_f = np.concatenate([f_p, f_2])
        better = new_f < f[idx]
        X[idx[better]] = new_x[better]
        f[idx[better]] = new_f[better]

    def _finish(self, old: np.ndarray, new: np.ndarray) -> np.ndarray:
        """Clip to the box; a move that overflowed to NaN keeps the old position."""
        new = np.where(np.isnan(new), old, new)
        return self.problem.clip(new)

    def _producer_moves(self, Xp: np.ndarray, rank: np.ndarray, t: int) -> np.ndarray:
        rng = self.rng
        if rng.random() < self.safety_threshold:  # AV < ST: wide search (Eq. 19 / Eq. 27)
            if self.improved:
                alpha = issa_alpha(self._time(t), self.max_iter, self.alpha_eps)
                factor = issa_producer_factor(rank, alpha, self.max_iter)
            else:
                alpha = 1.0 - rng.random(rank.size)  # in (0, 1]
                factor = np.exp(-rank / (alpha * self.max_iter))
            new = Xp * factor[:, None]
        else:  # AV >= ST: alarm, move by Q * L
            new = Xp + rng.standard_normal(rank.size)[:, None]
        return self._finish(Xp, new)

    def _scrounger_moves(
        self, Xs: np.ndarray, rank: np.ndarray, x_lead: np.ndarray, x_worst: np.ndarray, n: int
    ) -> np.ndarray:
        rng = self.rng
        m, d = Xs.shape
        q = rng.standard_normal(m)
        a = rng.integers(0, 2, size=(m, d)) * 2 - 1
        with np.errstate(over="ignore", invalid="ignore"):
            starving = q[:, None] * np.exp((x_worst - Xs) / rank[:, None] ** 2)
        following = x_lead + ((np.abs(Xs - x_lead) * a).sum(axis=1) / d)[:, None]
        new = np.where((rank > n / 2)[:, None], starving, following)
        return self._finish(Xs, new)

    def _vigilante_moves(
        self,
        Xv: np.ndarray,
        fv: np.ndarray,
        x_best: np.ndarray,
        f_best: float,
        x_worst: np.ndarray,
        f_worst: float,
        t: int,
    ) -> np.ndarray:
        rng = self.rng
        m, d = Xv.shape
        beta = rng.standard_normal((m, d))
        if self.improved and self.vigilante_k == "text":
            step = issa_vigilante_step(self._time(t), self.max_iter, self.k_a, self.k_b)
            k = (rng.integers(0, 2, size=m) * 2.0 - 1.0)[:, None] * step
        elif self.improved:
            k = np.broadcast_to(
                issa_vigilante_k(self._time(t), self.max_iter, self.k_a, self.k_b), (m, d)
            )
        else:
            k = rng.uniform(-1.0, 1.0, size=m)[:, None]
        diff = np.abs(Xv - x_worst) if self.abs_in_vigilante else Xv - x_worst
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            edge = x_best + beta * np.abs(Xv - x_best)
            centre = Xv + k * diff / ((fv - f_worst)[:, None] + VIGILANTE_EPS)
        new = np.where((fv > f_best)[:, None], edge, centre)
        return self._finish(Xv, new)


def ssa(
    func: Objective,
    bounds: BoundsLike,
    *,
    pop_size: int = 30,
    max_iter: int = 500,
    seed: SeedLike = None,
    integrality: object = None,
    workers: Workers = 1,
    callback: Callback | None = None,
    vectorized: bool = False,
    keep_population: bool = False,
    decode: Decoder | None = None,
    producer_fraction: float = 0.2,
    vigilante_fraction: float = 0.1,
    safety_threshold: float = 0.8,
) -> OptimizeResult:
    """Minimise ``func`` over ``bounds`` with the sparrow search algorithm (Xue and Shen 2020).

    Defaults PD = 0.2, SD = 0.1, ST = 0.8 are Xue and Shen's. Random initial population.
    Arguments and result fields as in :func:`optimizer.issa`.
    """
    algorithm = SparrowSearch(
        producer_fraction=producer_fraction,
        vigilante_fraction=vigilante_fraction,
        safety_threshold=safety_threshold,
    )
    return run(
        algorithm,
        func,
        bounds,
        pop_size=pop_size,
        max_iter=max_iter,
        seed=seed,
        integrality=integrality,
        workers=workers,
        callback=callback,
        vectorized=vectorized,
        keep_population=keep_population,
        decode=decode,
    )


def issa(
    func: Objective,
    bounds: BoundsLike,
    *,
    pop_size: int = 30,
    max_iter: int = 500,
    seed: SeedLike = None,
    integrality: object = None,
    workers: Workers = 1,
    callback: Callback | None = None,
    vectorized: bool = False,
    keep_population: bool = False,
    decode: Decoder | None = None,
    producer_fraction: float = 0.2,
    vigilante_fraction: float = 0.1,
    safety_threshold: float = 0.8,
    variant: Variant = "interpreted",
    good_point_rule: PRule | None = None,
    k_upper: float | None = None,
    k_lower: float | None = None,
    alpha_eps: float = 1e-8,
    vigilante_k: KReading | None = None,
    good_point_shift: bool | None = None,
) -> OptimizeResult:
    """Minimise ``func`` over ``bounds`` with the paper's improved sparrow search (ISSA).

    ISSA is SSA with three changes: a good-point-set initial population (Eqs. 22-25), the
    deterministic ``alpha`` of Eq. 26 in the producer move with the extra exponent of
    Eq. 27, and the sigmoid step ``K`` of Eqs. 28-29 for the best vigilantes.

    ``variant="interpreted"`` (default) reads the garbled parts as follows:

    * Eq. 25: ``p`` is the smallest prime ``>= max(n + m - 1, 2n + 3)`` (the paper's
      ``n + (m - t)/t`` at the initialising iteration ``t = 1``, kept a valid good-point
      prime); see :mod:`optimizer.good_point_set`.
    * Eqs. 26-28: ``t`` counts completed iterations, ``0 .. I_max - 1``, so
      ``alpha >= 1/I_max`` and ``t / (T - 1)`` runs exactly over ``[0, 1]``.
    * Eq. 27: the exponent ``exp(1/i)`` applies to the exponential factor.
    * Eq. 22-25: the good-point set is shifted by a random vector modulo 1 drawn from the
      seed (``good_point_shift=True``), so each seed starts from other points.
    * Eq. 28 (``vigilante_k="text"``): the text says K "gradually decreases" so that the
      search turns from global to local; as printed, K rises from 0 to 0.050, which turns
      the improved vigilante step off. We read the sigmoid as a step length falling from
      ``a`` to ``b`` (``a = 1``, ``b = 0``, the limits of ``|K|`` in Eq. 21), centred on the
      middle of the run (:func:`issa_vigilante_step`), with SSA's random sign per
      vigilante. ``vigilante_k="equation"`` is the printed formula with ``a = 1``,
      ``b = -1`` (the earlier reading).
    * Eq. 29: the ``+ b`` outside the fraction is a slip for ``K`` in brackets; the
      ``|X - X_w|`` of Xue and Shen's vigilante move is kept.

    ``variant="paper"`` takes them literally: ``p = n + m - 1`` (not necessarily prime),
    ``t = 1 .. I_max`` (so ``alpha = eps`` in the last iteration, where every producer in
    wide-search mode jumps to the origin), the printed Eq. 28 with ``a``/``b`` the
    search-space upper/lower bounds of each dimension, ``X - X_w`` without bars, and the
    fixed good-point set. ``good_point_rule``, ``k_upper``, ``k_lower``, ``vigilante_k``,
    ``good_point_shift`` override single choices; ``alpha_eps`` is Eq. 26's ``eps``.

    Parameters
    ----------
    func : callable
        ``func(x) -> float`` for a 1-D ``x``; with ``vectorized=True``, ``func(X)`` for an
        ``(n, d)`` array returning ``(n,)`` values (note: scipy passes ``(d, n)``).
    bounds : sequence of (low, high) pairs or scipy.optimize.Bounds
        Finite box bounds.
    pop_size : int
        Number of sparrows (>= 2).
    max_iter : int
        Number of iterations; every algorithm spends ``pop_size`` evaluations per
        iteration plus ``pop_size`` for the initial population.
    seed : int, numpy Generator or None
        Source of all random numbers; the same seed gives the same run.
    integrality : bool array-like or None
        Integer dimensions, rounded (and clipped) before evaluation. With any, the run
        caches evaluated points and never evaluates the same point twice.
    workers : int or map-like callable
        1 serial; N > 1 a local process pool for this run; -1 all cores; or a callable
        ``workers(func, points)`` returning the fitness values in order. It receives only
        distinct, not yet evaluated points. The result does not depend on ``workers``.
    callback : callable or None
        ``callback(intermediate_result)`` after every iteration with ``x, fun, nit, nfev``;
        returning True or raising StopIteration stops the run (``success=False``).
    vectorized : bool
        Call ``func`` once per batch with an ``(n, d)`` array (overrides ``workers``).
    keep_population : bool
        Also return ``population`` and ``population_fun``: the points evaluated in each
        iteration (rounded as evaluated), shape ``(nit + 1, pop_size, d)``.
    decode : callable or None
        ``decode(x) -> point``: maps a (feasible) search point to the point ``func`` is
        evaluated at, e.g. a unit-box point to an integer candidate. The run caches on the
        decoded points, so ``nfev`` counts distinct candidates; ``x``, ``best_x_history``
        and ``population`` then hold decoded points.

    Returns
    -------
    scipy.optimize.OptimizeResult
        ``x, fun, nit, nfev, success, message``; ``convergence``: best fitness after each
        iteration, ``(nit + 1,)``, entry 0 being the initial population;
        ``best_x_history``: the best point after each iteration, ``(nit + 1, d)``.
    """
    algorithm = SparrowSearch(
        producer_fraction=producer_fraction,
        vigilante_fraction=vigilante_fraction,
        safety_threshold=safety_threshold,
        improved=True,
        variant=variant,
        good_point_rule=good_point_rule,
        k_upper=k_upper,
        k_lower=k_lower,
        alpha_eps=alpha_eps,
        vigilante_k=vigilante_k,
        good_point_shift=good_point_shift,
    )
    return run(
        algorithm,
        func,
        bounds,
        pop_size=pop_size,
        max_iter=max_iter,
        seed=seed,
        integrality=integrality,
        workers=workers,
        callback=callback,
        vectorized=vectorized,
        keep_population=keep_population,
        decode=decode,
    )
