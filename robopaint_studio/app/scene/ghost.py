"""The physics check's ghost: the simulated object drawn where the simulation has it, beside the recorded one
(same mesh, see-through violet), under ``<scene root>/physics_ghost/<object>`` so it goes with its scene."""

from __future__ import annotations

import numpy as np
import viser

from ...overlay.overlay_models import OverlayModels
from .layers import node_name, position_wxyz

__all__ = ["GHOST_COLOR", "GHOST_OPACITY", "ObjectGhost"]

#: a colour no recorded object, hand or table uses (violet), see-through so the recorded object shows inside it
GHOST_COLOR = (150, 90, 230)
GHOST_OPACITY = 0.45


class ObjectGhost:
    """One hidden mesh per object of ``models`` that has one; :meth:`show` poses one of them (the others hide).
    ``visible``: the toggle (off: nothing is drawn whatever :meth:`show` is told)."""

    def __init__(self, api: viser.SceneApi, *, root: str, models: OverlayModels, visible: bool = True) -> None:
        self.root_name = f"{root.rstrip('/')}/physics_ghost"
        self.group = api.add_frame(self.root_name, show_axes=False, visible=visible)
        self.meshes: dict[str, viser.MeshHandle] = {
            name: api.add_mesh_simple(
                f"{self.root_name}/{node_name(name)}", mesh.vertices, mesh.faces, color=GHOST_COLOR,
                opacity=GHOST_OPACITY, visible=False,
            )  # fmt: skip
            for name, mesh in models.object_meshes.items()
            if mesh is not None
        }
        #: the object shown and its pose (None: none shown)
        self.shown: tuple[str, np.ndarray] | None = None

    @property
    def visible(self) -> bool:
        return bool(self.group.visible)

    @visible.setter
    def visible(self, on: bool) -> None:
        self.group.visible = bool(on)

    def show(self, pose: tuple[str, np.ndarray] | None) -> None:
        """Put the ghost of ``pose[0]`` at ``pose[1]`` (``T_world_obj``, 4x4; None: hide every ghost)."""
        name = None if pose is None else pose[0]
        for other, other_handle in self.meshes.items():
            if other != name and other_handle.visible:
                other_handle.visible = False
        handle = self.meshes.get(name) if name is not None else None
        if pose is None or handle is None:
            self.shown = None
            return
        handle.position, handle.wxyz = position_wxyz(np.asarray(pose[1], np.float64))
        handle.visible = True
        self.shown = (pose[0], np.array(pose[1], np.float64))

    def remove(self) -> None:
        self.group.remove()
