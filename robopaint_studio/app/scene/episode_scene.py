"""The viser 3D scene of one episode: cameras, table, gloves, objects, the retargeted DexH13, taxels, forces.

Scene code only (no GUI panels). :class:`EpisodeScene` adds every node once, from the episode's static info
and the :class:`~robopaint_studio.overlay.frame_geometry.OverlayModels`; :meth:`EpisodeScene.update` then
moves the existing handles to one :class:`~robopaint_studio.overlay.frame_geometry.FrameGeometry` (poses
from our FK; no URDF is parsed per frame). Node tree (``root`` = ``/episode`` by default)::

    /episode/world, /episode/robot_base, /episode/table
    /episode/<layer>/<item>     one group node per layer (its ``.visible`` is the layer toggle), e.g.
                                /episode/glove/right, /episode/cameras/RGBD_0_color, /episode/objects/bottle

Coordinates are the DF-2 world (metres; origin at the ``RGBD_0`` colour camera, OpenCV axes), so a handle's
``.position`` is a world position. viser poses are ``wxyz`` quaternions, converted from rotation matrices
with :func:`robopaint_studio.geometry.matrix_to_pose7_wxyz`. The scene's up direction is set to the table
normal (``up_direction=True``), so the orbit controls treat the table as the floor.

Hand links are drawn as one batched box mesh per hand model (one instance per URDF box, posed by its link's
FK pose): one message per hand per update where a node per link would cost ~150 messages.

The scene is built from :mod:`.layers` (the layer toggles, colours, pose conversion), :mod:`.link_meshes` (a
vendor URDF's mesh visuals) and :mod:`.hand_nodes` (every hand's nodes); :class:`EpisodeScene` holds them.
"""

from __future__ import annotations

import contextlib
from collections.abc import Collection, Iterator, Mapping, Sequence
from dataclasses import fields, replace
from typing import TYPE_CHECKING

import cv2
import numpy as np
import viser

from ...camera import Camera
from ...episode import estimate_table_pose
from ...geometry import make_transform, matrix_to_pose7_wxyz
from ...overlay.draw import force_colors
from ...overlay.frame_geometry import FrameGeometry, HandGeometry
from ...overlay.overlay_models import OverlayModels

if TYPE_CHECKING:
    from ...episode import CameraStream, Episode
from .hand_nodes import add_hand_nodes
from .layers import (
    DEFAULT_LAYERS,
    LAYER_GROUPS,
    OBJECT_COLORS,
    TABLE_COLOR,
    VIRTUAL_COLOR,
    SceneLayers,
    frustum_fov_aspect,
    node_name,
    position_wxyz,
)

__all__ = ["EpisodeScene"]


class EpisodeScene:
    """The 3D scene of one episode on a viser server (or a client's scene).

    ``episode``: cameras (frustums from ``K``, size and ``T_world_cam``) and object tracks; ``models``: link
    boxes, taxel counts and object meshes. ``T_world_robotbase`` (4, 4): where the robot's base frame is
    drawn (default identity: the DF-2 world origin, until a calibration says otherwise). ``T_world_table``:
    the table top (default :func:`estimate_table_pose`), ``table_size`` its (x, y) extent in metres.
    ``frustum_scale``: frustum depth in metres; ``frustum_image_width``: thumbnails are shrunk to this width
    before they are sent. ``force_max`` (N) tops the taxel colormap; pad-force arrows (from the pad centre along
    its outward normal: the push on what the pad touches) are ``force_arrow_scale`` metres per newton and
    coloured up to ``pad_force_max`` N. Handles are public attributes (viser style).
    """

    def __init__(
        self,
        target: viser.ViserServer | viser.SceneApi,
        *,
        episode: Episode,
        models: OverlayModels,
        T_world_robotbase: np.ndarray | None = None,
        T_world_table: np.ndarray | None = None,
        table_size: tuple[float, float] = (1.2, 0.8),
        root: str = "/episode",
        layers: SceneLayers = DEFAULT_LAYERS,
        frustum_scale: float = 0.08,
        frustum_image_width: int = 256,
        force_max: float = 1.0,
        force_arrow_scale: float = 0.003,
        pad_force_max: float = 20.0,
        taxel_point_size: float = 0.003,
        up_direction: bool = True,
    ) -> None:
        self.server = target if isinstance(target, viser.ViserServer) else None
        self.api: viser.SceneApi = target.scene if isinstance(target, viser.ViserServer) else target
        self.root_name = root.rstrip("/") or "/episode"
        self.layers = layers
        self.force_max = float(force_max)
        self.force_arrow_scale = float(force_arrow_scale)
        self.pad_force_max = float(pad_force_max)
        self.frustum_image_width = int(frustum_image_width)
        self.cameras: list[CameraStream] = list(episode.cameras)
        self.T_world_robotbase = np.eye(4) if T_world_robotbase is None else np.asarray(T_world_robotbase, float)
        self.T_world_table = estimate_table_pose(episode) if T_world_table is None else np.asarray(T_world_table)
        api, r = self.api, self.root_name

        self.root = api.add_frame(r, show_axes=False)
        self.groups: dict[str, viser.FrameHandle] = {
            g: api.add_frame(f"{r}/{g}", show_axes=False, visible=getattr(layers, g)) for g in LAYER_GROUPS
        }
        self.world_frame = api.add_frame(f"{r}/world_frame/world", axes_length=0.15, axes_radius=0.004)
        pos, wxyz = position_wxyz(self.T_world_robotbase)
        self.robot_base_frame = api.add_frame(
            f"{r}/robot_base/base", axes_length=0.12, axes_radius=0.005, position=pos, wxyz=wxyz
        )
        T_top = self.T_world_table @ make_transform(translation=np.array([0.0, 0.0, -0.01]))
        pos, wxyz = position_wxyz(T_top)
        self.table = api.add_box(
            f"{r}/table/top", color=TABLE_COLOR, dimensions=(*table_size, 0.02), opacity=0.85, position=pos, wxyz=wxyz
        )
        if up_direction:
            api.set_up_direction(self.T_world_table[:3, 2])

        self.frustums: dict[str, viser.CameraFrustumHandle] = {}
        #: each frustum's name label (a child node: it follows the frustum), "(edited)" once its pose is
        self.frustum_labels: dict[str, viser.LabelHandle] = {}
        #: names of the frustums of virtual views (added by :meth:`set_camera_poses`)
        self.virtual: set[str] = set()
        self.frustum_scale = float(frustum_scale)
        for cam in self.cameras:
            fov, aspect = frustum_fov_aspect(cam.K, cam.width, cam.height)
            self.frustums[cam.name] = api.add_camera_frustum(
                f"{r}/cameras/{node_name(cam.name)}",
                fov=fov,
                aspect=aspect,
                scale=frustum_scale,
                thickness=2.0,
                thickness_units="screen",
                color=(40, 40, 40) if cam.kind == "rgb" else (40, 90, 160),
            )
            self._add_label(cam.name)
        self.refresh_cameras()

        hands = add_hand_nodes(api, r, models, taxel_point_size=taxel_point_size)
        self.hand_boxes = hands.hand_boxes
        self.skeletons = hands.skeletons
        self.taxel_clouds = hands.taxel_clouds
        self.wrist_frames = hands.wrist_frames
        #: mesh visuals per hand (vendor URDFs given by path; ours are boxes): (link mesh, handle) pairs
        self.link_meshes = hands.link_meshes

        self.objects: dict[str, viser.MeshHandle] = {}
        for k, obj in enumerate(episode.objects):
            mesh = models.object_meshes.get(obj.name)
            if mesh is None:
                continue
            self.objects[obj.name] = api.add_mesh_simple(
                f"{r}/objects/{node_name(obj.name)}",
                mesh.vertices,
                mesh.faces,
                color=OBJECT_COLORS[k % len(OBJECT_COLORS)],
                opacity=0.8,
                visible=False,
            )

        self.correspondence_lines: dict[str, viser.LineSegmentsHandle] = {}
        self.pad_arrows: dict[str, viser.ArrowsHandle] = {}
        for side in models.correspondences:
            self.correspondence_lines[side] = api.add_line_segments(
                f"{r}/correspondence/{side}", np.zeros((1, 2, 3)), (255, 255, 255), thickness=1.0,
                thickness_units="screen", visible=False,
            )  # fmt: skip
        for side in models.gloves:
            self.pad_arrows[side] = api.add_arrows(
                f"{r}/pad_forces/{side}", np.zeros((1, 2, 3)), (255, 60, 40), shaft_radius=0.0015,
                head_radius=0.004, head_length=0.008, visible=False,
            )  # fmt: skip

    # -- layers -----------------------------------------------------------------------------------------
    def set_layers(self, layers: SceneLayers) -> None:
        """Apply every toggle of ``layers`` (group nodes' ``.visible``; frustum images cleared when off)."""
        with self._atomic():
            for g, handle in self.groups.items():
                handle.visible = bool(getattr(layers, g))
            if not layers.camera_images and self.layers.camera_images:
                for f in self.frustums.values():
                    f.image = None
        self.layers = layers

    def set_layer(self, name: str, visible: bool) -> None:
        """One toggle by its :class:`SceneLayers` field name."""
        if name not in {f.name for f in fields(SceneLayers)}:
            raise ValueError(f"unknown scene layer {name!r}")
        self.set_layers(replace(self.layers, **{name: bool(visible)}))

    # -- per frame --------------------------------------------------------------------------------------
    def refresh_cameras(self) -> None:
        """Re-pose the frustums from the streams' cameras (after the episode's extrinsics convention changed)."""
        with self._atomic():
            for cam in self.cameras:
                try:
                    pos, wxyz = position_wxyz(cam.camera().T_world_cam)
                except Exception:  # a camera without extrinsics: hide it rather than fail the scene
                    self.frustums[cam.name].visible = False
                    continue
                handle = self.frustums[cam.name]
                handle.position, handle.wxyz, handle.visible = pos, wxyz, True

    def set_robot_base(self, T_world_robotbase: np.ndarray) -> None:
        """Move the robot-base frame (4, 4: robot base -> DF-2 world)."""
        self.T_world_robotbase = np.asarray(T_world_robotbase, dtype=np.float64)
        self.robot_base_frame.position, self.robot_base_frame.wxyz = position_wxyz(self.T_world_robotbase)

    def set_camera_poses(self, views: Mapping[str, Camera], *, edited: Collection[str] = ()) -> None:
        """Pose the frustums from ``{camera name: Camera}`` (edited poses included; their names in
        ``edited`` are labelled so); names that are not episode cameras are virtual views: their frustums are
        added, and removed once no longer listed."""
        with self._atomic():
            for name, view in views.items():
                handle = self.frustums.get(name)
                if handle is None:
                    fov, aspect = frustum_fov_aspect(view.K, view.width, view.height)
                    handle = self.api.add_camera_frustum(
                        f"{self.root_name}/cameras/{node_name(name)}", fov=fov, aspect=aspect,
                        scale=self.frustum_scale, thickness=2.0, thickness_units="screen", color=VIRTUAL_COLOR,
                    )  # fmt: skip
                    self.frustums[name] = handle
                    self.virtual.add(name)
                    self._add_label(name)
                handle.position, handle.wxyz = position_wxyz(view.T_world_cam)
                handle.visible = True
                label = name + (" (edited)" if name in edited else "")
                if self.frustum_labels[name].text != label:
                    self.frustum_labels[name].text = label
            for name in [n for n in self.virtual if n not in views]:
                self.frustum_labels.pop(name).remove()
                self.frustums.pop(name).remove()
                self.virtual.discard(name)

    def _add_label(self, name: str) -> None:
        self.frustum_labels[name] = self.api.add_label(
            f"{self.root_name}/cameras/{node_name(name)}/label", name, font_screen_scale=0.8, anchor="bottom-left"
        )

    def update(
        self,
        geometry: FrameGeometry,
        *,
        camera_images: Mapping[str, np.ndarray] | None = None,
        robot_only: bool = False,
    ) -> None:
        """Move every handle to ``geometry``; ``camera_images``: ``{camera name: (H, W, 3) uint8 RGB}`` to show
        on the frustums (e.g. the composed thumbnails; shrunk to ``frustum_image_width``). ``robot_only``: only
        the DexH13 hands and the correspondence lines (a parameter edit changes nothing else)."""
        with self._atomic():
            for kind, side in self.hand_boxes:
                if robot_only and kind == "glove":
                    continue
                hands = geometry.gloves if kind == "glove" else geometry.dexh13
                self._update_hand(kind, side, hands.get(side))
            self._update_lines(geometry)
            if robot_only:
                return
            for name, handle in self.objects.items():
                obj = next((o for o in geometry.objects if o.name == name), None)
                if obj is None or not obj.valid:
                    handle.visible = False
                    continue
                handle.position, handle.wxyz = position_wxyz(obj.T_world_obj)
                handle.visible = True
            for side, arrows in self.pad_arrows.items():
                glove = geometry.gloves.get(side)
                k = np.flatnonzero(glove.pad_force > 1e-3) if glove is not None else np.zeros(0, int)
                if glove is None or k.size == 0:
                    arrows.visible = False
                    continue
                c = glove.pad_center[k]
                tips = c + glove.pad_normal[k] * (self.force_arrow_scale * glove.pad_force[k])[:, None]
                arrows.points = np.stack([c, tips], axis=1).astype(np.float32)
                arrows.colors = force_colors(glove.pad_force[k], vmax=self.pad_force_max)
                arrows.visible = True
            if camera_images and self.layers.camera_images:
                self.set_camera_images(camera_images)

    def _update_lines(self, geometry: FrameGeometry) -> None:
        for side, handle in self.correspondence_lines.items():
            lines = geometry.correspondences.get(side)
            if lines is None or len(lines) == 0:
                handle.visible = False
                continue
            col = force_colors(lines.force, vmax=self.force_max)
            handle.points = lines.segments().astype(np.float32)
            handle.colors = np.repeat(col[:, None, :], 2, axis=1)
            handle.visible = True

    def set_camera_images(self, images: Mapping[str, np.ndarray]) -> None:
        """Show ``{camera name: RGB image}`` on the frustums (unknown names are ignored)."""
        for name, image in images.items():
            handle = self.frustums.get(name)
            if handle is None or image is None:
                continue
            img = np.asarray(image)
            if img.shape[1] > self.frustum_image_width:
                h = max(2, round(img.shape[0] * self.frustum_image_width / img.shape[1]))
                img = cv2.resize(img, (self.frustum_image_width, h), interpolation=cv2.INTER_AREA)
            handle.image = np.ascontiguousarray(img)

    def _update_hand(self, kind: str, side: str, hand: HandGeometry | None) -> None:
        key = (kind, side)
        boxes, skeleton, cloud, wrist = (
            self.hand_boxes[key],
            self.skeletons[key],
            self.taxel_clouds[key],
            self.wrist_frames[key],
        )
        meshes = self.link_meshes.get(key, [])
        if hand is None:
            for h in (boxes, skeleton, cloud, wrist, *(m for _, m in meshes)):
                h.visible = False
            return
        for lm, handle in meshes:
            handle.position, handle.wxyz = position_wxyz(hand.T_world_links[lm.link] @ lm.T_link_mesh)
            handle.visible = True
        pose = matrix_to_pose7_wxyz(hand.box_poses())
        boxes.batched_positions = pose[:, :3].astype(np.float32)  # viser keeps them float32
        boxes.batched_wxyzs = pose[:, 3:].astype(np.float32)
        if len(hand.edges):
            skeleton.points = hand.skeleton_segments().astype(np.float32)
        cloud.points = hand.taxels.astype(np.float32)
        cloud.colors = force_colors(hand.taxel_forces, vmax=self.force_max)
        wrist.position, wrist.wxyz = position_wxyz(hand.T_world_wrist)
        for h in (boxes, skeleton, cloud, wrist):
            h.visible = True

    # -- lifetime ---------------------------------------------------------------------------------------
    @contextlib.contextmanager
    def _atomic(self) -> Iterator[None]:
        if self.server is None:
            yield
        else:
            with self.server.atomic():
                yield

    def remove(self) -> None:
        """Remove every node of this scene (the root and its subtree)."""
        self.root.remove()

    def handles(self) -> Sequence[viser.SceneNodeHandle]:
        """Every per-frame handle (for callers that want to attach click callbacks)."""
        return [
            *self.hand_boxes.values(),
            *self.skeletons.values(),
            *self.taxel_clouds.values(),
            *self.wrist_frames.values(),
            *self.objects.values(),
            *self.correspondence_lines.values(),
            *self.pad_arrows.values(),
        ]
