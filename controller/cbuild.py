"""Compile a small C source into a shared library at first use, cached per user by its hash.

Used by the controller's native kernel and the plant's native integrator: the build is keyed
by the hash of the source (and of whatever else the caller adds, e.g. libraries it links), so
an edited source is rebuilt and an unchanged one is loaded from the cache.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

__all__ = ["build_shared", "cache_dir", "find_compiler", "open_shared"]


def cache_dir() -> Path:
    """Per-user directory for compiled shims (``$XDG_CACHE_HOME`` or ``~/.cache``)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "mpc-cosim" / "native"


def find_compiler() -> str | None:
    """The system C compiler: ``$CC``, else the first of cc, gcc, clang on the PATH."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return name
    return None


def build_shared(
    source: Path, flags: Sequence[str] = ("-O2",), link: Sequence[str] = (), key: bytes = b""
) -> Path:
    """Compile ``source`` into ``<cache>/<stem>-<hash>.so`` unless that file exists.

    ``key`` adds bytes to the hash (e.g. the linked libraries); ``link`` comes after the
    source on the command line. Raises :class:`OSError` without a compiler or on a failed
    build (first line of the compiler's message)."""
    digest = hashlib.sha256(source.read_bytes())
    digest.update(" ".join((*flags, *link)).encode())
    digest.update(key)
    target = cache_dir() / f"{source.stem}-{digest.hexdigest()[:16]}.so"
    if target.exists():
        return target
    cc = find_compiler()
    if cc is None:
        raise OSError("no C compiler found (cc, gcc or clang; or set CC)")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=target.parent)
    os.close(fd)
    cmd = [cc, *flags, "-shared", "-fPIC", "-o", tmp, str(source), *link]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            first = (proc.stderr.strip().splitlines() or ["no output"])[0]
            raise OSError(f"compiling {source.name} failed: {first}")
        os.replace(tmp, target)  # atomic: concurrent workers see a whole file or none
    finally:
        if os.path.exists(tmp):  # a failed build (or a compiler that vanished) leaves nothing
            os.unlink(tmp)
    return target


def open_shared(build: Callable[[], Path], what: str) -> tuple[ctypes.CDLL | None, str | None]:
    """The library ``build()`` compiles (or finds cached), loaded; else ``None`` and the
    one-line reason (no compiler, a failed build, a platform without these builds)."""
    if not sys.platform.startswith("linux") and sys.platform != "darwin":
        return None, f"{what} not built on {sys.platform}"
    try:
        return ctypes.CDLL(str(build())), None
    except (OSError, ImportError) as exc:
        return None, str(exc).splitlines()[0]
