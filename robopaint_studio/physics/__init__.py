"""Physics check: replay a retargeted DexH13 with the episode's object in MuJoCo and measure whether the grasp
holds (object deviation, success, the paper's contact error, penetration, pad agreement).

    result = retarget_episode(episode)                 # robopaint_studio.retarget
    check = check_physics(episode, result)             # a PhysicsCheck
    check.success, check.summary()["sim_contact_error_mean_mm"]

Modules: :mod:`.params` (:class:`PhysicsParams`, from a preset's ``[physics]`` table), :mod:`.scene` (the
MuJoCo scene), :mod:`.replay` (stepping it along the episode), :mod:`.measures` (the measures and the success
rule), :mod:`.result` (:class:`PhysicsCheck`), :mod:`.check` (:func:`check_physics`, the one entry point).
Object meshes' convex pieces: :mod:`robopaint_studio.models.convex_pieces`.
"""

from __future__ import annotations

from .check import attach_physics, check_physics, manipulated_hand
from .errors import PhysicsCancelled, PhysicsInputError
from .measures import (
    PENETRATION_SPIKE_MM,
    Verdict,
    contact_error,
    failure_frames,
    judge,
    object_deviation,
    pad_agreement,
    penetration_depth,
)
from .params import PhysicsParams, physics_params_for_preset
from .replay import FrameContacts, Replay, replay
from .result import SUMMARY_FIELDS, PhysicsCheck
from .scene import PhysicsScene, coupling_polynomial

__all__ = [
    "PENETRATION_SPIKE_MM",
    "SUMMARY_FIELDS",
    "FrameContacts",
    "PhysicsCancelled",
    "PhysicsCheck",
    "PhysicsInputError",
    "PhysicsParams",
    "PhysicsScene",
    "Replay",
    "Verdict",
    "attach_physics",
    "check_physics",
    "contact_error",
    "failure_frames",
    "coupling_polynomial",
    "judge",
    "manipulated_hand",
    "object_deviation",
    "pad_agreement",
    "penetration_depth",
    "physics_params_for_preset",
    "replay",
]
