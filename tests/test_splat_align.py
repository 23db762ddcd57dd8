"""Aligning a splat to the world (robopaint_studio.splat.align): Umeyama recovers a known similarity from noisy
points and reports its residual, degenerate input is refused, and a moved splat renders as the original does."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robopaint_studio.camera import Camera
from robopaint_studio.geometry import look_at
from robopaint_studio.splat import GaussianSplat, Similarity, SplatError, fit_similarity, render_splat, transform_splat


def _known(seed: int = 0) -> Similarity:
    rng = np.random.default_rng(seed)
    return Similarity(
        scale=0.37, rotation=Rotation.random(random_state=seed).as_matrix(), translation=rng.uniform(-2, 2, 3)
    )


def _angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    return float(np.degrees(Rotation.from_matrix(R_a.T @ R_b).magnitude()))


def test_recovers_known_similarity_from_noisy_points() -> None:
    rng = np.random.default_rng(1)
    truth = _known()
    # 4 markers x 4 corners in the splat frame (splat units ~ 2.7x metres), world corners with 0.5 mm noise
    source = rng.uniform(-1.5, 1.5, (16, 3))
    noise = rng.normal(0.0, 0.0005, (16, 3))
    target = truth.apply(source) + noise
    fit = fit_similarity(source_points=source, target_points=target)
    assert fit.scale == pytest.approx(truth.scale, rel=1e-3)
    assert _angle_deg(fit.rotation, truth.rotation) < 0.1
    assert np.linalg.norm(fit.translation - truth.translation) < 1e-3
    assert np.abs(fit.apply(source) - truth.apply(source)).max() < 1e-3  # within 1 mm over the points
    assert fit.residual_rms_mm is not None and fit.residual_max_mm is not None
    expected_rms = np.sqrt(np.mean(np.sum(noise**2, axis=1))) * 1000
    assert 0.5 * expected_rms < fit.residual_rms_mm < 1.2 * expected_rms  # the fit absorbs a little of the noise
    assert fit.residual_rms_mm <= fit.residual_max_mm < 3.0
    assert np.linalg.det(fit.rotation) == pytest.approx(1.0)


def test_exact_points_give_zero_residual_and_matrix_inverse_agree() -> None:
    truth = _known(3)
    source = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    fit = fit_similarity(source_points=source, target_points=truth.apply(source))
    assert fit.residual_max_mm is not None and fit.residual_max_mm < 1e-6
    np.testing.assert_allclose(fit.matrix, truth.matrix, atol=1e-9)
    points = np.random.default_rng(0).normal(size=(5, 3))
    homogeneous = np.c_[points, np.ones(5)] @ fit.matrix.T
    np.testing.assert_allclose(homogeneous[:, :3], fit.apply(points), atol=1e-12)
    np.testing.assert_allclose(fit.inverse().apply(fit.apply(points)), points, atol=1e-9)
    assert fit.inverse().residual_rms_mm is None


def test_a_mirrored_point_set_still_gives_a_rotation() -> None:
    rng = np.random.default_rng(4)
    source = rng.normal(size=(10, 3))
    fit = fit_similarity(source_points=source, target_points=source * [1.0, 1.0, -1.0])
    assert np.linalg.det(fit.rotation) == pytest.approx(1.0)
    assert fit.residual_rms_mm is not None and fit.residual_rms_mm > 100.0  # a reflection is not a similarity


@pytest.mark.parametrize(
    ("source", "target", "expected"),
    [
        (np.zeros((2, 3)), np.zeros((2, 3)), r"at least 3 corresponding points, got 2"),
        (np.eye(3), np.eye(4)[:, :3], r"as many source as target points, got 3 and 4"),
        (np.outer(np.arange(5.0), [1.0, 2.0, 3.0]), np.random.default_rng(0).normal(size=(5, 3)),
         r"source points are collinear"),
        (np.random.default_rng(0).normal(size=(4, 3)), np.ones((4, 3)), r"target points are coincident"),
        (np.eye(3) * [1, 1, np.nan], np.eye(3), r"source points contain NaN"),
        (np.eye(3)[:, :2], np.eye(3), r"must be \(N, 3\) points, got shape \(3, 2\)"),
    ],
)  # fmt: skip
def test_degenerate_input_is_refused(source: np.ndarray, target: np.ndarray, expected: str) -> None:
    with pytest.raises(SplatError, match=expected):
        fit_similarity(source_points=source, target_points=target)


def test_transformed_splat_renders_as_the_original_from_the_transformed_camera() -> None:
    """Positions, scales, rotations and the SH bands all move with the similarity: the same view of the moved
    splat gives the same image (a wrong quaternion order or unrotated SH would change it)."""
    rng = np.random.default_rng(8)
    n = 150
    splat = GaussianSplat(
        positions=rng.uniform(-0.3, 0.3, (n, 3)).astype(np.float32),
        scales=(rng.uniform(0.01, 0.06, (n, 3)) * [1.0, 0.3, 0.1]).astype(np.float32),  # anisotropic
        rotations_wxyz=Rotation.random(n, random_state=2).as_quat()[:, [3, 0, 1, 2]].astype(np.float32),
        opacities=rng.uniform(0.2, 1.0, n).astype(np.float32),
        sh=rng.normal(0.0, 0.4, (n, 16, 3)).astype(np.float32),
    )
    S_world_splat = Similarity(scale=2.5, rotation=Rotation.random(random_state=9).as_matrix(),
                               translation=np.array([0.4, -1.0, 0.7]))  # fmt: skip
    moved = transform_splat(splat, S_world_splat=S_world_splat)
    T_splat_cam = look_at((0.1, -0.7, 0.3), (0.0, 0.0, 0.0))
    K = np.array([[70.0, 0.0, 39.5], [0.0, 70.0, 29.5], [0.0, 0.0, 1.0]])
    camera = Camera(name="a", kind="virtual", K=K, dist=np.zeros(5), width=80, height=60, T_world_cam=T_splat_cam)
    # the same camera in the world: positioned by S, its axes rotated by R (a similarity keeps the image, depth x s)
    T_world_cam = np.eye(4)
    T_world_cam[:3, :3] = S_world_splat.rotation @ T_splat_cam[:3, :3]
    T_world_cam[:3, 3] = S_world_splat.apply(T_splat_cam[:3, 3][None])[0]
    before = render_splat(splat, camera=camera, near=0.001)
    after = render_splat(moved, camera=camera.with_pose(T_world_cam), near=0.001)
    assert before.alpha.mean() > 0.2
    assert np.abs(after.rgb - before.rgb).max() < 2e-3
    assert np.abs(after.alpha - before.alpha).max() < 1e-3
    covered = before.alpha > 0.5
    np.testing.assert_allclose(after.depth[covered], 2.5 * before.depth[covered], rtol=1e-4)
