"""Target speed as a function of arc length along the reference path.

A :class:`SpeedProfile` is piecewise linear in the arc length ``s`` between its nodes and
constant beyond the first and last node; on a closed path (``period`` = lap length) it is
evaluated at ``s`` modulo the lap, so progress that keeps increasing over laps reads the same
profile every lap. Speeds are in m/s here; km/h belong to files and the command line only.
A step in the target is two nodes close together (nodes must be strictly increasing in s).
"""

from __future__ import annotations

import math

import numpy as np

from controller.validation import check_real

__all__ = ["SpeedProfile"]


class SpeedProfile:
    """Target speed [m/s] at arc length ``s`` [m].

    Args:
        s: node arc lengths [m], finite, strictly increasing (one node: a constant speed).
        speed: target speed at the nodes [m/s], finite and > 0.
        period: lap length [m] of a closed path (the profile repeats), or ``None``.
    """

    def __init__(
        self, s: np.ndarray | list[float], speed: np.ndarray | list[float], *, period=None
    ) -> None:
        s_arr = np.asarray(s, dtype=float).reshape(-1)
        v_arr = np.asarray(speed, dtype=float).reshape(-1)
        if s_arr.size == 0 or s_arr.size != v_arr.size:
            raise ValueError(
                f"a speed profile needs as many speeds as arc lengths (at least one), got "
                f"{s_arr.size} arc lengths and {v_arr.size} speeds"
            )
        for i, (si, vi) in enumerate(zip(s_arr, v_arr, strict=True)):
            check_real(f"speed profile s[{i}] (m)", si)
            check_real(f"speed profile speed[{i}] (m/s)", vi, positive=True)
            if i and si <= s_arr[i - 1]:
                raise ValueError(
                    f"speed profile s[{i}] = {si} m must be greater than s[{i - 1}] = "
                    f"{s_arr[i - 1]} m (arc lengths strictly increasing)"
                )
        if period is not None:
            period = check_real("speed profile period (m)", period, positive=True)
        self._s = s_arr
        self._v = v_arr
        self.period = period
        self._constant = float(v_arr[0]) if v_arr.size == 1 or np.all(v_arr == v_arr[0]) else None

    @classmethod
    def constant(cls, speed: float) -> SpeedProfile:
        """The same target speed [m/s] everywhere."""
        return cls([0.0], [speed])

    @property
    def s(self) -> np.ndarray:
        return self._s.copy()

    @property
    def speed(self) -> np.ndarray:
        """Node speeds [m/s]."""
        return self._v.copy()

    @property
    def is_constant(self) -> bool:
        return self._constant is not None

    def __repr__(self) -> str:
        return f"SpeedProfile({self._s.size} nodes, {self._v.min():.3g}-{self._v.max():.3g} m/s" + (
            f", period {self.period:.6g} m)" if self.period else ")"
        )

    def __call__(self, s: float) -> float:
        """Target speed [m/s] at arc length ``s`` [m]."""
        if self._constant is not None:
            return self._constant
        if self.period is not None:
            s = s % self.period
        return float(np.interp(s, self._s, self._v))

    def slope(self, s: float) -> float:
        """d(target speed)/ds [1/s] at ``s`` (of the piece ahead at a node; 0 beyond the ends),
        so that ``speed(s) * slope(s)`` is the acceleration the profile asks for."""
        if self._constant is not None:
            return 0.0
        if self.period is not None:
            s = s % self.period
        i = int(np.searchsorted(self._s, s, side="right")) - 1
        if i < 0 or i >= self._s.size - 1:
            return 0.0
        return float((self._v[i + 1] - self._v[i]) / (self._s[i + 1] - self._s[i]))

    def travel_time(self, s0: float, s1: float) -> float:
        """Time [s] to drive from ``s0`` to ``s1 >= s0`` exactly at the profile's speed."""
        if self._constant is not None:
            return (s1 - s0) / self._constant
        if s1 <= s0:
            return 0.0
        nodes = self._s
        if self.period is not None:
            first, last = math.floor(s0 / self.period), math.floor(s1 / self.period)
            nodes = np.concatenate([self._s + k * self.period for k in range(first, last + 1)])
        inner = nodes[(nodes > s0) & (nodes < s1)]
        grid = np.concatenate(([s0], inner, [s1]))
        lo, hi = grid[:-1], grid[1:]
        if self.period is not None:  # each piece within one lap (limits at the lap's ends)
            base = np.floor(0.5 * (lo + hi) / self.period) * self.period
            lo, hi = lo - base, hi - base
        va, vb = np.interp(lo, self._s, self._v), np.interp(hi, self._s, self._v)
        # exact integral of ds / v for v linear in s on each piece
        h = np.diff(grid)
        same = np.isclose(va, vb, rtol=1e-12, atol=0.0)
        ratio = np.where(same, 1.0, np.log(vb / va) / np.where(same, 1.0, vb - va))
        return float(np.sum(np.where(same, h / va, h * ratio)))
