"""Open-loop steering experiments on a plant FMU through its mapping.

Each experiment starts the plant at a speed, holds that speed with the same PI loop the
closed loop uses (through the mapped longitudinal input; a plant without one keeps its
initial speed), feeds a steering sequence sample by sample (held over each sample of the
controller's period T, as the closed loop does) and records the canonical outputs. It
refuses, with one line, a plant that cannot be driven: one that does not reach or hold the
speed, one that does not answer the steering, one that diverges.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from collections.abc import Mapping as MappingType
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from cosim.common.errors import FMUError, IdentificationError
from cosim.identify.signals import SETTLE_S
from cosim.plant import OUTPUTS, MappedPlant
from cosim.plant.speed_hold import speed_controller

__all__ = ["ExperimentRunner", "Recording", "SteeringPolicy"]

SPEED_TOLERANCE = 0.05  # relative speed error allowed when the steering starts
_VX, _VY, _R, _AY = (OUTPUTS.index(n) for n in ("vx", "vy", "r", "ay"))


@dataclass(frozen=True)
class Recording:
    """One experiment: the steering command over each sample and the plant's response.

    ``outputs`` has one row per sample instant (``len(steering) + 1``), columns as
    :data:`cosim.plant.OUTPUTS`; ``delta_wheel`` is the plant's road-wheel angle (rad) or
    None when the mapping has none; ``measured`` names the outputs the FMU gives (the others
    are reconstructed from positions by the master)."""

    name: str
    purpose: str  # "fit" or "validation"
    speed_mps: float
    T: float
    steering: np.ndarray
    outputs: np.ndarray
    delta_wheel: np.ndarray | None
    measured: frozenset[str]
    plant: str = "the plant"  # the FMU's file name, for messages

    @property
    def speed_kmh(self) -> float:
        """The speed asked, in km/h (rounded to 1e-6: 3.6 * v is not exact in binary)."""
        return round(3.6 * self.speed_mps, 6)

    @property
    def vx_mean(self) -> float:
        """Mean forward speed over the experiment (m/s): the speed the model is fitted at."""
        return float(np.mean(self.outputs[:, _VX]))

    @property
    def max_abs_ay(self) -> float:
        """Largest lateral acceleration reached (m/s2)."""
        return float(np.max(np.abs(self.outputs[:, _AY])))

    def channel(self, name: str) -> np.ndarray:
        """One output by canonical name (``delta_wheel`` included)."""
        if name == "delta_wheel":
            if self.delta_wheel is None:
                raise KeyError("delta_wheel is not mapped")
            return self.delta_wheel
        return self.outputs[:, OUTPUTS.index(name)]


class SteeringPolicy(Protocol):
    """A steering sequence decided while it runs: the command of sample ``k`` (rad) from the
    outputs at that sample (canonical order), ``None`` to end; at most ``max_samples``."""

    max_samples: int

    def __call__(self, k: int, outputs: np.ndarray) -> float | None: ...


class _Fixed:
    """A steering sequence given in advance, as a :class:`SteeringPolicy`."""

    def __init__(self, steering: np.ndarray) -> None:
        self.steering = np.asarray(steering, dtype=float)
        self.max_samples = len(self.steering)

    def __call__(self, k: int, outputs: np.ndarray) -> float | None:
        return float(self.steering[k])


class ExperimentRunner:
    """Runs steering sequences on one open plant at given speeds (m/s); ``on_test`` gets
    every recording made."""

    def __init__(
        self,
        plant: MappedPlant,
        parameters: MappingType[str, float],
        T: float,
        on_test: Callable[[Recording], None] | None = None,
    ) -> None:
        self.plant = plant
        self.on_test = on_test
        self.parameters = dict(parameters)
        self.T = T
        self.wheel_index = (
            plant.extra_outputs.index("delta_wheel")
            if "delta_wheel" in plant.extra_outputs
            else None
        )
        self.measured = frozenset(n for n in OUTPUTS if n not in plant.reconstructed)
        self.name = plant.plant.file.path.name

    def run(
        self,
        name: str,
        purpose: str,
        speed_mps: float,
        steering: np.ndarray | SteeringPolicy,
        *,
        settled: bool = True,
    ) -> Recording:
        """Drive ``steering`` (rad, one value per sample, or a policy deciding each sample)
        at ``speed_mps``; checks as above (``settled=False``: not whether the yaw rate decays
        at the end, for a test that may leave the car spinning on purpose)."""
        plant, T = self.plant, self.T
        policy = steering if callable(steering) else _Fixed(steering)
        n_max = policy.max_samples
        outputs = np.empty((n_max + 1, len(OUTPUTS)))
        wheel = np.empty(n_max + 1) if self.wheel_index is not None else None
        hold = speed_controller(plant, self.parameters, T) if plant.has_longitudinal else None
        settle = int(round(SETTLE_S / T))
        outputs[0] = plant.start(speed_mps, self.parameters)  # bad start values: their error
        applied: list[float] = []
        try:
            self._read_wheel(wheel, 0)
            for k in range(n_max):
                self._check_sample(outputs[k], speed_mps, k * T, settled=k >= settle)
                command = policy(k, outputs[k])
                if command is None:
                    break
                applied.append(command)
                longitudinal = hold.command(outputs[k, _VX], speed_mps) if hold else None
                plant.apply(command, longitudinal)
                plant.step(T)
                outputs[k + 1] = plant.read()
                self._read_wheel(wheel, k + 1)
        except FMUError as exc:
            raise IdentificationError(
                f"{self.name} fails open loop in the {name} test at {3.6 * speed_mps:g} km/h: {exc}"
            ) from None
        n = len(applied)
        self._check_sample(outputs[n], speed_mps, n * T, settled=True)
        recording = Recording(
            name, purpose, speed_mps, T, np.array(applied), outputs[: n + 1],
            None if wheel is None else wheel[: n + 1], self.measured, self.name,
        )  # fmt: skip
        if settled:
            self._check_settled(recording)
        if self.on_test is not None:
            self.on_test(recording)
        return recording

    def _read_wheel(self, wheel: np.ndarray | None, k: int) -> None:
        if wheel is not None:
            wheel[k] = self.plant.read_extra()[self.wheel_index]

    def _check_sample(self, y: np.ndarray, speed: float, t: float, *, settled: bool) -> None:
        """A sample that shows the plant diverging, or not at its speed once the straight
        lead-in is over (``settled``), stops with one line."""
        at = f"at t = {t:.2f} s of a test at {3.6 * speed:g} km/h"
        if not np.all(np.isfinite(y)):
            raise IdentificationError(f"{self.name} diverges open loop: non-finite output {at}")
        if not settled:
            return
        vx, vy = y[_VX], y[_VY]
        if abs(t - SETTLE_S) < 0.5 * self.T and abs(vx - speed) > SPEED_TOLERANCE * speed:
            how = (
                "the mapped longitudinal input does not hold it"
                if self.plant.has_longitudinal
                else "the plant has no longitudinal input and its [initial_speed] start values "
                "do not set it"
            )
            raise IdentificationError(
                f"{self.name} does not reach the speed asked: vx = {vx:.2f} m/s after "
                f"{SETTLE_S:g} s, asked {speed:.2f} m/s ({how})"
            )
        if vx < 0.5 * speed or abs(vy) > 0.5 * abs(vx):
            raise IdentificationError(
                f"{self.name} diverges open loop (spins or stops): vx = {vx:.2f} m/s, "
                f"vy = {vy:.2f} m/s {at}"
            )

    def _check_settled(self, rec: Recording) -> None:
        """After the steering returns to straight the yaw rate must decay (stable plant)."""
        r = np.abs(rec.outputs[:, _R])
        peak = float(np.max(r))
        if r[-1] > 0.2 * peak or not math.isfinite(peak):
            raise IdentificationError(
                f"{self.name} diverges open loop: the yaw rate does not decay after the "
                f"{rec.name} test at {rec.speed_kmh:g} km/h returns to straight "
                f"({r[-1]:.3g} rad/s at the end, peak {peak:.3g}); an open-loop unstable "
                "plant cannot be identified this way"
            )
