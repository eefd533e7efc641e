"""The controller-model file: what ``cosim identify`` writes and ``--controller-model`` reads.

A TOML file whose ``[controller]`` table holds the :class:`controller.MPCConfig` settings the
model sets (``actuator_tau``, ``delay_steps`` and the ``[controller.vehicle]`` table of
:class:`controller.VehicleParams`, with the tyres' ``mu`` and ``tyre_shape``), followed by the
record of where they came from: the plant (file, SHA-256, mapping, interface, parameters
set), the range the model is valid in (speeds, lateral acceleration, the sample time the
delay is counted in), the fit (sources, standard errors, residuals, per-speed fits), the
validation test and the limit test. Every table is read
strictly: an unknown key is refused by name with the closest valid one.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controller import VehicleParams
from cosim.common.errors import ScenarioError
from cosim.common.toml_file import read_toml_file
from cosim.identify.model_records import (
    FORMAT,
    MODEL_VEHICLE_KEYS,
    LimitRecord,
    PlantInfo,
    SpeedFit,
    Validation,
)
from cosim.identify.model_schema import parse_model

__all__ = ["IdentifiedModel", "load_controller_model", "same_settings"]


@dataclass(frozen=True)
class IdentifiedModel:
    """An identified prediction model and its record (see the module docstring)."""

    vehicle: VehicleParams
    actuator_tau: float
    delay_steps: int
    sample_time_s: float
    speed_min_kmh: float
    speed_max_kmh: float
    lateral_accel_max_mps2: float
    sources: dict[str, str]
    std: dict[str, float]
    residual_rms: float
    delay_residual_rms: tuple[float, ...]
    at_bound: tuple[str, ...]
    per_speed: tuple[SpeedFit, ...]
    validation: Validation
    plant: PlantInfo | None = None
    tool: str = field(default_factory=lambda: _tool_version())
    delta_max: float | None = None  # rad, the vehicle's steering bound; None: the controller's
    limit: LimitRecord | None = None  # the ramp steer the tyres' limit was fitted to
    discretization: str | None = None  # how the controller predicts with it; None: its own

    def controller_settings(self, T: float | None = None) -> dict[str, Any]:
        """The ``[controller]`` settings of this model for a controller of sample time ``T``
        (s; default the identification's): the delay is converted to whole samples of it."""
        delay = self.delay_steps
        if T is not None and delay and not math.isclose(T, self.sample_time_s):
            samples = delay * self.sample_time_s / T
            if not math.isclose(samples, round(samples), abs_tol=1e-6):
                raise ScenarioError(
                    f"the controller model's delay of {delay} samples of "
                    f"{self.sample_time_s:g} s is not a whole number of samples of T = {T:g} s; "
                    "identify the plant at the run's T"
                )
            delay = int(round(samples))
        vehicle = {k: getattr(self.vehicle, k) for k in MODEL_VEHICLE_KEYS}
        settings = {"vehicle": vehicle, "actuator_tau": self.actuator_tau, "delay_steps": delay}
        if self.delta_max is not None:
            settings["delta_max"] = self.delta_max
        if self.discretization is not None:
            settings["discretization"] = self.discretization
        return settings

    def to_dict(self) -> dict[str, Any]:
        """The file's tables as plain data (what :meth:`write` writes)."""
        settings = self.controller_settings()
        data: dict[str, Any] = {"format": FORMAT, "controller": settings}
        if self.plant is not None:
            data["plant"] = dict(vars(self.plant))
        data["validity"] = {
            "speed_min_kmh": self.speed_min_kmh, "speed_max_kmh": self.speed_max_kmh,
            "lateral_accel_max_mps2": self.lateral_accel_max_mps2,
            "sample_time_s": self.sample_time_s,
        }  # fmt: skip
        data["fit"] = {
            "tool": self.tool, "residual_rms": self.residual_rms,
            "delay_residual_rms": list(self.delay_residual_rms), "at_bound": list(self.at_bound),
            "sources": dict(self.sources), "std": dict(self.std),
            "per_speed": [dict(vars(s)) for s in self.per_speed],
        }  # fmt: skip
        data["validation"] = dict(vars(self.validation))
        if self.limit is not None:
            data["limit"] = dict(vars(self.limit))
        return data

    def to_toml(self, header: str = "") -> str:
        """The TOML text (``header`` lines become comments)."""
        lines = [f"# {line}" for line in header.splitlines()]
        return "\n".join(lines + _toml_lines(self.to_dict(), ())) + "\n"

    def write(self, path: str | os.PathLike[str], header: str = "") -> Path:
        """Write the model file to ``path``."""
        path = Path(path)
        path.write_text(self.to_toml(header), encoding="utf-8")
        return path

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> IdentifiedModel:
        """Read the tables of a model file; unknown or missing keys raise ScenarioError."""
        return parse_model(cls, data, source)


def same_settings(a: IdentifiedModel, b: IdentifiedModel, rel_tol: float = 1e-6) -> bool:
    """Whether two models set the same controller (delay and discretisation equal, numbers
    within ``rel_tol``)."""
    sa, sb = a.controller_settings(), b.controller_settings()
    return (
        sa["delay_steps"] == sb["delay_steps"]
        and sa.get("discretization") == sb.get("discretization")
        and math.isclose(sa["actuator_tau"], sb["actuator_tau"], rel_tol=rel_tol)
        and all(
            math.isclose(v, sb["vehicle"][k], rel_tol=rel_tol) for k, v in sa["vehicle"].items()
        )
    )


def load_controller_model(path: str | os.PathLike[str]) -> IdentifiedModel:
    """Read a controller-model file written by ``cosim identify``."""
    data = read_toml_file(path, "controller model", ScenarioError)
    return IdentifiedModel.from_dict(data, str(path))


def _tool_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"mpc-cosim {version('mpc-cosim')}"
    except PackageNotFoundError:
        return "mpc-cosim (not installed)"


def _toml_scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # inf, -inf and nan are TOML's spellings too
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_scalar(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def _toml_lines(table: dict[str, Any], path: tuple[str, ...]) -> list[str]:
    """Scalars of ``table`` first, then its sub-tables and arrays of tables."""
    lines = []
    is_table = lambda v: isinstance(v, dict)  # noqa: E731
    is_array = lambda v: isinstance(v, list) and v and all(map(is_table, v))  # noqa: E731
    for key, value in table.items():
        if not is_table(value) and not is_array(value):
            lines.append(f"{key} = {_toml_scalar(value)}")
    for key, value in table.items():
        name = ".".join((*path, key))
        if is_table(value):
            lines += ["", f"[{name}]", *_toml_lines(value, (*path, key))]
        elif is_array(value):
            for item in value:
                lines += ["", f"[[{name}]]", *_toml_lines(item, (*path, key))]
    return lines
