"""Vehicle parameters of the MPC prediction model (3-DOF dynamic bicycle, paper Eq. 1)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from controller.validation import check_real

# the Magic Formula's typical shape factor of the side force (Pacejka and Bakker, 1992)
DEFAULT_TYRE_SHAPE = 1.3

__all__ = ["VehicleParams"]


@dataclass(frozen=True)
class VehicleParams:
    """Parameters of the prediction model, defaults from the paper's Table 1.

    Cornering stiffnesses are PER TYRE: Eq. 1 multiplies them by 2 (one axle = two tyres).

    Attributes:
        m: vehicle mass [kg].
        Iz: yaw moment of inertia [kg m^2].
        Ccf, Ccr: front / rear cornering stiffness per tyre [N/rad].
        lf, lr: distance CG to front / rear axle [m]. Table 1 gives lf = 1.468, lr = 1.232;
            the textbook's MATLAB code swaps them (``VehicleParams(lf=1.232, lr=1.468)`` or
            :meth:`textbook`).
        Clf, Clr: longitudinal tyre stiffness per tyre [N] (textbook code: 66900, 62700).
        sf, sr: longitudinal slip ratios used by the prediction model. Default 0: the
            ``2 (Clf sf + Clr sr)`` term of Eq. 1 is switched off, because with the textbook's
            constant slip of 0.2 it predicts about 30 m/s^2 of forward acceleration. Speed is held
            by the separate speed controller, so the predicted xdot changes only through
            ``vy * r`` and the front lateral force times delta.
        front_force_x_sign: sign of the ``Fyf * delta`` term in the xdot equation. ``-1``
            (default) is the physical projection of the front lateral force on the body x-axis
            (``-Fyf sin(delta)``); ``+1`` is the sign printed in Eq. 1 and in the textbook code.
    """

    m: float = 1723.0
    Iz: float = 4175.0
    Ccf: float = 66900.0
    Ccr: float = 62700.0
    lf: float = 1.468
    lr: float = 1.232
    Clf: float = 66900.0
    Clr: float = 62700.0
    sf: float = 0.0
    sr: float = 0.0
    front_force_x_sign: float = -1.0
    mu: float = math.inf
    tyre_shape: float = DEFAULT_TYRE_SHAPE

    def __post_init__(self) -> None:
        for name in ("m", "Iz", "Ccf", "Ccr", "lf", "lr", "Clf", "Clr", "sf", "sr"):
            positive = name in ("m", "Iz", "Ccf", "Ccr", "lf", "lr")
            check_real(f"VehicleParams.{name}", getattr(self, name), positive=positive,
                       type_error=ValueError)  # fmt: skip
        check_real("VehicleParams.mu", self.mu, positive=True, allow_inf=True,
                   type_error=ValueError)  # fmt: skip
        check_real("VehicleParams.tyre_shape", self.tyre_shape, type_error=ValueError)
        if not 1.0 < self.tyre_shape < 2.0:
            raise ValueError(
                f"VehicleParams.tyre_shape must be a number in (1, 2), got {self.tyre_shape!r}"
            )
        if self.front_force_x_sign not in (-1.0, 1.0):
            raise ValueError(
                f"VehicleParams.front_force_x_sign must be -1 (physical) or +1 (as printed in "
                f"Eq. 1), got {self.front_force_x_sign!r}"
            )

    @classmethod
    def textbook(cls) -> VehicleParams:
        """The textbook MATLAB example: lf/lr swapped w.r.t. Table 1, slip 0.2, Eq. 1 sign."""
        return cls(lf=1.232, lr=1.468, sf=0.2, sr=0.2, front_force_x_sign=1.0)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> VehicleParams:
        """Build from a mapping (e.g. a TOML table); unknown keys are rejected by name."""
        if not isinstance(d, dict):
            raise TypeError(f"vehicle parameters must be a dict, got {type(d).__name__}")
        valid = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - valid)
        if unknown:
            raise ValueError(
                f"unknown vehicle parameter(s) {unknown}; valid keys are {sorted(valid)}"
            )
        return cls(**d)

    def to_dict(self) -> dict[str, float]:
        """Plain dict of the parameters (round-trips through :meth:`from_dict`)."""
        return asdict(self)
