"""The LeRobot side of an export's episode: the retargeted hand replayed on the arm, the frames where that replay
is not finite, and the painted views added to the dataset."""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Executor, Future
from pathlib import Path
from typing import Any

import numpy as np

from ..camera import Camera
from ..episode import Episode
from ..episode.tactile import decode_pad
from ..render.background_choice import BackgroundChoice
from ..render.playback import RobotPlayback
from ..retarget.pipeline import RetargetResult
from ..review.records import EpisodeReview
from ..review.sidecar import EpisodeSidecar
from .episode import Fit, episode_data_from_playback
from .finite import BadFrames, BadFramesError
from .lerobot import LeRobotWriter

__all__ = ["add_lerobot_episode", "replay_on_arm", "with_replay_bad_frames"]


def replay_on_arm(
    episode: Episode, sidecar: EpisodeSidecar, result: RetargetResult, *, views: list[Camera], arm: str
) -> RobotPlayback:
    """The retargeted right hand (else the only one) replayed on ``arm``, based where the sidecar says, else where
    it hides the least of the hand and the objects in ``views`` (the views to be painted)."""
    from ..overlay.overlay_models import OverlayModels
    from ..render.episode_video import replay_hand

    models = OverlayModels.for_episode(episode)
    return replay_hand(episode, sidecar, result.hands, models=models, arm=arm, views=views)


def with_replay_bad_frames(bad: BadFrames, playback: RobotPlayback, label: str | Path, skip: bool) -> BadFrames:
    """``bad`` with the frames where the replay on the arm (hand state, arm joints) is not finite; refused
    (BadFramesError) unless ``skip``."""
    more = bad.merged({"replayed wrist pose": np.asarray(playback.T_world_wrist),
                       "replayed hand joints": np.asarray(playback.q_hand), "arm joints": np.asarray(playback.arm.q)})
    if more.frames != bad.frames and not skip:  # fmt: skip
        raise BadFramesError(more.describe(label))
    return more


def add_lerobot_episode(
    writer: LeRobotWriter,
    episode: Episode,
    playback: RobotPlayback,
    review: EpisodeReview,
    file: Path,
    result: RetargetResult,
    *,
    views: list[Camera],
    size: int,
    fit: Fit,
    background: BackgroundChoice = "auto",
    plates: Sequence[Future] = (),
    executor: Executor | None = None,
    occlusion: dict[str, dict[str, Any]] | None = None,
    dropped: Sequence[int] = (),
    physics: dict[str, Any] | None = None,
) -> None:
    """Paint ``views`` of ``playback`` (the replay of :func:`replay_on_arm`; in ``executor``'s workers, once their
    ``plates`` are made) over ``background`` and add the episode, with its ``occlusion`` record, less the
    ``dropped`` frames."""
    side = playback.scene.hand_side
    hand = result.hands[side]
    pads = hand.tactile_layout.pads
    tactile = np.stack([decode_pad(hand.tactile, p).total for p in pads], axis=1).astype(np.float32)
    keep = None
    if dropped:
        keep = np.setdiff1d(np.arange(playback.n_frames), np.asarray(dropped, dtype=np.int64))
        if not keep.size:
            raise BadFramesError(f"{file}: every frame has non-finite values: nothing left to export")
    data = episode_data_from_playback(episode, playback, views, side=side, size=(size, size), fit=fit,
                                      background=background,
                                      tactile=tactile, tactile_names=tuple(p.name for p in pads),
                                      keep=keep)  # fmt: skip
    for f in plates:
        f.result()
    writer.add_episode(data, source=str(file), params_hash=result.params_hash, review=review, executor=executor,
                       occlusion=occlusion, dropped_frames=[int(i) for i in dropped] or None,
                       physics=physics)  # fmt: skip
