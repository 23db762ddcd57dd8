"""Normalisation statistics as LeRobot writes them: per feature ``min``, ``max``, ``mean``, ``std``, ``count`` and
the quantiles ``q01``, ``q10``, ``q50``, ``q90``, ``q99`` (pi0.5 normalises with q01 / q99).

Numeric features: stats over the frame axis, shape (dim,). Images: over a subsample of frames (LeRobot's
``sample_indices``) and all pixels, values in 0..1, per channel (RGB), shape (3, 1, 1).
Aggregation over episodes (``meta/stats.json``) follows LeRobot's ``aggregate_stats``: min / max of extremes,
count-weighted mean, pooled variance (exact), quantiles as the count-weighted mean of the per-episode quantiles
(an approximation, as in LeRobot).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "QUANTILES",
    "ImageStatsAccumulator",
    "aggregate_stats",
    "feature_stats",
    "image_sample_indices",
    "check_finite",
    "image_stats",
    "to_json",
]

QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
Stats = dict[str, np.ndarray]


def feature_stats(values: np.ndarray) -> Stats:
    """Stats of (n, dim) values over axis 0 (float64 results, shapes (dim,); ``count`` (1,)). Raises ValueError for
    non-finite values: one NaN would make the whole dataset's aggregated statistics NaN (the exporter refuses, or
    drops, such frames before it gets here)."""
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 1:
        v = v[:, None]
    check_finite(v)
    out: Stats = {
        "min": v.min(axis=0),
        "max": v.max(axis=0),
        "mean": v.mean(axis=0),
        "std": v.std(axis=0),
        "count": np.array([len(v)], dtype=np.int64),
    }
    for k, q in QUANTILES.items():
        out[k] = np.quantile(v, q, axis=0)
    return out


def check_finite(v: np.ndarray) -> None:
    """ValueError naming the frames (rows) and columns of (n, dim) ``v`` that hold non-finite values."""
    bad = ~np.isfinite(v)
    if bad.any():
        rows, cols = np.flatnonzero(bad.any(axis=1)), np.flatnonzero(bad.any(axis=0))
        raise ValueError(f"non-finite values in {len(rows)} frame(s) {rows[:10].tolist()} (columns "
                         f"{cols[:10].tolist()}): statistics would be NaN")  # fmt: skip


def image_sample_indices(n: int, min_samples: int = 100, max_samples: int = 10_000, power: float = 0.75) -> np.ndarray:
    """Frame indices LeRobot samples for image stats: ``clip(n ** 0.75, 100, 10000)`` (at most n) evenly spaced."""
    if n <= 0:
        return np.zeros(0, dtype=np.int64)
    lo = min(min_samples, n)
    k = int(np.clip(int(n**power), lo, max_samples))
    return np.unique(np.round(np.linspace(0, n - 1, k)).astype(np.int64))


class ImageStatsAccumulator:
    """Per-channel 256-bin histograms of (H, W, 3) uint8 RGB frames, added one at a time (nothing stored).

    Exact for uint8 data: min / max / mean / std and the quantiles (``np.quantile``'s linear interpolation between
    order statistics, read off the cumulative counts) of the pixel values scaled to 0..1.
    """

    def __init__(self) -> None:
        self.counts = np.zeros((3, 256), dtype=np.int64)
        self.frames = 0

    def add(self, frame: np.ndarray) -> None:
        f = np.asarray(frame)
        if f.ndim != 3 or f.shape[-1] != 3 or f.dtype != np.uint8:
            raise ValueError(f"expected a (H, W, 3) uint8 frame, got {f.shape} {f.dtype}")
        for c in range(3):
            self.counts[c] += np.bincount(f[..., c].ravel(), minlength=256)
        self.frames += 1

    def result(self) -> Stats:
        """Stats of shape (3, 1, 1) each, values in 0..1; ``count`` (1,) = frames added."""
        if not self.frames:
            raise ValueError("no frames added")
        v = np.arange(256, dtype=np.float64) / 255.0
        n = self.counts.sum(axis=1).astype(np.float64)
        cum = np.cumsum(self.counts, axis=1)
        mean = (self.counts * v).sum(axis=1) / n
        out: Stats = {
            "min": np.array([v[np.flatnonzero(c)[0]] for c in self.counts]),
            "max": np.array([v[np.flatnonzero(c)[-1]] for c in self.counts]),
            "mean": mean,
            "std": np.sqrt((self.counts * (v[None, :] - mean[:, None]) ** 2).sum(axis=1) / n),
        }
        for k, q in QUANTILES.items():
            vals = []
            for c in range(3):
                h = (n[c] - 1) * q
                lo, hi = int(np.floor(h)), int(np.ceil(h))
                x_lo = v[np.searchsorted(cum[c], lo, side="right")]
                x_hi = v[np.searchsorted(cum[c], hi, side="right")]
                vals.append(x_lo + (h - lo) * (x_hi - x_lo))
            out[k] = np.array(vals)
        out = {k: a.reshape(3, 1, 1) for k, a in out.items()}
        out["count"] = np.array([self.frames], dtype=np.int64)
        return out


def image_stats(frames: np.ndarray) -> Stats:
    """Stats of (k, H, W, 3) uint8 frames in 0..1 per channel, each of shape (3, 1, 1); ``count`` = k."""
    acc = ImageStatsAccumulator()
    for f in np.asarray(frames):
        acc.add(f)
    return acc.result()


def aggregate_stats(per_episode: list[dict[str, Stats]]) -> dict[str, Stats]:
    """Combine per-episode stats of the same features (see the module docstring)."""
    if not per_episode:
        return {}
    out: dict[str, Stats] = {}
    for key in per_episode[0]:
        eps = [e[key] for e in per_episode]
        w = np.array([float(np.asarray(e["count"]).reshape(-1)[0]) for e in eps])
        shape = np.asarray(eps[0]["mean"]).shape
        wb = w.reshape((-1,) + (1,) * len(shape))
        means = np.stack([np.asarray(e["mean"], dtype=np.float64) for e in eps])
        stds = np.stack([np.asarray(e["std"], dtype=np.float64) for e in eps])
        total = w.sum()
        mean = (wb * means).sum(axis=0) / total
        var = (wb * (stds**2 + (means - mean) ** 2)).sum(axis=0) / total
        agg: Stats = {
            "min": np.min(np.stack([np.asarray(e["min"], dtype=np.float64) for e in eps]), axis=0),
            "max": np.max(np.stack([np.asarray(e["max"], dtype=np.float64) for e in eps]), axis=0),
            "mean": mean,
            "std": np.sqrt(np.maximum(var, 0.0)),
            "count": np.array([int(total)], dtype=np.int64),
        }
        for k in QUANTILES:
            agg[k] = (wb * np.stack([np.asarray(e[k], dtype=np.float64) for e in eps])).sum(axis=0) / total
        out[key] = agg
    return out


def to_json(stats: dict[str, Stats]) -> dict[str, dict[str, Any]]:
    """Nested lists (JSON-ready) of ``{feature: {stat: array}}``; ValueError naming the feature if any is not
    finite (strict JSON has no NaN)."""
    for f, s in stats.items():
        for k, v in s.items():
            if not np.isfinite(np.asarray(v, dtype=np.float64)).all():
                raise ValueError(f"statistics {f}/{k} are not finite")
    return {f: {k: np.asarray(v).tolist() for k, v in s.items()} for f, s in stats.items()}


def from_json(stats: dict[str, dict[str, Any]]) -> dict[str, Stats]:
    """Inverse of :func:`to_json`."""
    return {f: {k: np.asarray(v) for k, v in s.items()} for f, s in stats.items()}
