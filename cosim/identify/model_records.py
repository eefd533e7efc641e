"""The records a controller-model file holds beside the model: the plant it was identified
on, each speed's own fit, the validation test; and the file's format name and key rules
(:mod:`cosim.identify.model_file` reads and writes the file, :mod:`.model_schema` checks it)."""

from __future__ import annotations

import difflib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.common.file_hash import sha256_of_file
from cosim.plant.mapping import DEFAULT_MAPPING

FORMAT = "mpc-cosim controller model 1"
MODEL_VEHICLE_KEYS = ("m", "Iz", "Ccf", "Ccr", "lf", "lr", "mu", "tyre_shape")
OPTIONAL_VEHICLE_KEYS = ("mu", "tyre_shape")  # a file without them: linear tyres
BUILT_IN = "built-in"


@dataclass(frozen=True)
class PlantInfo:
    """The plant a model was identified on: file name, SHA-256, mapping, interface used and
    the FMU parameters set for the experiments."""

    file: str
    sha256: str
    mapping: str = BUILT_IN
    mapping_sha256: str = ""
    interface: str = "auto"
    parameters: dict[str, float] = field(default_factory=dict)

    @classmethod
    def of(
        cls,
        fmu: str | os.PathLike[str],
        mapping: str | os.PathLike[str] | None,
        interface: str,
        parameters: dict[str, float],
    ) -> PlantInfo:
        mapping_file = Path(mapping) if mapping is not None else DEFAULT_MAPPING
        return cls(
            file=Path(fmu).name,
            sha256=sha256_of_file(fmu),
            mapping=BUILT_IN if mapping is None else Path(mapping).name,
            mapping_sha256=sha256_of_file(mapping_file),
            interface=interface,
            parameters={k: float(v) for k, v in parameters.items()},
        )


@dataclass(frozen=True)
class SpeedFit:
    """The fit of one speed's experiments alone (delay fixed): is the model speed-bound?"""

    speed_kmh: float
    Ccf: float
    Ccr: float
    Iz: float
    tau: float
    residual_rms: float

    @classmethod
    def of(cls, speed_kmh: float, result: Any) -> SpeedFit:
        p = result.params
        return cls(float(speed_kmh), p.Ccf, p.Ccr, p.Iz, p.tau, result.rms)


@dataclass(frozen=True)
class Validation:
    """The model's error on a test not used for fitting: per channel the RMS error over the
    RMS of the plant's signal (``nrmse``) and the largest error (``max_error``, SI units),
    and the NRMSE of the paper's uncalibrated model on the same test."""

    test: str
    speed_kmh: float
    nrmse: dict[str, float]
    max_error: dict[str, float]
    paper_nrmse: dict[str, float]

    @classmethod
    def of(cls, rec: Any, errors: dict, paper_errors: dict) -> Validation:
        return cls(
            rec.name,
            rec.speed_kmh,
            {k: v[0] for k, v in errors.items()},
            {k: v[1] for k, v in errors.items()},
            {k: v[0] for k, v in paper_errors.items()},
        )


@dataclass(frozen=True)
class LimitRecord:
    """The test the limit was identified by: its name, speed, the peak lateral acceleration it
    reached (m/s2), the RMS error of the fitted axle curves (fraction of the axle load) and
    whether the car came back to straight running after it (else it spun at its limit)."""

    test: str
    speed_kmh: float
    peak_lateral_accel_mps2: float
    residual_rms: float
    recovered: bool = True


def unknown_key_message(where: str, key: str, valid: list[str]) -> str:
    close = difflib.get_close_matches(key, valid, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else f"; expected some of {', '.join(valid)}"
    return f"{where} has unknown key {key!r}{hint}"
