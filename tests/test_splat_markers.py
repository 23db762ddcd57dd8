"""ArUco markers in one image: the sample's four table markers found in its cameras' clean plates with corners
within a fraction of a pixel of where the generator put them; bad input refused."""

from __future__ import annotations

import numpy as np
import pytest

from robopaint_studio.sample.aruco import aruco_corners_world
from robopaint_studio.splat import SplatError, aruco_dictionary, detect_markers


@pytest.mark.parametrize("camera", ["RGB_Camera2", "RGBD_0/color"])
def test_markers_are_found_where_the_generator_put_them(sample_plates: dict, camera: str) -> None:
    cam, plate = sample_plates[camera]
    found = detect_markers(plate)
    assert [d.marker_id for d in found] == [0, 1, 2, 3]
    truth = aruco_corners_world(seed=0)
    errors = np.concatenate([np.linalg.norm(d.corners_px - cam.project(truth[d.marker_id])[0], axis=1) for d in found])
    print(f"{camera}: corner error {errors.mean():.2f} px mean, {errors.max():.2f} px max")
    assert errors.mean() < 0.4 and errors.max() < 1.0


def test_an_image_without_markers_has_none_and_bad_input_is_refused() -> None:
    assert detect_markers(np.full((120, 160, 3), 200, np.uint8)) == []
    with pytest.raises(SplatError, match="uint8"):
        detect_markers(np.zeros((10, 10, 3), np.float32))
    with pytest.raises(SplatError, match="unknown ArUco dictionary 'NOPE'"):
        aruco_dictionary("NOPE")
