"""The compact ``.splat`` layout (antimatter15's WebGL viewer, also written by several web tools): 32 bytes per
Gaussian, no header, SH degree 0 only.

Each record, little-endian: position ``x y z`` (3 float32), scales (3 float32, standard deviations, not logs),
colour ``r g b a`` (4 uint8: ``255 * (0.5 + SH_C0 * f_dc)`` clipped, ``255 * opacity``), rotation (4 uint8,
**wxyz**, ``128 * q + 128`` of the unit quaternion, clipped). Reading maps the file; colour and rotation come back
quantised to 1/255 and 1/128.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from robopaint_studio.atomic import atomic_open

from .errors import SplatError
from .gaussians import GaussianSplat
from .sh import SH_C0

__all__ = ["SPLAT_RECORD", "load_splat_file", "save_splat_file"]

#: one Gaussian's record in a ``.splat`` file
SPLAT_RECORD = np.dtype([("position", "<f4", 3), ("scale", "<f4", 3), ("rgba", "u1", 4), ("rot_wxyz", "u1", 4)])


def load_splat_file(*, path: str | Path) -> GaussianSplat:
    """The ``.splat`` file at ``path`` as a degree-0 :class:`GaussianSplat`. Raises :class:`SplatError` naming the
    file for a size that is not whole records, non-finite or negative values, or a zero rotation."""
    path = Path(path)
    try:
        size = os.path.getsize(path)
    except OSError as e:
        raise SplatError(f"{path}: cannot read the splat ({e.strerror or e})") from e
    if size % SPLAT_RECORD.itemsize:
        raise SplatError(
            f"{path}: {size} bytes is not a whole number of {SPLAT_RECORD.itemsize}-byte .splat records "
            "(expected the antimatter15 .splat layout)"
        )
    count = size // SPLAT_RECORD.itemsize
    body = (
        np.memmap(path, dtype=SPLAT_RECORD, mode="r", shape=(count,)).view(np.ndarray)
        if count
        else np.zeros(0, dtype=SPLAT_RECORD)
    )
    positions = np.array(body["position"], dtype=np.float32)
    scales = np.array(body["scale"], dtype=np.float32)
    for what, values in (("positions", positions), ("scales", scales)):
        bad = ~np.isfinite(values).all(axis=1)
        if bad.any():
            raise SplatError(f"{path}: {int(bad.sum())} Gaussians have NaN or infinite {what} (first: Gaussian "
                             f"{int(np.flatnonzero(bad)[0])}); expected finite")  # fmt: skip
    if (scales < 0).any():
        raise SplatError(f"{path}: negative scales; expected standard deviations >= 0 (the .splat layout)")
    rgba = body["rgba"].astype(np.float32) / 255.0
    rotations = (body["rot_wxyz"].astype(np.float32) - 128.0) / 128.0
    norms = np.linalg.norm(rotations, axis=1, keepdims=True)
    if count and not (norms > 0).all():
        raise SplatError(f"{path}: {int((norms == 0).sum())} Gaussians have a zero rotation; expected a quaternion")
    sh = ((rgba[:, :3] - 0.5) / SH_C0)[:, None, :]
    return GaussianSplat(
        positions=positions, scales=scales, rotations_wxyz=rotations / norms, opacities=rgba[:, 3], sh=sh
    )


def save_splat_file(splat: GaussianSplat, *, path: str | Path) -> None:
    """Write ``splat`` at ``path`` in the ``.splat`` layout, atomically. Only SH degree 0 survives (the higher
    bands are dropped: the layout has none); colour is quantised to 8 bits."""
    records = np.zeros(len(splat), dtype=SPLAT_RECORD)
    records["position"] = splat.positions
    records["scale"] = splat.scales
    rgb = 0.5 + SH_C0 * splat.sh[:, 0, :].astype(np.float64)
    rgba = np.concatenate([rgb, splat.opacities[:, None].astype(np.float64)], axis=1)
    records["rgba"] = np.clip(np.round(rgba * 255.0), 0, 255).astype(np.uint8)
    q = splat.rotations_wxyz.astype(np.float64)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    records["rot_wxyz"] = np.clip(np.round(q * 128.0 + 128.0), 0, 255).astype(np.uint8)
    with atomic_open(path, "wb") as f:
        f.write(records.tobytes())
