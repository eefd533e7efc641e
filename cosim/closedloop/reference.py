"""What a run drives: the reference path, the target speed along it, and the start pose.

The path is a built-in manoeuvre or a waypoint CSV file (``path``, smoothed by
:mod:`controller.spline_path`). The target speed at progress s is, in this order of
precedence, the scenario's ``speed_profile`` table (s in m, speed in km/h), the path file's
``speed`` column, or the constant ``speed``. On a closed path the profile repeats every lap.

The plant always starts at its own origin heading +X. For a built-in manoeuvre that is the
path's frame. For a path file the runner places the plant's origin at the path's first point,
heading along the path (or along the file's ``psi``), and converts the plant's X, Y, psi into
the file's coordinates, so the time series is in the coordinates of the file.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from controller import ReferencePath, make_maneuver
from controller.speed_profile import SpeedProfile
from cosim.errors import ScenarioError
from cosim.validators import check_real

if TYPE_CHECKING:
    from controller.spline_path import WaypointPath
    from cosim.closedloop.scenario import Scenario

PATH_MANEUVER = "path"
EXAMPLES_DIR = Path(__file__).resolve().parents[1] / "data" / "paths"


@dataclass(frozen=True)
class RunReference:
    """Reference of one run. ``start_pose`` is the ``(X, Y, yaw)`` of the plant's origin in the
    path's coordinates (``None``: the frames coincide)."""

    path: ReferencePath
    speed: SpeedProfile
    start_s: float
    start_pose: tuple[float, float, float] | None = None

    def to_path_frame(self, y: np.ndarray) -> np.ndarray:
        """Canonical plant outputs with X, Y, psi converted to the path's coordinates."""
        if self.start_pose is None:
            return y
        x0, y0, yaw0 = self.start_pose
        c, s = math.cos(yaw0), math.sin(yaw0)
        out = np.array(y, dtype=float)
        out[0] = x0 + c * y[0] - s * y[1]
        out[1] = y0 + s * y[0] + c * y[1]
        out[2] = y[2] + yaw0
        return out


def example_paths() -> dict[str, Path]:
    """The waypoint files shipped with the package, by name (file stem)."""
    return {p.stem: p for p in sorted(EXAMPLES_DIR.glob("*.csv"))}


def resolve_path_file(value: str, base_dir: Path | None = None) -> str:
    """A path file relative to ``base_dir`` (or the working directory), else the shipped
    example of that name; returned unchanged when neither exists (reported on loading)."""
    candidate = Path(value) if base_dir is None else base_dir / value
    if candidate.exists():
        return str(candidate.resolve())
    examples = example_paths()
    return str(examples[value]) if value in examples else str(candidate)


def speed_profile_from_table(table: Any, period: float | None = None) -> SpeedProfile:
    """A ``speed_profile`` table ``{"s": [m, ...], "speed": [km/h, ...]}`` as a profile."""
    if not isinstance(table, dict) or set(table) != {"s", "speed"}:
        keys = sorted(table) if isinstance(table, dict) else table
        raise ScenarioError(
            f"speed_profile must be a table with keys s (m) and speed (km/h), got {keys!r}"
        )
    lists = {}
    for key in ("s", "speed"):
        values = table[key]
        if not isinstance(values, list | tuple) or not values:
            raise ScenarioError(f"speed_profile.{key} must be a non-empty list, got {values!r}")
        lists[key] = [
            check_real(f"speed_profile.{key}[{i}]", v, error=ScenarioError)
            for i, v in enumerate(values)
        ]
    s, kmh = lists["s"], lists["speed"]
    if len(s) != len(kmh):
        raise ScenarioError(
            f"speed_profile: s has {len(s)} entries but speed has {len(kmh)}; one speed per s"
        )
    for i, v in enumerate(kmh):
        if v <= 0:
            raise ScenarioError(f"speed_profile.speed[{i}] = {v:g} km/h; expected a speed > 0")
    for i in range(1, len(s)):
        if s[i] <= s[i - 1]:
            raise ScenarioError(
                f"speed_profile.s[{i}] = {s[i]:g} m must be greater than s[{i - 1}] = "
                f"{s[i - 1]:g} m (a step is two close points)"
            )
    if period is not None and s[-1] > period:
        raise ScenarioError(
            f"speed_profile.s[{len(s) - 1}] = {s[-1]:g} m is beyond the lap length "
            f"{period:.2f} m of the closed path"
        )
    return SpeedProfile(s, [v / 3.6 for v in kmh], period=period)


def load_path_file(
    path_file: str, smoothing: float, wheelbase: float, delta_max: float
) -> WaypointPath:
    """Read, smooth and check a waypoint file (cached while the file is unchanged)."""
    file = Path(path_file)
    if not file.is_file():
        names = ", ".join(example_paths())
        raise ScenarioError(f"path file not found: {path_file} (shipped examples: {names})")
    stat = file.stat()
    return _load(str(file.resolve()), stat.st_mtime_ns, stat.st_size, smoothing, wheelbase,
                 delta_max)  # fmt: skip


@functools.lru_cache(maxsize=16)
def _load(
    file: str, _mtime: int, _size: int, smoothing: float, wheelbase: float, delta_max: float
) -> WaypointPath:
    from controller.spline_path import smooth_waypoints  # scipy's splines: path files only
    from controller.waypoints import read_waypoints

    try:
        return smooth_waypoints(
            read_waypoints(file), smoothing=smoothing, wheelbase=wheelbase, delta_max=delta_max
        )
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None


def _waypoint_path(scenario: Scenario) -> WaypointPath:
    config = scenario.mpc_config()
    wheelbase = config.vehicle.lf + config.vehicle.lr
    return load_path_file(str(scenario.path), scenario.path_smoothing, wheelbase, config.delta_max)


def check_reference_settings(scenario: Scenario) -> None:
    """Fail on bad ``path``, ``path_smoothing`` or ``speed_profile`` settings (nothing run)."""
    if scenario.maneuver == PATH_MANEUVER and scenario.path is None:
        raise ScenarioError(f"maneuver {PATH_MANEUVER!r} needs a path file (path / --path)")
    if scenario.path is not None and scenario.maneuver != PATH_MANEUVER:
        raise ScenarioError(
            "a path file and a built-in maneuver exclude each other: give path (maneuver "
            f"omitted or {PATH_MANEUVER!r}) or a maneuver, got maneuver {scenario.maneuver!r} "
            f"and path {scenario.path!r}"
        )
    check_real("path_smoothing (m)", scenario.path_smoothing, nonnegative=True, error=ScenarioError)
    if scenario.speed_profile is not None:
        speed_profile_from_table(scenario.speed_profile)
    if scenario.path is not None:
        _waypoint_path(scenario)


def has_speed_profile(scenario: Scenario) -> bool:
    """Whether the target speed varies along s (a profile table or a speed column)."""
    if scenario.speed_profile is not None:
        return True
    return scenario.path is not None and _waypoint_path(scenario).speed_profile() is not None


def run_reference(scenario: Scenario) -> RunReference:
    """Path, target-speed profile and start of ``scenario``'s run."""
    if scenario.path is not None:
        smoothed = _waypoint_path(scenario)
        path, start_s, pose = smoothed.path, 0.0, smoothed.start_pose()
        from_file = smoothed.speed_profile()
    else:
        try:
            path = make_maneuver(scenario.maneuver, **scenario.maneuver_params)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"maneuver {scenario.maneuver}: {exc}") from None
        start_s, pose, from_file = path.project(0.0, 0.0, None).s, None, None
    period = path.length if path.closed else None
    if scenario.speed_profile is not None:
        speed = speed_profile_from_table(scenario.speed_profile, period)
    elif from_file is not None:
        speed = from_file
    else:
        speed = SpeedProfile.constant(scenario.speed_mps)
    return RunReference(path, speed, start_s, pose)
