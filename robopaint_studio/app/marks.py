"""Frames worth a reviewer's look, by kind, for the timeline's marks and its previous / next buttons."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

__all__ = ["MARK_KINDS", "TimelineMarks", "frame_runs"]

#: the kinds of marks, in the order the timeline lists them: (the letter its slider shows, what it means)
MARK_KINDS: dict[str, tuple[str, str]] = {
    "flag": ("F", "flagged by a reviewer"),
    "anomaly": ("A", "anomaly (inspect's list)"),
    "unreachable": ("R", "arm out of reach"),
    "occluded": ("O", "arm hides hand/object"),
    "physics": ("P", "physics check failed"),
    "quality": ("Q", "quality flag of the folder check"),
}


def frame_runs(frames: Iterable[int]) -> list[tuple[int, int]]:
    """(first, last) of every run of consecutive frames, sorted: ``[3, 4, 5, 9]`` -> ``[(3, 5), (9, 9)]``."""
    f = np.unique(np.fromiter((int(x) for x in frames), dtype=np.int64))
    if not f.size:
        return []
    breaks = np.flatnonzero(np.diff(f) > 1)
    starts = np.concatenate([[f[0]], f[breaks + 1]])
    ends = np.concatenate([f[breaks], [f[-1]]])
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


@dataclass(frozen=True)
class TimelineMarks:
    """``frames``: per kind of :data:`MARK_KINDS`, the marked frames (sorted, unique)."""

    frames: Mapping[str, tuple[int, ...]] = field(default_factory=dict)

    @classmethod
    def of(cls, **kinds: Iterable[int]) -> TimelineMarks:
        unknown = sorted(set(kinds) - set(MARK_KINDS))
        if unknown:
            raise ValueError(f"unknown mark kinds {unknown}; expected some of {', '.join(MARK_KINDS)}")
        return cls({k: tuple(sorted({int(f) for f in v})) for k, v in kinds.items()})

    def every(self, kinds: Iterable[str] | None = None) -> tuple[int, ...]:
        """The marked frames of ``kinds`` (None: all), sorted and unique."""
        chosen = self.frames.keys() if kinds is None else kinds
        return tuple(sorted({f for k in chosen for f in self.frames.get(k, ())}))

    def step(self, frame: int, direction: int, kinds: Iterable[str] | None = None) -> int | None:
        """The nearest marked frame after (``direction`` > 0) or before ``frame``, wrapping; None: none."""
        marked = self.every(kinds)
        if not marked:
            return None
        if direction > 0:
            later = [f for f in marked if f > frame]
            return later[0] if later else marked[0]
        earlier = [f for f in marked if f < frame]
        return earlier[-1] if earlier else marked[-1]

    def counts(self) -> dict[str, int]:
        return {k: len(v) for k, v in self.frames.items() if v}

    def slider_marks(self, *, limit: int = 80) -> tuple[tuple[int, str], ...]:
        """Marks for a viser slider: the first frame of each run of marked frames, labelled by the letters of
        its kinds (e.g. ``"FA"``); at most ``limit`` runs (the earliest), so the slider stays legible."""
        letters: dict[int, str] = {}
        for kind, (letter, _) in MARK_KINDS.items():
            for first, _ in frame_runs(self.frames.get(kind, ())):
                letters[first] = letters.get(first, "") + letter
        return tuple(sorted(letters.items()))[:limit]
