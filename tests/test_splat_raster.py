"""The CPU splat rasteriser (robopaint_studio.splat.raster) against a brute-force NumPy reference and against the
camera model: footprint, depth, view-dependent colour, lens distortion."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robopaint_studio.camera import Camera
from robopaint_studio.geometry import invert_transform, look_at, transform_points
from robopaint_studio.splat import SH_C1, GaussianSplat, render_splat, sh_colors


def _camera(*, width: int, height: int, f: float, eye, target, dist=None) -> Camera:
    K = np.array([[f, 0.0, (width - 1) / 2 + 0.7], [0.0, f * 1.05, (height - 1) / 2 - 0.4], [0.0, 0.0, 1.0]])
    return Camera(
        name="test", kind="virtual", K=K, dist=np.zeros(5) if dist is None else np.asarray(dist, float),
        width=width, height=height, T_world_cam=look_at(eye, target),
    )  # fmt: skip


def _splat(positions, scales, quats_wxyz, opacities, sh) -> GaussianSplat:
    return GaussianSplat(
        positions=np.asarray(positions, np.float32), scales=np.asarray(scales, np.float32),
        rotations_wxyz=np.asarray(quats_wxyz, np.float32), opacities=np.asarray(opacities, np.float32),
        sh=np.asarray(sh, np.float32),
    )  # fmt: skip


def _reference(splat: GaussianSplat, camera: Camera, background) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every Gaussian at every pixel, sorted by depth, composited without tiles or early termination."""
    T_cam_world = invert_transform(camera.T_world_cam)
    W = T_cam_world[:3, :3]
    p = transform_points(T_cam_world, splat.positions.astype(np.float64))
    R = Rotation.from_quat(splat.rotations_wxyz.astype(np.float64)[:, [1, 2, 3, 0]]).as_matrix()
    s2 = splat.scales.astype(np.float64) ** 2
    sigma = np.einsum("nij,nj,nkj->nik", R, s2, R)
    fx, fy, cx, cy = camera.K[0, 0], camera.K[1, 1], camera.K[0, 2], camera.K[1, 2]
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    J = np.zeros((len(p), 2, 3))
    J[:, 0, 0], J[:, 0, 2] = fx / z, -fx * x / z**2
    J[:, 1, 1], J[:, 1, 2] = fy / z, -fy * y / z**2
    JW = J @ W
    cov2 = JW @ sigma @ JW.transpose(0, 2, 1) + 0.3 * np.eye(2)
    conic = np.linalg.inv(cov2)
    mean = np.stack([fx * x / z + cx, fy * y / z + cy], axis=1)
    eye = camera.T_world_cam[:3, 3]
    view = splat.positions - eye
    colors = sh_colors(splat.sh, directions=view / np.linalg.norm(view, axis=1, keepdims=True))
    ys, xs = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    C = np.zeros((camera.height, camera.width, 3))
    T = np.ones((camera.height, camera.width))
    D = np.zeros((camera.height, camera.width))
    for g in np.argsort(z, kind="stable"):
        dx, dy = xs - mean[g, 0], ys - mean[g, 1]
        q = conic[g, 0, 0] * dx * dx + 2 * conic[g, 0, 1] * dx * dy + conic[g, 1, 1] * dy * dy
        alpha = np.minimum(0.99, splat.opacities[g] * np.exp(-0.5 * q))
        alpha[alpha < 1 / 255] = 0.0
        C += (T * alpha)[..., None] * colors[g]
        D += T * alpha * z[g]
        T *= 1 - alpha
    coverage = 1 - T
    with np.errstate(invalid="ignore"):
        depth = np.where(coverage > 0, D / coverage, np.inf)
    return C + T[..., None] * np.asarray(background), coverage, depth


def test_matches_brute_force_reference_on_random_splat() -> None:
    rng = np.random.default_rng(7)
    n = 200
    camera = _camera(width=64, height=48, f=60.0, eye=(0.0, -1.5, 0.4), target=(0.0, 0.0, 0.2))
    # means inside the view (where the reference's unclamped Jacobian is the renderer's)
    cam_points = np.stack([rng.uniform(-0.45, 0.45, n), rng.uniform(-0.35, 0.35, n), np.ones(n)], axis=1)
    cam_points *= rng.uniform(1.0, 2.0, n)[:, None]
    positions = transform_points(camera.T_world_cam, cam_points)
    sh = rng.normal(0.0, 0.15, (n, 16, 3))
    sh[:, 0] = rng.normal(0.0, 1.0, (n, 3))
    splat = _splat(
        positions, rng.uniform(0.005, 0.08, (n, 3)), Rotation.random(n, random_state=3).as_quat()[:, [3, 0, 1, 2]],
        rng.uniform(0.02, 1.0, n), sh,
    )  # fmt: skip
    background = (0.2, 0.4, 0.9)
    image = render_splat(splat, camera=camera, background=background)
    rgb, alpha, depth = _reference(splat, camera, background)
    assert image.rgb.shape == (48, 64, 3) and image.alpha.shape == (48, 64) and image.depth.shape == (48, 64)
    assert 0.3 < alpha.mean() < 0.999 and rgb.std() > 0.05  # a non-trivial scene
    # early termination leaves at most T < 1e-4 of a pixel's colour out: far below one 8-bit level, every pixel
    assert np.abs(image.rgb - rgb).max() < 1e-3
    assert np.abs(image.alpha - alpha).max() < 1e-4
    covered = alpha > 0.05
    assert np.abs(image.depth[covered] - depth[covered]).max() < 1e-3
    assert np.array_equal(np.isinf(image.depth), np.isinf(depth))
    assert np.abs(image.rgb_uint8().astype(int) - np.round(np.clip(rgb, 0, 1) * 255)).max() <= 1


def test_isotropic_gaussian_centred_at_projection_with_ewa_footprint() -> None:
    camera = _camera(width=80, height=60, f=90.0, eye=(0.3, -1.0, 0.5), target=(0.0, 0.0, 0.0))
    centre_cam = np.array([0.12, -0.07, 1.1])
    centre = transform_points(camera.T_world_cam, centre_cam)
    sigma, opacity = 0.025, 0.6
    splat = _splat([centre], [[sigma] * 3], [[1.0, 0.0, 0.0, 0.0]], [opacity], np.zeros((1, 1, 3)))
    image = render_splat(splat, camera=camera)
    uv, _ = camera.project(centre[None])
    # the expected screen covariance: sigma^2 J J^T + 0.3 px^2 (isotropic: the camera rotation drops out)
    (x, y, z), fx, fy = centre_cam, camera.K[0, 0], camera.K[1, 1]
    J = np.array([[fx / z, 0.0, -fx * x / z**2], [0.0, fy / z, -fy * y / z**2]])
    conic = np.linalg.inv(sigma**2 * J @ J.T + 0.3 * np.eye(2))
    ys, xs = np.mgrid[0:60, 0:80].astype(float)
    d = np.stack([xs - uv[0, 0], ys - uv[0, 1]], axis=-1)
    expected = opacity * np.exp(-0.5 * np.einsum("hwi,ij,hwj->hw", d, conic, d))
    expected[expected < 1 / 255] = 0.0
    assert np.abs(image.alpha - expected).max() < 1e-5
    weights = image.alpha / image.alpha.sum()
    centroid = np.array([(weights * xs).sum(), (weights * ys).sum()])
    assert np.linalg.norm(centroid - uv[0]) < 0.02
    assert image.alpha.max() == pytest.approx(expected.max(), abs=1e-6) and image.alpha.max() > 0.5


def test_depth_of_opaque_plane_is_plane_distance() -> None:
    eye = np.array([0.2, -0.1, 2.0])
    camera = _camera(width=96, height=72, f=80.0, eye=eye, target=(0.2, -0.1, 0.0))
    g = np.arange(-0.8, 0.8001, 0.01)
    gx, gy = np.meshgrid(g, g)
    positions = np.stack([gx.ravel() + 0.2, gy.ravel() - 0.1, np.zeros(gx.size)], axis=1)  # the plane z = 0
    n = len(positions)
    splat = _splat(
        positions, np.tile([0.012, 0.012, 1e-4], (n, 1)), np.tile([1.0, 0, 0, 0], (n, 1)), np.full(n, 0.95),
        np.zeros((n, 1, 3)),
    )  # fmt: skip
    image = render_splat(splat, camera=camera)
    inner = (slice(10, 60), slice(22, 74))  # well inside the plane's image (+-32 px, +-34 px around the centre)
    assert image.alpha[inner].min() > 0.999
    assert np.abs(image.depth[inner] - 2.0).max() < 1e-3
    assert np.isinf(image.depth[0, 0]) and image.alpha[0, 0] == 0.0  # beyond the plane's edge: empty


def test_sh_view_dependence_follows_the_camera_position() -> None:
    target = np.array([0.0, 0.0, 0.0])
    sh = np.zeros((1, 16, 3))
    a = 0.4
    sh[0, 3, 0] = a  # red: 0.5 - SH_C1 * a * d_x (the degree-1 x term)
    rng = np.random.default_rng(2)
    sh[0, 4:, 1] = rng.normal(0.0, 0.3, 12)  # green: degrees 2-3 only
    splat = _splat([target], [[0.2] * 3], [[1.0, 0, 0, 0]], [1.0], sh)  # wide: the cap holds at the pixel
    colours = []
    for eye in ((-1.0, -1.0, 0.2), (1.0, -1.0, 0.2)):
        camera = _camera(width=41, height=31, f=40.0, eye=eye, target=target)
        uv, _ = camera.project(target[None])
        image = render_splat(splat, camera=camera, background=(0.0, 0.0, 0.0))
        x, y = int(round(uv[0, 0])), int(round(uv[0, 1]))
        d = (target - np.asarray(eye)) / np.linalg.norm(target - np.asarray(eye))
        assert image.alpha[y, x] == pytest.approx(0.99, abs=2e-3)  # the alpha cap, at the centre
        assert image.rgb[y, x, 0] == pytest.approx(image.alpha[y, x] * (0.5 - SH_C1 * a * d[0]), abs=2e-3)
        colours.append(image.rgb[y, x])
    assert abs(colours[0][0] - colours[1][0]) > 0.2  # x of the view direction flips sign
    assert abs(colours[0][1] - colours[1][1]) > 0.01  # the higher bands change too
    assert colours[0][2] == pytest.approx(colours[1][2], abs=1e-4)  # blue has no view dependence


def test_distortion_warp_puts_a_point_where_the_camera_projects_it() -> None:
    dist = [-0.3, 0.09, 0.002, -0.0015, 0.0]
    camera = _camera(width=160, height=120, f=110.0, eye=(0.0, -1.0, 0.0), target=(0.0, 0.0, 0.0), dist=dist)
    pinhole = _camera(width=160, height=120, f=110.0, eye=(0.0, -1.0, 0.0), target=(0.0, 0.0, 0.0))
    for cam_point in ([-0.55, -0.42, 1.0], [0.5, 0.3, 1.0], [0.05, 0.02, 1.0]):
        centre = transform_points(camera.T_world_cam, np.array(cam_point))
        splat = _splat([centre], [[0.004] * 3], [[1.0, 0, 0, 0]], [0.8], np.full((1, 1, 3), 1.0))
        uv, _ = camera.project(centre[None])
        uv_pinhole, _ = pinhole.project(centre[None])
        image = render_splat(splat, camera=camera, background=(0.0, 0.0, 0.0))
        ys, xs = np.mgrid[0:120, 0:160].astype(float)
        near = np.hypot(xs - uv[0, 0], ys - uv[0, 1]) < 6
        w = image.alpha * near
        assert w.sum() > 0.5 and (image.alpha * ~near).max() == 0.0  # all of it is around the projection
        centroid = np.array([(w * xs).sum(), (w * ys).sum()]) / w.sum()
        assert np.linalg.norm(centroid - uv[0]) < 0.15
        assert np.isfinite(image.depth[near & (image.alpha > 0.1)]).all()
        if abs(cam_point[0]) > 0.3:  # in the corners the lens moves it by pixels: the warp is doing the work
            assert np.linalg.norm(uv_pinhole[0] - uv[0]) > 5
