"""Strict reading of a controller-model file's tables (see :mod:`cosim.identify.model_file`).

Each table is checked for missing and unknown keys (the closest valid key is named) and each
value for its type; the vehicle table goes through :class:`controller.VehicleParams`, which
checks the values themselves.
"""

from __future__ import annotations

import math
from typing import Any

from controller import VehicleParams
from controller.discretize import DISCRETIZATIONS
from cosim.common.errors import ScenarioError
from cosim.common.validators import is_number
from cosim.identify.model_records import (
    FORMAT,
    MODEL_VEHICLE_KEYS,
    OPTIONAL_VEHICLE_KEYS,
    LimitRecord,
    PlantInfo,
    SpeedFit,
    Validation,
    unknown_key_message,
)

__all__ = ["parse_model"]

# per table: key -> kind ("float", "int", "bool", "str", "floats", "strs", "table" (str ->
# number), "texts" (str -> str)); a trailing "?" marks an optional key
CONTROLLER = {"actuator_tau": "float", "delay_steps": "int", "vehicle": "table",
              "delta_max": "float?", "discretization": "str?"}  # fmt: skip
PLANT = {"file": "str", "sha256": "str", "mapping": "str", "mapping_sha256": "str",
         "interface": "str", "parameters": "table"}  # fmt: skip
VALIDITY = {"speed_min_kmh": "float", "speed_max_kmh": "float",
            "lateral_accel_max_mps2": "float", "sample_time_s": "float"}  # fmt: skip
FIT = {"tool": "str", "residual_rms": "float", "delay_residual_rms": "floats",
       "at_bound": "strs", "sources": "texts", "std": "table", "per_speed": "records"}  # fmt: skip
SPEED_FIT = {"speed_kmh": "float", "Ccf": "float", "Ccr": "float", "Iz": "float",
             "tau": "float", "residual_rms": "float"}  # fmt: skip
VALIDATION = {"test": "str", "speed_kmh": "float", "nrmse": "table", "max_error": "table",
              "paper_nrmse": "table"}  # fmt: skip
LIMIT = {"test": "str", "speed_kmh": "float", "peak_lateral_accel_mps2": "float",
         "residual_rms": "float", "recovered": "bool"}  # fmt: skip
VEHICLE = {k: "float?" if k in OPTIONAL_VEHICLE_KEYS else "float" for k in MODEL_VEHICLE_KEYS}
TOP = {"format": "str", "controller": "record", "plant": "record?", "validity": "record",
       "fit": "record", "validation": "record", "limit": "record?"}  # fmt: skip


def parse_model(cls: type, data: dict[str, Any], source: str) -> Any:
    """An ``IdentifiedModel`` (``cls``) from the parsed TOML ``data`` of file ``source``."""
    top = _checked(data, TOP, source)
    if top["format"] != FORMAT:
        raise ScenarioError(f"{source}: format = {top['format']!r}; expected {FORMAT!r}")
    controller = _checked(top["controller"], CONTROLLER, f"{source}: [controller]")
    vehicle = controller["vehicle"]
    _keys(vehicle, VEHICLE, f"{source}: [controller.vehicle]")
    try:
        params = VehicleParams(**vehicle)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{source}: [controller.vehicle]: {exc}") from None
    if controller["actuator_tau"] < 0 or controller["delay_steps"] < 0:
        raise ScenarioError(f"{source}: [controller] actuator_tau and delay_steps must be >= 0")
    delta_max = controller.get("delta_max")
    if delta_max is not None and not 0.0 < delta_max < math.pi / 2:
        raise ScenarioError(f"{source}: [controller] delta_max must be in (0, pi/2) rad, got "
                            f"{delta_max!r}")  # fmt: skip
    discretization = controller.get("discretization")
    if discretization is not None and discretization not in DISCRETIZATIONS:
        raise ScenarioError(f"{source}: [controller] discretization must be one of "
                            f"{', '.join(DISCRETIZATIONS)}, got {discretization!r}")  # fmt: skip
    plant = top.get("plant")
    validity = _checked(top["validity"], VALIDITY, f"{source}: [validity]")
    fit = _checked(top["fit"], FIT, f"{source}: [fit]")
    per_speed = tuple(
        SpeedFit(**_checked(row, SPEED_FIT, f"{source}: [[fit.per_speed]] {i + 1}"))
        for i, row in enumerate(fit["per_speed"])
    )
    validation = _checked(top["validation"], VALIDATION, f"{source}: [validation]")
    limit = top.get("limit")
    if limit is not None:
        limit = LimitRecord(**_checked(limit, LIMIT, f"{source}: [limit]"))
    return cls(
        vehicle=params,
        actuator_tau=controller["actuator_tau"],
        delay_steps=controller["delay_steps"],
        sample_time_s=validity["sample_time_s"],
        speed_min_kmh=validity["speed_min_kmh"],
        speed_max_kmh=validity["speed_max_kmh"],
        lateral_accel_max_mps2=validity["lateral_accel_max_mps2"],
        sources=fit["sources"],
        std=fit["std"],
        residual_rms=fit["residual_rms"],
        delay_residual_rms=tuple(fit["delay_residual_rms"]),
        at_bound=tuple(fit["at_bound"]),
        per_speed=per_speed,
        validation=Validation(**validation),
        delta_max=delta_max,
        discretization=discretization,
        plant=None if plant is None else PlantInfo(**_checked(plant, PLANT, f"{source}: [plant]")),
        tool=fit["tool"],
        limit=limit,
    )


def _keys(table: Any, spec: dict[str, str], where: str) -> None:
    """Missing and unknown keys of ``table`` against ``spec``."""
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} must be a table, got {table!r}")
    for key in table:
        if key not in spec:
            raise ScenarioError(unknown_key_message(where, key, list(spec)))
    missing = [k for k, kind in spec.items() if not kind.endswith("?") and k not in table]
    if missing:
        raise ScenarioError(f"{where} lacks {', '.join(missing)}")


def _checked(table: Any, spec: dict[str, str], where: str) -> dict[str, Any]:
    """``table`` with every value checked against its kind in ``spec``."""
    _keys(table, spec, where)
    out = {}
    for key, value in table.items():
        out[key] = _value(value, spec[key].rstrip("?"), f"{where} {key}")
    return out


def _value(value: Any, kind: str, where: str) -> Any:
    def fail(expected: str) -> ScenarioError:
        return ScenarioError(f"{where} must be {expected}, got {value!r}")

    number = is_number(value)
    if kind == "float":
        if not number or not math.isfinite(value):
            raise fail("a finite number")
        return float(value)
    if kind == "bool":
        if not isinstance(value, bool):
            raise fail("true or false")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail("an integer")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise fail("a string")
        return value
    if kind in ("floats", "strs"):
        ok = is_number if kind == "floats" else (lambda v: isinstance(v, str))
        if not isinstance(value, list) or not all(map(ok, value)):
            raise fail("an array of " + ("numbers" if kind == "floats" else "strings"))
        return [float(v) for v in value] if kind == "floats" else list(value)
    if kind in ("table", "texts"):
        ok = is_number if kind == "table" else (lambda v: isinstance(v, str))
        if not isinstance(value, dict) or not all(map(ok, value.values())):
            raise fail("a table of " + ("numbers" if kind == "table" else "strings"))
        return {k: float(v) for k, v in value.items()} if kind == "table" else dict(value)
    if kind == "records":
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise fail("an array of tables")
        return value
    if not isinstance(value, dict):  # "record": checked by the caller
        raise fail("a table")
    return value
