"""Retarget a whole DF-2 episode to the DexH13 and write it as DF-2R (``*_dh13.hdf5``).

    result = retarget_episode(episode, preset="bottle")          # both hands, solved + evaluated
    write_df2r(result, episode, "episode_..._dh13.hdf5")        # atomic (temporary name, then rename)

Per hand and frame the result holds the DexH13 joints ``q`` (n, 16), the robot wrist ``T_world_wrist``
(n, 4, 4) (the DexH13 palm is at ``T_world_wrist @ base_tf_rel_wrist``, the transform the glove uses), the
synthesised DexH13 tactile rows (n, 3750) in the ``30 + 3N`` layout, the solver's per-term losses, and the
metrics per frame and per episode (:mod:`~robopaint_studio.retarget.evaluate`). The file itself is written
by :mod:`robopaint_studio.episode.df2r_writer`; this module adds the provenance.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robopaint_studio import __version__
from robopaint_studio.episode.df2r_writer import METRICS_GROUP, RobotHandRecord, write_df2r_file
from robopaint_studio.episode.errors import EpisodeError
from robopaint_studio.models.frames import T_WRIST_BASE
from robopaint_studio.retarget.episode_solver import CancelFlag
from robopaint_studio.retarget.errors import RetargetCancelled, RetargetInputError
from robopaint_studio.retarget.evaluate import (
    ROBOT_MODEL,
    HandResult,
    Sdf,
    evaluate_hand,
    known_object_sdfs,
    object_tracks,
)
from robopaint_studio.retarget.jobs import RetargetSession, UrdfPaths, usable_sides
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.presets import load_preset, preset_for_object
from robopaint_studio.retarget.tactile import CONTACT_THRESHOLD

if TYPE_CHECKING:
    from robopaint_studio.episode import Episode

__all__ = [
    "METRICS_GROUP",
    "TOOL_NAME",
    "RetargetCancelled",
    "RetargetInputError",
    "RetargetResult",
    "StageProgress",
    "df2r_path_for",
    "make_session",
    "resolve_params",
    "retarget_episode",
    "write_df2r",
]

TOOL_NAME = "robopaint_studio"

#: ``progress(stage, done, total)``
StageProgress = Callable[[str, int, int], object]


def df2r_path_for(episode_path: str | Path, model: str = "dh13") -> Path:
    """``…_glove.hdf5`` -> ``…_{model}.hdf5`` beside it (the DF-2R naming)."""
    p = Path(episode_path)
    stem = p.name.removesuffix(".hdf5").removesuffix(".h5").removesuffix("_glove")
    return p.with_name(f"{stem}_{model}.hdf5")


@dataclass
class RetargetResult:
    """A retargeted episode: ``hands`` by side, the parameters used and where they came from."""

    source: Path
    n_frames: int
    params: RetargetParams
    preset: str
    hands: dict[str, HandResult]
    hand_urdf: str | None = None
    glove_urdf: str | None = None
    seconds: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    #: measures made after the retargeting, by side: per-frame arrays (n,) and per-episode values, written into
    #: that hand's DF-2R ``metrics`` beside the retargeting's own (a physics check's, for one)
    extra_frame_metrics: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    extra_summary: dict[str, dict[str, object]] = field(default_factory=dict)

    @property
    def params_hash(self) -> str:
        return self.params.hash()

    def add_hand_metrics(
        self, side: str, *, frame_metrics: Mapping[str, np.ndarray], summary: Mapping[str, object]
    ) -> None:
        """Record measures of hand ``side`` made after the retargeting (see :attr:`extra_frame_metrics`)."""
        if side not in self.hands:
            raise KeyError(f"no retargeted {side} hand")
        for name, a in frame_metrics.items():
            if np.shape(a) != (self.n_frames,):
                raise ValueError(f"{name}: expected ({self.n_frames},) per-frame values, got {np.shape(a)}")
        self.extra_frame_metrics.setdefault(side, {}).update(frame_metrics)
        self.extra_summary.setdefault(side, {}).update(summary)

    def summary_lines(self) -> list[str]:
        """The per-episode metrics, one line per hand and measure, for people."""
        lines = [f"retargeted {self.n_frames} frames with preset {self.preset!r} (parameters {self.params_hash})"]
        for side, h in self.hands.items():
            m = h.metrics
            lines += [
                f"{side} hand:",
                f"  fingertip position error  mean {m.tip_pos_mean_mm:.2f} mm, p95 {m.tip_pos_p95_mm:.2f} mm, "
                f"max {m.tip_pos_max_mm:.2f} mm",
                f"  fingertip direction error mean {m.tip_dir_mean_deg:.2f} deg, p95 {m.tip_dir_p95_deg:.2f} deg",
                "  tactile contact error     "
                + (
                    f"mean {m.contact_error_mean_mm:.2f} mm, p95 {m.contact_error_p95_mm:.2f} mm over "
                    f"{m.contact_frames} contact frames"
                    if m.contact_frames
                    else "no contact frames"
                ),
                f"  joints at limits          mean {m.joints_at_limits_mean:.2f}, max {m.joints_at_limits_max:.0f}",
                f"  coupling violation        mean {m.coupling_violation_mean_rad:.4f} rad, "
                f"max {m.coupling_violation_max_rad:.4f} rad",
                "  penetration               "
                + (
                    f"mean {m.penetration_mean_mm:.2f} mm, p95 {m.penetration_p95_mm:.2f} mm, "
                    f"max {m.penetration_max_mm:.2f} mm ({h.penetration})"
                    if not h.penetration.startswith("not computed")
                    else h.penetration
                ),
                f"  solver                    mean {h.iterations.mean():.2f} iterations/frame, "
                f"{h.converged.mean():.0%} converged",
            ]
        timing = ", ".join(f"{k} {v:.2f} s" for k, v in self.seconds.items())
        if timing:
            lines.append(f"time: {timing}")
        return lines


# ---------------------------------------------------------------------------------------------------------------


def resolve_params(
    objects: Iterable[str], *, preset: str | None = None, overrides: Iterable[str] = ()
) -> tuple[RetargetParams, str]:
    """``(params, preset name)``: preset ``preset`` (else the one named like one of ``objects``, else
    "default") with ``--set key=value`` ``overrides`` applied. :class:`RetargetInputError` when bad."""
    name = preset if preset is not None else preset_for_object(list(objects))
    try:
        params = load_preset(name)
    except KeyError as exc:
        raise RetargetInputError(str(exc.args[0]) if exc.args else str(exc)) from None
    except ValueError as exc:
        raise RetargetInputError(str(exc)) from None
    overrides = list(overrides)
    if overrides:
        try:
            params = params.with_overrides(overrides)
        except ValueError as exc:
            msg = str(exc)
            raise RetargetInputError(msg if msg.startswith("--set") else f"--set: {msg}") from None
    return params, name


def retarget_episode(
    episode: Episode,
    *,
    params: RetargetParams | None = None,
    preset: str | None = None,
    hand_urdf: UrdfPaths = None,
    glove_urdf: UrdfPaths = None,
    progress: StageProgress | None = None,
    cancel: CancelFlag | None = None,
    session: RetargetSession | None = None,
    object_sdfs: Mapping[str, Sdf] | None = None,
) -> RetargetResult:
    """Retarget every hand of an open DF-2 ``episode`` (each side its own problem) to the DexH13.

    ``params`` win over ``preset``; with neither, the preset named like one of the episode's objects (else
    "default"). ``progress(stage, done, total)``; ``cancel`` (Event or callable) polled every frame:
    :class:`RetargetCancelled` when set. ``session``: reuse a :class:`RetargetSession`'s precompute and cache
    (its models win over ``hand_urdf`` / ``glove_urdf``). ``object_sdfs``: extra ``{object name: sdf}`` for
    penetration (beside :func:`known_object_sdfs`).
    """
    t0 = time.perf_counter()
    seconds: dict[str, float] = {}
    if params is None:
        params, preset = resolve_params([o.name for o in episode.objects], preset=preset)
    elif preset is None:
        preset = "custom"
    if session is None:
        if progress is not None:
            progress("precompute", 0, 1)
        session = make_session(episode, hand_urdf, glove_urdf)
        if progress is not None:
            progress("precompute", 1, 1)
    seconds["precompute"] = time.perf_counter() - t0

    t1 = time.perf_counter()
    per_side = None if progress is None else (lambda side, i, n: progress(f"solve {side} hand", i, n))
    sols = session.solve_episode(params, cancel=cancel, progress_per_side=per_side)
    if len(sols) < len(session.sides) or any(s.cancelled for s in sols.values()):
        raise RetargetCancelled("retargeting cancelled")
    seconds["solve"] = time.perf_counter() - t1

    t2 = time.perf_counter()
    sdfs = known_object_sdfs()
    sdfs.update(object_sdfs or {})
    objects = object_tracks(episode)
    hands = {}
    for side in session.sides:
        if progress is not None:
            progress(f"tactile + metrics {side} hand", 0, 1)
        hands[side] = evaluate_hand(session, side, sols[side], params, objects=objects, sdfs=sdfs)
        if progress is not None:
            progress(f"tactile + metrics {side} hand", 1, 1)
    seconds["tactile+metrics"] = time.perf_counter() - t2
    notes = [f"no usable {s} hand in the episode: not retargeted" for s in ("right", "left") if s not in hands]
    return RetargetResult(
        source=Path(episode.path),
        n_frames=episode.n_frames,
        params=params,
        preset=str(preset),
        hands=hands,
        hand_urdf=session.hand_urdf,
        glove_urdf=session.glove_urdf,
        seconds=seconds,
        notes=notes,
    )


def make_session(episode: Episode, hand_urdf: UrdfPaths, glove_urdf: UrdfPaths) -> RetargetSession:
    """A :class:`RetargetSession` on ``episode``, with the ways it can fail on bad input turned into one-line
    errors (:class:`EpisodeError`, :class:`RetargetInputError`)."""
    if not usable_sides(episode):
        raise EpisodeError(
            episode.label,
            episode.layout.observation + "/{righthand,lefthand}",
            "a hand with joints/data and handpose/data",
        )
    try:
        return RetargetSession(episode, hand_urdf=hand_urdf, glove_urdf=glove_urdf)
    except KeyError as exc:  # glove joints missing by name
        raise EpisodeError(
            episode.label,
            episode.layout.observation + "/*hand/joints/data",
            "the glove's joints by name",
            found=str(exc.args[0]) if exc.args else str(exc),
        ) from None
    except (ValueError, RuntimeError, OSError, SyntaxError) as exc:
        if hand_urdf is None and glove_urdf is None:
            raise
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RetargetInputError(f"cannot load the hand models ({first})") from None


# ---------------------------------------------------------------------------------------------------------------
# DF-2R


def _same_file(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


def _json_attr(value: object) -> str:
    return json.dumps(value, sort_keys=True, ensure_ascii=False)


def write_df2r(
    result: RetargetResult,
    episode: Episode,
    out_path: str | Path,
    *,
    link_cameras: bool = False,
    progress: StageProgress | None = None,
    extra_attrs: Mapping[str, str] | None = None,
) -> Path:
    """Write ``result`` as a DF-2R file: the source episode's tree with the hands replaced by the DexH13 (see
    :mod:`robopaint_studio.episode.df2r_writer` for what is copied, linked and written). Root attributes
    record the provenance (tool, parameters and their hash, preset, models); ``extra_attrs``: more root
    attributes (e.g. the export's ``review_record`` JSON). Atomic. :class:`RetargetInputError` when
    ``out_path`` is the episode itself."""
    src_path = Path(episode.path)
    out_path = Path(out_path)
    if _same_file(src_path, out_path):
        raise RetargetInputError(f"{out_path}: the output would overwrite the input episode")
    models = {side: h.description for side, h in result.hands.items()}
    attrs = {
        "format": "DF-2R",
        "retarget_tool": TOOL_NAME,
        "retarget_tool_version": __version__,
        "retarget_time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "retarget_source": src_path.name,
        "retarget_source_path": str(src_path.resolve()),
        "retarget_robot_model": ROBOT_MODEL,
        "retarget_hand_models": _json_attr(models),
        "retarget_glove_models": _json_attr({s: h.source_description for s, h in result.hands.items()}),
        "retarget_hand_urdf": result.hand_urdf or "bundled",
        "retarget_glove_urdf": result.glove_urdf or "bundled",
        "retarget_params": result.params.canonical_json(),
        "retarget_params_hash": result.params_hash,
        "retarget_preset": result.preset,
        "retarget_cameras": "external links" if link_cameras else "copied",
        **(extra_attrs or {}),
    }
    records = []
    for side, h in result.hands.items():
        arrays = dict(h.frame_metrics)
        arrays.update({f"loss_{k}": v for k, v in h.losses.items()})
        arrays["iterations"] = h.iterations
        arrays["converged"] = h.converged
        arrays.update(result.extra_frame_metrics.get(side, {}))
        summary: dict[str, object] = dict(h.metrics.to_dict())
        summary.update({"penetration": h.penetration, "side": side, "notes": "; ".join(h.notes)})
        summary.update(result.extra_summary.get(side, {}))
        records.append(
            RobotHandRecord(
                side=side,
                description=h.description,
                source_description=h.source_description,
                joint_names=h.joint_names,
                joints=h.q,
                T_world_wrist=h.T_world_wrist,
                tactile=h.tactile,
                sensor_names=h.tactile_layout.names,
                sensor_lengths=[p.width for p in h.tactile_layout.pads],
                base_link=f"{side}_palm_link",
                base_tf_rel_wrist=np.asarray(T_WRIST_BASE, dtype=np.float64),
                handpose_detail=(
                    "robot wrist pose T_world_wrist in the DF-2 world (RGBD_0), metres, quaternion scalar-first; "
                    "the DexH13 palm link is T_world_wrist @ base_tf_rel_wrist"
                ),
                attrs={"retarget_params_hash": result.params_hash},
                metrics=arrays,
                metrics_summary=summary,
            )
        )
    return write_df2r_file(
        episode,
        out_path,
        records,
        root_attrs=attrs,
        metrics_attrs={"params_hash": result.params_hash, "contact_threshold_N": CONTACT_THRESHOLD},
        link_cameras=link_cameras,
        progress=progress,
    )
