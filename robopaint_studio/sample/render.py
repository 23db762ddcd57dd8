"""Per-camera rendering of the sample scene with MuJoCo (EGL), with each camera's exact intrinsics and distortion.

The MuJoCo model is authored in the rig's room frame (z up). Cameras are rendered by
:class:`robopaint_studio.render.camera.CameraRenderer` (an ideal pinhole with the real focal lengths on a slightly
larger canvas, warped with ``cv2.remap`` into the distorted image), posed in the room frame. Hence
``geometry.project_points(p, T_world_cam=cam.T_world_cam, K=cam.K, dist=cam.dist)`` lands on the pixel where the
point was drawn, and the depth image holds the camera-frame z (metres).

``MUJOCO_GL`` defaults to ``egl`` (set by the package's ``__init__``, before mujoco is imported).

Workers: a :class:`SceneRenderer` owns GL contexts, which cannot cross processes. It pickles as its
constructor arguments (it is rebuilt on unpickling), and :func:`make_renderer` builds one from a rig and a
script, so a worker process can call it.
"""

from __future__ import annotations

from pathlib import Path

import cv2  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from robopaint_studio.camera import Camera  # noqa: E402
from robopaint_studio.geometry import invert_transform  # noqa: E402
from robopaint_studio.models.frames import T_WRIST_BASE  # noqa: E402
from robopaint_studio.models.glove import GLOVE_JOINT_NAMES as _GLOVE_JOINTS  # noqa: E402
from robopaint_studio.paths import ASSETS_DIR  # noqa: E402
from robopaint_studio.render.camera import CameraRenderer  # noqa: E402
from robopaint_studio.render.camera_maps import CameraMaps  # noqa: E402
from robopaint_studio.sample.aruco import aruco_scene_xml  # noqa: E402
from robopaint_studio.sample.rig import TABLE_SIZE, TABLE_TOP_Z, CameraSpec, Rig  # noqa: E402
from robopaint_studio.sample.script import ObjectSpec, SceneState  # noqa: E402

__all__ = [
    "FOREARM",
    "GLOVE_DIR",
    "MARKERS",
    "MARKER_RADIUS",
    "SCENE_DIR",
    "SceneRenderer",
    "ensure_scene_textures",
    "make_renderer",
]

SCENE_DIR = ASSETS_DIR / "scene"
GLOVE_DIR = ASSETS_DIR / "glove"

#: Test markers: name -> (mujoco body, local point (metres), rgba). ``right_base`` is on the right glove's
#: base_link (local = base_link frame), ``bottle_top`` on the bottle (object frame, centre of the cap).
MARKERS: dict[str, tuple[str, tuple[float, float, float], tuple[float, float, float, float]]] = {
    "right_base": ("R_base_link", (0.0045, 0.011, -0.0445), (1.0, 0.0, 1.0, 1.0)),
    "bottle_top": ("obj_bottle", (0.0, 0.0, 0.2205), (0.0, 1.0, 1.0, 1.0)),
}
MARKER_RADIUS = 0.004

#: Forearm capsule in the glove base_link frame: from, to (metres), radius.
FOREARM = ((-0.035, 0.011, 0.0), (-0.29, 0.011, -0.01), 0.034)


# ------------------------------------------------------------------------------------------ textures
def _write_png(path: Path, img: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img[..., ::-1])


def ensure_scene_textures() -> dict[str, Path]:
    """Procedural textures (deterministic), written to assets/scene/ when missing."""
    paths = {k: SCENE_DIR / f"{k}.png" for k in ("wall", "wood", "floor", "label")}
    if all(p.exists() for p in paths.values()):
        return paths
    rng = np.random.default_rng(7)
    n = 256
    yy, xx = np.mgrid[0:n, 0:n] / n
    # Wall: warm plaster with soft blotches and a few coloured "posters".
    noise = np.asarray(cv2.GaussianBlur(rng.normal(0, 1, (n, n)).astype(np.float32), (0, 0), 6), np.float32)
    wall = np.stack([200 + 18 * noise, 196 + 16 * noise, 184 + 14 * noise], -1)
    for _ in range(5):
        x0, y0 = rng.integers(10, n - 70, 2)
        w, h = rng.integers(30, 60, 2)
        wall[y0 : y0 + h, x0 : x0 + w] = rng.integers(40, 220, 3)
        wall[y0 + 4 : y0 + h - 4 : 6, x0 + 4 : x0 + w - 4] *= 0.8
    # Wood: grain along u.
    grain = np.sin(2 * np.pi * (yy * 9 + 0.4 * np.sin(2 * np.pi * xx * 2) + 0.05 * noise))
    wood = np.stack([150 + 30 * grain, 105 + 22 * grain, 65 + 12 * grain], -1)
    # Floor: tiles.
    tile = ((xx * 4).astype(int) + (yy * 4).astype(int)) % 2
    floor = np.stack([90 + 40 * tile + 8 * noise, 92 + 38 * tile + 8 * noise, 96 + 30 * tile + 8 * noise], -1)
    for k in range(5):
        floor[:, k * n // 4 : k * n // 4 + 2] = 40
        floor[k * n // 4 : k * n // 4 + 2, :] = 40
    # Bottle label: v along the profile (0 bottom .. 1 top), u around: stripes and a "logo".
    label = np.zeros((n, n, 3)) + [40, 140, 90]
    label[int(n * 0.35) : int(n * 0.55)] = [235, 235, 225]
    label[int(n * 0.40) : int(n * 0.50), int(n * 0.1) : int(n * 0.35)] = [200, 40, 40]
    label[int(n * 0.42) : int(n * 0.48), int(n * 0.55) : int(n * 0.9) : 8] = [30, 30, 30]
    label[int(n * 0.85) :] = [230, 200, 40]
    label[int(n * 0.05) : int(n * 0.08)] = [20, 70, 45]
    for name, img in (("wall", wall), ("wood", wood), ("floor", floor), ("label", label)):
        # Images are stored top row = v = 1 (MuJoCo's texture convention flips v).
        _write_png(paths[name], np.clip(img, 0, 255).astype(np.uint8)[::-1])
    return paths


# ------------------------------------------------------------------------------------------ model
def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


def _scene_xml(objects: list[ObjectSpec], tex: dict[str, Path], markers: bool) -> str:
    tx, ty = TABLE_SIZE
    top = TABLE_TOP_Z
    obj_assets, obj_bodies = [], []
    for o in objects:
        mat = f"mat_{o.name}"
        if o.name == "bottle":
            obj_assets.append(f'<material name="{mat}" texture="tex_label" specular="0.3" shininess="0.5"/>')
        else:
            r, g, b, a = o.rgba
            obj_assets.append(f'<material name="{mat}" rgba="{r} {g} {b} {a}" specular="0.2"/>')
        obj_assets.append(f'<mesh name="mesh_{o.name}" file="{o.mesh_path.resolve()}"/>')
        obj_bodies.append(
            f'<body name="obj_{o.name}" mocap="true"><geom type="mesh" mesh="mesh_{o.name}" material="{mat}"/>'
            + "".join(
                f'<geom name="marker_{k}" type="sphere" size="{MARKER_RADIUS}" pos="{p[0]} {p[1]} {p[2]}" '
                f'material="mat_marker_{k}"/>'
                for k, (body, p, _) in MARKERS.items()
                if markers and body == f"obj_{o.name}"
            )
            + "</body>"
        )
    marker_mats = "".join(
        f'<material name="mat_marker_{k}" rgba="{c[0]} {c[1]} {c[2]} 1" emission="1" specular="0" shininess="0"/>'
        for k, (_, _, c) in MARKERS.items()
    )
    fa, fb, fr = FOREARM
    arms = "".join(
        f'<body name="{s}_mount" mocap="true">'
        f'<geom type="capsule" fromto="{fa[0]} {fa[1]} {fa[2]} {fb[0]} {fb[1]} {fb[2]}" size="{fr}" '
        f'material="mat_skin"/>'
        f'<geom type="capsule" fromto="{fa[0]} {fa[1]} {fa[2] + 0.03} {fa[0] - 0.1} {fa[1]} {fa[2] + 0.025}" '
        f'size="0.03" material="mat_sleeve"/></body>'
        for s in ("R", "L")
    )
    legs = "".join(
        f'<geom type="box" size="0.03 0.03 {top / 2}" pos="{sx * (tx / 2 - 0.06)} {sy * (ty / 2 - 0.06)} {top / 2}" '
        f'material="mat_leg"/>'
        for sx in (-1, 1)
        for sy in (-1, 1)
    )
    aruco_asset, aruco_geom = aruco_scene_xml()
    return f"""
<mujoco model="robopaint_sample_scene">
  <compiler angle="radian"/>
  <statistic extent="2" center="0 0 1"/>
  <visual>
    <quality shadowsize="0" offsamples="4"/>
    <map znear="0.01" zfar="10"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.35 0.35 0.35" specular="0.05 0.05 0.05"/>
    <global offwidth="64" offheight="64"/>
  </visual>
  <asset>
    <texture name="tex_wall" type="2d" file="{tex["wall"]}"/>
    <texture name="tex_wood" type="2d" file="{tex["wood"]}"/>
    <texture name="tex_floor" type="2d" file="{tex["floor"]}"/>
    <texture name="tex_label" type="2d" file="{tex["label"]}"/>
    <material name="mat_wall" texture="tex_wall" texrepeat="3 2" specular="0"/>
    <material name="mat_floor" texture="tex_floor" texrepeat="6 6" specular="0.1"/>
    <material name="mat_table" texture="tex_wood" texrepeat="2 1" specular="0.15"/>
    <material name="mat_leg" rgba="0.3 0.22 0.15 1"/>
    <material name="mat_skin" rgba="0.85 0.66 0.55 1" specular="0.1"/>
    <material name="mat_sleeve" rgba="0.2 0.3 0.55 1" specular="0.05"/>
    {marker_mats}
    {aruco_asset}
    {"".join(obj_assets)}
  </asset>
  <worldbody>
    <light name="key" directional="true" pos="0.5 -0.6 3" dir="-0.2 0.3 -1" diffuse="0.7 0.7 0.65"
           specular="0.1 0.1 0.1" castshadow="false"/>
    <light name="fill" directional="true" pos="-1 1 3" dir="0.4 -0.3 -1" diffuse="0.25 0.26 0.3"
           specular="0 0 0" castshadow="false"/>
    <geom name="floor" type="plane" size="4 4 0.1" material="mat_floor"/>
    <geom name="wall_n" type="box" size="4 0.02 1.5" pos="0 2.2 1.5" material="mat_wall"/>
    <geom name="wall_s" type="box" size="4 0.02 1.5" pos="0 -2.2 1.5" material="mat_wall"/>
    <geom name="wall_e" type="box" size="0.02 4 1.5" pos="2.2 0 1.5" material="mat_wall" euler="0 0 0"/>
    <geom name="wall_w" type="box" size="0.02 4 1.5" pos="-2.2 0 1.5" material="mat_wall"/>
    <geom name="table_top" type="box" size="{tx / 2} {ty / 2} 0.02" pos="0 0 {top - 0.02}" material="mat_table"/>
    {aruco_geom}
    {legs}
    {"".join(obj_bodies)}
    {arms}
    <camera name="render_cam" pos="0 0 1"/>
  </worldbody>
</mujoco>
"""


def _build_model(objects: list[ObjectSpec], markers: bool, offsize: tuple[int, int]) -> mujoco.MjModel:
    tex = ensure_scene_textures()
    spec = mujoco.MjSpec.from_string(_scene_xml(objects, tex, markers))
    for side, prefix in (("right", "R"), ("left", "L")):
        glove = mujoco.MjSpec.from_file(str(GLOVE_DIR / f"exoskeleton_glove_{side}.urdf"))
        mount = spec.body(f"{prefix}_mount")
        frame = mount.add_frame()
        frame.attach_body(glove.worldbody.first_body(), f"{prefix}_", "")
    if markers:
        for k, (body, p, _) in MARKERS.items():
            if body.startswith(("R_", "L_")):
                spec.body(body).add_geom(
                    name=f"marker_{k}",
                    type=mujoco.mjtGeom.mjGEOM_SPHERE,
                    size=[MARKER_RADIUS, 0, 0],
                    pos=list(p),
                    material=f"mat_marker_{k}",
                )
    for g in spec.geoms:
        g.contype = 0
        g.conaffinity = 0
    spec.visual.global_.offwidth = int(offsize[0])
    spec.visual.global_.offheight = int(offsize[1])
    return spec.compile()


class SceneRenderer:
    """Renders :class:`SceneState` snapshots for any camera of a rig (via :class:`CameraRenderer`)."""

    def __init__(self, rig: Rig, objects: list[ObjectSpec], *, markers: bool = False) -> None:
        self._args = (rig, objects, markers)
        self.rig = rig
        self.objects = list(objects)
        self.markers = markers
        canvases = [CameraMaps(c.K, c.dist, c.width, c.height).canvas for c in rig.all_cameras()]
        self._last_state: SceneState | None = None
        self._build((max(c[0] for c in canvases), max(c[1] for c in canvases)))

    def _build(self, offsize: tuple[int, int]) -> None:
        self.model = _build_model(self.objects, self.markers, offsize)
        self.data = mujoco.MjData(self.model)
        self._camera = CameraRenderer(self.model)
        self._T_room_world = invert_transform(self.rig.T_world_room)
        m = self.model
        self._qadr = {p: np.array([m.joint(f"{p}_{n}").qposadr[0] for n in _GLOVE_JOINTS]) for p in ("R", "L")}
        self._mocap = {
            name: m.body(name).mocapid[0] for name in ["R_mount", "L_mount", *[f"obj_{o.name}" for o in self.objects]]
        }

    def __reduce__(self):
        return (_rebuild, self._args)

    def close(self) -> None:
        self._camera.close()

    def set_state(self, state: SceneState) -> None:
        self._last_state = state
        m, d = self.model, self.data
        W2R = self._T_room_world
        d.qpos[self._qadr["R"]] = state.joints_right
        d.qpos[self._qadr["L"]] = state.joints_left
        poses = {
            "R_mount": W2R @ state.T_world_wrist_right @ T_WRIST_BASE,
            "L_mount": W2R @ state.T_world_wrist_left @ T_WRIST_BASE,
        }
        for o in self.objects:
            T = state.T_world_obj.get(o.name)
            poses[f"obj_{o.name}"] = W2R @ T if T is not None else np.diag([1.0, 1, 1, 1]) @ _far_away()
        for name, T in poses.items():
            i = self._mocap[name]
            d.mocap_pos[i] = T[:3, 3]
            d.mocap_quat[i] = _quat_wxyz(T[:3, :3])
        mujoco.mj_kinematics(m, d)

    def view(self, cam: CameraSpec) -> Camera:
        """``cam`` posed in the model's (room) frame."""
        T_room_cam = self._T_room_world @ np.asarray(cam.T_world_cam, dtype=np.float64)
        return Camera(name=cam.name, kind="rgb" if cam.kind == "rgb" else "rgbd", K=cam.K, dist=cam.dist,
                      width=cam.width, height=cam.height, T_world_cam=T_room_cam)  # fmt: skip

    # -------------------------------------------------------------------------------------------- API
    def render(
        self, cam: CameraSpec, state: SceneState | None = None, *, depth: bool = False
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(rgb (H, W, 3) uint8, depth (H, W) float32 metres or None) of ``cam`` for ``state``
        (None: the state last set)."""
        state = state if state is not None else self._last_state
        if state is not None:
            self.set_state(state)
        out = self._camera.render(self.data, self.view(cam), rgb=True, depth=depth)
        assert out.rgb is not None  # asked for with rgb=True
        return out.rgb, out.depth


def _far_away() -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, -50.0]
    return T


def _rebuild(rig: Rig, objects: list[ObjectSpec], markers: bool) -> SceneRenderer:
    return SceneRenderer(rig, objects, markers=markers)


def make_renderer(rig: Rig, script, *, markers: bool = False) -> SceneRenderer:
    """A renderer for ``script``'s objects and ``rig``'s cameras (call it inside each worker process)."""
    return SceneRenderer(rig, script.objects, markers=markers)
