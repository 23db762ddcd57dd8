"""The splat's arrays (robopaint_studio.splat.gaussians): shapes checked, read-only views, subsets."""

from __future__ import annotations

import numpy as np
import pytest

from robopaint_studio.splat import GaussianSplat, SplatError, sh_degree_of


def _arrays(n: int = 4, k: int = 9) -> dict[str, np.ndarray]:
    return {
        "positions": np.arange(3 * n, dtype=np.float32).reshape(n, 3),
        "scales": np.full((n, 3), 0.01, np.float32),
        "rotations_wxyz": np.tile(np.array([1.0, 0, 0, 0], np.float32), (n, 1)),
        "opacities": np.linspace(0.1, 0.9, n).astype(np.float32),
        "sh": np.zeros((n, k, 3), np.float32),
    }


def test_holds_read_only_views_and_leaves_the_callers_arrays_writable() -> None:
    arrays = _arrays()
    splat = GaussianSplat(**arrays)
    assert len(splat) == 4 and splat.sh_degree == 2
    assert not splat.positions.flags.writeable and arrays["positions"].flags.writeable
    assert np.shares_memory(splat.positions, arrays["positions"])  # float32 in: no copy
    part = splat.subset(np.array([3, 1]))
    np.testing.assert_array_equal(part.positions, arrays["positions"][[3, 1]])
    assert part.opacities[0] == pytest.approx(0.9)


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        ("scales", np.zeros((3, 3)), r"scales must have shape \(4, 3\), got \(3, 3\)"),
        ("rotations_wxyz", np.zeros((4, 3)), r"rotations_wxyz must have shape \(4, 4\)"),
        ("opacities", np.zeros((4, 1)), r"opacities must have shape \(4,\)"),
        ("sh", np.zeros((4, 9, 4)), r"sh must have shape \(4, K, 3\)"),
        ("sh", np.zeros((4, 5, 3)), r"1, 4, 9 or 16 \(degree 0-3\), got 5"),
    ],
)
def test_wrong_shapes_are_refused(field: str, value: np.ndarray, expected: str) -> None:
    arrays = _arrays()
    arrays[field] = value
    with pytest.raises(SplatError, match=expected):
        GaussianSplat(**arrays)


def test_sh_degree_of() -> None:
    assert [sh_degree_of(k) for k in (1, 4, 9, 16)] == [0, 1, 2, 3]
    with pytest.raises(SplatError):
        sh_degree_of(25)
