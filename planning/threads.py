"""Threads during a plan: the numeric libraries' settings, and work started ahead.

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
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, TypeVar

from threadpoolctl import ThreadpoolController

T = TypeVar("T")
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


#: Worker threads for work a plan starts ahead of the stage that needs it (``background``).
BACKGROUND_THREADS = 2
_background: ThreadPoolExecutor | None = None


def background(fn: Callable[..., T], *args: Any) -> Future[T]:
    """``fn(*args)`` on a shared pool of worker threads; the result (or the exception) is
    the future's. For work that releases the GIL (KD-tree builds and queries, the compiled
    kernels), started while the calling thread does something else: on 2 cores it fills the
    core a stage leaves idle. ``fn`` must not wait on another background future (the pool is
    small and shared by concurrent plans)."""
    global _background
    with _lock:
        if _background is None:
            _background = ThreadPoolExecutor(BACKGROUND_THREADS, thread_name_prefix="plan-ahead")
    return _background.submit(fn, *args)
