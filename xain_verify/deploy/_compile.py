"""Compile a header with the system C compiler and call it through ctypes.

The compiler is ``$CC`` if set, else the first of ``cc``, ``gcc`` and
``clang`` on ``PATH``; ``$CFLAGS`` (split like a shell would, never run
through one) is added after the fixed flags, so a robot build's own flags
(``-O3 -march=native -ffast-math``) can be verified too. The fixed flags are
those the header promises to be clean under:
``-std=c99 -Wall -Wextra -Werror -pedantic``.

Only text this package generated is ever compiled: ``verify-export``
regenerates the header from what it read and requires it to equal the
artifact before it gets here.
"""

from __future__ import annotations

import ctypes
import os
import shlex
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import InputError

WARNING_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
_CANDIDATES = ("cc", "gcc", "clang")
#: A 500,000-node nested header takes minutes to optimise; nothing legitimate takes longer.
_TIMEOUT_S = 900

_DRIVER = """#include "policy.h"

void xain_batch(const float *obs, long n, int *out);

void xain_batch(const float *obs, long n, int *out)
{
    long i;
    for (i = 0; i < n; ++i) {
        out[i] = xain_policy(obs + i * XAIN_POLICY_N_FEATURES);
    }
}
"""


def find_compiler() -> list[str] | None:
    """The compiler command (``$CC`` split, or a found ``cc``/``gcc``/``clang``), or None."""
    cc = os.environ.get("CC")
    if cc:
        return shlex.split(cc)
    for name in _CANDIDATES:
        path = shutil.which(name)
        if path:
            return [path]
    return None


def require_compiler() -> list[str]:
    """:func:`find_compiler`, or an :class:`InputError` (exit 2) saying how to get one."""
    cc = find_compiler()
    if cc is None:
        raise InputError(
            "no C compiler found (tried $CC, cc, gcc, clang)",
            fix="install one (apt-get install gcc) or set CC",
        )
    if shutil.which(cc[0]) is None:
        raise InputError(f"the compiler CC={cc[0]!r} is not found", fix="set CC to a C compiler")
    return cc


@dataclass
class Compiled:
    """A header compiled into a shared library: ``run(X)`` gives the actions of float32 states."""

    compiler: str
    _fn: object
    n_features: int
    _handle: object = None  # keeps the library loaded

    def run(self, X) -> np.ndarray:
        X = np.ascontiguousarray(X, dtype=np.float32)
        if X.ndim != 2 or X.shape[1] != self.n_features:
            raise ValueError(f"states must have shape (n, {self.n_features})")
        out = np.empty(X.shape[0], dtype=np.intc)
        self._fn(
            X.ctypes.data_as(ctypes.c_void_p), ctypes.c_long(X.shape[0]),
            out.ctypes.data_as(ctypes.c_void_p),
        )  # fmt: skip
        return out.astype(np.int64)


def compile_header(
    header: str, *, n_features: int, cc: list[str] | None = None, extra_flags=None
) -> Compiled:
    """Compile ``header`` (with a batch driver) into a shared library and load it.

    Raises
    ------
    InputError
        No compiler found.
    subprocess.CalledProcessError
        The compiler rejected the header (its stderr is in ``.stderr``).
    """
    cc = cc or require_compiler()
    flags = (
        list(extra_flags) if extra_flags is not None else shlex.split(os.environ.get("CFLAGS", ""))
    )
    with tempfile.TemporaryDirectory(prefix="xain-c-") as tmp:
        d = Path(tmp)
        (d / "policy.h").write_text(header)
        (d / "driver.c").write_text(_DRIVER)
        lib = d / "policy.so"
        cmd = [*cc, *WARNING_FLAGS, "-O2", *flags, "-shared", "-fPIC", "-o", str(lib),
               str(d / "driver.c")]  # fmt: skip
        subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=_TIMEOUT_S)
        handle = ctypes.CDLL(str(lib))  # mapped: the file may go with the folder
    fn = handle.xain_batch
    fn.restype = None
    fn.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_void_p]
    return Compiled(compiler=" ".join(cc), _fn=fn, n_features=n_features, _handle=handle)
