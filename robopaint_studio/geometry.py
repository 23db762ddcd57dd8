"""Rigid transforms, quaternions and the pinhole camera model shared by every stage.

Conventions used across robopaint_studio:
- A 4x4 ``T_a_b`` maps coordinates in frame ``b`` to frame ``a`` (``p_a = T_a_b @ p_b``).
- Lengths are metres, angles radians.
- Quaternions are named by their order wherever they cross a boundary: ``wxyz`` (scalar first, as DF-2
  stores them) or ``xyzw`` (scalar last, as SciPy wants them).
- Camera frames are OpenCV optical frames: x right, y down, z forward (out of the lens).
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

FloatArray = NDArray[np.float64]


def quat_wxyz_to_xyzw(q_wxyz: NDArray) -> FloatArray:
    """(..., 4) scalar-first -> (..., 4) scalar-last."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    return q[..., [1, 2, 3, 0]]


def quat_xyzw_to_wxyz(q_xyzw: NDArray) -> FloatArray:
    """(..., 4) scalar-last -> (..., 4) scalar-first."""
    q = np.asarray(q_xyzw, dtype=np.float64)
    return q[..., [3, 0, 1, 2]]


def pose7_wxyz_to_matrix(pose: NDArray) -> FloatArray:
    """(..., 7) ``[x, y, z, qw, qx, qy, qz]`` -> (..., 4, 4) homogeneous transforms.

    Quaternions need not be unit length (they are normalised); a zero or non-finite quaternion gives NaN.
    """
    pose = np.asarray(pose, dtype=np.float64)
    batch = pose.shape[:-1]
    flat = pose.reshape(-1, 7)
    out = np.full((flat.shape[0], 4, 4), np.nan)
    out[:, 3, :] = [0.0, 0.0, 0.0, 1.0]
    q = flat[:, 3:7]
    norm = np.linalg.norm(q, axis=1)
    good = np.isfinite(flat).all(axis=1) & (norm > 1e-9)
    if good.any():
        out[good, :3, :3] = Rotation.from_quat(quat_wxyz_to_xyzw(q[good] / norm[good, None])).as_matrix()
        out[good, :3, 3] = flat[good, :3]
    return out.reshape(*batch, 4, 4)


def matrix_to_pose7_wxyz(T: NDArray) -> FloatArray:
    """(..., 4, 4) -> (..., 7) ``[x, y, z, qw, qx, qy, qz]`` with ``qw >= 0``."""
    T = np.asarray(T, dtype=np.float64)
    batch = T.shape[:-2]
    flat = T.reshape(-1, 4, 4)
    q_wxyz = quat_xyzw_to_wxyz(Rotation.from_matrix(flat[:, :3, :3]).as_quat())
    q_wxyz *= np.where(q_wxyz[:, :1] < 0, -1.0, 1.0)
    return np.concatenate([flat[:, :3, 3], q_wxyz], axis=1).reshape(*batch, 7)


def make_transform(rotation: NDArray | None = None, translation: NDArray | None = None) -> FloatArray:
    """A 4x4 from a 3x3 rotation and a 3-vector (either may be omitted)."""
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    if translation is not None:
        T[:3, 3] = translation
    return T


def invert_transform(T: NDArray) -> FloatArray:
    """Inverse of (..., 4, 4) rigid transforms, without a general matrix inverse."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def transform_points(T_a_b: NDArray, points_b: NDArray) -> FloatArray:
    """Apply (4, 4) ``T_a_b`` to (..., 3) points in frame b; returns (..., 3) in frame a."""
    T_a_b = np.asarray(T_a_b, dtype=np.float64)
    p = np.asarray(points_b, dtype=np.float64)
    return p @ T_a_b[:3, :3].T + T_a_b[:3, 3]


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> FloatArray:
    """``T_world_cam`` of an OpenCV camera at ``eye`` looking at ``target`` (image "up" towards ``up``)."""
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_transform(np.stack([x, y, z], axis=1), eye)


def project_points(
    points_world: NDArray,
    *,
    T_world_cam: NDArray,
    K: NDArray,
    dist: NDArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Project (N, 3) world points into a camera with OpenCV's model (distortion included).

    Returns ``(uv, depth)``: (N, 2) pixel coordinates (pixel centres at integers) and (N,) z in the camera
    frame in metres. Points behind the camera get NaN pixels.
    """
    pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    p_cam = transform_points(invert_transform(T_world_cam), pts)
    depth = p_cam[:, 2].copy()
    uv = np.full((pts.shape[0], 2), np.nan)
    front = depth > 1e-6
    if front.any():
        dist_coeffs = np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64).ravel()
        projected, _ = cv2.projectPoints(
            p_cam[front].reshape(-1, 1, 3), np.zeros(3), np.zeros(3), np.asarray(K, np.float64), dist_coeffs
        )
        uv[front] = projected.reshape(-1, 2)
    return uv, depth
