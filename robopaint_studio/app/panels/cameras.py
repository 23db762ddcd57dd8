"""Camera views and the camera panel: which cameras the grid shows, the overlays, and editing one camera's
pose (gizmo on its frustum or numeric fields), the extrinsics convention, and new virtual views."""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass, fields
from typing import Protocol

import numpy as np
import viser
from scipy.spatial.transform import Rotation

from ...overlay.compose import OverlayLayers
from ..offered import Choice

__all__ = [
    "AUTO",
    "CONVENTIONS",
    "LAYER_LABELS",
    "CameraHandles",
    "CamerasActions",
    "build_cameras",
    "fill_pose_fields",
    "fill_shown",
    "layers_from",
    "pose_fields_matrix",
    "pose_from_fields",
    "show_pose",
]

AUTO = "auto (probe)"
CONVENTIONS = (AUTO, "T_world_cam", "T_cam_world")
#: the overlays a reviewer toggles, with their labels
LAYER_LABELS = {
    "glove_skeleton": "Glove skeleton",
    "glove_outline": "Glove outline",
    "glove_taxels": "Glove taxels (force)",
    "object_outline": "Object outline",
    "dex_skeleton": "DexH13 skeleton",
    "dex_outline": "DexH13 outline",
    "dex_taxels": "DexH13 taxels",
    "correspondence": "Correspondence lines",
    "pad_forces": "Pad forces",
    "wrist_axes": "Wrist axes",
    "force_legend": "Force legend",
}


class CamerasActions(Protocol):
    """What the camera panel's controls do (the workstation provides it)."""

    def report_refused(self, message: str) -> None: ...
    def set_layers(self, layers: OverlayLayers) -> None: ...
    def set_cameras_shown(self, names: list[str]) -> None: ...
    def select_camera(self, name: str) -> None: ...
    def set_camera_pose(self, name: str, T_world_cam: np.ndarray) -> None: ...
    def show_gizmo(self, on: bool) -> None: ...
    def reset_camera(self, name: str) -> None: ...
    def on_convention_field(self, convention: str | None) -> None: ...
    def new_view_from_viewport(self, name: str, client: viser.ClientHandle | None) -> None: ...
    def remove_view(self, name: str) -> None: ...


@dataclass
class CameraHandles:
    shown: dict[str, viser.GuiCheckboxHandle]
    layers: dict[str, viser.GuiCheckboxHandle]
    camera: Choice
    position: viser.GuiVector3Handle
    rpy_deg: viser.GuiVector3Handle
    apply: viser.GuiButtonHandle
    gizmo: viser.GuiCheckboxHandle
    reset: viser.GuiButtonHandle
    convention: Choice
    convention_info: viser.GuiMarkdownHandle
    view_name: viser.GuiTextHandle
    new_view: viser.GuiButtonHandle
    remove_view: viser.GuiButtonHandle
    info: viser.GuiMarkdownHandle
    shown_folder: viser.GuiFolderHandle


def build_cameras(gui: viser.GuiApi, ws: CamerasActions) -> CameraHandles:
    shown_folder = gui.add_folder("Shown in the grid")
    with gui.add_folder("Overlays"):
        defaults = OverlayLayers()
        layers = {}
        for name, label in LAYER_LABELS.items():
            layers[name] = gui.add_checkbox(label, initial_value=getattr(defaults, name))
            layers[name].on_update(lambda _: ws.set_layers(layers_from(layers)))
    camera = Choice(gui.add_dropdown("Camera", ("(none)",), initial_value="(none)"), on_refused=ws.report_refused)
    position = gui.add_vector3("Position (m)", initial_value=(0.0, 0.0, 0.0), step=0.001)
    rpy = gui.add_vector3("Roll/pitch/yaw (deg)", initial_value=(0.0, 0.0, 0.0), step=0.1)
    apply = gui.add_button("Apply pose")
    gizmo = gui.add_checkbox("Gizmo on frustum", initial_value=False)
    reset = gui.add_button("Reset camera")
    convention = Choice(gui.add_dropdown("Extrinsics", CONVENTIONS, initial_value=AUTO), on_refused=ws.report_refused)
    convention_info = gui.add_markdown("")
    view_name = gui.add_text("New view name", initial_value="view_1")
    new_view = gui.add_button("New view from the current viewport")
    remove_view = gui.add_button("Remove this virtual view")
    info = gui.add_markdown("")
    h = CameraHandles({}, layers, camera, position, rpy, apply, gizmo, reset, convention, convention_info, view_name,
                      new_view, remove_view, info, shown_folder)  # fmt: skip

    camera.on_update(lambda _: ws.select_camera(camera.value))
    apply.on_click(lambda _: ws.set_camera_pose(camera.value, pose_from_fields(h)))
    gizmo.on_update(lambda _: ws.show_gizmo(gizmo.value))
    reset.on_click(lambda _: ws.reset_camera(camera.value))
    convention.on_update(lambda _: ws.on_convention_field(None if convention.value == AUTO else convention.value))
    new_view.on_click(lambda event: ws.new_view_from_viewport(view_name.value.strip(), event.client))
    remove_view.on_click(lambda _: ws.remove_view(camera.value))
    return h


def layers_from(boxes: dict[str, viser.GuiCheckboxHandle]) -> OverlayLayers:
    known = {f.name for f in fields(OverlayLayers)}
    return OverlayLayers(**{n: bool(b.value) for n, b in boxes.items() if n in known})


def pose_fields_matrix(position: tuple[float, ...], rpy_deg: tuple[float, ...]) -> np.ndarray:
    """4x4 from a position (m) and roll/pitch/yaw (deg, extrinsic xyz) as the pose fields show them."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", np.asarray(rpy_deg), degrees=True).as_matrix()
    T[:3, 3] = np.asarray(position)
    return T


def show_pose(position: viser.GuiVector3Handle, rpy_deg: viser.GuiVector3Handle, T: np.ndarray) -> None:
    """Show a 4x4 in a pair of pose fields (the inverse of :func:`pose_fields_matrix`)."""
    x, y, z = (float(v) for v in T[:3, 3])
    roll, pitch, yaw = (float(v) for v in Rotation.from_matrix(T[:3, :3]).as_euler("xyz", degrees=True))
    # viser's ``value`` setter is not next to its getter, so mypy takes it as read-only
    position.value = (x, y, z)  # type: ignore[misc]
    rpy_deg.value = (roll, pitch, yaw)  # type: ignore[misc]


def pose_from_fields(h: CameraHandles) -> np.ndarray:
    """``T_world_cam`` (4, 4) from the camera panel's pose fields."""
    return pose_fields_matrix(h.position.value, h.rpy_deg.value)


def fill_pose_fields(h: CameraHandles, T_world_cam: np.ndarray) -> None:
    show_pose(h.position, h.rpy_deg, T_world_cam)


def fill_shown(
    gui: viser.GuiApi, h: CameraHandles, ws: CamerasActions, *, names: Sequence[str], shown: Collection[str]
) -> None:
    """One checkbox per camera (``names``: those of the open episode, in order) in the "Shown in the grid"
    folder, ticked for those in ``shown``."""
    for box in h.shown.values():
        box.remove()
    h.shown.clear()
    with h.shown_folder:
        for name in names:
            box = gui.add_checkbox(name, initial_value=name in shown)
            box.on_update(lambda _: ws.set_cameras_shown([n for n, b in h.shown.items() if b.value]))
            h.shown[name] = box
