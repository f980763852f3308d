"""numba compilation for the planner's kernels: no GIL, cached on disk where that is possible.

numba caches compiled code next to the source or in ``NUMBA_CACHE_DIR`` (the Docker image
compiles into one at build time), and refuses ``cache=True`` with a RuntimeError at import when
neither can be written (a read-only root file system and no writable home). Then the kernels are
compiled in memory at each start instead (a few seconds), rather than the import failing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba


def kernel(signature: str | None = None) -> Callable[[Callable[..., Any]], Any]:
    """``numba.njit(signature, nogil=True, cache=True)``, or without the cache where numba has
    nowhere to write it. A signature compiles at import; without one, at the first call."""

    def compile_(fn: Callable[..., Any]) -> Any:
        args = (signature,) if signature is not None else ()
        try:
            return numba.njit(*args, nogil=True, cache=True)(fn)
        except RuntimeError:  # "cannot cache function ...: no locator available"
            return numba.njit(*args, nogil=True)(fn)

    return compile_
