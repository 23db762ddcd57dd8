"""The review workstation's data layer: review decisions (SQLite, beside the data) and per-episode sidecars,
and where they live (:class:`StateDir`: the data folder, or ``--state-dir``).

The review store's parts: :mod:`.store` (:class:`ReviewStore`, the API), :mod:`.records` (what it holds),
:mod:`.limits` (what it accepts), :mod:`.history` (the append-only audit history), :mod:`.schema`,
:mod:`.database` (opening the file with SQLite), :mod:`.connection` (one connection per process and file).

Names are imported on first use, so ``robopaint_studio.review.store`` stays light (no numpy / h5py).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy_exports import lazy_getattr, module_of_names

if TYPE_CHECKING:
    from .check_records import CHECK_COLUMNS, SORTABLE_CHECK_COLUMNS, CheckFlag, CheckRecord
    from .history import HISTORY_LIMIT_BYTES, HISTORY_LIMIT_ROWS
    from .limits import MAX_TAGS, TEXT_LIMITS
    from .records import STATUSES, Action, Change, ChangeValue, EpisodeReview, Flag, Status, episode_key
    from .schema import SCHEMA_VERSION
    from .sidecar import EpisodeSidecar, SidecarError, SidecarView, check_intrinsics, check_rigid, sidecar_path_for
    from .state import (
        READ_ONLY_ERRNOS,
        SIDECAR_SUFFIX,
        STORE_DIR,
        STORE_NAME,
        ReadOnlyError,
        StateDir,
        StateDirError,
        is_read_only_error,
        sidecar_name,
    )
    from .store import ReviewStore, open_store, store_path
    from .store_errors import ReadOnlyStoreError, ReviewStoreError, read_only_message

__all__ = [
    "CHECK_COLUMNS",
    "SORTABLE_CHECK_COLUMNS",
    "CheckFlag",
    "CheckRecord",
    "HISTORY_LIMIT_BYTES",
    "HISTORY_LIMIT_ROWS",
    "MAX_TAGS",
    "READ_ONLY_ERRNOS",
    "SCHEMA_VERSION",
    "SIDECAR_SUFFIX",
    "STATUSES",
    "STORE_DIR",
    "STORE_NAME",
    "TEXT_LIMITS",
    "Action",
    "Change",
    "ChangeValue",
    "EpisodeReview",
    "EpisodeSidecar",
    "Flag",
    "ReadOnlyError",
    "ReadOnlyStoreError",
    "ReviewStore",
    "ReviewStoreError",
    "SidecarError",
    "StateDir",
    "StateDirError",
    "Status",
    "SidecarView",
    "check_intrinsics",
    "check_rigid",
    "episode_key",
    "is_read_only_error",
    "open_store",
    "read_only_message",
    "sidecar_name",
    "sidecar_path_for",
    "store_path",
]
#: the names of each module
_NAMES_BY_MODULE: dict[str, tuple[str, ...]] = {
    ".check_records": ("CHECK_COLUMNS", "SORTABLE_CHECK_COLUMNS", "CheckFlag", "CheckRecord"),
    ".history": ("HISTORY_LIMIT_BYTES", "HISTORY_LIMIT_ROWS"),
    ".limits": ("MAX_TAGS", "TEXT_LIMITS"),
    ".records": ("STATUSES", "Action", "Change", "ChangeValue", "EpisodeReview", "Flag", "Status", "episode_key"),
    ".schema": ("SCHEMA_VERSION",),
    ".sidecar": (
        "EpisodeSidecar",
        "SidecarError",
        "SidecarView",
        "check_intrinsics",
        "check_rigid",
        "sidecar_path_for",
    ),
    ".state": (
        "READ_ONLY_ERRNOS",
        "SIDECAR_SUFFIX",
        "STORE_DIR",
        "STORE_NAME",
        "ReadOnlyError",
        "StateDir",
        "StateDirError",
        "is_read_only_error",
        "sidecar_name",
    ),
    ".store": ("ReviewStore", "open_store", "store_path"),
    ".store_errors": ("ReadOnlyStoreError", "ReviewStoreError", "read_only_message"),
}
_MODULES = module_of_names(_NAMES_BY_MODULE)


__getattr__ = lazy_getattr(__name__, _MODULES)
