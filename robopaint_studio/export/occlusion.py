"""How much the arm hides of the hand and the objects in each painted view of an export, measured before the
episode is written (:func:`~robopaint_studio.render.occlusion.measure_occlusion`, every :data:`OCCLUSION_STRIDE`-th
frame): the manifest's per-view record (:func:`occlusion_record`) and the report's warnings
(:func:`occlusion_warnings`); with ``refuse_occluded`` an episode with flagged frames is refused
(:class:`OccludedEpisode`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..render.occlusion import OcclusionReport, flag_frames

__all__ = ["OCCLUSION_STRIDE", "OccludedEpisode", "occlusion_record", "occlusion_warnings"]

#: occlusion is measured every this many frames: at 30 fps 10 Hz, enough to catch the arm passing in front of the
#: hand, and at 5-7 ms a view and frame (two 160 px draws, CPU GL) about 0.3 s for the 5 s sample's view and 2 s
#: per view of a 30 s episode, beside the ~11 s a warm export of two such views takes (every frame: three times)
OCCLUSION_STRIDE = 3


class OccludedEpisode(Exception):
    """An episode refused by ``refuse_occluded``: the arm hides too much of the hand or an object in a view."""


def _finite(x: np.ndarray, how: Callable[[np.ndarray], Any]) -> float | None:
    """``how`` of the finite values of ``x`` rounded to 4 decimals (the manifest's JSON stays stable and short),
    None when there are none (never in view)."""
    x = x[np.isfinite(x)]
    return round(float(how(x)), 4) if len(x) else None


def occlusion_record(report: OcclusionReport, threshold: float, *, stride: int) -> dict[str, dict[str, Any]]:
    """The manifest's per-view occlusion record of ``report`` (see :mod:`.manifest`): hidden fractions and the
    frames over ``threshold`` (hand or an object) in that view."""
    out: dict[str, dict[str, Any]] = {}
    for k, name in enumerate(report.view_names):
        one = dataclasses.replace(report, view_names=(name,), hand_hidden=report.hand_hidden[k : k + 1],
                                  object_hidden=report.object_hidden[k : k + 1])  # fmt: skip
        hand, obj = report.hand_hidden[k], report.object_hidden[k]
        out[name] = {
            "hand_hidden_mean": _finite(hand, np.mean),
            "hand_hidden_max": _finite(hand, np.max),
            "object_hidden_max": _finite(obj, np.max),
            "flagged_frames": [int(f) for f in flag_frames(one, threshold)],
            "measured_frames": len(report.frames),
            "threshold": float(threshold),
            "stride": int(stride),
        }
    return out


def _runs(frames: Sequence[int], stride: int) -> str:
    """Frames measured every ``stride``-th as runs: ``40-52, 70``."""
    runs: list[list[int]] = []
    for f in frames:
        if runs and f - runs[-1][1] <= stride:
            runs[-1][1] = f
        else:
            runs.append([f, f])
    return ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in runs)


def occlusion_warnings(record: dict[str, dict[str, Any]]) -> list[str]:
    """One line per view of an :func:`occlusion_record` with flagged frames, e.g. ``"RGB_Camera0: the arm hides
    > 30 % of the hand or an object in 5 of 50 frames measured (every 3rd): 40-52"``."""
    out = []
    for name, r in record.items():
        flagged = r.get("flagged_frames") or []
        if not flagged:
            continue
        stride = int(r.get("stride", 1))
        every = "every frame" if stride == 1 else f"every {_ordinal(stride)}"
        of = f" of {r['measured_frames']}" if "measured_frames" in r else ""
        out.append(f"{name}: the arm hides > {100 * float(r['threshold']):g} % of the hand or an object in "
                   f"{len(flagged)}{of} frames measured ({every}): {_runs(flagged, stride)}")  # fmt: skip
    return out


def _ordinal(n: int) -> str:
    return f"{n}{'th' if 10 <= n % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(n % 10, 'th')}"
