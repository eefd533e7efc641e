"""The exported controller FMU as the closed loop's per-sample controller
(``cosim run --controller-fmu``), driven through FMPy.

:class:`FMUController` has the interface of :mod:`controller.sample_controller`'s
controllers (``step``, ``status``, ``failures``, ``inaccurate``, ``switches``, ``config``).
Each sample sets the FMU's inputs, reads its outputs (computed from those inputs) and steps
it by T: the closed loop's order. The FMU has no supervision stops; the run's supervision
(lateral corridor, end of the path or lap, the final sample) is applied here to its outputs,
in the C controller's order, as the C controller applies it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from controller import sample_record as sr
from controller.config import MPCConfig
from controller.horizon_schedule import Switch
from controller.qp import daqp_status
from controller.reference import Reference
from cosim.common.errors import ScenarioError
from cosim.controller_fmu.archive import read_summary
from cosim.controller_fmu.slave import ControllerSlave

__all__ = ["FMUController", "check_fits"]


def check_fits(summary: dict, config: MPCConfig, reference: Reference, file: str) -> None:
    """The run must be the one the FMU was exported for: its T, horizons and path (the rest
    of the controller's settings are the FMU's own)."""
    if summary is None:
        raise ScenarioError(f"{file} is not a controller FMU exported by cosim export-controller")
    if summary["T_s"] != config.T:
        raise ScenarioError(
            f"{file} steps at T = {summary['T_s']:g} s, the run at {config.T:g} s: run with "
            "the T (scenario) the FMU was exported with"
        )
    if summary["horizons"] is None and (summary["np"], summary["nc"]) != (config.np, config.nc):
        raise ScenarioError(
            f"{file} was exported with Np/Nc {summary['np']}/{summary['nc']}, the run asks "
            f"{config.np}/{config.nc}: its horizons are fixed at export"
        )
    length, closed = reference.path.length, reference.path.closed
    if not math.isclose(summary["path_length_m"], length, rel_tol=1e-12) or (
        summary["path_closed"] != closed
    ):
        raise ScenarioError(
            f"{file} was exported for another path ({summary['path_length_m']:.3f} m), the run "
            f"drives {length:.3f} m: run with the manoeuvre or path file it was exported for"
        )


class FMUController:
    """The controller FMU at ``path`` for a run with ``config`` and ``reference``; the
    keywords as :class:`controller.sample_controller.PythonSampleController`'s.

    Attributes:
        speed: the run's target speed profile (the FMU drives the one it was exported with,
            capped there by its model's grip: ``cosim export-controller`` says so).
    """

    def __init__(
        self,
        path: str | Path,
        config: MPCConfig,
        reference: Reference,
        *,
        s_start: float,
        supervision: sr.Supervision = sr.NO_STOPS,
        measured_wheel: bool = False,
    ) -> None:
        del s_start  # the FMU finds its first progress itself, as the loop does
        check_fits(read_summary(path), config, reference, str(path))
        self.config, self.supervision, self.start_pose = config, supervision, reference.start_pose
        self.speed = reference.speed
        self.slave = ControllerSlave(path)
        self._wheel = "delta_wheel" in self.slave.inputs
        if self._wheel and not measured_wheel:
            self.slave.close()
            raise ScenarioError(f"{path} reads delta_wheel, which this plant does not measure")
        self.slave.start()
        self.switches: list[Switch] = []
        self.failures, self.inaccurate, self._steps = 0, 0, 0
        self._last = [0.0, 0.0]
        self.status = ""

    def _plant_frame(self, y: np.ndarray) -> list[float]:
        """X, Y, psi back in the plant's frame (the FMU converts them as the loop does)."""
        values = y[:6].tolist()
        if self.start_pose is None:
            return values
        x0, y0, yaw0 = self.start_pose
        c, s = math.cos(yaw0), math.sin(yaw0)
        dx, dy = values[0] - x0, values[1] - y0
        values[:3] = [c * dx + s * dy, -s * dx + c * dy, values[2] - yaw0]
        return values

    def step(self, outputs: np.ndarray, delta_wheel: float | None, final: bool) -> list[float]:
        """One sample: the FMU's record, with the run's supervision applied."""
        inputs = self._plant_frame(outputs)
        if self._wheel:
            inputs.append(float(delta_wheel))
        rec = self.slave.sample(inputs)
        self.slave.step()
        if rec[sr.STOP] == sr.BAD_INPUT:
            return rec
        rec[sr.STOP] = stop = self.supervision.stop(
            rec[sr.LATERAL_ERROR], rec[sr.S], final, float(outputs[3]), self.config.v_min
        )
        if stop != sr.STEPPED:
            rec[sr.COMMANDS] = self._last
            return rec
        self._last = rec[sr.COMMANDS]
        self.failures += rec[sr.QP_SOLVED] != 1.0
        if rec[sr.SWITCHED]:
            self.switches.append(Switch(self._steps, rec[sr.SPEED_KMH], int(rec[sr.BAND_FROM]),
                                        int(rec[sr.BAND])))  # fmt: skip
        self._steps += 1
        self.status = daqp_status(int(rec[sr.QP_FLAG]))
        return rec

    def close(self) -> None:
        self.slave.close()
