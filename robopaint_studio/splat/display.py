"""A splat as a browser draws it (viser's ``scene.add_gaussian_splats``): centres, 3x3 covariances, RGB from the
SH degree-0 term and opacities, capped to the Gaussians that matter most on screen for slow browsers.

The cap keeps the Gaussians of largest ``opacity x area`` (area: the product of the two largest standard
deviations, the footprint of a flat splat seen face on): the many tiny or faint ones that fill in detail go
first, the walls and the table stay.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import SplatError
from .gaussians import GaussianSplat
from .sh import SH_C0

__all__ = ["DisplayGaussians", "display_gaussians", "display_order"]


@dataclass(frozen=True, eq=False, kw_only=True)
class DisplayGaussians:
    """N Gaussians in the frame of the splat they came from (the world, for an aligned one), float32."""

    #: (N, 3) centres
    centers: np.ndarray
    #: (N, 3, 3) covariances R diag(scale^2) R^T (units of the centres, squared)
    covariances: np.ndarray
    #: (N, 3) colour in [0, 1]: 0.5 + SH_C0 f_dc, clipped (the view-independent colour)
    rgbs: np.ndarray
    #: (N, 1) opacity in [0, 1]
    opacities: np.ndarray
    #: how many Gaussians the splat has (N of them are here)
    total: int

    def __len__(self) -> int:
        return int(self.centers.shape[0])


def display_order(splat: GaussianSplat) -> np.ndarray:
    """(N,) int64 indices of ``splat``'s Gaussians, the largest ``opacity x area`` first (ties: file order)."""
    s = np.sort(splat.scales.astype(np.float64), axis=1)
    weight = splat.opacities.astype(np.float64) * s[:, 1] * s[:, 2]
    return np.argsort(-weight, kind="stable")


def display_gaussians(splat: GaussianSplat, *, max_gaussians: int) -> DisplayGaussians:
    """At most ``max_gaussians`` of ``splat`` (:func:`display_order`'s first) ready for viser."""
    if max_gaussians < 1:
        raise SplatError(f"max_gaussians must be at least 1, got {max_gaussians}")
    picked = splat if len(splat) <= max_gaussians else splat.subset(np.sort(display_order(splat)[:max_gaussians]))
    q = picked.rotations_wxyz.astype(np.float64)
    R = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()  # scipy takes xyzw
    var = picked.scales.astype(np.float64) ** 2
    covariances = np.einsum("nij,nj,nkj->nik", R, var, R)
    rgbs = np.clip(0.5 + SH_C0 * picked.sh[:, 0, :].astype(np.float64), 0.0, 1.0)
    return DisplayGaussians(centers=np.ascontiguousarray(picked.positions, dtype=np.float32),
                            covariances=covariances.astype(np.float32), rgbs=rgbs.astype(np.float32),
                            opacities=picked.opacities.reshape(-1, 1).astype(np.float32),
                            total=len(splat))  # fmt: skip
