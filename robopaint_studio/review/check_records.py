"""What the review store keeps of an episode's automatic check (``robopaint-studio check``): the check's numbers
(:class:`CheckRecord`) and its per-frame quality flags (:class:`CheckFlag`), apart from the reviewers' own flags.

The numbers come in as a summary mapping (the triage's per-episode numbers, keyed by the names the physics
check and the retargeting give them); :data:`CHECK_COLUMNS` says which of them are columns a table sorts on.
"""

from __future__ import annotations

import json
import math
import sqlite3
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

__all__ = [
    "CHECK_COLUMNS",
    "MAX_CHECK_FLAGS",
    "MAX_DETAILS_CHARS",
    "SORTABLE_CHECK_COLUMNS",
    "CheckFlag",
    "CheckOutcome",
    "CheckRecord",
    "check_from_row",
    "column_values",
    "summary_json",
]

CheckOutcome = Literal["checked", "failed"]

#: sortable column -> the summary key it is filled from (NULL where the summary has no finite value)
CHECK_COLUMNS: dict[str, str] = {
    "success": "physics_success",
    "contact_error_mm": "sim_contact_error_mean_mm",
    "pos_dev_mean_mm": "object_pos_dev_mean_mm",
    "pos_dev_max_mm": "object_pos_dev_max_mm",
    "rot_dev_max_deg": "object_rot_dev_max_deg",
    "final_pos_dev_mm": "object_final_pos_dev_mm",
    "penetration_max_mm": "sim_penetration_max_mm",
    "pad_agreement": "pad_contact_agreement",
    "drop_frame": "physics_drop_frame",
    "retarget_contact_error_mm": "retarget_contact_error_mean_mm",
    "tip_pos_mean_mm": "retarget_tip_pos_mean_mm",
    "unreachable_frames": "arm_unreachable_frames",
    "anomalies": "anomalies",
    "seconds": "check_seconds",
}
#: every column :meth:`~.store.ReviewStore.checks` can order by
SORTABLE_CHECK_COLUMNS: tuple[str, ...] = (
    "episode", "outcome", *CHECK_COLUMNS, "quality_flags", "preset", "params_hash", "checked_at",
)  # fmt: skip
#: most quality flags kept per episode (a detector gone wild must not fill the store)
MAX_CHECK_FLAGS = 10_000
#: the longest ``details`` JSON kept per episode (characters)
MAX_DETAILS_CHARS = 1_000_000


class CheckFlag(NamedTuple):
    """One quality flag of a check: observation frames ``frame`` .. ``end_frame`` (inclusive, 0-based) of
    ``kind`` (e.g. ``wrist_jump``, ``stuck_pad``, ``drop``), with a ``detail`` for people."""

    frame: int
    kind: str
    detail: str
    end_frame: int


@dataclass(frozen=True)
class CheckRecord:
    """The last check of one episode. Numbers are None where not measured (a failed check, no physics).

    ``success``: the physics replay's verdict; ``contact_error_mm``: the paper's contact error in the simulation
    (mean, mm); ``pos_dev_*`` / ``rot_dev_max_deg`` / ``final_pos_dev_mm``: simulated vs recorded object pose;
    ``drop_frame``: first frame the simulated object fell away (None: never, or not simulated);
    ``retarget_contact_error_mm`` / ``tip_pos_mean_mm``: the retargeting's own errors; ``unreachable_frames``:
    frames the arm cannot reach; ``anomalies``: how many ``inspect`` lists; ``quality_flags``: how many flags;
    ``seconds``: the check's time; ``params_hash`` / ``preset``: the retargeting parameters checked;
    ``physics_hash``: the physics parameters'; ``file_size`` / ``file_mtime_ns``: the episode file when checked;
    ``checked_*``: who and when (UTC ISO 8601, epoch s); ``summary``: every number of the check (JSON-able);
    ``details``: what else it found, as text (JSON-able: lists of strings, the options it ran with).
    """

    episode: str
    outcome: CheckOutcome
    checked_by: str
    checked_at: str
    checked_epoch: float
    error: str | None = None
    success: bool | None = None
    contact_error_mm: float | None = None
    pos_dev_mean_mm: float | None = None
    pos_dev_max_mm: float | None = None
    rot_dev_max_deg: float | None = None
    final_pos_dev_mm: float | None = None
    penetration_max_mm: float | None = None
    pad_agreement: float | None = None
    drop_frame: int | None = None
    retarget_contact_error_mm: float | None = None
    tip_pos_mean_mm: float | None = None
    unreachable_frames: int | None = None
    anomalies: int | None = None
    quality_flags: int = 0
    seconds: float | None = None
    params_hash: str | None = None
    physics_hash: str | None = None
    preset: str | None = None
    file_size: int | None = None
    file_mtime_ns: int | None = None
    summary: dict[str, Any] = field(default_factory=dict)
    details: dict[str, Any] = field(default_factory=dict)


def _finite(value: object) -> object:
    """A JSON/SQL-safe value: NaN and infinities become None, numpy scalars plain Python."""
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def column_values(summary: Mapping[str, object]) -> dict[str, object]:
    """The sortable columns' values of ``summary`` (:data:`CHECK_COLUMNS`): None where missing or not finite;
    ``drop_frame`` None for the summary's "never dropped" (-1); ``success`` 0/1."""
    out: dict[str, object] = {}
    for column, key in CHECK_COLUMNS.items():
        value = _finite(summary.get(key))
        if isinstance(value, str):
            value = None  # a number column never holds text
        if column == "success" and value is not None:
            value = int(bool(value))
        if column == "drop_frame" and isinstance(value, int | float) and value < 0:
            value = None
        out[column] = value
    return out


def summary_json(summary: Mapping[str, object]) -> str:
    """``summary`` as strict JSON (NaN as null), keys sorted."""
    return json.dumps({str(k): _finite(v) for k, v in summary.items()}, sort_keys=True, allow_nan=False)


def check_from_row(row: sqlite3.Row) -> CheckRecord:
    """The :class:`CheckRecord` of a ``checks`` row."""
    values = {k: row[k] for k in row.keys()}  # noqa: SIM118 (a Row is not a mapping)
    values["summary"] = json.loads(values["summary"]) if values["summary"] else {}
    values["details"] = json.loads(values["details"]) if values["details"] else {}
    if values["success"] is not None:
        values["success"] = bool(values["success"])
    return CheckRecord(**values)
