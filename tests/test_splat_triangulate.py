"""Triangulation from calibrated cameras: exact on exact pixels; the sample's markers, detected in every camera's
clean plate, land within about a millimetre of the generator's true world corners."""

from __future__ import annotations

import numpy as np
import pytest

from robopaint_studio.sample.aruco import aruco_corners_world
from robopaint_studio.splat import SplatError, detect_markers, triangulate_markers, triangulate_point


def test_exact_pixels_triangulate_exactly(sample_plates: dict) -> None:
    cams = [sample_plates[name][0] for name in ("RGB_Camera2", "RGBD_1/color", "RGB_Camera0")]  # all distorted
    point = aruco_corners_world(seed=0)[1][2] + np.array([0.01, -0.02, 0.03])
    found = triangulate_point(cameras=cams, pixels=[c.project(point[None])[0][0] for c in cams])
    assert np.linalg.norm(found.position - point) < 1e-6 and found.reprojection_px.max() < 1e-4
    with pytest.raises(SplatError, match=">= 2 cameras"):
        triangulate_point(cameras=cams[:1], pixels=[np.zeros(2)])


def test_the_sample_markers_triangulate_to_their_true_corners(sample_plates: dict) -> None:
    detections = {name: detect_markers(plate) for name, (_, plate) in sample_plates.items()}
    cameras = {name: cam for name, (cam, _) in sample_plates.items()}
    markers = triangulate_markers(detections=detections, cameras=cameras)
    truth = aruco_corners_world(seed=0)
    assert sorted(markers) == [0, 1, 2, 3]
    errors_mm = np.concatenate([np.linalg.norm(m.corners_world - truth[k], axis=1) * 1000 for k, m in markers.items()])
    print(f"world corners: {errors_mm.mean():.2f} mm mean, {errors_mm.max():.2f} mm max; reprojection "
          + ", ".join(f"{k}: {m.reprojection_rms_px:.2f} px from {len(m.cameras)}" for k, m in markers.items()))
    assert all(len(m.cameras) >= 2 for m in markers.values())
    assert errors_mm.mean() < 1.0 and errors_mm.max() < 2.5
    # a marker seen by one camera only is left out
    one = {"RGB_Camera2": detections["RGB_Camera2"]}
    assert triangulate_markers(detections=one, cameras=cameras) == {}
