"""The whole LTV-MPC step in C (``native/mpc_step.c``) for one :class:`controller.LTVMPC`:
projection, reference sampling, the kernel, DAQP's solve, plan fallback, clipping, commands in
flight and actuator model, in one foreign call a step.

The C object owns every buffer (allocated once by ``mpc_create``); Python reads and writes them
in place through NumPy views: the input record before the call, the output record, the plan and
the QP data after it. Nothing is converted or allocated per step but the returned
:class:`~controller.mpc_result.MPCStep` and its copy of the plan.
"""

from __future__ import annotations

import ctypes
import math
import time
import weakref
from ctypes import POINTER, byref, c_double, c_int, c_long, c_void_p

import numpy as np

from controller.config import MPCConfig
from controller.mpc_result import MPCStep, check_state, finite, state_error
from controller.paths import ReferencePath
from controller.qp import daqp_status

__all__ = ["MPCSettings", "NativeMPC", "mpc_settings"]

# records of mpc_step.h (a test checks them against the header)
IN_S0, IN_DELTA_PREV, IN_WHEEL, IN_GIVEN, IN_N = 6, 7, 8, 9, 10
GIVEN_S0, GIVEN_DELTA_PREV, GIVEN_WHEEL = 1, 2, 4
OUT_N = 11
STATE_SENT = 4
_DP = POINTER(c_double)


class MPCSettings(ctypes.Structure):
    """Mirror of ``mpc_settings`` in ``mpc_step.h`` (same order, same types)."""

    _fields_ = [
        *((name, c_int) for name in ("np", "nc", "delay_steps", "zoh", "path_mode",
                                     "iter_limit")),
        *((name, c_double) for name in ("T", "q_phi", "q_lat", "r", "rho", "delta_max",
                                        "ddelta_max", "eps_max", "e_lat_max", "e_phi_max",
                                        "actuator_tau", "v_min", "primal_tol", "m", "iz", "ccf",
                                        "ccr", "lf", "lr", "front_force_x_sign", "fx_long",
                                        "mu", "tyre_shape")),
    ]  # fmt: skip


class _Views(ctypes.Structure):
    """Mirror of ``mpc_views`` in ``mpc_step.h``."""

    _fields_ = [
        *((name, _DP) for name in ("input", "output", "plan", "ref", "th", "e", "h", "f", "qp_h",
                                   "qp_f", "qp_a", "lower", "upper", "qp_x")),
        ("n", c_int),
        ("m", c_int),
    ]  # fmt: skip


def mpc_settings(cfg: MPCConfig) -> MPCSettings:
    """The C step's settings of ``cfg`` (a corridor that is ``None`` is ``inf``)."""
    p = cfg.vehicle
    return MPCSettings(
        np=cfg.np, nc=cfg.nc, delay_steps=cfg.delay_steps, zoh=cfg.discretization == "zoh",
        path_mode=cfg.output_mode == "path", iter_limit=cfg.max_iter, T=cfg.T, q_phi=cfg.q[0],
        q_lat=cfg.q[1], r=cfg.r, rho=cfg.rho, delta_max=cfg.delta_max,
        ddelta_max=cfg.ddelta_max, eps_max=cfg.eps_max,
        e_lat_max=math.inf if cfg.e_lat_max is None else cfg.e_lat_max,
        e_phi_max=math.inf if cfg.e_phi_max is None else cfg.e_phi_max,
        actuator_tau=cfg.actuator_tau, v_min=cfg.v_min, primal_tol=cfg.eps_abs, m=p.m,
        iz=p.Iz, ccf=p.Ccf, ccr=p.Ccr, lf=p.lf, lr=p.lr, front_force_x_sign=p.front_force_x_sign,
        fx_long=2.0 * (p.Clf * p.sf + p.Clr * p.sr), mu=p.mu, tyre_shape=p.tyre_shape,
    )  # fmt: skip


def declare(lib: ctypes.CDLL) -> None:
    """Argument and result types of the ``mpc_*`` functions (once per library)."""
    if getattr(lib, "_mpc_declared", False):
        return
    for name, args, res in (
        ("mpc_create", [c_void_p], c_void_p), ("mpc_free", [c_void_p], None),
        ("mpc_reset", [c_void_p], None), ("mpc_step", [c_void_p, c_void_p], c_int),
        ("mpc_views_of", [c_void_p, c_void_p], None), ("mpc_steps", [c_void_p], c_long),
        ("mpc_failures", [c_void_p], c_long), ("mpc_wheel_next", [c_void_p], c_double),
        ("mpc_export_state", [c_void_p, c_void_p], None),
        ("mpc_import_state", [c_void_p, c_void_p], None),
    ):  # fmt: skip
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, res
    lib._mpc_declared = True


def views(lib: ctypes.CDLL, handle: int, np_: int, nc: int) -> dict[str, np.ndarray]:
    """NumPy views of an ``mpc_ctrl``'s records and QP data (valid while it lives)."""
    v = _Views()
    lib.mpc_views_of(handle, byref(v))
    n, m = v.n, v.m

    def arr(ptr: ctypes._Pointer, *shape: int) -> np.ndarray:
        return np.ctypeslib.as_array(ptr, shape)

    return {
        "input": arr(v.input, IN_N), "output": arr(v.output, OUT_N + nc), "plan": arr(v.plan, nc),
        "ref": arr(v.ref, np_, 4), "th": arr(v.th, 2 * np_, nc), "e": arr(v.e, 2 * np_),
        "h": arr(v.h, nc, nc), "f": arr(v.f, nc), "qp_h": arr(v.qp_h, n, n),
        "qp_f": arr(v.qp_f, n), "qp_a": arr(v.qp_a, m - n, n), "lower": arr(v.lower, m),
        "upper": arr(v.upper, m), "qp_x": arr(v.qp_x, n),
    }  # fmt: skip


class NativeMPC:
    """One ``mpc_ctrl`` (freed with this object) for the settings of ``cfg``.

    Args:
        lib: the library from :func:`controller.native_kernel.load_library`.
        cfg: the controller's settings (``qp_solver`` must be ``"daqp"``).

    Attributes:
        views: the C object's buffers by name (:func:`views`), read in place.
    """

    def __init__(self, lib: ctypes.CDLL, cfg: MPCConfig) -> None:
        if cfg.qp_solver != "daqp":
            raise ValueError(f"the C step solves with DAQP, not {cfg.qp_solver!r}")
        declare(lib)
        handle = lib.mpc_create(byref(mpc_settings(cfg)))
        if not handle:
            raise ValueError(f"the C step cannot be built for {cfg!r}")
        self._lib, self.handle = lib, handle
        weakref.finalize(self, lib.mpc_free, handle)
        self.views = views(lib, handle, cfg.np, cfg.nc)
        self._in, self._out = self.views["input"], self.views["output"]
        self._plan_out = self._out[OUT_N:]
        self._uses_wheel = cfg.actuator_tau > 0
        self._delay = cfg.delay_steps
        self._step_c = lib.mpc_step
        self._path: ReferencePath | None = None
        self._path_arg = 0

    def step(
        self,
        state: np.ndarray,
        path: ReferencePath,
        s0: float | None,
        delta_prev: float | None,
        delta_wheel: float | None,
    ) -> MPCStep:
        """:meth:`controller.LTVMPC.step` in one C call; the same checks and errors."""
        t_start = time.perf_counter()
        buf = self._in
        if type(state) is np.ndarray and state.shape == (6,):
            try:
                buf[:6] = state  # C checks the values
            except (TypeError, ValueError):
                buf[:6] = check_state(state)  # says what is wrong
        else:  # a list, or a shape NumPy would broadcast
            buf[:6] = check_state(state)
        given = 0
        if s0 is not None:
            buf[IN_S0] = s0 = float(s0)
            if not math.isfinite(s0):
                raise ValueError(f"s0 must be finite, got {s0}")
            given = GIVEN_S0
        if delta_prev is not None:
            buf[IN_DELTA_PREV] = finite("delta_prev", delta_prev)
            given |= GIVEN_DELTA_PREV
        if delta_wheel is not None and self._uses_wheel:
            buf[IN_WHEEL] = finite("delta_wheel", delta_wheel)
            given |= GIVEN_WHEEL
        buf[IN_GIVEN] = given
        if path is not self._path:
            self._bind(path)
        if self._step_c(self.handle, self._path_arg):
            raise ValueError(state_error(buf[:6].copy()) or "the C step refused its input")
        o = self._out.tolist()
        return MPCStep(
            o[0], o[1], daqp_status(int(o[2])), o[3] == 1.0, int(o[4]), o[5],
            time.perf_counter() - t_start, o[7], o[8] == 1.0, o[9] == 1.0, o[10],
            self._plan_out.copy(),
        )  # fmt: skip

    def _bind(self, path: ReferencePath) -> None:
        if not isinstance(path, ReferencePath):
            raise TypeError(f"path must be a ReferencePath, got {type(path).__name__}")
        self._path, self._path_arg = path, path._native_path().address

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        self._lib.mpc_reset(self.handle)

    @property
    def steps(self) -> int:
        return int(self._lib.mpc_steps(self.handle))

    @property
    def failures(self) -> int:
        return int(self._lib.mpc_failures(self.handle))

    @property
    def wheel_next(self) -> float:
        """The road-wheel angle the model expects at the next step [rad]."""
        return float(self._lib.mpc_wheel_next(self.handle))

    def export_state(self) -> np.ndarray:
        """``[u_prev, delta_wheel, s_last, has_s_last, commands in flight...]``."""
        state = np.zeros(STATE_SENT + self._delay)
        self._lib.mpc_export_state(self.handle, state.ctypes.data)
        return state

    def import_state(self, state: np.ndarray) -> None:
        """Continue from ``state`` (:meth:`export_state`'s layout); the plan restarts."""
        state = np.ascontiguousarray(state, dtype=float)
        if state.shape != (STATE_SENT + self._delay,):
            raise ValueError(f"state must have {STATE_SENT + self._delay} values")
        self._lib.mpc_import_state(self.handle, state.ctypes.data)
