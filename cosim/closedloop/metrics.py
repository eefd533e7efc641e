"""Summary metrics of a closed-loop run (the numbers of the paper's Tables 3 and 4 and more),
computed from the runner's numpy record (columns of :mod:`cosim.closedloop.timeseries`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from cosim.closedloop.timeseries import INDEX


def _finite(values: np.ndarray) -> np.ndarray:
    return values[np.isfinite(values)]


def _max_abs(values: np.ndarray) -> float | None:
    values = _finite(values)
    return float(np.max(np.abs(values))) if values.size else None


def _mean_abs(values: np.ndarray) -> float | None:
    values = _finite(values)
    return float(np.mean(np.abs(values))) if values.size else None


def _rms(values: np.ndarray) -> float | None:
    values = _finite(values)
    return float(np.sqrt(np.mean(values**2))) if values.size else None


def measure(record: np.ndarray) -> dict[str, Any]:
    """The error, steering and timing metrics over all rows of ``record`` (one per sample; a
    row without a controller step has ``delta`` NaN), by their
    :class:`~cosim.closedloop.summary.RunSummary` field names (``None``: nothing to compute)."""

    def col(name: str) -> np.ndarray:
        return record[:, INDEX[name]]

    step_ms = _finite(col("step_time_ms"))
    controlled = ~np.isnan(col("delta"))
    steps = int(controlled.sum())
    saturated = int(np.count_nonzero(col("saturated")[controlled] == 1.0))
    lateral, yaw = col("lateral_error"), col("yaw_error")
    return dict(
        simulated_time_s=float(col("time")[-1]) if len(record) else 0.0,
        steps=steps,
        max_abs_lateral_error_m=_max_abs(lateral),
        rms_lateral_error_m=_rms(lateral),
        mean_abs_lateral_error_m=_mean_abs(lateral),
        max_abs_yaw_error_rad=_max_abs(yaw),
        mean_abs_yaw_error_rad=_mean_abs(yaw),
        max_abs_lateral_accel_mps2=_max_abs(col("ay")),
        max_abs_steering_rad=_max_abs(col("delta")),
        steering_saturated_steps=saturated,
        steering_saturated_fraction=saturated / max(steps, 1),
        controller_step_median_ms=float(np.median(step_ms)) if step_ms.size else None,
        controller_step_p95_ms=float(np.percentile(step_ms, 95)) if step_ms.size else None,
    )
