"""Retarget a whole DF-2 episode to the DexH13 and write it as DF-2R (``*_dh13.hdf5``).

    result = retarget_episode(episode, preset="bottle")          # both hands, solved + evaluated
    write_df2r(result, episode, "episode_..._dh13.hdf5")        # atomic (temporary name, then rename)

Per hand and frame the result holds the DexH13 joints ``q`` (n, 16), the robot wrist ``T_world_wrist``
(n, 4, 4) (the DexH13 palm is at ``T_world_wrist @ base_tf_rel_wrist``, the transform the glove uses), the
synthesised DexH13 tactile rows (n, 3750) in the ``30 + 3N`` layout, the solver's per-term losses, and the
metrics of :mod:`robopaint_studio.retarget.metrics` per frame and per episode.

Tactile synthesis: for each correspondence pair, delta = the distance after solving between the glove taxel
(scaled about the wrist by ``hand_scale``, exactly the target the solver saw) and its DexH13 taxel; the glove
force vector, attenuated by ``tactile_gain * attenuation(delta)``, becomes the DexH13 taxel's signal (see
:func:`~robopaint_studio.retarget.tactile.synthesize_dex_tactile`).

Metrics: fingertip position (mm) and direction (deg) errors against the (scaled) glove keypoints; tactile
contact error (mm) over the pairs whose glove taxel is in contact (normal force above
:data:`~robopaint_studio.retarget.tactile.CONTACT_THRESHOLD`); joints at limits; coupling violation (rad); and
penetration (mm) of the DexH13 taxels into the tracked objects whose shape is known (the sample's "bottle" and
"cup", analytic SDFs from :mod:`robopaint_studio.sample.shapes`; callers may add others through
``object_sdfs``). An object of unknown shape is reported as "not computed", never guessed; frames where the
tracker flags the object invalid give NaN.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from robopaint_studio.episode.errors import EpisodeError
from robopaint_studio.episode.inspect import hand_input_anomalies
from robopaint_studio.episode.tactile import TactileLayout, encode_pads
from robopaint_studio.errors import RobopaintError
from robopaint_studio.models.dexh13 import DEXH13_JOINT_NAMES
from robopaint_studio.models.frames import T_WRIST_BASE
from robopaint_studio.retarget.jobs import RetargetSession, UrdfPaths
from robopaint_studio.retarget.metrics import (
    EpisodeMetrics,
    coupling_violation,
    fingertip_errors,
    joints_at_limits,
    penetration_depth,
    tactile_contact_error,
)
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.presets import load_preset, preset_for_object
from robopaint_studio.retarget.tactile import (
    CONTACT_THRESHOLD,
    dex_tactile_layout,
    dex_tactile_pads,
    synthesize_dex_tactile,
)

__all__ = [
    "METRICS_GROUP",
    "HandResult",
    "RetargetCancelled",
    "RetargetInputError",
    "RetargetResult",
    "df2r_path_for",
    "known_object_sdfs",
    "resolve_params",
    "retarget_episode",
    "write_df2r",
]

#: The DF-2R group holding the metrics (readers of real DF-2R files ignore it).
METRICS_GROUP = "retarget_metrics"
ROBOT_MODEL = "dexh13"
TOOL_NAME = "robopaint_studio"
#: frames per block when transforming taxels into object frames (bounds memory on long episodes)
_PENETRATION_BLOCK = 64

StageProgress = Callable[[str, int, int], Any]


class RetargetInputError(RobopaintError, ValueError):
    """Bad input to the retargeting (unknown preset, bad parameter, output path = input path, ...): one line."""


class RetargetCancelled(RobopaintError):
    """The retargeting was cancelled before every frame was solved."""


def robot_description(side: str) -> str:
    """The robot hand model's name as DF-2R hand groups carry it (``dexh13_hand_right_description``)."""
    return f"{ROBOT_MODEL}_hand_{side}_description"


def df2r_path_for(episode_path: str | Path, model: str = "dh13") -> Path:
    """``…_glove.hdf5`` -> ``…_{model}.hdf5`` beside it (the DF-2R naming)."""
    p = Path(episode_path)
    stem = p.name.removesuffix(".hdf5").removesuffix(".h5").removesuffix("_glove")
    return p.with_name(f"{stem}_{model}.hdf5")


# ---------------------------------------------------------------------------------------------------------------
# objects with a known shape


def _bounded_revolved_sdf(shape: Any) -> Callable[[np.ndarray], np.ndarray]:
    """``shape.sdf`` evaluated only inside the shape's bounding cylinder (points outside it are outside the
    solid: any positive value is right for a penetration depth), which keeps 1140 taxels x n frames cheap."""
    r, h = float(shape.radius), float(shape.height)

    def sdf(points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.ones(len(p))
        near = (np.hypot(p[:, 0], p[:, 1]) <= r) & (p[:, 2] >= 0.0) & (p[:, 2] <= h)
        if near.any():
            out[near] = shape.sdf(p[near])
        return out

    return sdf


def known_object_sdfs() -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    """``{object name: sdf}`` of the objects whose shape the project knows: the sample's bottle and cup (the
    exact profiles the sample generator uses; object frame at the base centre, z up; negative inside)."""
    from robopaint_studio.sample.shapes import bottle_shape, cup_shape

    return {"bottle": _bounded_revolved_sdf(bottle_shape()), "cup": _bounded_revolved_sdf(cup_shape())}


# ---------------------------------------------------------------------------------------------------------------
# results


@dataclass
class HandResult:
    """One hand of a retargeted episode (arrays have n = the episode's frame count as first axis)."""

    side: str
    description: str
    source_description: str
    joint_names: tuple[str, ...]
    q: np.ndarray
    T_world_wrist: np.ndarray
    T_measured: np.ndarray
    tactile: np.ndarray
    tactile_layout: TactileLayout
    losses: dict[str, np.ndarray]
    iterations: np.ndarray
    converged: np.ndarray
    frame_metrics: dict[str, np.ndarray]
    metrics: EpisodeMetrics
    #: how penetration was measured, or why it was not ("not computed: ...")
    penetration: str
    notes: list[str] = field(default_factory=list)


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

    @property
    def params_hash(self) -> str:
        return self.params.hash()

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
    episode: Any,
    *,
    params: RetargetParams | None = None,
    preset: str | None = None,
    hand_urdf: UrdfPaths = None,
    glove_urdf: UrdfPaths = None,
    progress: StageProgress | None = None,
    cancel: threading.Event | Callable[[], bool] | None = None,
    session: RetargetSession | None = None,
    object_sdfs: Mapping[str, Callable[[np.ndarray], np.ndarray]] | None = None,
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
        session = _make_session(episode, hand_urdf, glove_urdf)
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
    objects = _object_tracks(episode)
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


def _make_session(episode: Any, hand_urdf: UrdfPaths, glove_urdf: UrdfPaths) -> RetargetSession:
    """A session, with the ways it can fail on bad input turned into one-line errors."""
    from robopaint_studio.retarget.jobs import usable_sides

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


def _object_tracks(episode: Any) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """``[(name, T_world_obj (n, 4, 4), valid (n,))]`` read once."""
    return [(o.name, o.T_world_obj(), o.valid()) for o in episode.objects]


def _penetration(
    taxels_world: np.ndarray,
    objects: list[tuple[str, np.ndarray, np.ndarray]],
    sdfs: Mapping[str, Callable[[np.ndarray], np.ndarray]],
) -> tuple[np.ndarray | None, dict[str, np.ndarray], str]:
    """Per-frame deepest penetration (m) of the DexH13 taxels over the known objects, per object, and how."""
    n = taxels_world.shape[0]
    known = [(name, T, v) for name, T, v in objects if name in sdfs]
    unknown = sorted({name for name, _, _ in objects if name not in sdfs})
    if not known:
        why = "no tracked object in the episode" if not objects else f"no known shape for {', '.join(unknown)}"
        return None, {}, f"not computed: {why}"
    per_object: dict[str, np.ndarray] = {}
    for name, T, valid in known:
        depth = np.full(n, np.nan)
        good = valid & np.isfinite(T).all(axis=(1, 2))
        for a in range(0, n, _PENETRATION_BLOCK):
            idx = np.flatnonzero(good[a : a + _PENETRATION_BLOCK]) + a
            if not len(idx):
                continue
            R = T[idx, :3, :3]
            t = T[idx, :3, 3]
            local = np.matmul(taxels_world[idx] - t[:, None, :], R)  # rows (p - t) R = (R^T (p - t))^T
            depth[idx] = penetration_depth(local, sdfs[name])
        per_object[name] = depth
    combined = np.fmax.reduce(np.stack(list(per_object.values())), axis=0)  # NaN only where every object is
    how = f"DexH13 taxels into {', '.join(per_object)}"
    if unknown:
        how += f"; not computed for {', '.join(unknown)} (no known shape)"
    return combined, per_object, how


@dataclass(frozen=True)
class FrameErrors:
    """Per-frame errors of a solved hand against its glove targets: ``tip_pos_mm`` (n, 4) and ``tip_dir_deg``
    (n, 4) per fingertip, ``contact_error_mm`` (n,) mean over in-contact taxel pairs (NaN: none),
    ``in_contact`` (n, M) bool, and what they came from: ``fk`` (the DexH13 forward kinematics) and the
    scaled taxel-pair targets ``pair_target`` (n, M, 3) / DexH13 taxels ``dex_pairs`` (n, M, 3), metres."""

    tip_pos_mm: np.ndarray
    tip_dir_deg: np.ndarray
    contact_error_mm: np.ndarray
    in_contact: np.ndarray
    fk: dict[str, np.ndarray]
    pair_target: np.ndarray
    dex_pairs: np.ndarray


def frame_errors(session: RetargetSession, side: str, sol: Any, params: RetargetParams) -> FrameErrors:
    """The cheap part of :func:`evaluate_hand` (no tactile synthesis, no penetration): what the workstation
    plots after every solve."""
    inputs = session.inputs[side]
    problem = inputs.problem
    fk = problem.kin.batch_forward(sol.q, sol.T_world_wrist)
    c = inputs.T_world_wrist[:, None, :3, 3]
    s = float(params.hand_scale)
    tip_target = c + s * (inputs.tip_pos - c)
    pair_target = c + s * (inputs.pair_pos - c)
    dex_pairs = fk["taxels"][:, problem.dex_flat]
    tip_pos_mm, tip_dir_deg = fingertip_errors(tip_target, fk["tip_pos"], inputs.tip_dir, fk["tip_dir"])
    in_contact = inputs.pair_force > CONTACT_THRESHOLD
    contact_mm = tactile_contact_error(pair_target, dex_pairs, in_contact)
    return FrameErrors(tip_pos_mm, tip_dir_deg, contact_mm, in_contact, fk, pair_target, dex_pairs)


def evaluate_hand(
    session: RetargetSession,
    side: str,
    sol: Any,
    params: RetargetParams,
    *,
    objects: list[tuple[str, np.ndarray, np.ndarray]] | None = None,
    sdfs: Mapping[str, Callable[[np.ndarray], np.ndarray]] | None = None,
) -> HandResult:
    """Tactile synthesis and metrics of one solved hand (``sol``: an :class:`EpisodeSolution`)."""
    episode = session.episode
    inputs = session.inputs[side]
    problem = inputs.problem
    dex = problem.dex
    corr = problem.correspondence
    hand = episode.hands[side]
    n = len(inputs)
    notes = [f"{a.message} ({a.where}): those frames reuse the last good frame's" for a in hand_input_anomalies(hand)]

    errors = frame_errors(session, side, sol, params)
    fk, pair_target, dex_pairs, in_contact = errors.fk, errors.pair_target, errors.dex_pairs, errors.in_contact
    tip_pos_mm, tip_dir_deg, contact_mm = errors.tip_pos_mm, errors.tip_dir_deg, errors.contact_error_mm

    # tactile synthesis
    layout = dex_tactile_layout(dex)
    delta = np.linalg.norm(pair_target - dex_pairs, axis=-1)  # (n, M) metres
    glove_layout = hand.tactile_layout
    if glove_layout is None:
        notes.append("glove has no decodable tactile: DexH13 tactile written as zeros")
        per_pad: dict[str, Any] = {}
    else:
        pads = [p for p in dict.fromkeys(corr.glove_pad.tolist()) if p in glove_layout.names]
        missing = sorted(set(corr.glove_pad.tolist()) - set(pads))
        if missing:
            notes.append(f"glove pads {', '.join(missing)} absent: their DexH13 counterparts read 0")
        per_pad = hand.tactile(pads=pads)
    if per_pad:
        try:
            dex_tac = synthesize_dex_tactile(per_pad, corr, delta, dex, params)
        except ValueError as exc:
            raise EpisodeError(
                episode.label,
                hand.paths.tactile or hand.paths.group,
                "glove pads of the glove model's sizes",
                found=str(exc),
            ) from None
    else:
        counts = dex.taxel_counts()
        dex_tac = {link: np.zeros((n, counts[link], 3)) for link in dex.pad_names}
    tactile = encode_pads(layout, dex_tactile_pads(dex_tac), n)

    pen, pen_objects, pen_how = _penetration(
        fk["taxels"], objects if objects is not None else [], sdfs if sdfs is not None else {}
    )
    q = sol.q
    at_limits = joints_at_limits(q, dex.lower, dex.upper)
    coupling = coupling_violation(q)
    frame_metrics = {
        "tip_pos_mm": tip_pos_mm,
        "tip_dir_deg": tip_dir_deg,
        "contact_error_mm": contact_mm,
        "contact_pairs": in_contact.sum(axis=1),
        "joints_at_limits": at_limits,
        "coupling_violation_rad": coupling,
        "penetration_mm": np.full(n, np.nan) if pen is None else pen * 1000.0,
        "wrist_offset_mm": np.linalg.norm(sol.T_world_wrist[:, :3, 3] - inputs.T_world_wrist[:, :3, 3], axis=-1)
        * 1000.0,
        # robot wrist vs the wrist prior's target T_meas @ T_offset (the glove-wrist -> robot-wrist offset)
        "wrist_prior_mm": np.linalg.norm(
            sol.T_world_wrist[:, :3, 3] - (inputs.T_world_wrist @ _wrist_offset_of(params, side))[:, :3, 3], axis=-1
        )
        * 1000.0,
    }
    for name, depth in pen_objects.items():
        frame_metrics[f"penetration_mm_{name}"] = depth * 1000.0
    metrics = EpisodeMetrics.from_frames(
        tip_pos_mm=tip_pos_mm,
        tip_dir_deg=tip_dir_deg,
        contact_error_mm=contact_mm,
        joints_at_limits=at_limits,
        coupling_violation_rad=coupling,
        penetration_m=pen,
    )
    return HandResult(
        side=side,
        description=robot_description(side),
        source_description=hand.description,
        joint_names=DEXH13_JOINT_NAMES(side),
        q=q,
        T_world_wrist=sol.T_world_wrist,
        T_measured=inputs.T_world_wrist,
        tactile=tactile,
        tactile_layout=layout,
        losses={k: np.asarray(v) for k, v in sol.losses.items()},
        iterations=np.asarray(sol.iterations),
        converged=np.asarray(sol.converged),
        frame_metrics=frame_metrics,
        metrics=metrics,
        penetration=pen_how,
        notes=notes,
    )


# ---------------------------------------------------------------------------------------------------------------
# DF-2R


def _same_file(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


def _json_attr(value: Any) -> str:
    return json.dumps(value, sort_keys=True, ensure_ascii=False)


def write_df2r(
    result: RetargetResult,
    episode: Any,
    out_path: str | Path,
    *,
    link_cameras: bool = False,
    progress: StageProgress | None = None,
    extra_attrs: Mapping[str, str] | None = None,
) -> Path:
    """Write ``result`` as a DF-2R file: the source episode's tree with the hands replaced by the DexH13.

    Carried over from the source, by HDF5 object copy (no payload passes through Python memory): root and
    ``meta`` attributes, ``aligned_timestamp``, audio, objects, anything else the source holds; cameras too,
    or, with ``link_cameras``, HDF5 external links to the source's camera groups (the source file must then
    stay beside the output: the link is stored relative to the output's folder). Hands (observation and
    action): ``joints/data`` (n, 16) with ``joint_names``, ``handpose/data`` (n, 7) = the robot
    ``T_world_wrist``, observation ``tactile/data`` (n, 3750) with ``sensor_names`` / ``sensor_lengths``;
    action = the next frame's state (the last repeats). Metrics: ``<root>/retarget_metrics``. Atomic.
    ``extra_attrs``: more root attributes (e.g. the export's ``review_record`` JSON).
    """
    from robopaint_studio import __version__
    from robopaint_studio.episode.writer import (
        atomic_h5,
        copy_attrs,
        copy_item,
        link_external,
        write_arrays,
        write_hand,
    )
    from robopaint_studio.geometry import matrix_to_pose7_wxyz

    src_path = Path(episode.path)
    out_path = Path(out_path)
    if _same_file(src_path, out_path):
        raise RetargetInputError(f"{out_path}: the output would overwrite the input episode")
    layout = episode.layout
    n = episode.n_frames
    nxt = np.r_[np.arange(1, n), n - 1]
    hand_names = {side: hp.group.rsplit("/", 1)[-1] for side, hp in layout.hands.items()}
    obs_hand_groups = {hp.group for hp in layout.hands.values()}
    act_hand_groups = {hp.group for hp in layout.action_hands.values()}
    root_path = layout.root if layout.root != "" else "/"

    def say(stage: str, i: int, total: int) -> None:
        if progress is not None:
            progress(stage, i, total)

    with h5py.File(src_path, "r") as src, atomic_h5(out_path) as dst:
        s_root = src[root_path]
        d_root = dst if root_path == "/" else dst.create_group(root_path)
        copy_attrs(s_root, d_root)
        if root_path != "/":
            for name in src:  # other top-level parts (e.g. a sample's ground truth)
                if "/" + name != root_path:
                    copy_item(src[name], dst, name)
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
        for key, value in attrs.items():
            d_root.attrs[key] = value

        for name, item in s_root.items():
            path = item.name
            if path == layout.observation or path == layout.action or name == METRICS_GROUP:
                continue
            copy_item(item, d_root, name)

        # observation: everything but the hands and the cameras copied; robot hands written
        s_obs = src[layout.observation]
        d_obs = d_root.create_group(layout.observation.rsplit("/", 1)[-1])
        copy_attrs(s_obs, d_obs)
        for name, item in s_obs.items():
            if item.name in obs_hand_groups or item.name == layout.image_group:
                continue
            copy_item(item, d_obs, name)
        if layout.image_group is not None:
            s_img = src[layout.image_group]
            d_img = d_obs.create_group(layout.image_group.rsplit("/", 1)[-1])
            copy_attrs(s_img, d_img)
            cams = list(s_img.keys())
            for i, name in enumerate(cams):
                say("cameras", i, len(cams))
                if link_cameras:
                    link_external(d_img, name, s_img[name])
                else:
                    copy_item(s_img[name], d_img, name)
            say("cameras", len(cams), len(cams))

        d_act = d_root.create_group(layout.action.rsplit("/", 1)[-1] if layout.action else "action")
        if layout.action is not None:
            s_act = src[layout.action]
            copy_attrs(s_act, d_act)
            for name, item in s_act.items():
                if item.name not in act_hand_groups:
                    copy_item(item, d_act, name)

        d_metrics = d_root.create_group(METRICS_GROUP)
        d_metrics.attrs["description"] = (
            "Retargeting metrics of robopaint_studio (not part of the DF-2R format; readers may ignore it). "
            "Per hand: per-frame arrays (units in the names) and per-episode summary attributes."
        )
        d_metrics.attrs["params_hash"] = result.params_hash
        d_metrics.attrs["contact_threshold_N"] = CONTACT_THRESHOLD

        for side, h in result.hands.items():
            group_name = hand_names.get(side, f"{side}hand")
            pose = matrix_to_pose7_wxyz(h.T_world_wrist)
            source_camera = "RGBD_0"
            hp = layout.hands.get(side)
            if hp is not None and hp.handpose is not None:
                source_camera = str(src[hp.handpose].attrs.get("source_camera", source_camera))
            common = dict(
                joint_names=h.joint_names,
                description=h.description,
                source_camera=source_camera,
                attrs={
                    "base_tf_rel_wrist": np.asarray(T_WRIST_BASE, dtype=np.float64),
                    "base_link": f"{side}_palm_link",
                    "source_description": h.source_description,
                    "retarget_params_hash": result.params_hash,
                },
                handpose_detail=(
                    "robot wrist pose T_world_wrist in the DF-2 world (RGBD_0), metres, quaternion scalar-first; "
                    "the DexH13 palm link is T_world_wrist @ base_tf_rel_wrist"
                ),
            )
            write_hand(
                d_obs.create_group(group_name),
                joints=h.q,
                handpose=pose,
                tactile=h.tactile,
                sensor_names=h.tactile_layout.names,
                sensor_lengths=[p.width for p in h.tactile_layout.pads],
                **common,
            )
            write_hand(d_act.create_group(group_name), joints=h.q[nxt], handpose=pose[nxt], **common)

            g = d_metrics.create_group(group_name)
            arrays = {k: v for k, v in h.frame_metrics.items()}
            arrays.update({f"loss_{k}": v for k, v in h.losses.items()})
            arrays["iterations"] = h.iterations
            arrays["converged"] = h.converged
            summary = {k: v for k, v in h.metrics.to_dict().items()}
            summary.update({"penetration": h.penetration, "side": side, "notes": "; ".join(h.notes)})
            write_arrays(g, arrays, summary)
        say("write", 1, 1)
    return out_path


def _wrist_offset_of(params: Any, side: str) -> np.ndarray:
    """The params' glove-wrist -> robot-wrist offset of ``side`` (identity for params without one)."""
    f = getattr(params, "T_wrist_offset", None)
    return np.asarray(f(side), dtype=np.float64) if callable(f) else np.eye(4)
