"""Aligning a splat to the world: the similarity ``S_world_splat = (s, R, t)``, ``p_world = s R p_splat + t``,
fitted by Umeyama's method to corresponding points (marker corners seen in both), and a splat moved by one.

A splat is captured in its own frame and unit (up to scale: structure from motion does not know metres); the
world is the DF-2 table world, metres. Residuals are reported in millimetres of the world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from robopaint_studio.geometry import quat_xyzw_to_wxyz

from .errors import SplatError
from .gaussians import GaussianSplat
from .sh import rotate_sh

__all__ = ["Similarity", "fit_similarity", "transform_splat"]

#: smallest ratio of the points' second to first spread (singular values) that is not a line
_COLLINEAR_RATIO = 1e-6


@dataclass(frozen=True, eq=False, kw_only=True)
class Similarity:
    """``p_target = scale * rotation @ p_source + translation`` (named ``S_target_source`` where it is held)."""

    #: uniform scale, > 0 (target units per source unit)
    scale: float
    #: (3, 3) proper rotation (det +1)
    rotation: np.ndarray
    #: (3,) in target units (metres in the world)
    translation: np.ndarray
    #: RMS distance (mm, target frame) between the mapped source points and the target points of the fit that
    #: made it; None when it was not fitted (or is an inverse)
    residual_rms_mm: float | None = None
    #: largest such distance (mm), or None
    residual_max_mm: float | None = None

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) homogeneous matrix ``[[s R, t], [0, 1]]``."""
        m = np.eye(4)
        m[:3, :3] = self.scale * np.asarray(self.rotation, dtype=np.float64)
        m[:3, 3] = self.translation
        return m

    def apply(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) source points mapped to the target frame, float64."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return self.scale * p @ np.asarray(self.rotation, dtype=np.float64).T + self.translation

    def inverse(self) -> Similarity:
        """``S_source_target`` (without residuals: those were measured in the target)."""
        R_inv = np.asarray(self.rotation, dtype=np.float64).T
        return Similarity(
            scale=1.0 / self.scale, rotation=R_inv, translation=-(R_inv @ self.translation) / self.scale
        )


def _points(name: str, points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise SplatError(f"alignment {name} must be (N, 3) points, got shape {p.shape}")
    if not np.isfinite(p).all():
        raise SplatError(f"alignment {name} contain NaN or infinite coordinates")
    return p


def _refuse_degenerate(name: str, centred: np.ndarray) -> None:
    spread = np.linalg.svd(centred, compute_uv=False)
    if spread[0] <= 1e-12 or spread[1] < _COLLINEAR_RATIO * spread[0]:
        raise SplatError(
            f"alignment {name} are {'coincident' if spread[0] <= 1e-12 else 'collinear'}: a similarity needs at "
            "least 3 points that are not on one line"
        )


def fit_similarity(*, source_points: np.ndarray, target_points: np.ndarray) -> Similarity:
    """The least-squares similarity mapping (N, 3) ``source_points`` onto (N, 3) ``target_points`` (row i to row
    i; N >= 3, not collinear), by Umeyama (1991), with its residuals in mm. Raises :class:`SplatError` for
    mismatched, too few, non-finite, coincident or collinear points."""
    src, dst = _points("source points", source_points), _points("target points", target_points)
    if src.shape != dst.shape:
        raise SplatError(f"alignment needs as many source as target points, got {len(src)} and {len(dst)}")
    if len(src) < 3:
        raise SplatError(f"alignment needs at least 3 corresponding points, got {len(src)}")
    mu_src, mu_dst = src.mean(axis=0), dst.mean(axis=0)
    src_c, dst_c = src - mu_src, dst - mu_dst
    _refuse_degenerate("source points", src_c)
    _refuse_degenerate("target points", dst_c)
    covariance = dst_c.T @ src_c / len(src)
    U, D, Vt = np.linalg.svd(covariance)
    # the closest proper rotation: flip the weakest axis when the best orthogonal map is a reflection
    sign = np.ones(3)
    sign[2] = np.sign(np.linalg.det(U) * np.linalg.det(Vt)) or 1.0
    rotation = (U * sign) @ Vt
    variance_src = float((src_c**2).sum() / len(src))
    scale = float((D * sign).sum() / variance_src)
    translation = mu_dst - scale * rotation @ mu_src
    fitted = Similarity(scale=scale, rotation=rotation, translation=translation)
    errors_mm = np.linalg.norm(fitted.apply(src) - dst, axis=1) * 1000.0
    return Similarity(
        scale=scale,
        rotation=rotation,
        translation=translation,
        residual_rms_mm=float(np.sqrt(np.mean(errors_mm**2))),
        residual_max_mm=float(errors_mm.max()),
    )


def _quat_multiply_wxyz(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of wxyz quaternions (broadcast)."""
    aw, ax, ay, az = (a[..., i] for i in range(4))
    bw, bx, by, bz = (b[..., i] for i in range(4))
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def transform_splat(splat: GaussianSplat, *, S_world_splat: Similarity) -> GaussianSplat:
    """``splat`` moved into the world by ``S_world_splat``: positions mapped, scales times ``s``, each Gaussian's
    rotation composed with ``R``, and the SH coefficients rotated so that every Gaussian keeps its colour for the
    same viewpoint relative to it."""
    R = np.asarray(S_world_splat.rotation, dtype=np.float64)
    q_R_wxyz = quat_xyzw_to_wxyz(Rotation.from_matrix(R).as_quat())
    rotations = _quat_multiply_wxyz(q_R_wxyz, splat.rotations_wxyz.astype(np.float64))
    return GaussianSplat(
        positions=S_world_splat.apply(splat.positions).astype(np.float32),
        scales=(splat.scales * np.float32(S_world_splat.scale)).astype(np.float32),
        rotations_wxyz=rotations.astype(np.float32),
        opacities=splat.opacities,
        sh=rotate_sh(splat.sh, R_new_old=R),
    )
