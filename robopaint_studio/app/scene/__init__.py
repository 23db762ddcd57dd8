"""The viser 3D scene of one episode (:class:`EpisodeScene`, in :mod:`.episode_scene`), its layers
(:mod:`.layers`), hands (:mod:`.hand_nodes`), a vendor URDF's mesh visuals (:mod:`.link_meshes`) and the physics
check's simulated object (:class:`ObjectGhost`, in :mod:`.ghost`)."""

from __future__ import annotations

from .episode_scene import EpisodeScene
from .ghost import GHOST_COLOR, ObjectGhost
from .hand_nodes import HandNodes, add_hand_nodes
from .layers import LAYER_GROUPS, SceneLayers, frustum_fov_aspect, node_name, position_wxyz
from .link_meshes import LinkMesh, link_meshes, resolve_urdf_mesh

__all__ = [
    "GHOST_COLOR",
    "LAYER_GROUPS",
    "EpisodeScene",
    "HandNodes",
    "LinkMesh",
    "ObjectGhost",
    "SceneLayers",
    "add_hand_nodes",
    "frustum_fov_aspect",
    "link_meshes",
    "node_name",
    "position_wxyz",
    "resolve_urdf_mesh",
]
