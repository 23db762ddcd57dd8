"""A 3D Gaussian Splatting scene held as arrays: one row per Gaussian, activated values (not the logits and logs
the INRIA ``.ply`` stores).

Frames and units: everything is in the splat's own frame (``splat``; metres once aligned to the world, see
:mod:`.align`, arbitrary units as captured). Arrays are float32 (a capture has millions of Gaussians) and
read-only; they may be views of each other's buffers, never of the file.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SplatError

__all__ = ["GaussianSplat", "sh_degree_of"]

#: SH coefficients per colour channel for degrees 0..3: (degree + 1) ** 2
_COEFFS_PER_DEGREE = {1: 0, 4: 1, 9: 2, 16: 3}


def sh_degree_of(coefficients: int) -> int:
    """The SH degree (0-3) of ``coefficients`` per channel (1, 4, 9 or 16)."""
    if coefficients not in _COEFFS_PER_DEGREE:
        raise SplatError(f"SH coefficients per channel must be 1, 4, 9 or 16 (degree 0-3), got {coefficients}")
    return _COEFFS_PER_DEGREE[coefficients]


@dataclass(frozen=True, eq=False, kw_only=True)
class GaussianSplat:
    """N Gaussians (see the module docstring for frames). Compared by identity."""

    #: (N, 3) centres in the splat frame (metres when aligned to the world)
    positions: np.ndarray
    #: (N, 3) standard deviations along the Gaussian's own axes, same unit as ``positions`` (``exp`` of the
    #: file's ``scale_*``)
    scales: np.ndarray
    #: (N, 4) unit quaternions, **wxyz**, rotating the Gaussian's axes into the splat frame (the file's
    #: ``rot_0..3``, normalised)
    rotations_wxyz: np.ndarray
    #: (N,) peak opacity in [0, 1] (``sigmoid`` of the file's ``opacity``)
    opacities: np.ndarray
    #: (N, K, 3) real SH coefficients per RGB channel, K = (degree + 1) ** 2; coefficient 0 is ``f_dc``;
    #: colour = SH . basis(view direction) + 0.5 (the 3DGS convention)
    sh: np.ndarray

    def __post_init__(self) -> None:
        n = self.positions.shape[0] if self.positions.ndim == 2 else -1
        expected = {
            "positions": (n, 3),
            "scales": (n, 3),
            "rotations_wxyz": (n, 4),
            "opacities": (n,),
        }
        for name, shape in expected.items():
            value = getattr(self, name)
            if value.shape != shape:
                raise SplatError(f"GaussianSplat.{name} must have shape {shape}, got {value.shape}")
        if self.sh.ndim != 3 or self.sh.shape[0] != n or self.sh.shape[2] != 3:
            raise SplatError(f"GaussianSplat.sh must have shape ({n}, K, 3), got {self.sh.shape}")
        sh_degree_of(self.sh.shape[1])
        for name in ("positions", "scales", "rotations_wxyz", "opacities", "sh"):
            # a view, so that making it read-only leaves the caller's array as it was; no copy when float32
            value = np.asarray(getattr(self, name), dtype=np.float32).view()
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return int(self.positions.shape[0])

    @property
    def sh_degree(self) -> int:
        """0 (a colour per Gaussian) to 3 (the most view dependence)."""
        return sh_degree_of(self.sh.shape[1])

    def subset(self, index: np.ndarray) -> GaussianSplat:
        """The Gaussians picked by ``index`` (a boolean mask or integer indices), copied."""
        return GaussianSplat(
            positions=self.positions[index],
            scales=self.scales[index],
            rotations_wxyz=self.rotations_wxyz[index],
            opacities=self.opacities[index],
            sh=self.sh[index],
        )
