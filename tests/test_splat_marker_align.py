"""A splat aligned by markers: the sample's room splat, with the episode's clean plates, recovers the splat's true
similarity (within 1 mm over the markers, 0.1 degree, residual <= 2 mm); bad input named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robopaint_studio.sample.aruco import aruco_corners_world
from robopaint_studio.sample.room_splat import room_splat_similarity
from robopaint_studio.splat import SplatError, align_splat_by_markers, load_ply


def _inputs(sample_plates: dict) -> tuple[dict, dict]:
    return ({n: plate for n, (_, plate) in sample_plates.items()}, {n: cam for n, (cam, _) in sample_plates.items()})


def test_alignment_recovers_the_true_similarity(room_splat: Path, sample_plates: dict) -> None:
    images, cameras = _inputs(sample_plates)
    result = align_splat_by_markers(splat=load_ply(path=room_splat), splat_path=room_splat, images=images,
                                    cameras=cameras, marker_side=0.1, label="the sample")  # fmt: skip
    S, truth = result.S_world_splat, room_splat_similarity(seed=0)
    corners = np.concatenate(list(aruco_corners_world(seed=0).values()))
    moved_mm = np.linalg.norm(S.apply(truth.inverse().apply(corners)) - corners, axis=1) * 1000
    angle = float(np.degrees(Rotation.from_matrix(S.rotation @ truth.rotation.T).magnitude()))
    assert S.residual_rms_mm is not None and S.residual_max_mm is not None
    print(f"alignment: residual {S.residual_rms_mm:.2f} mm RMS ({S.residual_max_mm:.2f} max), scale error "
          f"{(S.scale / truth.scale - 1) * 100:.3f} %, rotation {angle:.3f} deg, over the markers "
          f"{moved_mm.max():.2f} mm")  # fmt: skip
    assert result.fitted_ids == (0, 1, 2, 3) and result.scene.points == 16
    assert moved_mm.max() <= 1.0 and angle <= 0.1 and S.residual_rms_mm <= 2.0
    assert "the sample" in result.scene.source and result.scene.splat == room_splat.resolve()


def test_a_wrong_size_or_too_few_cameras_is_refused(room_splat: Path, sample_plates: dict) -> None:
    images, cameras = _inputs(sample_plates)
    splat = load_ply(path=room_splat)
    wrong_size = r"marker \d triangulates to a (99|100)\.\d mm side in .* not the 150.0 mm given"
    with pytest.raises(SplatError, match=wrong_size):
        align_splat_by_markers(splat=splat, splat_path=room_splat, images=images, cameras=cameras,
                               marker_side=0.15, label="the sample")  # fmt: skip
    one = {"RGB_Camera2": images["RGB_Camera2"]}
    with pytest.raises(SplatError, match="the sample: no ArUco 4X4_50 marker is seen by 2 or more cameras"):
        align_splat_by_markers(splat=splat, splat_path=room_splat, images=one, cameras=cameras, marker_side=0.1,
                               label="the sample")  # fmt: skip
    half = {"RGB_Camera2": images["RGB_Camera2"][::2, ::2]}
    with pytest.raises(SplatError, match="the image of RGB_Camera2 is 240 x 150, its calibration 480 x 300"):
        align_splat_by_markers(splat=splat, splat_path=room_splat, images=half, cameras=cameras, marker_side=0.1,
                               label="the sample")  # fmt: skip
