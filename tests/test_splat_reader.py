"""Opening a splat by file name (robopaint_studio.splat.reader)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robopaint_studio.splat import GaussianSplat, SplatError, load_gaussians, save_ply, save_splat_file


def test_picks_the_reader_by_suffix(tmp_path: Path) -> None:
    splat = GaussianSplat(
        positions=np.array([[0.1, 0.2, 0.3]], np.float32), scales=np.full((1, 3), 0.01, np.float32),
        rotations_wxyz=np.array([[1.0, 0, 0, 0]], np.float32), opacities=np.array([0.7], np.float32),
        sh=np.full((1, 16, 3), 0.1, np.float32),
    )  # fmt: skip
    save_ply(splat, path=tmp_path / "a.PLY")
    save_splat_file(splat, path=tmp_path / "a.splat")
    assert load_gaussians(path=tmp_path / "a.PLY").sh_degree == 3
    assert load_gaussians(path=tmp_path / "a.splat").sh_degree == 0
    with pytest.raises(SplatError, match=r"b\.obj: not a splat file name; expected one of \.ply, \.splat"):
        load_gaussians(path=tmp_path / "b.obj")
