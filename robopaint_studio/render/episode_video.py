"""``robopaint-studio render EPISODE --view NAME [--view NAME ...] -o OUT.mp4``: an episode retargeted, put on
the robot and painted into one or more views (cameras of the episode or virtual views of its sidecar), side
by side, encoded to H.264 MP4 (written under a temporary name, then renamed)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import cv2
import numpy as np

from ..atomic import atomic_path
from ..episode import Episode, estimate_table_pose, open_episode
from ..overlay.overlay_models import OverlayModels
from ..retarget import EpisodeSolution
from ..retarget.jobs import RetargetSession
from ..retarget.presets import load_preset, preset_for_object
from ..review.sidecar import EpisodeSidecar
from ..review.state import StateDir
from ..splat import find_splat_scene
from ..video.encode import VideoEncoder
from .background_choice import BackgroundChoice, check_background, view_background
from .base_choice import rank_robot_bases
from .occlusion import ViewsArg
from .paint import set_geom_appearance
from .placement import episode_robot_base
from .playback import HandReplay, RobotPlayback, build_robot_scene
from .preview import Painter
from .views import episode_views, find_view, has_video

__all__ = ["render_episode_video", "replay_hand", "replay_on_robot"]

Progress = Callable[[str, int, int], object]


def _even(n: int) -> int:
    return n - (n % 2)


def replay_on_robot(
    episode: Episode,
    sidecar: EpisodeSidecar,
    *,
    preset: str | None = None,
    arm: str = "ur5",
    progress: Progress | None = None,
    views: ViewsArg = (),
) -> tuple[dict[str, EpisodeSolution], RobotPlayback]:
    """Retarget ``episode`` (``preset``, default: by its object) and replay its right hand (else its only one)
    on ``arm``, based where the sidecar says (else chosen for ``views``, else the default placement; see
    :func:`replay_hand`): (solution by side, playback)."""
    session = RetargetSession(episode)
    params = load_preset(preset or preset_for_object([o.name for o in episode.objects]))
    solution = session.solve_episode(
        params, progress=None if progress is None else (lambda d, n: progress("retargeting", d, n))
    )
    models = OverlayModels.for_session(episode, session)
    return solution, replay_hand(episode, sidecar, solution, models=models, arm=arm, views=views)


def replay_hand(
    episode: Episode,
    sidecar: EpisodeSidecar,
    hands: Mapping[str, HandReplay],
    *,
    models: OverlayModels,
    arm: str = "ur5",
    views: ViewsArg = (),
    colour_objects: bool = True,
) -> RobotPlayback:
    """The right hand of ``hands`` (else its only one; anything with ``q`` (n, 16) and ``T_world_wrist``
    (n, 4, 4), e.g. an ``EpisodeSolution`` or a DF-2R ``HandResult``) replayed on ``arm``: the base where the
    sidecar says, else the one that hides the least of the hand and objects in ``views`` (the views to be
    painted; :func:`~robopaint_studio.render.base_choice.rank_robot_bases`), else without views the default
    placement behind the measured wrists on the estimated table. ``colour_objects``: give the objects the colour
    the cameras see (:meth:`~.playback.RobotPlayback.solve`; it decodes camera frames, which a replay that paints
    nothing, e.g. the arm's reach alone, does without)."""
    side = "right" if "right" in hands else next(iter(hands))
    T_table = estimate_table_pose(episode)
    T_base = sidecar.T_world_robotbase
    if T_base is None and len(views):
        best = rank_robot_bases(episode, side, T_table, views, hand=hands[side], models=models, arm=arm)[0]
        if best.playback is not None:  # verified on this very replay: no need to solve it again
            return best.playback
        T_base = best.T_world_robotbase
    if T_base is None:
        T_base = episode_robot_base(episode, side, T_table)
    scene = build_robot_scene(models, T_world_robotbase=T_base, T_world_table=T_table, arm=arm, side=side)
    return RobotPlayback.solve(scene, episode, hands[side], colour_objects=colour_objects)


def render_episode_video(
    episode_path: str | Path,
    out: str | Path,
    *,
    views: Sequence[str],
    preset: str | None = None,
    arm: str = "ur5",
    max_width: int = 640,
    frames: slice | None = None,
    background: str | Path | None = None,
    object_colors: dict[str, tuple[float, float, float]] | None = None,
    progress: Progress | None = None,
    state: StateDir | None = None,
    background_choice: BackgroundChoice = "auto",
) -> Path:
    """Render ``views`` of the episode to ``out`` (MP4, one tile per view, the episode's frame rate) and
    return the path. ``preset``: retargeting parameters (default: chosen by the episode's object).
    ``frames``: a range of observation frames (default: all). ``background``: an image file drawn behind every
    view instead of its own (background swap); ``background_choice``: what the views are painted over otherwise
    (:mod:`.background_choice`: ``auto``, ``clean_plate``, ``rgbd`` or ``splat``, the room's splat scene found
    up from the episode); ``object_colors``: {object name: (r, g, b) in 0..1} recolours
    those objects. ``progress(stage, done, total)``. The robot stands where the sidecar says, else where it
    hides the least of the hand and the objects in ``views`` (:func:`replay_hand`). ``state``: where the
    episode's sidecar is (default: beside it; ``--state-dir``: :class:`~..review.state.StateDir`)."""
    if not views:
        raise ValueError("give at least one --view")
    path, out = Path(episode_path), Path(out)
    sidecar = EpisodeSidecar.load(path, state=state)
    with open_episode(path) as episode:
        if sidecar.extrinsics_convention is not None:
            episode.set_extrinsics_convention(sidecar.extrinsics_convention)
        chosen = [find_view(episode_views(episode, sidecar), name, label=str(path)) for name in views]
        splat_scene = find_splat_scene(path)
        for v in chosen:
            view_background(check_background(background_choice), view=v, has_splat_scene=splat_scene is not None)
        # everything that can be wrong with the request is checked before the minutes of work
        index = range(episode.n_frames)[frames or slice(None)]
        if not index:
            asked = ":".join("" if v is None else str(v) for v in (frames.start, frames.stop)) if frames else ":"
            raise ValueError(f"--frames {asked}: selects no frame of {path.name}, which has {episode.n_frames} "
                             f"(0..{episode.n_frames - 1}); expected START:STOP with START < STOP")  # fmt: skip
        if out.is_dir():
            raise ValueError(f"{out}: is a folder; expected the path of an .mp4 file to write")
        if not out.parent.is_dir():
            raise ValueError(f"{out}: its folder {out.parent} does not exist")
        for v in chosen:  # a corrupt stream is found now, not after the retargeting
            if has_video(episode, v):
                episode.camera(v.name).video().ensure_index()
        _, playback = replay_on_robot(episode, sidecar, preset=preset, arm=arm, progress=progress, views=chosen)
        swap = None
        if background is not None:
            img = cv2.imread(str(background), cv2.IMREAD_COLOR)
            if img is None:
                raise ValueError(f"{background}: not an image file OpenCV can read")
            swap = np.ascontiguousarray(img[..., ::-1])
        for name, rgb in (object_colors or {}).items():
            ids = playback.scene.object_geom_ids.get(name)
            if ids is None:
                raise KeyError(f"no object {name!r} in {path}; it has {', '.join(playback.scene.object_names)}")
            set_geom_appearance(playback.scene.model, sorted(ids), rgba=(*rgb, 1.0))
        painter = Painter(episode, playback, max_width=max_width, background=swap,
                          background_choice=background_choice, splat_scene=splat_scene)
        try:
            tiles = [painter.frame(index[0], v) for v in chosen]
            height = _even(min(t.shape[0] for t in tiles))
            widths = [_even(round(t.shape[1] * height / t.shape[0])) for t in tiles]
            with atomic_path(out) as tmp, VideoEncoder(
                tmp, codec="h264", container="mp4", width=sum(widths), height=height, fps=episode.fps, crf=23
            ) as enc:
                for k, i in enumerate(index):
                    row = [
                        cv2.resize(painter.frame(i, v), (w, height),
                                   interpolation=cv2.INTER_AREA)
                        for v, w in zip(chosen, widths, strict=True)
                    ]  # fmt: skip
                    enc.add(np.ascontiguousarray(np.concatenate(row, axis=1)))
                    if progress is not None:
                        progress("painting", k + 1, len(index))
        finally:
            painter.close()
    return out
