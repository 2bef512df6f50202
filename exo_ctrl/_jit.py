"""The one numba configuration of exo_ctrl's compiled kernels, and where their cache lives.

Every kernel is compiled on first use and cached on disk (``cache=True``), so a
second process loads machine code instead of compiling. Where the cache goes:
``NUMBA_CACHE_DIR`` when the user set it; otherwise numba's own choice, which is
the ``__pycache__`` folder beside the source when it is writable and a per-user
cache folder (``~/.cache/numba`` or the platform's equivalent) when the package
is installed read-only. Nothing has to be configured for either case; the
tests check both.

The error model is numpy's (a division by zero gives inf instead of raising):
every kernel guards its divisions, and this keeps the checks out of the inner loops.
"""

from __future__ import annotations

import functools

import numba

#: Decorator of a compiled scalar kernel (cached on disk, no GIL needed).
jit = functools.partial(numba.njit, cache=True, nogil=True, error_model="numpy")
#: Decorator of a compiled batch kernel: a ``numba.prange`` loop over poses on every core.
jit_parallel = functools.partial(numba.njit, cache=True, nogil=True, error_model="numpy",
                                 parallel=True)
prange = numba.prange


def cache_dir(kernel: object) -> str | None:
    """The folder numba caches a compiled ``kernel`` in (None if it is not cached).

    Args:
        kernel: A function decorated with :data:`jit` or :data:`jit_parallel`.
    """
    cache = getattr(kernel, "_cache", None)
    return getattr(cache, "_cache_path", None)
