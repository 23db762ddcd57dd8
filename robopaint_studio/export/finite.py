"""Frames whose exported values are not finite (NaN or infinite), found before anything of an episode is written.

One NaN in a frame of tactile, state or action makes the dataset's statistics NaN for every episode (mean, std
and quantiles are aggregated), and NaN is not valid JSON. So the export refuses such an episode with a message
naming the file, the source's HDF5 datasets that hold non-finite values in those frames and the frames; with
``--skip-bad-frames`` it drops them from the LeRobot episode instead (:class:`BadFrames` says which).

The values checked are those exported: the retargeted hands (DexH13 joints, wrist pose, synthesised tactile) and,
for the LeRobot dataset, the replay on the arm. A source frame whose joints or wrist pose the retargeting could not
use (NaN, a zero-length quaternion: it reuses the last good frame's) counts as bad too: its exported values are
finite but made up, and a dataset must not hold them unless asked (``--skip-bad-frames`` drops them).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..episode import Episode
from ..episode.inspect import hand_input_anomalies
from ..errors import RobopaintError

if TYPE_CHECKING:
    from ..retarget.pipeline import RetargetResult

__all__ = ["BadFrames", "BadFramesError", "bad_rows", "find_bad_frames", "frame_runs"]

#: source frames read at a time when looking for where bad values came from
_BLOCK = 256


class BadFramesError(RobopaintError, ValueError):
    """An episode refused for non-finite values (the message names file, HDF5 paths and frames)."""


def frame_runs(frames: Iterable[int], limit: int = 8) -> str:
    """Frames as runs: ``40-42, 90`` (at most ``limit`` runs, then how many more)."""
    runs: list[list[int]] = []
    for f in sorted(int(x) for x in frames):
        if runs and f == runs[-1][1] + 1:
            runs[-1][1] = f
        else:
            runs.append([f, f])
    text = ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in runs[:limit])
    return text + (f", ... ({len(runs)} runs)" if len(runs) > limit else "")


def bad_rows(values: np.ndarray) -> np.ndarray:
    """Indices of the rows (first axis) of ``values`` with any non-finite value."""
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 0 or len(v) == 0:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(~np.isfinite(v.reshape(len(v), -1)).all(axis=1))


@dataclass(frozen=True)
class BadFrames:
    """``frames``: the frames (sorted) with a non-finite exported value; ``exported``: per exported array (e.g.
    ``"right hand tactile"``) its bad frames; ``sources``: per source HDF5 dataset path, its non-finite frames
    among ``frames``."""

    frames: tuple[int, ...]
    exported: dict[str, tuple[int, ...]] = field(default_factory=dict)
    sources: dict[str, tuple[int, ...]] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return bool(self.frames)

    def where(self) -> str:
        """``"/dataset/observation/righthand/tactile/data (frames 40-42)"``, or the exported arrays when the source
        holds nothing non-finite in those frames."""
        named = self.sources or {f"the retargeted {k}": v for k, v in self.exported.items()}
        return "; ".join(f"{k} (frames {frame_runs(v)})" for k, v in named.items())

    def describe(self, file: str | Path) -> str:
        """The refusal, one line."""
        n = len(self.frames)
        return (f"{file}: non-finite values in {n} frame{'s' if n != 1 else ''} ({frame_runs(self.frames)}): "
                f"{self.where()}; --skip-bad-frames drops such frames")  # fmt: skip

    def to_json(self) -> dict[str, Any]:
        return {"frames": list(self.frames), "sources": {k: list(v) for k, v in self.sources.items()},
                "exported": {k: list(v) for k, v in self.exported.items()}}  # fmt: skip

    def merged(self, exported: Mapping[str, np.ndarray]) -> BadFrames:
        """These bad frames and those of more ``exported`` arrays ({label: values})."""
        more = {k: tuple(int(i) for i in bad_rows(v)) for k, v in exported.items()}
        more = {k: v for k, v in more.items() if v}
        frames = sorted({*self.frames, *(i for v in more.values() for i in v)})
        return BadFrames(tuple(frames), {**self.exported, **more}, dict(self.sources))


def find_bad_frames(episode: Episode, result: RetargetResult) -> BadFrames:
    """The frames of ``result`` (a :class:`~robopaint_studio.retarget.pipeline.RetargetResult` of ``episode``)
    whose retargeted hands are not finite, and the source datasets that hold non-finite values in them."""
    exported: dict[str, tuple[int, ...]] = {}
    for side, hand in result.hands.items():
        for what, values in (("tactile", hand.tactile), ("joints", hand.q), ("wrist pose", hand.T_world_wrist)):
            rows = tuple(int(i) for i in bad_rows(values))
            if rows:
                exported[f"{side} hand {what}"] = rows
    filled: dict[str, tuple[int, ...]] = {}
    for side in result.hands:
        for anomaly in hand_input_anomalies(episode.hands[side]):
            exported[f"{side} hand (its {anomaly.kind.removeprefix('nan_')} reused from the frame before)"] = (
                anomaly.frames
            )
            filled[anomaly.where] = anomaly.frames
    frames = sorted({i for v in exported.values() for i in v})
    if not frames:
        return BadFrames(())
    return BadFrames(tuple(frames), exported, {**_source_bad_frames(episode, set(frames)), **filled})


def _source_bad_frames(episode: Episode, frames: set[int]) -> dict[str, tuple[int, ...]]:
    """Per source hand dataset (HDF5 path), its frames among ``frames`` with non-finite values."""
    out: dict[str, tuple[int, ...]] = {}
    n = int(episode.n_frames)
    for hand in episode.hands.values():
        readers = ((hand.paths.tactile, hand.tactile_rows), (hand.paths.joints, hand.joints),
                   (hand.paths.handpose, hand.handpose))  # fmt: skip
        for path, read in readers:
            if path is None:
                continue
            bad = [start + int(i) for start in range(0, n, _BLOCK)
                   for i in bad_rows(read(slice(start, min(n, start + _BLOCK))))]  # fmt: skip
            hit = tuple(f for f in bad if f in frames)
            if hit:
                out[path] = hit
    return out
