"""The review workstation's data layer: review decisions (SQLite, beside the data) and per-episode sidecars,
and where they live (:class:`StateDir`: the data folder, or ``--state-dir``).

Names are imported on first use, so ``robopaint_studio.review.store`` stays light (no numpy / h5py).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .sidecar import EpisodeSidecar, SidecarError, SidecarView, check_intrinsics, check_rigid, sidecar_path_for
    from .state import ReadOnlyError, StateDir, StateDirError
    from .store import (
        STATUSES,
        Change,
        EpisodeReview,
        Flag,
        ReadOnlyStoreError,
        ReviewStore,
        ReviewStoreError,
        Status,
        episode_key,
        open_store,
        store_path,
    )

__all__ = [
    "STATUSES",
    "Change",
    "EpisodeReview",
    "EpisodeSidecar",
    "Flag",
    "ReadOnlyError",
    "ReadOnlyStoreError",
    "ReviewStore",
    "ReviewStoreError",
    "SidecarError",
    "SidecarView",
    "StateDir",
    "StateDirError",
    "Status",
    "check_intrinsics",
    "check_rigid",
    "episode_key",
    "open_store",
    "sidecar_path_for",
    "store_path",
]
_SIDECAR = {"EpisodeSidecar", "SidecarError", "SidecarView", "check_intrinsics", "check_rigid", "sidecar_path_for"}


_STATE = {"ReadOnlyError", "StateDir", "StateDirError"}


def __getattr__(name: str) -> Any:
    if name in _STATE:
        return getattr(importlib.import_module(".state", __name__), name)
    if name in _SIDECAR:
        return getattr(importlib.import_module(".sidecar", __name__), name)
    if name in __all__:
        return getattr(importlib.import_module(".store", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
