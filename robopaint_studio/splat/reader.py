"""Opening a splat by its file name: the INRIA ``.ply`` (:mod:`.ply`) or the compact ``.splat``
(:mod:`.splat_file`)."""

from __future__ import annotations

from pathlib import Path

from .errors import SplatError
from .gaussians import GaussianSplat
from .ply import load_ply
from .splat_file import load_splat_file

__all__ = ["SPLAT_SUFFIXES", "load_gaussians"]

SPLAT_SUFFIXES = (".ply", ".splat")


def load_gaussians(*, path: str | Path) -> GaussianSplat:
    """The splat at ``path``, read by its suffix (``.ply``: INRIA layout; ``.splat``: antimatter15 layout)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".ply":
        return load_ply(path=path)
    if suffix == ".splat":
        return load_splat_file(path=path)
    raise SplatError(f"{path}: not a splat file name; expected one of {', '.join(SPLAT_SUFFIXES)}")
