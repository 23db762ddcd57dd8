"""A latest-wins worker: scrubbing asks for many frames, only the newest one still waiting is rendered."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

__all__ = ["LatestWorker"]


class LatestWorker:
    """Runs ``work(request)`` in one background thread for the most recent :meth:`submit`; requests that
    arrive while it works replace each other, so a burst of slider events costs one render after the one in
    progress. ``on_error(exc)`` gets any exception (the worker keeps running)."""

    def __init__(
        self,
        work: Callable[[Any], Any],
        *,
        name: str = "render",
        on_error: Callable[[BaseException], Any] | None = None,
    ) -> None:
        self._work = work
        self._on_error = on_error
        self._cond = threading.Condition()
        self._pending: Any = None
        self._has_pending = False
        self._busy = False
        self._stopped = False
        #: seconds the last request took, from its submit to the end of its work
        self.last_latency = 0.0
        self._submitted_at = 0.0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, request: Any) -> None:
        with self._cond:
            self._pending, self._has_pending = request, True
            self._submitted_at = time.perf_counter()
            self._cond.notify_all()

    @property
    def has_pending(self) -> bool:
        """A newer request waits: work for the current one that the user would not see can be skipped."""
        return self._has_pending

    def flush(self, timeout: float | None = 10.0) -> bool:
        """Wait until nothing is pending or running; False on timeout."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while self._has_pending or self._busy:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def stop(self) -> None:
        with self._cond:
            self._stopped = True
            self._cond.notify_all()
        self._thread.join(5.0)

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._has_pending and not self._stopped:
                    self._cond.wait()
                if self._stopped:
                    return
                request, self._has_pending, self._busy = self._pending, False, True
                submitted = self._submitted_at
            try:
                self._work(request)
            except BaseException as exc:  # noqa: BLE001 - reported, the worker lives on
                if self._on_error is not None:
                    self._on_error(exc)
            finally:
                with self._cond:
                    self._busy = False
                    self.last_latency = time.perf_counter() - submitted
                    self._cond.notify_all()
