"""The hands of the 3D scene: per hand model (glove or DexH13, each side) a batched box mesh, its skeleton, its
taxel cloud, its wrist axes with a label, and the mesh visuals a vendor URDF brings; added once, hidden until
the first frame poses them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import viser

from ...overlay.frame_geometry import UNIT_BOX_FACES, UNIT_BOX_VERTICES
from ...overlay.overlay_models import OverlayModels

if TYPE_CHECKING:
    pass
from .layers import DEX_OPACITY, GLOVE_OPACITY, SKELETON_COLORS
from .link_meshes import LinkMesh, link_meshes

__all__ = ["HandNodes", "add_hand_nodes"]


@dataclass(frozen=True)
class HandNodes:
    """The scene nodes of every hand model, keyed by ``(kind, side)`` (kind "glove" or "dexh13");
    ``link_meshes``: (link mesh, handle) pairs of the mesh visuals."""

    hand_boxes: dict[tuple[str, str], viser.BatchedMeshHandle]
    skeletons: dict[tuple[str, str], viser.LineSegmentsHandle]
    taxel_clouds: dict[tuple[str, str], viser.PointCloudHandle]
    wrist_frames: dict[tuple[str, str], viser.FrameHandle]
    link_meshes: dict[tuple[str, str], list[tuple[LinkMesh, viser.MeshHandle]]]


def add_hand_nodes(api: viser.SceneApi, r: str, models: OverlayModels, *, taxel_point_size: float) -> HandNodes:
    """Add the nodes of every hand model in ``models`` under the scene root ``r`` (hidden)."""
    hand_boxes: dict[tuple[str, str], viser.BatchedMeshHandle] = {}
    skeletons: dict[tuple[str, str], viser.LineSegmentsHandle] = {}
    taxel_clouds: dict[tuple[str, str], viser.PointCloudHandle] = {}
    wrist_frames: dict[tuple[str, str], viser.FrameHandle] = {}
    for (kind, side), lay in models.layouts.items():
        group = "glove" if kind == "glove" else "dexh13"
        nb = len(lay.box_size)
        hand_boxes[(kind, side)] = api.add_batched_meshes_simple(
            f"{r}/{group}/{side}",
            UNIT_BOX_VERTICES,
            UNIT_BOX_FACES,
            batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (nb, 1)),
            batched_positions=np.zeros((nb, 3)),
            batched_scales=lay.box_size,
            batched_colors=lay.box_rgba[:, :3],
            opacity=GLOVE_OPACITY if kind == "glove" else DEX_OPACITY,
            flat_shading=True,
            lod="off",
            visible=False,
        )
        skel = "glove_skeleton" if kind == "glove" else "dex_skeleton"
        skeletons[(kind, side)] = api.add_line_segments(
            f"{r}/{skel}/{side}",
            np.zeros((max(1, len(lay.edges)), 2, 3)),
            SKELETON_COLORS[kind],
            thickness=3.0,
            thickness_units="screen",
            visible=False,
        )
        cloud = "glove_taxels" if kind == "glove" else "dex_taxels"
        taxel_clouds[(kind, side)] = api.add_point_cloud(
            f"{r}/{cloud}/{side}",
            np.zeros((max(1, lay.n_taxels), 3), np.float32),
            np.zeros((max(1, lay.n_taxels), 3), np.uint8),
            point_size=taxel_point_size,
            point_shape="circle",
            precision="float32",
            point_shading="flat",
            visible=False,
        )
        wrist_frames[(kind, side)] = api.add_frame(
            f"{r}/wrist_axes/{kind}_{side}", axes_length=0.05 if kind == "glove" else 0.035, axes_radius=0.003,
            visible=False,
        )  # fmt: skip
        # which hand is which, at its wrist (a child node: it moves with the wrist at no cost per frame)
        api.add_label(f"{r}/wrist_axes/{kind}_{side}/label", f"{'glove' if kind == 'glove' else 'DexH13'} {side}",
                      font_screen_scale=0.8, anchor="top-right" if kind == "glove" else "bottom-left")  # fmt: skip

    # mesh visuals per hand (vendor URDFs given by path; ours are boxes): (link mesh, handle) pairs
    meshes: dict[tuple[str, str], list[tuple[LinkMesh, viser.MeshHandle]]] = {}
    for (kind, side), lay in models.layouts.items():
        model = (models.gloves if kind == "glove" else models.dexh13)[side]
        group = "glove" if kind == "glove" else "dexh13"
        pairs = []
        for k, lm in enumerate(link_meshes(model, lay)):
            handle = api.add_mesh_simple(
                f"{r}/{group}/{side}_mesh_{k}", lm.vertices, lm.faces, color=lm.rgb,
                opacity=GLOVE_OPACITY if kind == "glove" else DEX_OPACITY, visible=False,
            )  # fmt: skip
            pairs.append((lm, handle))
        meshes[(kind, side)] = pairs
    return HandNodes(hand_boxes, skeletons, taxel_clouds, wrist_frames, meshes)
