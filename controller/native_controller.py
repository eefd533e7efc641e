"""The per-sample controller in C (``native/controller.c``): projection and tracking record,
supervision, horizon schedule, MPC step (DAQP) and speed loop in one foreign call a sample.

:func:`controller_settings` turns the Python objects into the C settings (``ctrl_settings``):
what the C object is built from, and what an FMU of the controller has to carry. The C object
copies every table at creation and owns its memory; its input and output records are read and
written in place.
"""

from __future__ import annotations

import ctypes
import math
import weakref
from ctypes import POINTER, byref, c_double, c_int, c_long, c_void_p

import numpy as np

from controller import sample_record as sr
from controller.config import MPCConfig
from controller.grip_speed import target_speed
from controller.horizon_schedule import HorizonSchedule, Switch
from controller.native_kernel import PathData, load_library, unavailable_reason
from controller.native_step import MPCSettings, declare, mpc_settings, views
from controller.paths import ReferencePath
from controller.qp import daqp_status
from controller.speed import SpeedController
from controller.speed_profile import SpeedProfile

__all__ = [
    "CtrlSettings",
    "NativeController",
    "Tuning",
    "controller_settings",
    "uses_native_step",
]

IN_WHEEL, IN_FINAL, IN_N = 6, 7, 8  # controller.h CTRL_IN_*
SPEED_MODES = {"torque": 0, "acceleration": 1, "speed": 2, None: -1}
ERRORS = {1: "MPC settings", 2: "path", 3: "speed profile", 4: "horizon schedule",
          5: "speed loop", 6: "out of memory"}  # fmt: skip
TUNABLE = ("q_phi", "q_lat", "r", "rho", "delta_max", "ddelta_max", "eps_max", "e_lat_max",
           "e_phi_max")  # fmt: skip
_DP, _IP = POINTER(c_double), POINTER(c_int)


class SpeedProfileData(ctypes.Structure):
    """Mirror of ``speed_profile`` in ``speed_loop.h``."""

    _fields_ = [("s", _DP), ("v", _DP), ("n", c_int), ("period", c_double), ("constant", c_int)]


class SpeedPIData(ctypes.Structure):
    """Mirror of ``speed_pi`` in ``speed_loop.h``."""

    _fields_ = [
        ("mode", c_int),
        *((name, c_double) for name in ("T", "kp", "ki", "a_lo", "a_hi", "mass", "wheel_radius",
                                        "c_drag", "c_roll", "v_lo", "v_hi", "integral")),
        ("saturated", c_int),
    ]  # fmt: skip


class Tuning(ctypes.Structure):
    """Mirror of ``mpc_tuning`` in ``mpc_step.h``: the weights and bounds ``ctrl_tune`` (and
    ``mpc_tune``) change between steps."""

    _fields_ = [(name, c_double) for name in TUNABLE]

    @classmethod
    def of(cls, config: MPCConfig) -> Tuning:
        """The tuning of ``config`` (a corridor that is ``None`` is ``inf``)."""
        values = {name: getattr(config, name, None) for name in TUNABLE}
        values["q_phi"], values["q_lat"] = config.q
        for name in ("e_lat_max", "e_phi_max"):
            values[name] = math.inf if values[name] is None else values[name]
        return cls(**values)


class CtrlSettings(ctypes.Structure):
    """Mirror of ``ctrl_settings`` in ``controller.h``."""

    _fields_ = [
        ("mpc", MPCSettings), ("path", PathData), ("profile", SpeedProfileData),
        ("speed", SpeedPIData), ("n_bands", c_int), ("band_np", _IP), ("band_nc", _IP),
        ("band_lo_kmh", _DP), ("band_hi_kmh", _DP), ("hysteresis_kmh", c_double),
        ("measured_wheel", c_int),
        *((name, c_double) for name in ("s_start", "lateral_stop", "stop_s_ref", "stop_s_span")),
    ]  # fmt: skip


def uses_native_step(config: MPCConfig) -> bool:
    """Whether ``config`` runs the C step (native or auto kernel, DAQP, a C compiler found);
    ``kernel = "native"`` without a compiler raises RuntimeError."""
    if config.kernel == "python" or config.qp_solver != "daqp":
        return False
    if load_library() is None:
        if config.kernel == "native":
            raise RuntimeError(f"kernel 'native' cannot be used: {unavailable_reason()}")
        return False
    return True


def controller_settings(
    config: MPCConfig,
    path: ReferencePath,
    speed: SpeedProfile,
    speed_controller: SpeedController | None,
    schedule: HorizonSchedule | None,
    *,
    s_start: float,
    supervision: sr.Supervision,
    measured_wheel: bool,
) -> tuple[CtrlSettings, list[np.ndarray]]:
    """The C settings and the arrays they point to (keep them alive until ``ctrl_create``
    has copied them). The target speed is ``speed`` capped by the grip of the model's tyres
    (:func:`controller.grip_speed.target_speed`), as the Python reference drives it."""
    speed = target_speed(speed, path, config.vehicle, speed_controller)
    arrays = [path._s, path._table, path._dir, path._seg, speed._s, speed._v]
    c = CtrlSettings(mpc=mpc_settings(config))
    c.path = PathData(*(a.ctypes.data_as(_DP) for a in arrays[:4]), path.length, path._turn,
                      path.window, path._seg.size, path.closed)  # fmt: skip
    c.profile = SpeedProfileData(arrays[4].ctypes.data_as(_DP), arrays[5].ctypes.data_as(_DP),
                                 arrays[4].size, speed.period or 0.0, 0)  # fmt: skip
    c.speed = _speed_pi(speed_controller)
    if schedule is not None:
        bands = schedule.bands
        ints = [np.array([getattr(b, k) for b in bands], dtype=np.intc) for k in ("np", "nc")]
        lo = np.array([-math.inf if b.speed_min_kmh is None else b.speed_min_kmh for b in bands])
        hi = np.array([math.inf if b.speed_max_kmh is None else b.speed_max_kmh for b in bands])
        arrays += [*ints, lo, hi]
        c.n_bands, c.hysteresis_kmh = len(bands), schedule.hysteresis_kmh
        c.band_np, c.band_nc = (a.ctypes.data_as(_IP) for a in ints)
        c.band_lo_kmh, c.band_hi_kmh = lo.ctypes.data_as(_DP), hi.ctypes.data_as(_DP)
    c.measured_wheel, c.s_start = measured_wheel, s_start
    c.lateral_stop = supervision.lateral_stop
    c.stop_s_ref, c.stop_s_span = supervision.stop_s_ref, supervision.stop_s_span
    return c, arrays


def _speed_pi(sc: SpeedController | None) -> SpeedPIData:
    if sc is None:
        return SpeedPIData(mode=SPEED_MODES[None])
    (a_lo, a_hi), (v_lo, v_hi) = sc.accel_limits, sc.speed_limits
    return SpeedPIData(
        SPEED_MODES[sc.mode], sc.T, sc.kp, sc.ki, a_lo, a_hi, sc.mass, sc.wheel_radius,
        sc.c_drag, sc.c_roll, v_lo, v_hi, 0.0, 0,
    )  # fmt: skip


def declare_ctrl(lib: ctypes.CDLL) -> None:
    """Argument and result types of the ``ctrl_*`` functions (once per library)."""
    declare(lib)
    if getattr(lib, "_ctrl_declared", False):
        return
    for name, args, res in (
        ("ctrl_create", [c_void_p, c_void_p], c_void_p), ("ctrl_free", [c_void_p], None),
        ("ctrl_reset", [c_void_p], None), ("ctrl_step", [c_void_p], c_int),
        ("ctrl_records", [c_void_p, c_void_p, c_void_p], None),
        ("ctrl_mpc", [c_void_p, c_int], c_void_p), ("ctrl_steps", [c_void_p], c_long),
        ("ctrl_failures", [c_void_p], c_long), ("native_layout", [c_void_p], None),
        ("ctrl_tune", [c_void_p, c_void_p], c_int), ("mpc_tune", [c_void_p, c_void_p], c_int),
    ):  # fmt: skip
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, res
    lib._ctrl_declared = True


class NativeController:
    """The C per-sample controller; the arguments and :meth:`step` as
    :class:`controller.sample_controller.PythonSampleController`'s (its Python reference).

    Attributes:
        switches: every horizon switch, in order.
        speed: the target speed it drives (``speed`` capped by the model's grip).
    """

    def __init__(
        self,
        config: MPCConfig,
        path: ReferencePath,
        speed: SpeedProfile,
        speed_controller: SpeedController | None,
        schedule: HorizonSchedule | None = None,
        *,
        s_start: float,
        supervision: sr.Supervision = sr.NO_STOPS,
        measured_wheel: bool = False,
    ) -> None:
        lib = load_library()
        if lib is None:
            raise RuntimeError(f"the C controller cannot be used: {unavailable_reason()}")
        declare_ctrl(lib)
        self.speed = target_speed(speed, path, config.vehicle, speed_controller)
        settings, _arrays = controller_settings(
            config, path, self.speed, speed_controller, schedule, s_start=float(s_start),
            supervision=supervision, measured_wheel=measured_wheel,
        )  # fmt: skip
        error = c_int()
        handle = lib.ctrl_create(byref(settings), byref(error))
        if not handle:
            raise ValueError(f"the C controller refused its {ERRORS.get(error.value, '?')}")
        self._lib, self.handle, self.config, self.schedule = lib, handle, config, schedule
        weakref.finalize(self, lib.ctrl_free, handle)
        records = _DP(), _DP()
        lib.ctrl_records(handle, byref(records[0]), byref(records[1]))
        self._in = np.ctypeslib.as_array(records[0], (IN_N,))
        self._out = np.ctypeslib.as_array(records[1], (len(sr.RECORD_FIELDS),))
        self._step, self._measured_wheel = lib.ctrl_step, measured_wheel
        self.switches: list[Switch] = []
        self.inaccurate = 0  # DAQP is exact

    def step(self, outputs: np.ndarray, delta_wheel: float | None, final: bool) -> list[float]:
        """One sample in one C call; see the Python reference."""
        buf = self._in
        buf[:6] = outputs[:6]
        if self._measured_wheel:
            buf[IN_WHEEL] = delta_wheel
        buf[IN_FINAL] = final
        self._step(self.handle)
        rec = self._out.tolist()
        if rec[sr.SWITCHED]:
            step = int(self._lib.ctrl_steps(self.handle)) - 1
            band_from, band_to = int(rec[sr.BAND_FROM]), int(rec[sr.BAND])
            self.switches.append(Switch(step, rec[sr.SPEED_KMH], band_from, band_to))
        return rec

    @property
    def status(self) -> str:
        """The QP status of the last step."""
        return daqp_status(int(self._out[sr.QP_FLAG]))

    @property
    def failures(self) -> int:
        return int(self._lib.ctrl_failures(self.handle))

    def reset(self) -> None:
        """Back to the state after construction."""
        self._lib.ctrl_reset(self.handle)
        self.switches.clear()

    def tune(self, config: MPCConfig) -> None:
        """Take ``config``'s weights and bounds (:data:`TUNABLE`) from the next sample on, in
        every band; the rest of ``config`` is not read. A ValueError (nothing changed) if
        they are out of range or switch a corridor on or off."""
        if self._lib.ctrl_tune(self.handle, byref(Tuning.of(config))) != 0:
            raise ValueError("the C controller refused the tuning (a value out of range, or a "
                             "corridor switched on or off)")  # fmt: skip

    def mpc_views(self, band: int = 0) -> dict[str, np.ndarray]:
        """The buffers (records, QP data) of band ``band``'s MPC, read in place."""
        handle = self._lib.ctrl_mpc(self.handle, band)
        if not handle:
            raise IndexError(f"no band {band}")
        cfg = self.config
        if self.schedule is not None:
            cfg = self.schedule.bands[band]
        return views(self._lib, handle, cfg.np, cfg.nc)
