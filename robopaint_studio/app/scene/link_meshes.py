"""The mesh visuals of a hand model's URDF (vendor URDFs given by path have them; ours are boxes only), found on
disk the way ROS resolves ``package://`` names."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ...models.kinematic_model import KinematicModel
from ...overlay.overlay_models import ModelLayout, load_object_mesh

if TYPE_CHECKING:
    pass

__all__ = ["LinkMesh", "link_meshes", "resolve_urdf_mesh"]

def resolve_urdf_mesh(urdf_path: Path, filename: str) -> Path | None:
    """The file a URDF ``<mesh filename>`` names: ``package://PKG/rest`` is looked up in the folders above the
    URDF (the vendor's descriptions keep ``PKG/urdf/x.urdf`` and ``PKG/meshes/``), ``file://`` and relative
    paths are taken from the URDF's folder. None when it does not exist."""
    if filename.startswith("package://"):
        pkg, _, rest = filename[len("package://") :].partition("/")
        for parent in urdf_path.resolve().parents:
            if parent.name == pkg and (parent / rest).is_file():
                return parent / rest
            if (parent / pkg / rest).is_file():
                return parent / pkg / rest
        return None
    path = Path(filename.removeprefix("file://"))
    path = path if path.is_absolute() else urdf_path.parent / path
    return path if path.is_file() else None


@dataclass(frozen=True)
class LinkMesh:
    """One mesh visual of a hand model: its link's index in the layout, ``T_link_mesh`` (4, 4), the scaled
    mesh (vertices in metres, link frame after ``T_link_mesh``) and its colour."""

    link: int
    T_link_mesh: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    rgb: tuple[int, int, int]


def link_meshes(model: KinematicModel, layout: ModelLayout) -> list[LinkMesh]:
    """The mesh visuals of ``model``'s URDF that can be found on disk (our models have none: boxes only)."""
    out = []
    index = {name: i for i, name in enumerate(layout.link_names)}
    for g in model.geometry():
        if g.kind != "mesh" or g.filename is None or g.link not in index:
            continue
        path = resolve_urdf_mesh(Path(model.urdf_path), g.filename)
        if path is None:
            continue
        mesh = load_object_mesh(path)
        red, green, blue = (int(round(255 * c)) for c in g.rgba[:3])
        vertices = mesh.vertices * np.asarray(g.size)
        out.append(LinkMesh(index[g.link], g.T_link_geom, vertices, mesh.faces, (red, green, blue)))
    return out
