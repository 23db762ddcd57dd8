"""An episode's last check reused instead of redone (``check --skip-unchanged``): when the file is the same (size
and modification time), the retargeting and physics parameters it would be checked with have the same hashes,
and this program's version and the check's options are those it was made with.

What is stored besides the numbers and the flags (:func:`check_details`: anomalies, notes, the task and objects,
the options) comes back with it, so its report row is the one it had. A change to the code without a new
version number is not seen: check again without the option after updating.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .. import __version__
from ..physics import PhysicsInputError, physics_params_for_preset
from ..retarget import RetargetInputError, resolve_params
from ..review import ReviewStore
from .episode_check import CheckOptions
from .records import EpisodeCheck

__all__ = ["check_details", "reusable_check"]


def check_details(check: EpisodeCheck, options: CheckOptions) -> dict[str, Any]:
    """What the store keeps of ``check`` besides its numbers and flags (JSON-able)."""
    return {
        "anomalies": check.anomalies[:500], "notes": check.notes[:500], "task": check.task[:2000],
        "objects": list(check.objects)[:100], "frames": check.frames, "traceback": check.traceback,
        "version": __version__, "arm": options.arm, "check_video": options.check_video,
    }  # fmt: skip


def _expected_hashes(objects: tuple[str, ...]) -> tuple[str, str] | None:
    """(retargeting, physics) parameter hashes a check of an episode with ``objects`` would use."""
    try:
        params, preset = resolve_params(list(objects))
    except RetargetInputError:
        return None
    try:
        physics = physics_params_for_preset(preset, unknown_ok=True)  # what check_physics will use
    except PhysicsInputError:  # a bad [physics] table: the check will fail on it, nothing to reuse
        return None
    return params.hash(), physics.hash()


def reusable_check(store: ReviewStore, *, key: str, path: Path, size: int, mtime_ns: int, objects: tuple[str, ...],
                   status: str, options: CheckOptions) -> EpisodeCheck | None:  # fmt: skip
    """The stored check of episode ``key`` as an :class:`EpisodeCheck` when nothing it depends on changed (see
    the module docstring), else None. A failed check, or one without physics, is never reused."""
    record = store.check(key)
    if record is None or record.outcome != "checked" or record.physics_hash is None:
        return None
    details = record.details
    if (record.file_size, record.file_mtime_ns) != (size, mtime_ns) or details.get("version") != __version__:
        return None
    if (details.get("arm"), details.get("check_video")) != (options.arm, options.check_video):
        return None
    if _expected_hashes(objects) != (record.params_hash, record.physics_hash):
        return None
    return EpisodeCheck(
        episode=key, path=str(path), status=status, preset=record.preset, params_hash=record.params_hash,
        physics_hash=record.physics_hash, summary=dict(record.summary), flags=store.check_flags(key),
        anomalies=list(details.get("anomalies", [])), notes=list(details.get("notes", [])),
        seconds=record.seconds or 0.0, file_size=size, file_mtime_ns=mtime_ns, task=str(details.get("task", "")),
        objects=tuple(details.get("objects", ())), frames=int(details.get("frames", 0)),
        reused_from=record.checked_at,
    )  # fmt: skip
