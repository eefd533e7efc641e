"""Summary metrics of a closed-loop run (the numbers of the paper's Tables 3 and 4 and more)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from controller import MPCConfig
from cosim.closedloop.scenario import Scenario

if TYPE_CHECKING:
    import pandas as pd


def _finite(series: pd.Series) -> np.ndarray:
    values = series.to_numpy(dtype=float)
    return values[np.isfinite(values)]


def _max_abs(series: pd.Series) -> float | None:
    values = _finite(series)
    return float(np.max(np.abs(values))) if values.size else None


def _mean_abs(series: pd.Series) -> float | None:
    values = _finite(series)
    return float(np.mean(np.abs(values))) if values.size else None


def _rms(series: pd.Series) -> float | None:
    values = _finite(series)
    return float(np.sqrt(np.mean(values**2))) if values.size else None


def summarize(
    frame: pd.DataFrame,
    scenario: Scenario,
    config: MPCConfig,
    completed: bool,
    reason: str,
    wall_time_s: float,
    qp_failures: int,
) -> dict[str, Any]:
    """Metrics over all recorded samples (every step's measurement, from t = 0 to the last
    sample); a value that cannot be computed is ``None`` so the JSON stays valid."""
    step_ms = frame["step_time_ms"].dropna().to_numpy()
    simulated = float(frame["time"].iloc[-1]) if len(frame) else 0.0
    controlled = frame["delta"].notna()
    saturated = int(frame.loc[controlled, "saturated"].sum())
    summary: dict[str, Any] = {
        "maneuver": scenario.maneuver,
        "speed_kmh": scenario.speed_kmh,
        "np": config.np,
        "nc": config.nc,
        "T_s": config.T,
        "completed": bool(completed),
        "reason": reason,
        "simulated_time_s": simulated,
        "steps": int(controlled.sum()),
        "max_abs_lateral_error_m": _max_abs(frame["lateral_error"]),
        "rms_lateral_error_m": _rms(frame["lateral_error"]),
        "mean_abs_lateral_error_m": _mean_abs(frame["lateral_error"]),
        "max_abs_yaw_error_rad": _max_abs(frame["yaw_error"]),
        "mean_abs_yaw_error_rad": _mean_abs(frame["yaw_error"]),
        "max_abs_lateral_accel_mps2": _max_abs(frame["ay"]),
        "max_abs_steering_rad": _max_abs(frame["delta"]),
        "steering_bound_rad": config.delta_max,
        "steering_saturated_steps": saturated,
        "steering_saturated_fraction": saturated / max(int(controlled.sum()), 1),
        "qp_failures": int(qp_failures),
        "controller_step_median_ms": float(np.median(step_ms)) if step_ms.size else None,
        "controller_step_p95_ms": float(np.percentile(step_ms, 95)) if step_ms.size else None,
        "wall_time_s": wall_time_s,
        "real_time_factor": simulated / wall_time_s if wall_time_s > 0 else None,
        "plant": scenario.plant,
        "mapping": scenario.mapping,
    }
    return summary
