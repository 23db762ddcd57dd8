"""Markers found in a splat without knowing its frame: the sample room's four, their corners mapped by the true
similarity onto the generator's world corners within a millimetre."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robopaint_studio.sample.aruco import aruco_corners_world
from robopaint_studio.sample.room_splat import room_splat_similarity
from robopaint_studio.splat import GaussianSplat, find_splat_markers, load_ply


def test_the_room_splats_markers_are_found_in_its_own_frame(room_splat: Path) -> None:
    splat = load_ply(path=room_splat)
    found = find_splat_markers(splat)
    assert sorted(found) == [0, 1, 2, 3]
    S, truth = room_splat_similarity(seed=0), aruco_corners_world(seed=0)
    errors_mm = np.concatenate([np.linalg.norm(S.apply(m.corners_splat) - truth[k], axis=1) * 1000
                                for k, m in found.items()])  # fmt: skip
    print(f"splat corners: {errors_mm.mean():.2f} mm mean, {errors_mm.max():.2f} mm max")
    assert errors_mm.mean() < 0.8 and errors_mm.max() < 1.5
    assert all(m.camera.name.startswith("splat close-up") for m in found.values())


def test_a_splat_without_markers_has_none(room_splat: Path) -> None:
    splat = load_ply(path=room_splat)
    # the same room with the table's fine Gaussians (the markers among them) left out
    coarse = splat.subset(splat.scales.max(axis=1) > np.quantile(splat.scales.max(axis=1), 0.5))
    assert isinstance(coarse, GaussianSplat) and find_splat_markers(coarse) == {}
