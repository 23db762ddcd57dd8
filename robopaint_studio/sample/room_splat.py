"""A 3D Gaussian Splatting capture of the sample's room, made from the generator's own MuJoCo scene:
:func:`make_room_splat`, :func:`write_room_splat`, and the truth it hides, :func:`room_splat_similarity`.

What a capture would hold: the static room (walls, floor, table, the ArUco card, the objects that never move in
the script), not the hands nor the objects they carry. How: the scene is rendered with colour and depth from
many virtual pinhole viewpoints (rings around the table, as a person walking round with a phone would film,
looking across it to the walls and floor); every pixel is unprojected to a point with its surface
normal; points are merged on a voxel grid (fine over the table, coarse elsewhere; a view only feeds a voxel its
pixel footprint can resolve) into one flat Gaussian each: a disc in the surface's plane a little wider than the
voxel, opacity high, and SH degree 1 fitted by least squares to the colours the views saw it with (MuJoCo's
headlight sits at the camera, so a surface's diffuse shading ``n . -d`` is linear in the view direction ``d``:
exactly what degree 1 holds; with degree 0, the mean, the sample's cameras are 0.2-0.8 dB further off their plates).

The splat is written in its own *splat frame*, deliberately not the world, as structure from motion would leave
it: ``p_world = s R p_splat + t`` with a scale, rotation and translation drawn from the seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from robopaint_studio.geometry import look_at
from robopaint_studio.sample.render import SceneRenderer
from robopaint_studio.sample.rig import TABLE_SIZE, TABLE_TOP_Z, CameraSpec, Rig, make_rig
from robopaint_studio.sample.script import SampleScript, SceneState
from robopaint_studio.splat.align import Similarity, transform_splat
from robopaint_studio.splat.gaussians import GaussianSplat
from robopaint_studio.splat.ply import save_ply
from robopaint_studio.splat.sh import SH_C0, sh_basis

__all__ = ["RoomSplatOptions", "make_room_splat", "room_splat_similarity", "write_room_splat"]


@dataclass(frozen=True, kw_only=True)
class RoomSplatOptions:
    """How finely the room is captured."""

    #: voxel edge (metres) over the table top and what stands on it
    table_voxel: float = 0.0035
    #: voxel edge (metres) on the table where the colour changes sharply (the marker's edges, the cup's
    #: outline): finer, as 3DGS densifies where its image gradients are large
    edge_voxel: float = 0.0012
    #: colour step (0-1, grey, between a pixel's neighbours) that makes it an edge
    edge_step: float = 0.12
    #: voxel edge (metres) within :attr:`near_radius` of the table's centre (floor round it, legs, sides)
    near_voxel: float = 0.01
    near_radius: float = 1.3
    #: voxel edge (metres) further out (the walls, the far floor: metres from every camera)
    far_voxel: float = 0.025
    #: size of every virtual view (pixels) and its focal length as a fraction of the width
    view_size: tuple[int, int] = (640, 400)
    focal_fraction: float = 0.9
    #: Gaussian std-dev in the surface plane per voxel edge: neighbours overlap so no background shows through
    disc_sigma: float = 0.6
    #: std-dev across the surface per voxel edge: flat, like an optimised splat of a plane
    flat_sigma: float = 0.08
    opacity: float = 0.98
    #: ridge on the degree-1 coefficients, per sample (a voxel seen from one side only keeps its mean colour
    #: for views from elsewhere instead of extrapolating)
    sh1_ridge: float = 0.02


def room_splat_similarity(*, seed: int = 0) -> Similarity:
    """The true ``S_world_splat`` of the room splat made with ``seed``: scale in [0.6, 1.7], any rotation,
    a translation of up to 2 units per axis (what alignment has to recover)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5B1A7]))
    rotation = Rotation.random(random_state=rng).as_matrix()
    return Similarity(scale=float(rng.uniform(0.6, 1.7)), rotation=rotation,
                      translation=rng.uniform(-2.0, 2.0, size=3))  # fmt: skip


def _static_objects(script: SampleScript) -> list[str]:
    """Objects whose pose is the same all episode long (a room capture would hold them)."""
    times = np.linspace(0.0, script.duration_s, 25)
    states = [script.state_at(float(t)) for t in times]
    first = states[0].T_world_obj
    return [o.name for o in script.objects
            if all(np.allclose(s.T_world_obj[o.name], first[o.name], atol=1e-9) for s in states)]  # fmt: skip


def _empty_room_state(script: SampleScript, keep: list[str]) -> SceneState:
    state = script.state_at(0.0)
    far = np.eye(4)
    far[:3, 3] = [0.0, 0.0, -50.0]  # under the floor: out of every view
    return SceneState(
        t_s=0.0, joints_right=state.joints_right, joints_left=state.joints_left, T_world_wrist_right=far,
        T_world_wrist_left=far, T_world_obj={k: v for k, v in state.T_world_obj.items() if k in keep},
        obj_valid=state.obj_valid, grasp=0.0,
    )  # fmt: skip


def _viewpoints() -> list[np.ndarray]:
    """T_room_cam of the virtual views (OpenCV optical frames): rings round the table, as a person filming
    the room walks round it. Every view looks across the table, so the walls are filmed from where the rig's
    cameras see them: MuJoCo's headlight follows the camera, and a degree-0 Gaussian can only hold the mean of
    the shading it was filmed under (views straight at a wall, from the middle of the room, made the walls a
    grazing camera sees brighter than it sees them)."""
    poses: list[np.ndarray] = []
    tx, ty = TABLE_SIZE
    # (distance from the table's centre, height, views, height looked at)
    rings = ((0.5, 1.1, 16, TABLE_TOP_Z), (0.75, 1.25, 16, TABLE_TOP_Z), (1.2, 1.6, 16, TABLE_TOP_Z),
             (1.6, 1.15, 12, TABLE_TOP_Z), (1.3, 1.4, 12, 1.2), (1.0, 1.1, 12, 0.2))  # fmt: skip
    for ring, (distance, height, count, target_z) in enumerate(rings):
        for k in range(count):
            az = 2 * np.pi * (k + 0.5 * ring) / count
            # spots spread over the table top (and the far wall / floor through it for the last rings)
            target = np.array([0.3 * tx * np.cos(3 * az), 0.3 * ty * np.sin(2 * az), target_z])
            eye = np.array([distance * np.cos(az), distance * np.sin(az), height])
            poses.append(look_at(eye, target))
    return poses


def _edges(rgb: np.ndarray, step: float) -> np.ndarray:
    """(H, W) pixels within 2 of a colour step above ``step``: a band wide enough that no coarse voxel
    next to it mixes both sides."""
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
    gx, gy = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3) / 8, cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3) / 8
    strong = (np.hypot(gx, gy) * 2 > step).astype(np.uint8)
    return cv2.dilate(strong, np.ones((5, 5), np.uint8)) > 0


def _view_points(
    rgb: np.ndarray, depth: np.ndarray, K: np.ndarray, T_room_cam: np.ndarray, far: float, edge_step: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(points room, colours [0, 1], unit normals room facing the camera, footprint metres per pixel, on an
    edge, unit view directions room: from the camera's centre to the point)."""
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    z = depth.astype(np.float64)
    P = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=-1)
    # normals from central differences; a depth jump (an occluding edge) gives no trustworthy normal
    dx, dy = P[1:-1, 2:] - P[1:-1, :-2], P[2:, 1:-1] - P[:-2, 1:-1]
    n = np.cross(dx, dy)
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    inner = z[1:-1, 1:-1]
    jumps = np.maximum.reduce([np.abs(z[1:-1, 2:] - z[1:-1, :-2]), np.abs(z[2:, 1:-1] - z[:-2, 1:-1])])
    ok = (inner < 0.98 * far) & (inner > 0.05) & (jumps < 0.05 * inner)
    P, n = P[1:-1, 1:-1][ok], n[ok]
    n *= -np.sign((n * P).sum(axis=1, keepdims=True))  # towards the camera
    R, t = T_room_cam[:3, :3], T_room_cam[:3, 3]
    colours = rgb[1:-1, 1:-1][ok].astype(np.float64) / 255.0
    edges = _edges(rgb, edge_step)[1:-1, 1:-1][ok]
    view = P / np.linalg.norm(P, axis=1, keepdims=True)
    return P @ R.T + t, colours, n @ R.T, inner[ok] / K[0, 0], edges, view @ R.T


_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def _sh_values(colours: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Per sample, what the voxel's least-squares SH fit sums: ``Y`` (3), ``Y_i Y_j`` (6), ``(c - 0.5) Y`` (9)."""
    Y = sh_basis(directions, degree=1)[:, 1:]  # the degree-1 terms (the constant is fitted apart)
    c = colours - 0.5
    return np.concatenate([Y, np.stack([Y[:, i] * Y[:, j] for i, j in _PAIRS], axis=1),
                           (c[:, :, None] * Y[:, None, :]).reshape(-1, 9)], axis=1)  # fmt: skip


def _fit_sh1(mean_colour: np.ndarray, sums: np.ndarray, count: np.ndarray, ridge: float) -> np.ndarray:
    """(M, 4, 3) SH coefficients per voxel from its sample sums (:func:`_sh_values`, in that order): least squares
    of ``c - 0.5 = a_0 C0 + sum_k a_k Y_k`` with a ridge on ``a_1..a_3``."""
    m = len(count)
    n = count[:, 0]
    sum_y = sums[:, :3]
    yy = np.zeros((m, 3, 3))
    for col, (i, j) in enumerate(_PAIRS):
        yy[:, i, j] = yy[:, j, i] = sums[:, 3 + col]
    cy = sums[:, 9:18].reshape(m, 3, 3)  # [voxel, channel, k]
    A = np.zeros((m, 4, 4))
    A[:, 0, 0] = SH_C0**2 * n
    A[:, 0, 1:] = A[:, 1:, 0] = SH_C0 * sum_y
    A[:, 1:, 1:] = yy + ridge * n[:, None, None] * np.eye(3)
    b = np.zeros((m, 4, 3))
    b[:, 0, :] = SH_C0 * (mean_colour - 0.5) * n[:, None]
    b[:, 1:, :] = np.transpose(cy, (0, 2, 1))
    return np.linalg.solve(A, b)


def _tier(points: np.ndarray, edges: np.ndarray, options: RoomSplatOptions) -> np.ndarray:
    """0 on an edge on the table, 1 elsewhere on the table top (and what stands on it), 2 near the table, 3
    further out."""
    tx, ty = TABLE_SIZE
    on_table = ((np.abs(points[:, 0]) < tx / 2 - 0.002) & (np.abs(points[:, 1]) < ty / 2 - 0.002)
                & (points[:, 2] > TABLE_TOP_Z - 0.002) & (points[:, 2] < TABLE_TOP_Z + 0.4))  # fmt: skip
    near = np.hypot(points[:, 0], points[:, 1]) < options.near_radius
    return np.where(on_table, np.where(edges, 0, 1), np.where(near, 2, 3))


def _voxels(options: RoomSplatOptions) -> tuple[float, float, float, float]:
    return options.edge_voxel, options.table_voxel, options.near_voxel, options.far_voxel


def _voxel_keys(points: np.ndarray, voxel: float) -> np.ndarray:
    # 21 bits per axis: +-1 M voxels, +-3 km at 3 mm
    ijk = np.floor(points / voxel).astype(np.int64) + (1 << 20)
    return (ijk[:, 0] << 42) | (ijk[:, 1] << 21) | ijk[:, 2]


def _merge(keys: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per unique key, the sum of ``values`` rows (the last column counts)."""
    unique, inverse = np.unique(keys, return_inverse=True)
    sums = np.stack([np.bincount(inverse, weights=values[:, c], minlength=len(unique))
                     for c in range(values.shape[1])], axis=1)  # fmt: skip
    return unique, sums


def _quat_z_to_wxyz(normals: np.ndarray) -> np.ndarray:
    """wxyz quaternions rotating +z onto each unit normal (the shortest arc)."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, normals)
    w = 1.0 + normals[:, 2]
    q = np.concatenate([w[:, None], axis], axis=1)
    flipped = w < 1e-9  # normal = -z: any half turn about a horizontal axis
    q[flipped] = [0.0, 1.0, 0.0, 0.0]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _room_gaussians_room_frame(rig: Rig, script: SampleScript, options: RoomSplatOptions) -> GaussianSplat:
    keep = _static_objects(script)
    renderer = SceneRenderer(rig, [o for o in script.objects if o.name in keep])
    renderer.set_state(_empty_room_state(script, keep))
    far = float(renderer.model.vis.map.zfar * renderer.model.stat.extent)
    w, h = options.view_size
    f = options.focal_fraction * w
    K = np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])
    tiers: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in _voxels(options)]
    try:
        for i, T_room_cam in enumerate(_viewpoints()):
            spec = CameraSpec(name=f"capture_{i}", kind="rgb", width=w, height=h, K=K, dist=np.zeros(5),
                              T_world_cam=rig.T_world_room @ T_room_cam)  # fmt: skip
            rgb, depth = renderer.render(spec, depth=True)
            assert depth is not None  # asked for with depth=True
            points, colours, normals, footprint, edges, view = _view_points(rgb, depth, K, T_room_cam, far,
                                                                            options.edge_step)  # fmt: skip
            tier = _tier(points, edges, options)
            for k, voxel in enumerate(_voxels(options)):
                pick = (tier == k) & (footprint <= voxel)
                values = np.concatenate([points[pick], colours[pick], normals[pick],
                                         _sh_values(colours[pick], view[pick]), np.ones((pick.sum(), 1))], 1)
                tiers[k].append(_merge(_voxel_keys(points[pick], voxel), values))
    finally:
        renderer.close()
    parts = []
    for merged, voxel in zip(tiers, _voxels(options), strict=True):
        keys, sums = _merge(np.concatenate([k for k, _ in merged]), np.concatenate([s for _, s in merged]))
        del keys
        # each view's voxel sums carry their own counts: a weighted mean over all pixels
        count = sums[:, -1:]
        mean = sums[:, :-1] / count
        normals = mean[:, 6:9] / np.maximum(np.linalg.norm(mean[:, 6:9], axis=1, keepdims=True), 1e-12)
        sigma = np.array([options.disc_sigma, options.disc_sigma, options.flat_sigma]) * voxel
        sh = _fit_sh1(mean[:, 3:6], sums[:, 9:27], count, options.sh1_ridge)
        parts.append((mean[:, :3], sh, normals, np.broadcast_to(sigma, (len(mean), 3))))
    positions, sh, normals, scales = (np.concatenate([p[i] for p in parts]) for i in range(4))
    return GaussianSplat(
        positions=positions, scales=scales, rotations_wxyz=_quat_z_to_wxyz(normals),
        opacities=np.full(len(positions), options.opacity), sh=sh,
    )  # fmt: skip


def make_room_splat(
    *, seed: int = 0, duration_s: float = 5.0, options: RoomSplatOptions | None = None
) -> GaussianSplat:
    """The room of the sample made with ``seed`` (and ``duration_s``: which objects stay put) as Gaussians in
    the splat frame (``p_world = S p_splat`` with ``S = room_splat_similarity(seed=seed)``). Small rig only."""
    rig = make_rig(seed=seed)
    script = SampleScript(seed=seed, duration_s=duration_s, rig=rig)
    room = _room_gaussians_room_frame(rig, script, options or RoomSplatOptions())
    T = rig.T_world_room
    S_world_room = Similarity(scale=1.0, rotation=T[:3, :3], translation=T[:3, 3])
    world = transform_splat(room, S_world_splat=S_world_room)
    return transform_splat(world, S_world_splat=room_splat_similarity(seed=seed).inverse())


def write_room_splat(
    path: str | Path, *, seed: int = 0, duration_s: float = 5.0, options: RoomSplatOptions | None = None
) -> Path:
    """:func:`make_room_splat` written at ``path`` (INRIA ``.ply``, SH degree 1, atomically); returns it."""
    target = Path(path)
    save_ply(make_room_splat(seed=seed, duration_s=duration_s, options=options), path=target)
    return target
