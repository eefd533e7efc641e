"""The optimizer package's process pool: ordered maps and results as they complete."""

from __future__ import annotations

import os
import time

from optimizer.pool import ProcessPool


def _square_after(x: int) -> tuple[int, int]:
    time.sleep(0.02 * (x % 3))  # later items may finish first
    return x * x, os.getpid()


def test_map_keeps_the_submission_order_and_uses_the_workers():
    with ProcessPool(2) as pool:
        out = pool.map(_square_after, range(12))
    assert [v for v, _ in out] == [x * x for x in range(12)]
    assert os.getpid() not in {pid for _, pid in out}


def test_as_completed_yields_every_result_once():
    with ProcessPool(2, ignore_sigint=True) as pool:
        values = sorted(v for v, _ in pool.as_completed(_square_after, range(20), window=2))
    assert values == sorted(x * x for x in range(20))


def test_leaving_as_completed_early_cancels_what_has_not_started():
    start = time.perf_counter()
    with ProcessPool(2) as pool:
        results = pool.as_completed(_square_after, range(10_000), window=1)
        first = [next(results) for _ in range(3)]
        results.close()  # what an exception or Ctrl-C in the loop does
    assert len(first) == 3
    assert time.perf_counter() - start < 10.0  # the 10 000 queued items did not run
