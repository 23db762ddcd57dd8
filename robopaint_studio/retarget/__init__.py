"""Dex-Tactile retargeting: glove episode -> DexH13 robot hand.

Layers, bottom up: :mod:`.params` (every weight), :mod:`.kernels` (THE objective, its maths documented
there), :mod:`.problem` (one hand's models and per-episode inputs), :mod:`.frame_solver` (one frame:
Levenberg-Marquardt), :mod:`.episode_solver` (every frame in order), :mod:`.jobs` (the GUI's session:
caching, background threads), :mod:`.evaluate` (tactile synthesis + metrics), :mod:`.pipeline` (a whole
episode to DF-2R). Beside them: :mod:`.correspondence` (and the vendor's map, :mod:`.vendor_correspondence`),
:mod:`.keypoints`, :mod:`.tactile`, :mod:`.metrics`, :mod:`.presets`. Internals of the per-frame solve:
:mod:`.solve_plan` (its constants), :mod:`.lm_step` (one compiled step).
"""

from .correspondence import Correspondence, build_default_correspondence
from .episode_solver import EpisodeSolution, solve_episode
from .errors import RetargetCancelled, RetargetInputError
from .evaluate import FrameErrors, HandResult, evaluate_hand, frame_errors, known_object_sdfs, penetration
from .frame_solver import FrameSolution, FrameSolver, ObjectiveEvaluation, prior_target, solve_frame
from .jobs import SIDES, RetargetSession, SolutionCache, SolveHandle, UrdfPaths, usable_sides
from .params import COUPLING_MODES, RetargetParams, describe, wrist_offset_matrix
from .pipeline import (
    METRICS_GROUP,
    TOOL_NAME,
    RetargetResult,
    df2r_path_for,
    resolve_params,
    retarget_episode,
    write_df2r,
)
from .presets import list_presets, load_preset, load_preset_physics, preset_for_object, save_preset
from .problem import EpisodeInputs, FrameInputs, RetargetProblem, pair_weights
from .tactile import CONTACT_THRESHOLD

__all__ = [
    "CONTACT_THRESHOLD",
    "COUPLING_MODES",
    "METRICS_GROUP",
    "SIDES",
    "TOOL_NAME",
    "Correspondence",
    "EpisodeInputs",
    "EpisodeSolution",
    "FrameErrors",
    "FrameInputs",
    "FrameSolution",
    "FrameSolver",
    "HandResult",
    "ObjectiveEvaluation",
    "RetargetCancelled",
    "RetargetInputError",
    "RetargetParams",
    "RetargetProblem",
    "RetargetResult",
    "RetargetSession",
    "SolutionCache",
    "SolveHandle",
    "UrdfPaths",
    "build_default_correspondence",
    "describe",
    "df2r_path_for",
    "evaluate_hand",
    "frame_errors",
    "known_object_sdfs",
    "list_presets",
    "load_preset",
    "pair_weights",
    "penetration",
    "preset_for_object",
    "prior_target",
    "resolve_params",
    "retarget_episode",
    "load_preset_physics",
    "save_preset",
    "solve_episode",
    "solve_frame",
    "usable_sides",
    "write_df2r",
    "wrist_offset_matrix",
]
