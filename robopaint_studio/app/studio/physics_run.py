"""What the studio's physics check hands out: a finished check with what it was run on (:class:`PhysicsRun`), a
check under way in its worker thread (:class:`PhysicsJob`) and the per-episode numbers the episode list shows
(:class:`PhysicsRow`, from this session's runs or from the review store's checks: :func:`stored_physics_rows`).
The frames a reviewer should look at are :func:`robopaint_studio.physics.failure_frames`."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

import numpy as np

from ...physics import PhysicsCheck, PhysicsParams
from ...review import ReviewStore

__all__ = [
    "PHYSICS_STAGES",
    "PhysicsJob",
    "PhysicsRow",
    "PhysicsRun",
    "row_of_run",
    "stored_physics_rows",
]

#: the stages of a check, in order (the progress bar gives each an equal share)
PHYSICS_STAGES: tuple[str, ...] = ("retarget", "simulate")


@dataclass(frozen=True)
class PhysicsRun:
    """One finished physics check of an episode and what it was run on.

    ``relative``: the episode (its path in the served folder); ``params_hash`` / ``preset``: the retargeting
    parameters (hash, preset label) the hand was solved with; ``physics``: the simulation parameters and
    ``physics_source`` where they came from (for people); ``check``: what the check found; ``seconds``: the
    whole run (retargeting included)."""

    relative: str
    params_hash: str
    preset: str
    physics: PhysicsParams
    physics_source: str
    check: PhysicsCheck
    seconds: float

    @property
    def physics_hash(self) -> str:
        return self.physics.hash()


@dataclass
class PhysicsJob:
    """A physics check running in a worker thread (the studio starts it; one at a time).

    ``stage``: one of :data:`PHYSICS_STAGES` ("queued" until it starts, "done" once finished) with ``progress``
    (done, total) within it; once :attr:`done`: ``run`` (finished), ``error`` (what stopped it) or
    ``cancelled``."""

    relative: str
    params_hash: str
    physics_hash: str
    preset: str
    stage: str = "queued"
    progress: tuple[int, int] = (0, 0)
    run: PhysicsRun | None = None
    error: BaseException | None = None
    cancelled: bool = False
    started: float = field(default_factory=time.perf_counter)
    _cancel: threading.Event = field(default_factory=threading.Event, repr=False)
    _finished: threading.Event = field(default_factory=threading.Event, repr=False)

    def start(self, work: Callable[[], None]) -> None:
        """Run ``work`` (which ends with :meth:`finish`) in its own daemon thread."""
        threading.Thread(target=work, name="physics-check", daemon=True).start()

    def cancel(self) -> None:
        """Ask the worker to stop (returns at once; the replay polls it every 30 frames, the solve every frame)."""
        self._cancel.set()

    @property
    def cancel_requested(self) -> bool:
        return self._cancel.is_set()

    @property
    def done(self) -> bool:
        return self._finished.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until finished (or ``timeout`` seconds); True when finished."""
        return self._finished.wait(timeout)

    def fraction(self) -> float:
        """How far it is, 0..1 (each stage an equal share)."""
        if self.done:
            return 1.0
        if self.stage not in PHYSICS_STAGES:
            return 0.0
        done, total = self.progress
        within = done / total if total > 0 else 0.0
        return (PHYSICS_STAGES.index(self.stage) + min(max(within, 0.0), 1.0)) / len(PHYSICS_STAGES)

    def describe(self) -> str:
        """What it is doing, for people (no file-borne text in it)."""
        done, total = self.progress
        count = f" {done} / {total}" if total else ""
        return {
            "queued": "waiting for the previous check to stop",
            "retarget": f"retargeting the episode ({100 * done // max(total, 1)} %)",
            "simulate": f"simulating{count} frames",
        }.get(self.stage, self.stage)

    def finish(self, *, run: PhysicsRun | None = None, error: BaseException | None = None,
               cancelled: bool = False) -> None:  # fmt: skip
        """Record how it ended and wake :meth:`wait` (called once, by the worker)."""
        self.run, self.error, self.cancelled = run, error, cancelled
        self.stage = "done"
        self._finished.set()


class PhysicsRow(NamedTuple):
    """An episode's physics numbers in the episode list: ``success`` (None: could not be checked, ``error`` says
    why), the simulated ``contact_error_mm`` (mean) and the object's ``deviation_max_mm``, None where not
    measured; ``params_hash``: the retargeting parameters checked; ``source``: a check run in this session or
    one the review store keeps (``robopaint-studio check``)."""

    success: bool | None
    contact_error_mm: float | None
    deviation_max_mm: float | None
    params_hash: str | None
    source: Literal["session", "store"]
    error: str | None = None


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def row_of_run(run: PhysicsRun) -> PhysicsRow:
    summary = run.check.summary()
    return PhysicsRow(bool(run.check.success), _number(summary["sim_contact_error_mean_mm"]),
                      _number(summary["object_pos_dev_max_mm"]), run.params_hash, "session")  # fmt: skip


def stored_physics_rows(store: ReviewStore) -> dict[str, PhysicsRow]:
    """``{episode: PhysicsRow}`` of the checks ``store`` keeps (``robopaint-studio check``); empty before any."""
    rows: dict[str, PhysicsRow] = {}
    for record in store.checks():
        failed = record.outcome == "failed"
        unmeasured = failed or record.success is None
        rows[record.episode] = PhysicsRow(
            None if unmeasured else bool(record.success),
            _number(record.contact_error_mm),
            _number(record.pos_dev_max_mm),
            record.params_hash,
            "store",
            (record.error or "not simulated") if unmeasured else None,
        )
    return rows
