"""What a physics check finds: per-frame measures and the episode verdict (:class:`PhysicsCheck`).

Units in names: ``_mm``, ``_deg``; frames are observation frames of the episode (0-based). Where a frame has
nothing to measure (no glove contact, no valid recorded object pose) the value is NaN.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["PhysicsCheck", "SUMMARY_FIELDS"]

#: The per-episode numbers, in the order tables show them (DF-2R ``metrics``, manifests, the review store).
SUMMARY_FIELDS: tuple[str, ...] = (
    "physics_success",
    "physics_drop_frame",
    "object_pos_dev_mean_mm",
    "object_pos_dev_max_mm",
    "object_rot_dev_max_deg",
    "object_final_pos_dev_mm",
    "sim_contact_error_mean_mm",
    "sim_penetration_max_mm",
    "sim_penetration_mean_mm",
    "pad_contact_agreement",
    "glove_contact_frames",
)


@dataclass
class PhysicsCheck:
    """The physics replay of one hand with one object.

    Per frame (n = the episode's frames): ``object_pos_dev_mm`` / ``object_rot_dev_deg`` simulated vs recorded
    object pose; ``contact_error_mm`` the paper's contact error (mean over the glove's in-contact taxels of the
    distance from their NN_Dex DexH13 taxel to the nearest simulated hand-object contact point; NaN without
    glove contact or without any simulated contact); ``penetration_mm`` deepest hand-object penetration in the
    simulation (0 without contact); ``sim_contact`` (n,) bool, any hand-object contact; ``pad_agreement`` (n,)
    fraction of the glove's in-contact pads whose DexH13 pad touches the object in the simulation (NaN without
    glove contact); ``T_world_obj_sim`` (n, 4, 4) the simulated object pose (the ghost).

    ``success``: :func:`~robopaint_studio.physics.measures.judge` (the rule is documented there); ``reason``
    says why not; ``drop_frame``: the first frame the object fell away from the hand, or None.
    """

    side: str
    object_name: str
    n_frames: int
    object_pos_dev_mm: np.ndarray
    object_rot_dev_deg: np.ndarray
    contact_error_mm: np.ndarray
    penetration_mm: np.ndarray
    sim_contact: np.ndarray
    pad_agreement: np.ndarray
    T_world_obj_sim: np.ndarray
    success: bool
    reason: str
    drop_frame: int | None
    params_hash: str = ""
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    def summary(self) -> dict[str, float | int | bool | str]:
        """The per-episode numbers (:data:`SUMMARY_FIELDS`, plus ``physics_object`` / ``physics_side`` /
        ``physics_reason``); NaN where nothing was measured, ``physics_drop_frame`` -1 when it never dropped."""
        glove_contact = np.isfinite(self.pad_agreement)
        return {
            "physics_success": bool(self.success),
            "physics_drop_frame": -1 if self.drop_frame is None else int(self.drop_frame),
            "object_pos_dev_mean_mm": _nanmean(self.object_pos_dev_mm),
            "object_pos_dev_max_mm": _nanmax(self.object_pos_dev_mm),
            "object_rot_dev_max_deg": _nanmax(self.object_rot_dev_deg),
            "object_final_pos_dev_mm": _last_finite(self.object_pos_dev_mm),
            "sim_contact_error_mean_mm": _nanmean(self.contact_error_mm),
            "sim_penetration_max_mm": _nanmax(self.penetration_mm),
            "sim_penetration_mean_mm": _nanmean(self.penetration_mm[self.sim_contact]),
            "pad_contact_agreement": _nanmean(self.pad_agreement),
            "glove_contact_frames": int(glove_contact.sum()),
            "physics_object": self.object_name,
            "physics_side": self.side,
            "physics_reason": self.reason,
        }

    def json_summary(self) -> dict[str, float | int | bool | str | None]:
        """:meth:`summary` with ``physics_params_hash``, NaN written as None (valid JSON: manifests, reports)."""
        out: dict[str, float | int | bool | str | None] = {**self.summary(), "physics_params_hash": self.params_hash}
        return {k: None if isinstance(v, float) and not np.isfinite(v) else v for k, v in out.items()}

    def summary_line(self) -> str:
        """One line for people: the verdict, then the numbers."""
        s = self.summary()
        verdict = "holds (success)" if self.success else f"FAILED: {self.reason}"
        return (
            f"physics check ({self.side} hand, {self.object_name}): {verdict}; contact error "
            f"{s['sim_contact_error_mean_mm']:.1f} mm, object deviation max {s['object_pos_dev_max_mm']:.1f} mm / "
            f"final {s['object_final_pos_dev_mm']:.1f} mm, penetration max {s['sim_penetration_max_mm']:.1f} mm, "
            f"pad agreement {s['pad_contact_agreement']:.0%}"
        )

    def frame_arrays(self) -> dict[str, np.ndarray]:
        """Per-frame arrays by name (prefixed ``physics_``, as DF-2R ``metrics`` stores them)."""
        return {
            "physics_object_pos_dev_mm": self.object_pos_dev_mm,
            "physics_object_rot_dev_deg": self.object_rot_dev_deg,
            "physics_contact_error_mm": self.contact_error_mm,
            "physics_penetration_mm": self.penetration_mm,
            "physics_sim_contact": self.sim_contact.astype(np.uint8),
            "physics_pad_agreement": self.pad_agreement,
        }


def _nanmean(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(x.mean()) if len(x) else float("nan")


def _nanmax(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(x.max()) if len(x) else float("nan")


def _last_finite(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=np.float64)
    idx = np.flatnonzero(np.isfinite(x))
    return float(x[idx[-1]]) if len(idx) else float("nan")
