"""The controller's per-step numerics in C (``native/mpc_kernel.c``), called through ctypes.

One call goes from the checked state, wheel angle, acting and last command, the commands in
flight and the sampled reference rows to everything the QP needs: H and f (scaled), the Theta
rows and free-response errors of both outputs, and this step's bounds. It does what
:meth:`controller.LTVMPC._build_python` does with NumPy (the reference implementation and the
fallback), in the same order, with the condensing by plain recursion (results equal to
rounding: ~1e-13 relative).

The source is compiled with the system C compiler at first use into the per-user cache
(:mod:`controller.cbuild`). All buffers belong to the caller and are passed once, at
construction, as pointers in a ctypes structure; a step is one foreign call without argument
conversion.
"""

from __future__ import annotations

import ctypes
import sys
from ctypes import POINTER, c_double, c_int
from pathlib import Path

import numpy as np

from controller.cbuild import build_shared

__all__ = ["NativeKernel", "load_library", "unavailable_reason"]

SOURCE = Path(__file__).with_name("native") / "mpc_kernel.c"
# -ffp-contract=off: no fused multiply-add, so that the kernel rounds as NumPy does
_FLAGS = ("-O3", "-ffp-contract=off")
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
    ]  # fmt: skip


def load_library() -> ctypes.CDLL | None:
    """The compiled kernel, or ``None`` (see :func:`unavailable_reason`)."""
    global _library, _unavailable
    if _library is not None or _unavailable is not None:
        return _library
    if not sys.platform.startswith("linux") and sys.platform != "darwin":
        _unavailable = f"native kernel not built on {sys.platform}"
        return None
    try:
        lib = ctypes.CDLL(str(build_shared(SOURCE, _FLAGS, link=("-lm",))))
    except OSError as exc:
        _unavailable = str(exc).splitlines()[0]
        return None
    lib.mpc_kernel_run.argtypes = [ctypes.c_void_p]
    lib.mpc_kernel_run.restype = c_double
    _library = lib
    return lib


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
        cfg: object,
        soft: list[tuple[str, float]],
        rows: tuple[int, int, int],
        buffers: dict[str, np.ndarray],
    ) -> None:
        from controller.actuator import actuator_pole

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
