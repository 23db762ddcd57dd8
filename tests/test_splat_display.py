"""A splat as viser draws it (splat.display): covariances from scales and rotations, colour from SH degree 0,
and the cap keeping the Gaussians of largest opacity x area."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robopaint_studio.splat import SH_C0, GaussianSplat, SplatError, display_gaussians, display_order


def _splat(n: int, seed: int = 0) -> GaussianSplat:
    rng = np.random.default_rng(seed)
    return GaussianSplat(positions=rng.normal(size=(n, 3)), scales=rng.uniform(0.01, 0.1, (n, 3)),
                         rotations_wxyz=Rotation.random(n, random_state=seed).as_quat()[:, [3, 0, 1, 2]],
                         opacities=rng.uniform(0.05, 1.0, n), sh=rng.normal(0.0, 1.0, (n, 4, 3)))  # fmt: skip


def test_covariances_colours_and_opacities() -> None:
    splat = _splat(50)
    shown = display_gaussians(splat, max_gaussians=1000)
    assert len(shown) == shown.total == 50
    R = Rotation.from_quat(splat.rotations_wxyz[:, [1, 2, 3, 0]].astype(np.float64)).as_matrix()
    for i in (0, 17, 49):  # the covariance's eigenvectors are the Gaussian's axes, its eigenvalues the variances
        axis = R[i] @ np.array([0.0, 0.0, 1.0])
        np.testing.assert_allclose(shown.covariances[i] @ axis, splat.scales[i, 2] ** 2 * axis, rtol=1e-4, atol=1e-9)
    expected = np.clip(0.5 + SH_C0 * splat.sh[:, 0, :], 0.0, 1.0)
    np.testing.assert_allclose(shown.rgbs, expected, atol=1e-6)
    assert shown.rgbs.min() == 0.0 and shown.rgbs.max() == 1.0  # some were clipped
    np.testing.assert_array_equal(shown.opacities[:, 0], splat.opacities)
    np.testing.assert_array_equal(shown.centers, splat.positions)


def test_the_cap_keeps_the_largest_most_opaque() -> None:
    splat = _splat(400, seed=1)
    shown = display_gaussians(splat, max_gaussians=100)
    assert len(shown) == 100 and shown.total == 400
    s = np.sort(splat.scales, axis=1)
    weight = splat.opacities * s[:, 1] * s[:, 2]
    kept = {tuple(p) for p in shown.centers.tolist()}
    is_kept = np.array([tuple(p) in kept for p in splat.positions.tolist()])
    assert is_kept.sum() == 100 and weight[is_kept].min() >= weight[~is_kept].max()
    assert display_order(splat)[0] == int(np.argmax(weight))
    with pytest.raises(SplatError, match="at least 1"):
        display_gaussians(splat, max_gaussians=0)
