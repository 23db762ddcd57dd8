"""Small hand-made splat scenes for painter, export and workstation tests: flat walls of Gaussians facing the
world's -y (a camera at negative y looking at +y sees them), saved as INRIA ``.ply`` files in the splat's own
frame with a ``splat_scene.json`` holding a known, non-trivial similarity ``S_world_splat``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from robopaint_studio.camera import Camera
from robopaint_studio.geometry import look_at
from robopaint_studio.splat import SH_C0, GaussianSplat, Similarity, SplatScene, save_ply, transform_splat

#: splat -> world used by the test scenes: scale 2, 30 degrees about z, a shift (metres)
S_WORLD_SPLAT = Similarity(scale=2.0, rotation=Rotation.from_euler("z", 30, degrees=True).as_matrix(),
                           translation=np.array([0.3, -0.2, 0.1]))  # fmt: skip


def wall(*, y: float, x: tuple[float, float], z: tuple[float, float], spacing: float = 0.05) -> GaussianSplat:
    """Opaque flat Gaussians on the plane ``y`` (world, metres) over ``x`` x ``z``, coloured by position (a
    gradient, so that a shifted or mis-scaled render shows)."""
    xs = np.arange(x[0], x[1] + 1e-9, spacing)
    zs = np.arange(z[0], z[1] + 1e-9, spacing)
    gx, gz = np.meshgrid(xs, zs)
    n = gx.size
    positions = np.stack([gx.ravel(), np.full(n, y), gz.ravel()], axis=1)
    rgb = np.stack([(gx.ravel() - x[0]) / (x[1] - x[0]), (gz.ravel() - z[0]) / (z[1] - z[0]),
                    np.full(n, 0.4)], axis=1)  # fmt: skip
    # the Gaussian's own z (its thin axis) along world y: -90 degrees about x (wxyz)
    q = np.tile([np.cos(-np.pi / 4), np.sin(-np.pi / 4), 0.0, 0.0], (n, 1))
    return GaussianSplat(positions=positions, scales=np.tile([0.7 * spacing, 0.7 * spacing, 0.002], (n, 1)),
                         rotations_wxyz=q, opacities=np.full(n, 0.99),
                         sh=((rgb - 0.5) / SH_C0)[:, None, :])  # fmt: skip


def save_room(folder: Path, splat_world: GaussianSplat, *, S_world_splat: Similarity = S_WORLD_SPLAT,
              name: str = "room.ply") -> SplatScene:  # fmt: skip
    """``splat_world`` (world frame) written in the splat frame (``inv(S_world_splat)``) as ``folder/name``,
    with the scene file ``folder/splat_scene.json``; the scene as saved."""
    folder.mkdir(parents=True, exist_ok=True)
    save_ply(transform_splat(splat_world, S_world_splat=S_world_splat.inverse()), path=folder / name)
    return SplatScene(splat=folder / name, S_world_splat=S_world_splat).save(folder)


def virtual_view(*, width: int = 160, height: int = 120, f: float = 120.0) -> Camera:
    """A virtual pinhole view at (0, -2.5, 0.5) looking at (0, 0, 0.3): it sees the walls of :func:`wall`."""
    K = np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])
    return Camera(name="virtual_front", kind="virtual", K=K, dist=np.zeros(5), width=width, height=height,
                  T_world_cam=look_at((0.0, -2.5, 0.5), (0.0, 0.0, 0.3)))  # fmt: skip


def facing_wall(view: Camera, *, distance: float, spacing: float = 0.05) -> GaussianSplat:
    """A :func:`wall` ``distance`` metres in front of ``view`` (world frame), square to its optical axis and
    filling its field of view (with a margin)."""
    half_w = 0.6 * distance * view.width / view.K[0, 0]
    half_h = 0.6 * distance * view.height / view.K[1, 1]
    # wall's (x, y, z) -> the camera's (x, z, -y): its plane y = distance becomes the camera's z = distance
    wall_to_cam = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    T = np.asarray(view.T_world_cam, dtype=np.float64)
    S_world_wall = Similarity(scale=1.0, rotation=T[:3, :3] @ wall_to_cam, translation=T[:3, 3])
    flat = wall(y=distance, x=(-half_w, half_w), z=(-half_h, half_h), spacing=spacing)
    return transform_splat(flat, S_world_splat=S_world_wall)
