"""The controller's C library (``native/``, built at first use) and two of its parts called
through ctypes: the MPC's QP data (:class:`NativeKernel`, ``mpc_kernel.c``) and a path's
sampling and segment search (:class:`NativePath`, ``path.c``, used by
:class:`controller.ReferencePath`). The whole step in C is bound by :mod:`controller.native_step`
and :mod:`controller.native_controller`.

One call goes from the checked state, wheel angle, acting and last command, the commands in
flight and the sampled reference rows to everything the QP needs: H and f (scaled), the Theta
rows and free-response errors of both outputs, and this step's bounds. It does what
:meth:`controller.LTVMPC._build_python` does with NumPy (the reference implementation and the
fallback), in the same order, with the condensing by plain recursion (results equal to
rounding: at most ~5e-12 relative, measured). The path functions repeat the NumPy operations
exactly (results bitwise equal).

The sources (:mod:`controller.native_sources`) are compiled with the system C compiler at first
use into the per-user cache (:mod:`controller.cbuild`). All buffers belong to the caller and are
passed once, at construction, as pointers in a ctypes structure; a step is one foreign call
without argument conversion.
"""

from __future__ import annotations

import ctypes
import threading
from ctypes import POINTER, c_double, c_int
from pathlib import Path

import numpy as np

from controller import native_sources
from controller.actuator import actuator_pole
from controller.cbuild import build_library, open_shared
from controller.config import MPCConfig
from controller.tyres import axle_peaks

__all__ = ["NativeKernel", "NativePath", "PathData", "load_library", "unavailable_reason"]

SOURCE = native_sources.NATIVE_DIR / "mpc_kernel.c"
_NMAX = 7  # vehicle states plus the actuator state
_DP = POINTER(c_double)

_library: ctypes.CDLL | None = None
_unavailable: str | None = None


class _Kernel(ctypes.Structure):
    """Mirror of ``mpc_kernel`` in the C source (same order, same types)."""

    _fields_ = [
        *((name, _DP) for name in ("inputs", "ref", "th", "e", "h", "f", "lower", "upper",
                                   "work")),
        *((name, c_double) for name in ("T", "tau", "pole", "v_min", "m", "iz", "ccf", "ccr",
                                        "lf", "lr", "sgn", "fx_long", "q2_phi", "q2_lat", "r2",
                                        "delta_max", "eps_max")),
        ("bound", c_double * 2),
        *((name, c_int) for name in ("np", "nc", "delay", "zoh", "path_mode", "n_soft")),
        ("channel", c_int * 2),
        *((name, c_int) for name in ("row_angle", "row_eps", "row_soft")),
        *((name, c_double) for name in ("peak_f", "peak_r", "shape")),
    ]  # fmt: skip


class PathData(ctypes.Structure):
    """Mirror of ``path_data`` in the C source."""

    _fields_ = [
        *((name, _DP) for name in ("s", "table", "dir", "seg")),
        *((name, c_double) for name in ("length", "turn", "window")),
        ("nseg", c_int),
        ("closed", c_int),
    ]


def load_library() -> ctypes.CDLL | None:
    """The compiled kernel, or ``None`` (see :func:`unavailable_reason`)."""
    global _library, _unavailable
    if _library is not None or _unavailable is not None:
        return _library
    lib, _unavailable = open_shared(_build, "native kernel")
    if lib is None:
        return None
    vp = ctypes.c_void_p
    lib.mpc_kernel_run.argtypes = [vp]
    lib.mpc_kernel_run.restype = c_double
    lib.path_sample.argtypes = [vp, vp, c_int, vp]
    lib.path_sample.restype = None
    lib.path_closest.argtypes = [vp, c_int, c_int, c_double, c_double]
    lib.path_closest.restype = c_int
    lib.path_project.argtypes = [vp, c_double, c_double, c_int, c_double, vp]
    lib.path_project.restype = c_double
    _library = lib
    return lib


def _build() -> Path:
    """The controller library from :mod:`controller.native_sources` (cached)."""
    src = native_sources
    return build_library(
        "mpc_controller", src.units(), include=src.INCLUDE_DIRS, depends=src.HEADERS,
        link=src.LINK,
    )  # fmt: skip


def unavailable_reason() -> str | None:
    """Why the native kernel cannot be used on this machine, or ``None`` if it can."""
    load_library()
    return _unavailable


def _ptr(a: np.ndarray) -> ctypes._Pointer:
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        raise ValueError("kernel buffers must be C-contiguous float64 arrays")
    return a.ctypes.data_as(_DP)


class NativeKernel:
    """The C kernel bound to one controller's buffers.

    Args:
        lib: the library from :func:`load_library`.
        cfg: the controller's :class:`~controller.config.MPCConfig`.
        soft: ``(name, bound)`` of the softened channels in QP order (``"lat"``/``"phi"``).
        rows: ``(row_angle, row_eps, row_soft)`` of the QP's constraint rows.
        buffers: ``inputs`` (9 + delay_steps), ``ref`` (np, 4), ``th`` (2 np, nc), ``e``
            (2 np), ``h`` (nc, nc), ``f`` (nc), ``lower`` and ``upper`` (m); written by
            :meth:`run` in place (``inputs`` and ``ref`` read).
    """

    def __init__(
        self,
        lib: ctypes.CDLL,
        cfg: MPCConfig,
        soft: list[tuple[str, float]],
        rows: tuple[int, int, int],
        buffers: dict[str, np.ndarray],
    ) -> None:
        np_, nc, p = cfg.np, cfg.nc, cfg.vehicle
        self._buffers = buffers  # keep the arrays alive as long as the pointers
        self._work = np.zeros((np_ + 1) * _NMAX + np_ * _NMAX + 2 * np_ * nc)
        k = self._struct = _Kernel()
        for name in ("inputs", "ref", "th", "e", "h", "f", "lower", "upper"):
            setattr(k, name, _ptr(buffers[name]))
        k.work = _ptr(self._work)
        k.T, k.tau, k.v_min = cfg.T, cfg.actuator_tau, cfg.v_min
        k.pole = actuator_pole(cfg.T, cfg.actuator_tau)
        k.m, k.iz, k.ccf, k.ccr, k.lf, k.lr = p.m, p.Iz, p.Ccf, p.Ccr, p.lf, p.lr
        k.sgn = p.front_force_x_sign
        k.fx_long = 2.0 * (p.Clf * p.sf + p.Clr * p.sr)
        k.peak_f, k.peak_r = axle_peaks(p.m, p.lf, p.lr, p.mu)
        k.shape = p.tyre_shape
        k.q2_phi, k.q2_lat = 2.0 * cfg.q[0], 2.0 * cfg.q[1]
        k.r2, k.delta_max, k.eps_max = 2.0 * cfg.r, cfg.delta_max, cfg.eps_max
        k.np, k.nc, k.delay = np_, nc, cfg.delay_steps
        k.zoh, k.path_mode = cfg.discretization == "zoh", cfg.output_mode == "path"
        k.n_soft = len(soft)
        for c, (name, bound) in enumerate(soft):
            k.channel[c], k.bound[c] = name == "lat", bound
        k.row_angle, k.row_eps, k.row_soft = rows
        self._run = lib.mpc_kernel_run
        self._arg = ctypes.addressof(k)

    def run(self) -> float:
        """One step on the current ``inputs`` and ``ref``; returns the cost scale
        (1 / max diag of the unscaled H)."""
        return self._run(self._arg)


class NativePath:
    """The C sampling and segment search bound to one path's node arrays.

    Args:
        lib: the library from :func:`load_library`.
        s, table, direction, seg: the path's node arc lengths (nseg + 1), node rows
            ``[X, Y, phi, kappa]`` (nseg + 1, 4), unit segment directions (nseg, 2) and segment
            lengths (nseg); kept referenced, not copied.
        length, turn: arc length [m] and heading gain per lap [rad] (closed paths).
        closed: the path is periodic.
        window: half width [m] of the local search of :meth:`project`.
    """

    def __init__(
        self,
        lib: ctypes.CDLL,
        s: np.ndarray,
        table: np.ndarray,
        direction: np.ndarray,
        seg: np.ndarray,
        length: float,
        turn: float,
        closed: bool,
        window: float,
    ) -> None:
        self._arrays = (s, table, direction, seg)  # keep them alive as long as the pointers
        d = self._struct = PathData()
        d.s, d.table, d.dir, d.seg = (_ptr(a) for a in self._arrays)
        d.length, d.turn, d.window, d.nseg, d.closed = length, turn, window, seg.size, closed
        self.address = self._arg = ctypes.addressof(d)  # public: the C step takes the path
        self._sample, self._closest = lib.path_sample, lib.path_closest
        self._project = lib.path_project
        self._lock = threading.Lock()
        self._reserve(64)

    def _reserve(self, size: int) -> None:
        """Scratch buffers for ``size`` points, their addresses taken once (asking an array
        for its address costs more than the C call)."""
        self._s_buf, self._out_buf = np.zeros(size), np.zeros((size, 4))
        self._s_addr, self._out_addr = self._s_buf.ctypes.data, self._out_buf.ctypes.data

    def sample(self, s: np.ndarray) -> np.ndarray:
        """New array of rows ``[X, Y, phi, kappa]`` at the 1-D arc lengths ``s``."""
        n = s.size
        with self._lock:  # one set of scratch buffers per path, threads may share the path
            if n > self._s_buf.size:
                self._reserve(2 * n)
            self._s_buf[:n] = s
            self._sample(self._arg, self._s_addr, n, self._out_addr)
            return self._out_buf[:n].copy()

    def closest(self, first: int, count: int, X: float, Y: float) -> int:
        """Position in the window of ``count`` segments from ``first`` (modulo the segment
        count for a closed path) of the segment closest to ``(X, Y)`` [m]."""
        return self._closest(self._arg, first, count, X, Y)

    def project(self, X: float, Y: float, hint: float | None) -> tuple[float, float]:
        """Arc length and signed lateral offset [m] of the closest point to ``(X, Y)``, as
        :meth:`controller.ReferencePath.project` (``path.c``)."""
        lateral = c_double()
        s = self._project(self._arg, X, Y, hint is not None, hint or 0.0, ctypes.byref(lateral))
        return s, lateral.value
