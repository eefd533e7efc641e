"""Closed-loop run settings: one dataclass, read from a TOML scenario file or built in code.

A scenario file holds the same settings as the ``cosim run`` flags (flags override it)::

    plant = "fmus/vehicle.fmu"      # relative paths are relative to the scenario file
    maneuver = "dlc"                # dlc | lane_change | circle | iso3888_1
    # path = "lap.csv"              # instead of maneuver: CSV X, Y[, speed, psi] (docs/paths.md)
    # path_smoothing = 0.05         # m, RMS deviation of the smoothed path (default 0)
    speed = 36.0                    # km/h, initial and target speed
    # mapping = "my_plant.mapping.toml"
    # duration = 20.0               # s; default: until the end of the path (one lap of a circle)
    # steering_delay_steps = 1      # samples the master delays the applied steering (default 0)
    # horizons = "schedule.toml"    # Np, Nc scheduled by speed (docs/schedule.md)

    [maneuver_params]               # keyword arguments of controller.make_maneuver
    [controller]                    # controller.MPCConfig fields: np, nc, T, q, r, rho, ...
    np = 12
    nc = 3
    # actuator_tau = 0.2            # s, steering lag in the prediction model
    # delay_steps = 1               # samples of command delay the controller compensates
    [controller.vehicle]            # the controller's model parameters, not the plant's
    # m = 1723.0                    # (controller.VehicleParams fields: m, Iz, Ccf, Ccr, lf, lr)
    [plant_parameters]              # FMU parameter values, e.g. mu = 0.8
    [speed_control]                 # controller.SpeedController keyword arguments
    [limits]
    max_lateral_error = 5.0         # m; a run beyond it is stopped as diverged
    [speed_profile]                 # target speed along the path, instead of speed
    s = [0.0, 100.0]                # m of arc length
    speed = [36.0, 90.0]            # km/h
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from controller import MANEUVERS, MPCConfig
from controller.config import PAPER_DELTA_MAX
from cosim.closedloop.reference import (
    PATH_MANEUVER,
    check_reference_settings,
    has_speed_profile,
    resolve_path_file,
)
from cosim.errors import ScenarioError
from cosim.toml_file import read_toml_file
from cosim.validators import check_real


def default_plant() -> str:
    """``fmus/vehicle.fmu`` of the current folder, else of the source tree (editable install)."""
    here = Path.cwd() / "fmus" / "vehicle.fmu"
    source_tree = Path(__file__).resolve().parents[2] / "fmus" / "vehicle.fmu"
    return str(here if here.is_file() or not source_tree.is_file() else source_tree)


TOP_LEVEL_KEYS = {
    "plant", "mapping", "interface", "maneuver", "speed", "duration", "maneuver_params",
    "controller", "plant_parameters", "speed_control", "limits", "steering_delay_steps",
    "path", "path_smoothing", "speed_profile", "horizons",
}  # fmt: skip


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run needs; ``speed_kmh`` is the file's and the CLI's
    ``speed`` (km/h), ``speed_mps`` the same in m/s, the unit of the plant and controller."""

    maneuver: str = "dlc"
    speed_kmh: float = 36.0
    plant: str = field(default_factory=default_plant)
    mapping: str | None = None
    interface: str = "auto"
    duration: float | None = None
    maneuver_params: dict[str, Any] = field(default_factory=dict)
    controller: dict[str, Any] = field(default_factory=dict)
    plant_parameters: dict[str, float] = field(default_factory=dict)
    speed_control: dict[str, Any] = field(default_factory=dict)
    max_lateral_error: float = 5.0
    path: str | None = None
    path_smoothing: float = 0.0
    speed_profile: dict[str, list[float]] | None = None
    steering_delay_steps: int = 0
    horizons: str | None = None  # horizon schedule TOML (cosim.schedule): Np, Nc by speed

    def __post_init__(self) -> None:
        if self.maneuver not in MANEUVERS and self.maneuver != PATH_MANEUVER:
            raise ScenarioError(
                f"unknown maneuver {self.maneuver!r}; expected one of {', '.join(MANEUVERS)}"
            )
        check_real("speed (km/h)", self.speed_kmh, positive=True, error=ScenarioError)
        if self.duration is not None:
            check_real("duration (s)", self.duration, positive=True, error=ScenarioError)
        check_real("limits.max_lateral_error (m)", self.max_lateral_error, positive=True,
                   error=ScenarioError)  # fmt: skip
        delay = self.steering_delay_steps
        if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
            raise ScenarioError(f"steering_delay_steps must be an integer >= 0, got {delay!r}")
        for name, value in self.plant_parameters.items():
            check_real(f"plant_parameters.{name}", value, error=ScenarioError)
        self.mpc_config()
        check_reference_settings(self)
        if self.horizons is not None:
            from cosim.schedule import load_schedule

            load_schedule(self.horizons)

    @property
    def speed_mps(self) -> float:
        """The initial and target speed in m/s."""
        return self.speed_kmh / 3.6

    def mpc_config(self) -> MPCConfig:
        """The controller settings as a validated :class:`controller.MPCConfig`; a
        ``kernel = "native"`` that cannot be built here is refused."""
        try:
            config = MPCConfig.from_dict(dict(self.controller))
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"controller: {exc}") from None
        if config.kernel == "native":
            from controller.native_kernel import unavailable_reason

            reason = unavailable_reason()
            if reason is not None:
                raise ScenarioError(f"controller: kernel 'native' cannot be used: {reason}")
        return config

    def with_horizons(self, np: int, nc: int) -> Scenario:  # noqa: A002 - the paper's names
        """Fixed horizons (Np, Nc); they replace a horizon schedule."""
        return replace(self, controller={**self.controller, "np": np, "nc": nc}, horizons=None)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (JSON/TOML-able), e.g. for summaries and evaluation-store keys."""
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        if data["horizons"] is None:  # absent, as before schedules: store keys stay valid
            del data["horizons"]
        return data


def _merged(base: dict[str, Any] | None, override: dict[str, Any] | None) -> dict[str, Any]:
    """Controller settings of ``base`` updated by ``override``, the vehicle table merged."""
    for table in (base, override):
        if table is not None and not isinstance(table, dict):
            raise ScenarioError(f"controller must be a table of settings, got {table!r}")
    merged = {**(base or {}), **(override or {})}
    vehicles = [t.get("vehicle") for t in (base or {}, override or {})]
    if all(isinstance(v, dict) for v in vehicles):
        merged["vehicle"] = {**vehicles[0], **vehicles[1]}
    return merged


def _table(data: dict[str, Any], key: str, source: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise ScenarioError(f"{source}: [{key}] must be a table")
    return dict(value)


def load_scenario(file: str | Path, /, **overrides: Any) -> Scenario:
    """Read a scenario TOML file; keyword ``overrides`` (not None) replace its values."""
    path = Path(file)
    data = read_toml_file(path, "scenario", ScenarioError)
    unknown = set(data) - TOP_LEVEL_KEYS
    if unknown:
        raise ScenarioError(
            f"{path}: unknown key(s) {', '.join(sorted(unknown))}; "
            f"expected some of {', '.join(sorted(TOP_LEVEL_KEYS))}"
        )
    limits = _table(data, "limits", str(path))
    extra = set(limits) - {"max_lateral_error"}
    if extra:
        raise ScenarioError(f"{path}: [limits] has unknown key(s) {', '.join(sorted(extra))}")
    kwargs: dict[str, Any] = {
        key: data[key]
        for key in (
            "maneuver",
            "interface",
            "duration",
            "path_smoothing",
            "steering_delay_steps",
        )
        if key in data
    }
    if "speed" in data:
        kwargs["speed_kmh"] = data["speed"]
    for key in ("plant", "mapping", "horizons"):
        if key in data:
            if not isinstance(data[key], str):
                raise ScenarioError(f"{path}: {key} must be a file path string, got {data[key]!r}")
            kwargs[key] = str((path.parent / data[key]).resolve())
    if "path" in data:
        if not isinstance(data["path"], str):
            raise ScenarioError(f"{path}: path must be a file path string, got {data['path']!r}")
        kwargs["path"] = resolve_path_file(data["path"], path.parent)
    if "speed_profile" in data:
        kwargs["speed_profile"] = _table(data, "speed_profile", str(path))
    for key, kind in (("maneuver", str), ("interface", str)):
        if key in data and not isinstance(data[key], kind):
            raise ScenarioError(f"{path}: {key} must be a string, got {data[key]!r}")
    for key in ("maneuver_params", "controller", "plant_parameters", "speed_control"):
        kwargs[key] = _table(data, key, str(path))
    if "max_lateral_error" in limits:
        kwargs["max_lateral_error"] = limits["max_lateral_error"]
    scenario = build_scenario(kwargs, **overrides)
    if "speed" in data and overrides.get("speed_kmh") is None and has_speed_profile(scenario):
        raise ScenarioError(
            f"{path}: speed = {data['speed']!r} would be ignored: the run has a speed profile "
            "(speed_profile or the path file's speed column); remove one of them"
        )
    return scenario


def build_scenario(base: dict[str, Any] | None = None, **overrides: Any) -> Scenario:
    """A :class:`Scenario` from a dict plus overrides; ``np``/``nc``/``T`` go to the controller,
    ``paper_bounds=True`` sets the paper's |delta| <= 2.5 deg (Eq. 14). A ``controller``
    override is merged key by key into the base's (its ``vehicle`` table too). The speed is
    ``speed_kmh`` (km/h); the old keyword ``speed`` raises a ``TypeError`` naming it."""
    kwargs = dict(base or {})
    _reject_renamed(kwargs, overrides)
    controller = _merged(kwargs.pop("controller", None), overrides.pop("controller", None))
    for key in ("np", "nc", "T"):
        value = overrides.pop(key, None)
        if value is not None:
            controller[key] = value
    if overrides.pop("paper_bounds", False):
        controller["delta_max"] = PAPER_DELTA_MAX
    _path_or_maneuver(kwargs, overrides)
    kwargs.update({k: v for k, v in overrides.items() if v is not None})
    kwargs["controller"] = controller
    try:
        return Scenario(**kwargs)
    except TypeError as exc:
        raise ScenarioError(str(exc)) from None


RENAMED = {"speed": "speed_kmh"}  # old keyword -> its name with the unit


def _reject_renamed(*settings: dict[str, Any]) -> None:
    """A keyword renamed to carry its unit gives an error naming the new one, not a run at a
    silently different speed."""
    for table in settings:
        for old, new in RENAMED.items():
            if old in table:
                raise TypeError(
                    f"build_scenario() got {old}={table[old]!r}; the keyword is now {new} (km/h)"
                )


def _path_or_maneuver(kwargs: dict[str, Any], overrides: dict[str, Any]) -> None:
    """A path given as an override replaces the base's maneuver and vice versa; a path alone
    implies ``maneuver = "path"``."""
    path, maneuver = overrides.get("path"), overrides.get("maneuver")
    if path is not None:
        if maneuver not in (None, PATH_MANEUVER):
            raise ScenarioError(f"--maneuver {maneuver} and --path {path} exclude each other")
        overrides["path"] = resolve_path_file(path)
        kwargs["maneuver"] = PATH_MANEUVER
    elif maneuver is not None and maneuver != PATH_MANEUVER:
        kwargs.pop("path", None)
    elif kwargs.get("path") is not None:
        kwargs.setdefault("maneuver", PATH_MANEUVER)
