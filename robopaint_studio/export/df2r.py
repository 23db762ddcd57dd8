"""The DF-2R side of an export: what is written into the file beside the retargeting (the review record), and
the parameter hash of a file already there (a re-run keeps it unless its hash differs)."""

from __future__ import annotations

import json
from pathlib import Path

import h5py

from ..review.records import EpisodeReview

__all__ = ["df2r_params_hash", "review_record_json"]


def review_record_json(review: EpisodeReview) -> str:
    """The ``review_record`` attribute of an exported DF-2R file: the episode's review, as JSON."""
    return json.dumps(
        {
            "status": review.status,
            "tags": sorted(review.tags),
            "notes": review.notes,
            "flags": [{"frame": f.frame, "label": f.label, "note": f.note} for f in review.flags],
            "updated_by": review.updated_by,
            "updated_at": review.updated_at,
            "decided_by": review.status_by,
            "decided_at": review.status_at,
            "params_hash": review.status_params_hash,
            "preset": review.status_preset,
        },
        ensure_ascii=False,
    )


def df2r_params_hash(path: Path) -> str | None:
    """The parameter hash of an existing DF-2R file, None when it cannot be read (it is then rewritten)."""
    try:
        with h5py.File(path, "r") as f:
            value = f.attrs.get("retarget_params_hash")
            if value is None:
                for item in f.values():
                    value = item.attrs.get("retarget_params_hash") if hasattr(item, "attrs") else None
                    if value is not None:
                        break
    except OSError:
        return None
    return None if value is None else str(value)
