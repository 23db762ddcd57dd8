"""The 3DGS spherical harmonics (robopaint_studio.splat.sh): orthonormal basis (the constants), the degree-1
sign convention, colours, and rotated coefficients."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robopaint_studio.splat import SH_C0, SH_C1, SplatError, rotate_sh, sh_basis, sh_colors, view_colors


def _directions(n: int, seed: int) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_basis_is_orthonormal_over_the_sphere() -> None:
    d = _directions(400_000, 0)
    basis = sh_basis(d, degree=3)
    gram = basis.T @ basis / len(d) * 4 * np.pi  # Monte Carlo: integral of Y_i Y_j over the sphere
    assert np.abs(gram - np.eye(16)).max() < 0.01


def test_degree_one_convention_and_colours() -> None:
    d = np.array([[0.6, 0.0, 0.8], [0.0, -1.0, 0.0]])
    np.testing.assert_allclose(sh_basis(d, degree=1), [[SH_C0, 0, 0.8 * SH_C1, -0.6 * SH_C1],
                                                         [SH_C0, SH_C1, 0, 0]])  # fmt: skip
    sh = np.zeros((2, 4, 3))
    sh[:, 0, 0] = 1.0
    sh[:, 3, 1] = 0.5
    sh[:, 0, 2] = -5.0  # clamped at 0
    np.testing.assert_allclose(sh_colors(sh, directions=d), [[0.5 + SH_C0, 0.5 - 0.3 * SH_C1, 0.0],
                                                            [0.5 + SH_C0, 0.5, 0.0]])  # fmt: skip
    positions = np.array([[3.0, 0.0, 4.0], [0.0, 0.0, 0.0], [0.0, -2.0, 0.0]])
    colours = view_colors(sh[[0, 0, 0]], index=np.array([2, 0]), positions=positions, eye=np.zeros(3))
    np.testing.assert_allclose(colours, sh_colors(sh, directions=d)[[1, 0]])
    with pytest.raises(SplatError, match="1, 4, 9 or 16"):
        sh_colors(np.zeros((1, 5, 3)), directions=d[:1])


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_rotated_coefficients_give_the_colour_along_the_rotated_direction(degree: int) -> None:
    rng = np.random.default_rng(degree)
    sh = rng.normal(0, 0.5, (20, (degree + 1) ** 2, 3)).astype(np.float32)
    R = Rotation.random(random_state=degree).as_matrix()
    rotated = rotate_sh(sh, R_new_old=R)
    d = _directions(20, 5)
    basis_old = sh_basis(d, degree=degree)
    basis_new = sh_basis(d @ R.T, degree=degree)
    before = np.einsum("nk,nkc->nc", basis_old, sh)
    after = np.einsum("nk,nkc->nc", basis_new, rotated)
    np.testing.assert_allclose(after, before, atol=1e-5)
    assert np.abs(rotated - sh).max() > 0.05  # it did change the coefficients
