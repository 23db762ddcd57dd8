"""The synthetic capture rig of the sample episodes: RGB cameras and RGB-D cameras around a table.

The scene is authored in a *room* frame (z up, floor at z = 0, table top at ``TABLE_TOP_Z``, table centred
on the origin, the person standing on the -y side facing +y). DF-2 expresses everything in one *world*
frame whose origin is the colour optical frame of ``RGBD_0``; :attr:`Rig.T_world_room` converts, so the
``RGBD_0`` colour camera's ``T_world_cam`` is the identity.

Camera frames are OpenCV optical frames (x right, y down, z forward). ``K`` uses the convention of
:func:`robopaint_studio.geometry.project_points` (pixel centres at integer coordinates).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robopaint_studio.geometry import invert_transform, look_at, make_transform

#: Height of the table top in the room frame (metres).
__all__ = ["TABLE_SIZE", "TABLE_TOP_Z", "WORKSPACE_CENTER_ROOM", "CameraSpec", "Rig", "RgbdSpec", "make_rig"]

TABLE_TOP_Z = 0.75
#: Table top extent (x, y) in metres, centred on the room origin.
TABLE_SIZE = (1.2, 0.8)
#: Centre of the manipulation workspace in the room frame (what the cameras look at).
WORKSPACE_CENTER_ROOM = np.array([0.0, 0.0, TABLE_TOP_Z + 0.12])

#: RGB camera ids of the small and the full rig (deliberately not contiguous, as in real files).
SMALL_RGB_IDS = (0, 2, 5)
FULL_RGB_IDS = (0, 1, 2, 4, 6, 7, 8, 9, 11, 12, 14)


@dataclass(frozen=True, eq=False)
class CameraSpec:
    """One pinhole camera with OpenCV distortion, posed in the DF-2 world frame."""

    name: str
    #: "rgb" | "rgbd_color" | "rgbd_left" | "rgbd_right"
    kind: str
    width: int
    height: int
    #: (3, 3) intrinsics, pixel centres at integer coordinates.
    K: np.ndarray
    #: OpenCV distortion: 8 coefficients (k1, k2, p1, p2, k3, k4, k5, k6) for RGB, 5 for RGB-D streams.
    dist: np.ndarray
    #: (4, 4) camera -> world (OpenCV optical camera frame).
    T_world_cam: np.ndarray

    @property
    def size(self) -> tuple[int, int]:
        """(width, height)."""
        return self.width, self.height


@dataclass
class RgbdSpec:
    """An RGB-D camera: a colour camera and a stereo pair rigidly mounted with it."""

    name: str
    color: CameraSpec
    left: CameraSpec
    right: CameraSpec
    #: (4, 4) "left_to_color": maps left-eye coordinates to the colour frame (metres).
    T_color_left: np.ndarray
    #: (4, 4) maps right-eye coordinates to the colour frame (metres).
    T_color_right: np.ndarray = field(default_factory=lambda: np.eye(4))


@dataclass
class Rig:
    rgb: list[CameraSpec]
    rgbd: list[RgbdSpec]
    #: (4, 4) room -> world (world = RGBD_0 colour optical frame).
    T_world_room: np.ndarray

    @property
    def T_room_world(self) -> np.ndarray:
        return invert_transform(self.T_world_room)

    def all_cameras(self) -> list[CameraSpec]:
        """Every image stream: the RGB cameras, then colour, left, right of each RGB-D camera."""
        out = list(self.rgb)
        for r in self.rgbd:
            out += [r.color, r.left, r.right]
        return out

    def camera(self, name: str) -> CameraSpec:
        for cam in self.all_cameras():
            if cam.name == name:
                return cam
        raise KeyError(name)


def _intrinsics(rng: np.random.Generator, width: int, height: int, f_scale: tuple[float, float]) -> np.ndarray:
    f = rng.uniform(*f_scale) * width
    fx = f * rng.uniform(0.998, 1.002)
    fy = f * rng.uniform(0.998, 1.002)
    # Principal point off-centre by 0.4 % .. 2 % of the size, either way.
    cx = (width - 1) / 2 + rng.choice([-1.0, 1.0]) * rng.uniform(0.004, 0.02) * width
    cy = (height - 1) / 2 + rng.choice([-1.0, 1.0]) * rng.uniform(0.004, 0.02) * height
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def _dist_rgb(rng: np.random.Generator) -> np.ndarray:
    k1 = rng.uniform(-0.1, 0.06)
    k2 = rng.uniform(-0.03, 0.04)
    p1, p2 = rng.uniform(-8e-4, 8e-4, size=2)
    k3 = rng.uniform(-0.01, 0.01)
    k4, k5, k6 = rng.uniform(-0.004, 0.004, size=3)
    return np.array([k1, k2, p1, p2, k3, k4, k5, k6])


def _dist_rgbd(rng: np.random.Generator) -> np.ndarray:
    return np.array(
        [rng.uniform(-0.05, 0.05), rng.uniform(-0.03, 0.03), *rng.uniform(-5e-4, 5e-4, size=2),
         rng.uniform(-0.005, 0.005)]
    )


def _ring_pose(rng: np.random.Generator, azimuth: float, distance: float, height: float) -> np.ndarray:
    """T_room_cam of a camera on a ring around the workspace, looking at it (with a little jitter)."""
    target = WORKSPACE_CENTER_ROOM + rng.uniform(-0.04, 0.04, size=3) * [1, 1, 0.5]
    horiz = np.sqrt(max(distance**2 - (height - target[2]) ** 2, 0.05))
    eye = np.array([target[0] + horiz * np.cos(azimuth), target[1] + horiz * np.sin(azimuth), height])
    T = look_at(eye, target, up=(0.0, 0.0, 1.0))
    # A small roll about the optical axis, as real mounts are never perfectly level.
    roll = rng.uniform(-0.04, 0.04)
    c, s = np.cos(roll), np.sin(roll)
    return T @ make_transform(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]))


def make_rig(*, seed: int, full: bool = False) -> Rig:
    """The camera rig of a sample episode, deterministic per ``seed``.

    ``full=False``: RGB_Camera{0,2,5} at 480x300 and RGBD_{0,1} at 320x180 (tests, quick samples).
    ``full=True``: 11 RGB cameras at 1920x1200 (non-contiguous ids) and RGBD_{0,1,2} at 1280x720.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x51A7]))
    rgb_ids = FULL_RGB_IDS if full else SMALL_RGB_IDS
    rgb_size = (1920, 1200) if full else (480, 300)
    rgbd_size = (1280, 720) if full else (320, 180)
    n_rgbd = 3 if full else 2

    # RGB-D cameras: RGBD_0 faces the person from across the table, high; others at the sides.
    rgbd_az = [np.pi / 2, np.pi / 2 + 1.0, np.pi / 2 - 1.1][:n_rgbd]
    rgbd_room = []
    for k, az in enumerate(rgbd_az):
        rgbd_room.append(_ring_pose(rng, az + rng.uniform(-0.08, 0.08), rng.uniform(0.95, 1.15),
                                    rng.uniform(1.30, 1.45) if k == 0 else rng.uniform(1.15, 1.40)))
    T_room_rgbd0 = rgbd_room[0]
    T_world_room = invert_transform(T_room_rgbd0)

    # RGB cameras spread around the table (the person stands at azimuth -pi/2, cameras avoid right behind).
    n = len(rgb_ids)
    az0 = -np.pi / 2 + 0.55
    span = 2 * np.pi - 1.1
    rgb: list[CameraSpec] = []
    for i, cam_id in enumerate(rgb_ids):
        az = az0 + span * (i + 0.5) / n + rng.uniform(-0.1, 0.1)
        T_room_cam = _ring_pose(rng, az, rng.uniform(0.85, 1.5), rng.uniform(1.05, 1.75))
        rgb.append(
            CameraSpec(
                name=f"RGB_Camera{cam_id}", kind="rgb", width=rgb_size[0], height=rgb_size[1],
                K=_intrinsics(rng, *rgb_size, (0.8, 1.05)), dist=_dist_rgb(rng),
                T_world_cam=T_world_room @ T_room_cam,
            )
        )

    rgbd: list[RgbdSpec] = []
    for k, T_room_color in enumerate(rgbd_room):
        name = f"RGBD_{k}"
        T_world_color = np.eye(4) if k == 0 else T_world_room @ T_room_color
        T_color_left = make_transform(
            translation=np.array([-0.03 + rng.uniform(-5e-4, 5e-4), rng.uniform(-5e-4, 5e-4), 0])
        )
        T_color_right = make_transform(
            translation=np.array([0.02 + rng.uniform(-5e-4, 5e-4), rng.uniform(-5e-4, 5e-4), 0])
        )
        specs = {}
        for kind, T_c_eye in (("color", np.eye(4)), ("left", T_color_left), ("right", T_color_right)):
            specs[kind] = CameraSpec(
                name=name if kind == "color" else f"{name}_{kind}", kind=f"rgbd_{kind}",
                width=rgbd_size[0], height=rgbd_size[1],
                K=_intrinsics(rng, *rgbd_size, (0.72, 0.8) if kind == "color" else (0.62, 0.68)),
                dist=_dist_rgbd(rng), T_world_cam=T_world_color @ T_c_eye,
            )
        rgbd.append(RgbdSpec(name=name, color=specs["color"], left=specs["left"], right=specs["right"],
                             T_color_left=T_color_left, T_color_right=T_color_right))
    return Rig(rgb=rgb, rgbd=rgbd, T_world_room=T_world_room)
