"""Write a DF-2R file (``*_dh13.hdf5``): a source DF-2 episode's tree with its glove hands replaced by robot
hands, given as plain arrays (:class:`RobotHandRecord`); whoever computed them (the retargeting) stays above
this package.

Carried over from the source, by HDF5 object copy (no payload passes through Python memory): root and
``meta`` attributes, ``aligned_timestamp``, audio, objects, anything else the source holds; cameras too, or,
with ``link_cameras``, HDF5 external links to the source's camera groups (the source file must then stay
beside the output: the link is stored relative to the output's folder). Hands (observation and action):
``joints/data`` (n, J) with ``joint_names``, ``handpose/data`` (n, 7) = the robot ``T_world_wrist`` as
``[x, y, z, qw, qx, qy, qz]`` (metres, quaternion scalar-first), observation ``tactile/data`` (n, W) with
``sensor_names`` / ``sensor_lengths``; action = the next frame's state (the last repeats). Per-hand metrics
go to ``<root>/retarget_metrics/<hand>`` (:data:`METRICS_GROUP`; readers of DF-2R ignore it). Atomic
(temporary name, then rename).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import h5py
import numpy as np

from ..geometry import matrix_to_pose7_wxyz
from .writer import atomic_h5, copy_attrs, copy_item, link_external, write_arrays, write_hand

if TYPE_CHECKING:
    from .reader import Episode

__all__ = ["METRICS_GROUP", "RobotHandRecord", "write_df2r_file"]

#: The DF-2R group holding the metrics (readers of real DF-2R files ignore it).
METRICS_GROUP = "retarget_metrics"

#: ``progress(stage, done, total)``
StageProgress = Callable[[str, int, int], object]


@dataclass(frozen=True)
class RobotHandRecord:
    """One robot hand of a DF-2R file (n = the episode's frame count as first axis).

    ``joints`` (n, J) radians in ``joint_names`` order; ``T_world_wrist`` (n, 4, 4) the robot wrist (metres,
    DF-2 world); ``tactile`` (n, W) rows of ``sensor_names`` / ``sensor_lengths``; ``description`` the robot
    hand model's name, ``source_description`` the glove's; ``base_link`` and ``base_tf_rel_wrist`` (4, 4)
    where the hand's root link sits (``T_world_wrist @ base_tf_rel_wrist``). ``attrs``: more attributes of
    the hand groups. ``metrics`` (per-frame arrays) and ``metrics_summary`` (attributes) go to the metrics
    group."""

    side: str
    description: str
    source_description: str
    joint_names: tuple[str, ...]
    joints: np.ndarray
    T_world_wrist: np.ndarray
    tactile: np.ndarray
    sensor_names: Sequence[str]
    sensor_lengths: Sequence[int]
    base_link: str
    base_tf_rel_wrist: np.ndarray
    #: the ``detail`` attribute of ``handpose/data`` (what the pose is, in words)
    handpose_detail: str = "robot wrist pose T_world_wrist in the DF-2 world (RGBD_0), metres, quaternion scalar-first"
    attrs: Mapping[str, object] = field(default_factory=dict)
    metrics: Mapping[str, np.ndarray] = field(default_factory=dict)
    metrics_summary: Mapping[str, object] = field(default_factory=dict)


def write_df2r_file(
    episode: Episode,
    out_path: str | Path,
    hands: Sequence[RobotHandRecord],
    *,
    root_attrs: Mapping[str, str],
    metrics_attrs: Mapping[str, object],
    link_cameras: bool = False,
    progress: StageProgress | None = None,
) -> Path:
    """Write ``hands`` over ``episode``'s tree to ``out_path`` (see the module doc); ``root_attrs`` are set on
    the root group after the source's (provenance), ``metrics_attrs`` on the metrics group. The caller
    checks that ``out_path`` is not the source."""
    src_path = Path(episode.path)
    out_path = Path(out_path)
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
        for key, value in root_attrs.items():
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
        for key, metric_value in metrics_attrs.items():
            d_metrics.attrs[key] = metric_value

        for h in hands:
            side = h.side
            group_name = hand_names.get(side, f"{side}hand")
            pose = matrix_to_pose7_wxyz(h.T_world_wrist)
            source_camera = "RGBD_0"
            hp = layout.hands.get(side)
            if hp is not None and hp.handpose is not None:
                source_camera = str(src[hp.handpose].attrs.get("source_camera", source_camera))
            hand_attrs = {
                "base_tf_rel_wrist": np.asarray(h.base_tf_rel_wrist, dtype=np.float64),
                "base_link": h.base_link,
                "source_description": h.source_description,
                **h.attrs,
            }
            write_hand(
                d_obs.create_group(group_name),
                joints=h.joints,
                joint_names=h.joint_names,
                handpose=pose,
                description=h.description,
                tactile=h.tactile,
                sensor_names=h.sensor_names,
                sensor_lengths=h.sensor_lengths,
                source_camera=source_camera,
                attrs=hand_attrs,
                handpose_detail=h.handpose_detail,
            )
            write_hand(
                d_act.create_group(group_name),
                joints=h.joints[nxt],
                joint_names=h.joint_names,
                handpose=pose[nxt],
                description=h.description,
                source_camera=source_camera,
                attrs=hand_attrs,
                handpose_detail=h.handpose_detail,
            )
            write_arrays(d_metrics.create_group(group_name), dict(h.metrics), dict(h.metrics_summary))
        say("write", 1, 1)
    return out_path
