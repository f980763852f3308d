"""Thread settings of the numeric libraries during a plan.

numpy's and scipy's OpenBLAS split even tiny products (a RANSAC plane test, 2000×3 by 3×200)
over every core with spin-waiting threads: on a 2-core machine that other processes share, a
product that takes 0.1 ms alone took 24 ms. A plan's products are all small, and the stages
that have real parallel work (the representation's blocks, the decision model's rows) run
their own single-threaded workers, so a plan runs OpenBLAS on one thread. BLAS products give
the same result on any thread count (threads split the output, not the sums).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

from threadpoolctl import ThreadpoolController

_lock = threading.Lock()
_controller: ThreadpoolController | None = None


def _openblas() -> ThreadpoolController:
    """The loaded OpenBLAS libraries (found once, after the plan's imports loaded them)."""
    global _controller
    with _lock:
        if _controller is None:
            _controller = ThreadpoolController().select(internal_api="openblas")
        return _controller


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """OpenBLAS on one thread inside the block (process-wide: plans running concurrently in
    other threads share the setting until the last block exits, which changes only speed)."""
    with _openblas().limit(limits=1):
        yield
