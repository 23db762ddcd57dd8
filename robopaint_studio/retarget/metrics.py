"""Retargeting quality, per frame and per episode: pure functions over arrays.

Inputs are in project units (metres, radians); outputs say their unit in their name (``_mm``, ``_deg``,
``_rad``, ``_m``). Where a frame has nothing to measure (no contact, no valid point) the value is NaN and the
episode summaries skip it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from robopaint_studio.models.dexh13 import coupled_joint3

if TYPE_CHECKING:
    import trimesh

__all__ = [
    "EpisodeMetrics",
    "coupling_violation",
    "fingertip_errors",
    "joints_at_limits",
    "penetration_depth",
    "tactile_contact_error",
    "trimesh_sdf",
]


def fingertip_errors(
    p_glove: np.ndarray, p_dex: np.ndarray, d_glove: np.ndarray, d_dex: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Fingertip position and pointing-direction errors.

    ``p_*``: (n, K, 3) keypoint positions (m, same frame); ``d_*``: (n, K, 3) pointing directions (any
    length; normalised here). Returns ``(pos_mm (n, K), dir_deg (n, K))``; a zero-length direction gives NaN.
    """
    pos_mm = np.linalg.norm(np.asarray(p_glove, np.float64) - np.asarray(p_dex, np.float64), axis=-1) * 1000.0
    a, b = np.asarray(d_glove, np.float64), np.asarray(d_dex, np.float64)
    na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = (a * b).sum(axis=-1) / (na * nb)
        # atan2 of |a x b| and a.b is accurate at small angles, where arccos(cos) is not.
        sin = np.linalg.norm(np.cross(a, b), axis=-1) / (na * nb)
    dir_deg = np.degrees(np.arctan2(sin, cos))
    dir_deg = np.where((na > 1e-12) & (nb > 1e-12), dir_deg, np.nan)
    return pos_mm, dir_deg


def tactile_contact_error(g_world: np.ndarray, dex_world: np.ndarray, in_contact: np.ndarray) -> np.ndarray:
    """(n,) mean distance (mm) between in-contact glove taxels and their DexH13 counterparts.

    ``g_world``, ``dex_world``: (n, M, 3) positions (m) of the M pairs' glove and DexH13 taxels in one frame;
    ``in_contact``: (n, M) bool. NaN for frames with no pair in contact.
    """
    d_mm = np.linalg.norm(np.asarray(g_world, np.float64) - np.asarray(dex_world, np.float64), axis=-1) * 1000.0
    c = np.asarray(in_contact, dtype=bool) & np.isfinite(d_mm)
    count = c.sum(axis=-1)
    total = np.where(c, d_mm, 0.0).sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def joints_at_limits(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float = 1e-3) -> np.ndarray:
    """(n,) number of joints within ``tol`` (rad) of a limit, for q (n, J) and limits (J,)."""
    q = np.atleast_2d(np.asarray(q, np.float64))
    lo, hi = np.asarray(lower, np.float64), np.asarray(upper, np.float64)
    return ((q <= lo + tol) | (q >= hi - tol)).sum(axis=-1)


def coupling_violation(q: np.ndarray, *, reduce: str = "max") -> np.ndarray:
    """(n,) |joint_3 - coupled_joint3(joint_2)| (rad) over the four fingers, ``reduce`` "max" or "mean".

    ``q``: (n, 16) in ``DEXH13_JOINT_NAMES`` order (index, middle, ring, thumb; joints 0..3 each).
    """
    q = np.atleast_2d(np.asarray(q, np.float64))
    if q.shape[-1] != 16:
        raise ValueError(f"q must be (n, 16), got {q.shape}")
    j2 = np.array([4 * k + 2 for k in range(4)])
    v = np.abs(q[:, j2 + 1] - coupled_joint3(q[:, j2]))
    if reduce == "max":
        return v.max(axis=1)
    if reduce == "mean":
        return v.mean(axis=1)
    raise ValueError(f"reduce must be 'max' or 'mean', not {reduce!r}")


def penetration_depth(points_obj_frame: np.ndarray, sdf_fn: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """(n,) deepest penetration (m, >= 0) of hand points into an object, per frame.

    ``points_obj_frame``: (n, P, 3) points in the object frame (m); ``sdf_fn``: (N, 3) -> (N,) signed distance,
    NEGATIVE inside (e.g. :meth:`robopaint_studio.models.objects.RevolvedShape.sdf`; wrap a mesh with
    :func:`trimesh_sdf`). Non-finite points are skipped; a frame with none finite gives NaN.
    """
    pts = np.asarray(points_obj_frame, np.float64)
    if pts.ndim == 2:
        pts = pts[None]
    n, P = pts.shape[:2]
    flat = pts.reshape(-1, 3)
    ok = np.isfinite(flat).all(axis=1)
    depth = np.full(n * P, np.nan)
    if ok.any():
        depth[ok] = np.maximum(-np.asarray(sdf_fn(flat[ok]), np.float64).reshape(-1), 0.0)
    depth = depth.reshape(n, P)
    out = np.full(n, np.nan)
    has = np.isfinite(depth).any(axis=1)
    out[has] = np.nanmax(depth[has], axis=1)
    return out


def trimesh_sdf(mesh: trimesh.Trimesh) -> Callable[[np.ndarray], np.ndarray]:
    """A signed-distance callable (negative inside) for a ``trimesh.Trimesh``. trimesh's own
    ``proximity.signed_distance`` is POSITIVE inside; this flips it."""
    import trimesh

    def sdf(points: np.ndarray) -> np.ndarray:
        return -np.asarray(trimesh.proximity.signed_distance(mesh, np.asarray(points, np.float64)), np.float64)

    return sdf


# ---------------------------------------------------------------------------------------------------------------


def _stats(x: np.ndarray | None) -> tuple[float, float, float, float]:
    """(mean, median, p95, max) over finite values; NaN when none."""
    if x is None:
        return (np.nan,) * 4
    v = np.asarray(x, np.float64).ravel()
    v = v[np.isfinite(v)]
    if not len(v):
        return (np.nan,) * 4
    return float(v.mean()), float(np.median(v)), float(np.percentile(v, 95)), float(v.max())


@dataclass(frozen=True)
class EpisodeMetrics:
    """Per-episode summary. ``*_mean`` / ``_p50`` / ``_p95`` / ``_max`` over frames (and fingertips where
    per-fingertip); NaN where nothing was measured (e.g. no contact in the whole episode, no known object).
    ``contact_frames``: frames with at least one glove taxel in contact. ``contact_error_mean_mm`` is the mean
    of the per-frame means (the paper's headline figure is of this kind)."""

    n_frames: int
    tip_pos_mean_mm: float
    tip_pos_p50_mm: float
    tip_pos_p95_mm: float
    tip_pos_max_mm: float
    tip_dir_mean_deg: float
    tip_dir_p50_deg: float
    tip_dir_p95_deg: float
    tip_dir_max_deg: float
    contact_frames: int
    contact_error_mean_mm: float
    contact_error_p50_mm: float
    contact_error_p95_mm: float
    contact_error_max_mm: float
    joints_at_limits_mean: float
    joints_at_limits_max: float
    coupling_violation_mean_rad: float
    coupling_violation_max_rad: float
    penetration_mean_mm: float
    penetration_p95_mm: float
    penetration_max_mm: float

    @classmethod
    def from_frames(
        cls,
        *,
        tip_pos_mm: np.ndarray,
        tip_dir_deg: np.ndarray,
        contact_error_mm: np.ndarray | None = None,
        joints_at_limits: np.ndarray | None = None,
        coupling_violation_rad: np.ndarray | None = None,
        penetration_m: np.ndarray | None = None,
    ) -> EpisodeMetrics:
        """Summarise per-frame arrays: ``tip_*`` (n, K); the others (n,) (None: not measured -> NaN)."""
        tp = np.asarray(tip_pos_mm, np.float64)
        n = int(tp.shape[0]) if tp.ndim else 0
        pm, p50, p95, pmax = _stats(tp)
        dm, d50, d95, dmax = _stats(tip_dir_deg)
        ce = None if contact_error_mm is None else np.asarray(contact_error_mm, np.float64)
        cm, c50, c95, cmax = _stats(ce)
        jm, _, _, jmax = _stats(joints_at_limits)
        km, _, _, kmax = _stats(coupling_violation_rad)
        pen_mm = None if penetration_m is None else np.asarray(penetration_m, np.float64) * 1000.0
        em, _, e95, emax = _stats(pen_mm)
        return cls(
            n_frames=n,
            tip_pos_mean_mm=pm,
            tip_pos_p50_mm=p50,
            tip_pos_p95_mm=p95,
            tip_pos_max_mm=pmax,
            tip_dir_mean_deg=dm,
            tip_dir_p50_deg=d50,
            tip_dir_p95_deg=d95,
            tip_dir_max_deg=dmax,
            contact_frames=0 if ce is None else int(np.isfinite(ce).sum()),
            contact_error_mean_mm=cm,
            contact_error_p50_mm=c50,
            contact_error_p95_mm=c95,
            contact_error_max_mm=cmax,
            joints_at_limits_mean=jm,
            joints_at_limits_max=jmax,
            coupling_violation_mean_rad=km,
            coupling_violation_max_rad=kmax,
            penetration_mean_mm=em,
            penetration_p95_mm=e95,
            penetration_max_mm=emax,
        )

    def to_dict(self) -> dict[str, float | int]:
        """``{field: value}``, plain Python numbers (NaN kept as float NaN)."""
        return asdict(self)
