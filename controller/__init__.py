"""LTV-MPC steering controller of the paper, speed holding and reference manoeuvres.

Public API::

    from controller import (MPCConfig, VehicleParams, LTVMPC, MPCStep, SpeedController,
                            make_maneuver, ReferencePath)

The names are imported on first use (PEP 562), so that a light submodule such as
:mod:`controller.validation` is importable without the QP solvers.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "LTVMPC": "mpc",
    "MANEUVERS": "maneuvers",
    "MPCConfig": "config",
    "MPCStep": "mpc",
    "Projection": "paths",
    "ReferencePath": "paths",
    "SpeedController": "speed",
    "VehicleParams": "params",
    "make_maneuver": "maneuvers",
    "wrap_angle": "paths",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'controller' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"controller.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
