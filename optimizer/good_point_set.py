"""Good-point-set initial population (the paper's Eqs. 22-25).

A good point set (Hua and Wang) is the Weyl sequence ``P(i)_j = frac(i * r_j)``,
``i = 1..m``, with ``r_j = frac(2 cos(2 pi j / p))`` (Eq. 22; ``mod(., 1)`` of a negative
number is taken in ``[0, 1)`` as in MATLAB and numpy). Eq. 23's braces are the fractional
part. Eq. 24 scales the unit-cube points to the box; it calls ``a_j`` the upper and
``b_j`` the lower limit, which we read as the usual ``lower + P * (upper - lower)``.

How ``p`` is chosen (:func:`good_point_p`):

``"standard"``
    the smallest prime ``p >= 2n + 3`` (Hua and Wang; ``n`` = dimension).
``"paper"``
    Eq. 25 literally, ``p = n + (m - t) / t`` with ``m`` the population size and ``t`` the
    iteration counter. The population is initialised once, at the first iteration, so
    ``t = 1`` and ``p = n + m - 1``. It need not be prime, and when ``p <= 2n`` two
    dimensions get the same ``r_j`` (``cos`` is symmetric: ``r_j = r_{p-j}``), e.g. at
    30-D with 30 sparrows ``p = 59`` makes coordinates 29 and 30 identical in every
    initial point.
``"paper-prime"`` (default)
    our reading of Eq. 25's intent: the paper's scale ``n + m - 1``, raised to the
    smallest prime that is also ``>= 2n + 3`` so the set keeps the good-point property
    (distinct ``r_j``). At 30-D/30 sparrows it equals ``"standard"`` (p = 67); at 2-D/30
    sparrows (the Np/Nc search) p = 31 instead of 7.

The set itself is deterministic. :func:`good_point_population` can shift it by a random
vector modulo 1 (a Cranley-Patterson rotation, drawn from the run's generator): the shifted
set keeps the good-point spacing, but each seed starts from other points, so a seed that
starts next to a poor cell does not make every seed start there. ``shift=False`` is the
paper's fixed set.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from optimizer.problem import Problem
from optimizer.validation import check_int, check_real

PRule = Literal["paper-prime", "paper", "standard"]
P_RULES: tuple[str, ...] = ("paper-prime", "paper", "standard")


def _next_prime(k: int) -> int:
    p = max(2, int(k))
    while any(p % q == 0 for q in range(2, int(p**0.5) + 1)):
        p += 1
    return p


def good_point_p(dim: int, pop_size: int, rule: PRule = "paper-prime") -> int:
    """The ``p`` of Eq. 22 for ``dim`` dimensions and ``pop_size`` points under ``rule``."""
    dim = check_int("dim", dim, 1)
    pop_size = check_int("pop_size", pop_size, 1)
    t = 1  # Eq. 25 is applied once, when the population is initialised (first iteration)
    paper = dim + (pop_size - t) // t
    if rule == "paper":
        return paper
    if rule == "standard":
        return _next_prime(2 * dim + 3)
    if rule == "paper-prime":
        return _next_prime(max(paper, 2 * dim + 3))
    raise ValueError(f"good-point rule must be one of {P_RULES}; got {rule!r}")


def good_point_set(n_points: int, dim: int, p: float) -> np.ndarray:
    """``n_points`` good points in the unit cube ``[0, 1)^dim`` for the given ``p``."""
    n_points = check_int("n_points", n_points, 1)
    dim = check_int("dim", dim, 1)
    p = check_real("p", p, positive=True)
    j = np.arange(1, dim + 1)
    r = np.mod(2.0 * np.cos(2.0 * np.pi * j / p), 1.0)  # Eq. 22
    i = np.arange(1, n_points + 1)[:, None]
    return np.mod(i * r, 1.0)  # Eq. 23


def good_point_population(
    problem: Problem,
    pop_size: int,
    rule: PRule = "paper-prime",
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """A ``(pop_size, d)`` good-point population scaled to the box (Eq. 24).

    With ``rng``, the unit-cube set is first shifted by ``rng.random(d)`` modulo 1.
    """
    p = good_point_p(problem.dim, pop_size, rule)
    unit = good_point_set(pop_size, problem.dim, p)
    if rng is not None:
        unit = np.mod(unit + rng.random(problem.dim), 1.0)
    return problem.lower + unit * problem.width
