"""The review workstation's data layer: review decisions (SQLite, beside the data) and per-episode sidecars.

Names are imported on first use, so ``robopaint_studio.review.store`` stays light (no numpy / h5py).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .sidecar import EpisodeSidecar, SidecarError, VirtualView, check_intrinsics, check_rigid, sidecar_path_for
    from .store import (
        STATUSES,
        Change,
        EpisodeReview,
        Flag,
        ReviewStore,
        ReviewStoreError,
        Status,
        episode_key,
        store_path,
    )

__all__ = [
    "STATUSES",
    "Change",
    "EpisodeReview",
    "EpisodeSidecar",
    "Flag",
    "ReviewStore",
    "ReviewStoreError",
    "SidecarError",
    "Status",
    "VirtualView",
    "check_intrinsics",
    "check_rigid",
    "episode_key",
    "sidecar_path_for",
    "store_path",
]
_SIDECAR = {"EpisodeSidecar", "SidecarError", "VirtualView", "check_intrinsics", "check_rigid", "sidecar_path_for"}


def __getattr__(name: str) -> Any:
    if name in _SIDECAR:
        return getattr(importlib.import_module(".sidecar", __name__), name)
    if name in __all__:
        return getattr(importlib.import_module(".store", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
