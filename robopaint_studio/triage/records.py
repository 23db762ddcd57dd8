"""What the triage finds for one episode (:class:`EpisodeCheck`), and the names of its per-episode numbers."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..review import CheckFlag

__all__ = ["REPORT_NUMBERS", "EpisodeCheck", "Number"]

Number = float | int | bool | str | None

#: the per-episode numbers a report table shows, in order: (summary key, column heading, unit)
REPORT_NUMBERS: tuple[tuple[str, str, str], ...] = (
    ("physics_success", "success", ""),
    ("sim_contact_error_mean_mm", "contact error", "mm"),
    ("object_pos_dev_mean_mm", "object deviation mean", "mm"),
    ("object_pos_dev_max_mm", "object deviation max", "mm"),
    ("object_rot_dev_max_deg", "object rotation max", "deg"),
    ("object_final_pos_dev_mm", "final deviation", "mm"),
    ("sim_penetration_max_mm", "penetration max", "mm"),
    ("pad_contact_agreement", "pad agreement", ""),
    ("physics_drop_frame", "drop frame", ""),
    ("retarget_contact_error_mean_mm", "retarget contact error", "mm"),
    ("retarget_tip_pos_mean_mm", "fingertip error", "mm"),
    ("arm_unreachable_frames", "unreachable frames", ""),
    ("anomalies", "anomalies", ""),
    ("quality_flags", "quality flags", ""),
)


@dataclass
class EpisodeCheck:
    """One episode checked (or not: ``error``).

    ``episode``: its path relative to the checked folder (the review store's key); ``path``: absolute.
    ``status``: its review status when checked. ``summary``: the per-episode numbers by name (the physics
    check's :data:`~robopaint_studio.physics.result.SUMMARY_FIELDS` and ``physics_*`` texts, the retargeting's
    ``retarget_*``, ``arm_*``, counts and ``check_seconds``; NaN where not measured). ``flags``: the quality flags
    (:mod:`.quality`). ``anomalies``: what ``inspect`` lists, as text. ``notes``: what could not be measured and
    why. ``error``: why the episode could not be checked at all (the whole message); ``traceback``: for an
    unexpected failure, where it happened. ``task`` / ``objects``: from the file (untrusted text).
    ``worker_peak_rss_mb``: the peak resident memory of the process that checked it, so far. ``reused_from``:
    when the stored check reused instead of a new one was made (``--skip-unchanged``; None: checked now).
    """

    episode: str
    path: str
    status: str = "unreviewed"
    error: str | None = None
    traceback: str | None = None
    preset: str | None = None
    params_hash: str | None = None
    physics_hash: str | None = None
    summary: dict[str, Number] = field(default_factory=dict)
    flags: list[CheckFlag] = field(default_factory=list)
    anomalies: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0
    file_size: int | None = None
    file_mtime_ns: int | None = None
    task: str = ""
    objects: tuple[str, ...] = ()
    frames: int = 0
    worker_peak_rss_mb: float | None = None
    reused_from: str | None = None

    @property
    def outcome(self) -> str:
        """``checked`` or ``failed`` (could not be checked)."""
        return "failed" if self.error is not None else "checked"

    def number(self, key: str) -> float | None:
        """The summary number ``key`` as a float; None where missing, text or not finite."""
        value = self.summary.get(key)
        if isinstance(value, bool):
            return float(value)
        if not isinstance(value, int | float) or not math.isfinite(value):
            return None
        return float(value)

    @property
    def success(self) -> bool | None:
        """The physics verdict; None where the physics did not run."""
        value = self.summary.get("physics_success")
        return value if isinstance(value, bool) else None
