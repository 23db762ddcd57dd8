"""The one camera type: read-only calibration, projection (with a scaled image), a moved and a downscaled copy."""

from __future__ import annotations

import numpy as np
import pytest

from robopaint_studio.camera import Camera
from robopaint_studio.geometry import look_at, project_points

K = np.array([[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]])
DIST = np.array([-0.2, 0.05, 0.001, -0.001, 0.0])


def _camera(**kw: object) -> Camera:
    args = dict(name="cam", kind="rgb", K=K, dist=DIST, width=320, height=240,
                T_world_cam=look_at(eye=[0, -1, 0.5], target=[0, 0, 0.5]))  # fmt: skip
    return Camera(**{**args, **kw})  # type: ignore[arg-type]


def test_arrays_are_private_read_only_copies() -> None:
    K_in = K.copy()
    cam = _camera(K=K_in)
    K_in[0, 0] = 1.0
    assert cam.K[0, 0] == 300.0
    for array in (cam.K, cam.dist, cam.T_world_cam):
        assert array.dtype == np.float64
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0.0
    assert _camera(dist=[[0.1, 0.0, 0.0, 0.0]]).dist.shape == (4,)  # OpenCV's (1, N) coefficients, flat
    with pytest.raises(ValueError, match="K must be 3x3"):
        _camera(K=np.eye(2))
    assert _camera(kind="virtual").is_virtual and not _camera().is_virtual


def test_project_is_the_opencv_model_scaled() -> None:
    cam = _camera()
    pts = np.array([[0.1, 0.0, 0.45], [-0.2, 0.3, 0.6], [0.0, -2.0, 0.5]])  # the last one behind the camera
    uv_ref, z_ref = project_points(pts, T_world_cam=cam.T_world_cam, K=K, dist=DIST)
    uv, z = cam.project(pts)
    np.testing.assert_array_equal(uv, uv_ref)
    np.testing.assert_array_equal(z, z_ref)
    half, _ = cam.project(pts, scale=0.5)
    np.testing.assert_allclose(half[:2], uv_ref[:2] * 0.5)
    assert np.isnan(uv[2]).all() and z[2] < 0


def test_with_pose_and_scaled() -> None:
    cam = _camera()
    moved = cam.with_pose(np.eye(4))
    assert moved.edited and not cam.edited and moved.name == cam.name and np.array_equal(moved.K, cam.K)
    np.testing.assert_array_equal(moved.T_world_cam, np.eye(4))
    assert not cam.with_pose(np.eye(4), edited=False).edited
    assert cam.scaled(None) is cam and cam.scaled(320) is cam
    small = cam.scaled(160)
    assert (small.width, small.height) == (160, 120)
    np.testing.assert_allclose(small.K[:2], K[:2] / 2)
    np.testing.assert_array_equal(small.T_world_cam, cam.T_world_cam)
    assert small.has_distortion and not _camera(dist=np.zeros(5)).has_distortion
