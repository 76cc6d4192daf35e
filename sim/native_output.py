"""Keep PyBullet's C-level chatter off the terminal.

PyBullet prints from C straight to the process's file descriptors — its build time on import
(stderr), ``argv[0]=`` on connecting and ``b3Warning`` lines for the Husky URDF's inertia-less
links (stdout) — which interleaves with our progress bars and tables and cannot be caught by
redirecting ``sys.stdout``. The context manager points descriptors 1 and 2 at the null device
for the duration of such a call; Python exceptions raised inside still propagate normally.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator

try:
    _LIBC = ctypes.CDLL(None)
except OSError:  # not a POSIX C library (Windows): Python-side flushing only
    _LIBC = None


def _flush() -> None:
    """Flush Python's and C's stdio buffers, so text goes to the descriptor it was meant for."""
    sys.stdout.flush()
    sys.stderr.flush()
    if _LIBC is not None:
        _LIBC.fflush(None)


@contextlib.contextmanager
def native_output_silenced() -> Iterator[None]:
    """Discard what C code writes to stdout and stderr inside the block."""
    _flush()
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no real descriptors (an embedding host): nothing to silence
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
        yield
    finally:
        _flush()
        for descriptor, original in zip((1, 2), saved, strict=True):
            os.dup2(original, descriptor)
            os.close(original)
