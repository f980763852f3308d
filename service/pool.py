"""A bounded worker pool for the planner's CPU work.

``size`` threads run jobs; up to ``queue_size`` more wait. A job beyond that is refused at once
with :class:`PoolFullError` (the API answers 503 with ``Retry-After``) instead of queueing
without bound, so a burst cannot grow memory or latency past what the settings allow. A slot is
released when its job finishes, not when its caller stops waiting, so a client that disconnects
does not let more work in than there are threads to run it.
"""

from __future__ import annotations

import asyncio
import contextvars
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")


class PoolFullError(RuntimeError):
    """Every thread is busy and the wait queue is full."""


class WorkerPool:
    """``size`` planner threads plus a wait queue of ``queue_size`` jobs."""

    def __init__(self, size: int, queue_size: int):
        if size < 1 or queue_size < 0:
            raise ValueError("need size >= 1 and queue_size >= 0")
        self.size = size
        self.queue_size = queue_size
        self._executor = ThreadPoolExecutor(max_workers=size, thread_name_prefix="planner")
        self._lock = threading.Lock()
        self._in_flight = 0
        self.rejected = 0

    @property
    def in_flight(self) -> int:
        """Jobs admitted and not finished (running + waiting)."""
        return self._in_flight

    @property
    def queue_depth(self) -> int:
        """Jobs admitted and waiting for a thread."""
        return max(0, self._in_flight - self.size)

    @property
    def full(self) -> bool:
        return self._in_flight >= self.size + self.queue_size

    def submit(self, fn: Callable[..., T], *args, **kwargs) -> Future[T]:
        """Admit one job or raise PoolFullError."""
        with self._lock:
            if self._in_flight >= self.size + self.queue_size:
                self.rejected += 1
                raise PoolFullError(
                    f"all {self.size} planner threads are busy and {self.queue_size} requests wait"
                )
            self._in_flight += 1
        try:
            # The caller's context (its request id) goes with the job, for its log records.
            fut = self._executor.submit(contextvars.copy_context().run, fn, *args, **kwargs)
        except BaseException:
            self._release(None)
            raise
        fut.add_done_callback(self._release)
        return fut

    async def run(self, fn: Callable[..., T], *args, **kwargs) -> T:
        """Run ``fn(*args, **kwargs)`` on a planner thread and await its result."""
        return await asyncio.wrap_future(self.submit(fn, *args, **kwargs))

    def _release(self, _fut) -> None:
        with self._lock:
            self._in_flight -= 1

    def shutdown(self, wait: bool = True) -> None:
        self._executor.shutdown(wait=wait, cancel_futures=True)
