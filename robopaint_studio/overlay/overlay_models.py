"""The models the overlays need for one episode, built once: glove and DexH13 per side, each model's per-frame
constants (:class:`ModelLayout`), the glove -> DexH13 correspondence per side and the objects' meshes.

::

    models = OverlayModels.for_episode(episode)                   # once per episode: URDFs, meshes, maps

Frames and units: metres, radians; a glove's ``base_link`` is at ``T_world_wrist @ T_WRIST_BASE`` and a DexH13
palm at ``T_world_wrist @ T_WRIST_PALM`` (:mod:`robopaint_studio.models.frames`); flat taxel arrays follow the
model's ``pad_names`` order (the rows of ``KinematicModel.taxel_positions(q)``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Literal, cast

import numpy as np

from ..models.dexh13 import T_WRIST_PALM, DexH13Model
from ..models.frames import T_WRIST_BASE
from ..models.glove import GloveModel
from ..models.kinematic_model import KinematicModel
from ..models.objects import find_object_mesh
from ..paths import ASSETS_DIR
from ..retarget.correspondence import Correspondence, build_default_correspondence

if TYPE_CHECKING:
    from ..episode import Episode
    from ..retarget import RetargetSession

__all__ = ["SIDES", "HandKind", "ModelLayout", "ObjectMesh", "OverlayModels", "Side",
           "load_object_mesh"]  # fmt: skip

HandKind = Literal["glove", "dexh13"]
Side = Literal["right", "left"]
SIDES: tuple[Side, Side] = ("right", "left")

#: Object mesh file suffixes looked for, in order, beside a track's name (``assets/objects/bottle.obj``).


@dataclass(frozen=True, eq=False)
class ModelLayout:
    """Constants of one hand model that every frame reuses (built once by :meth:`from_model`).

    ``fk_frames``: the frames FK evaluates (every link, then pad frames that are not links); ``pad_frame``
    (P,) their index per pad. ``edges`` (E, 2): (parent, child) link indices. ``taxel_local`` (N, 3) taxel
    positions in their pad frame, ``taxel_pad`` (N,) pad index, ``pad_slices`` (P + 1,) offsets into the flat
    taxel order. Boxes (one per URDF visual; cylinders and spheres as their bounding box, meshes skipped):
    ``box_link`` (B,) link index, ``T_link_box`` (B, 4, 4), ``box_size`` (B, 3) full edges in metres,
    ``box_rgba`` (B, 4) in 0..1.
    """

    kind: HandKind
    side: str
    link_names: tuple[str, ...]
    fk_frames: tuple[str, ...]
    pad_names: tuple[str, ...]
    pad_frame: np.ndarray
    edges: np.ndarray
    taxel_local: np.ndarray
    taxel_pad: np.ndarray
    pad_slices: np.ndarray
    box_link: np.ndarray
    T_link_box: np.ndarray
    box_size: np.ndarray
    box_rgba: np.ndarray
    T_wrist_base: np.ndarray

    @classmethod
    def from_model(cls, model: KinematicModel, *, kind: HandKind) -> ModelLayout:
        links = tuple(model.link_names)
        extra = tuple(p for p in model.pad_names if p not in links)
        fk_frames = links + extra
        index = {n: i for i, n in enumerate(fk_frames)}
        edges = np.array([(index[a], index[b]) for a, b in model.skeleton_edges()], dtype=np.int64).reshape(-1, 2)
        local = [model.taxel_poses(p)[:, :3, 3] for p in model.pad_names]
        counts = np.array([len(x) for x in local], dtype=np.int64)
        box_link, T_boxes, sizes, rgba = [], [], [], []
        for g in model.geometry():
            if g.link not in index or g.kind == "mesh":
                continue
            if g.kind == "box":
                size = tuple(g.size)
            elif g.kind == "cylinder":
                size = (2 * g.size[0], 2 * g.size[0], g.size[1])
            else:  # sphere
                size = (2 * g.size[0],) * 3
            box_link.append(index[g.link])
            T_boxes.append(g.T_link_geom)
            sizes.append(size)
            rgba.append(g.rgba)
        return cls(
            kind=kind,
            side=model.side,
            link_names=links,
            fk_frames=fk_frames,
            pad_names=tuple(model.pad_names),
            pad_frame=np.array([index[p] for p in model.pad_names], dtype=np.int64),
            edges=edges,
            taxel_local=np.concatenate(local) if local else np.zeros((0, 3)),
            taxel_pad=np.repeat(np.arange(len(counts)), counts),
            pad_slices=np.concatenate([[0], np.cumsum(counts)]),
            box_link=np.array(box_link, dtype=np.int64),
            T_link_box=np.array(T_boxes, dtype=np.float64).reshape(-1, 4, 4),
            box_size=np.array(sizes, dtype=np.float64).reshape(-1, 3),
            box_rgba=np.array(rgba, dtype=np.float64).reshape(-1, 4),
            T_wrist_base=np.asarray(T_WRIST_BASE if kind == "glove" else T_WRIST_PALM, dtype=np.float64),
        )

    @property
    def n_taxels(self) -> int:
        return int(self.pad_slices[-1])

    def pad_slice(self, pad: str) -> slice:
        """The rows of ``pad`` in the flat taxel order."""
        i = self.pad_names.index(pad)
        return slice(int(self.pad_slices[i]), int(self.pad_slices[i + 1]))


@dataclass(frozen=True, eq=False)
class ObjectMesh:
    """A triangle mesh in its object frame: ``vertices`` (V, 3) metres, ``faces`` (F, 3) int."""

    path: Path
    vertices: np.ndarray = field(repr=False)
    faces: np.ndarray = field(repr=False)


@lru_cache(maxsize=64)
def _load_mesh_cached(path: str, mtime_ns: int) -> ObjectMesh:
    import trimesh

    # trimesh annotates load() as returning a Geometry; force="mesh" always gives a Trimesh.
    mesh = cast("trimesh.Trimesh", trimesh.load(path, force="mesh", process=False))
    return ObjectMesh(Path(path), np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, np.int64))


def load_object_mesh(path: str | Path) -> ObjectMesh:
    """Load a mesh file (metres, object frame) once; later calls return the cached arrays."""
    p = Path(path).resolve()
    return _load_mesh_cached(str(p), p.stat().st_mtime_ns)


@dataclass
class OverlayModels:
    """The models the overlays need for one episode, built once: glove and DexH13 per side, their
    :class:`ModelLayout`, the glove -> DexH13 correspondence per side, and object meshes by track name."""

    gloves: dict[str, GloveModel]
    dexh13: dict[str, DexH13Model]
    correspondences: dict[str, Correspondence]
    layouts: dict[tuple[str, str], ModelLayout]
    object_meshes: dict[str, ObjectMesh | None]

    @classmethod
    def for_episode(
        cls,
        episode: Episode,
        *,
        glove_urdfs: Mapping[str, str | Path] | None = None,
        dexh13_urdfs: Mapping[str, str | Path] | None = None,
        gloves: Mapping[str, GloveModel] | None = None,
        dexh13: Mapping[str, DexH13Model] | None = None,
        correspondences: Mapping[str, Correspondence] | None = None,
        object_meshes: Mapping[str, str | Path] | None = None,
        mesh_dirs: Sequence[str | Path] = (ASSETS_DIR / "objects",),
    ) -> OverlayModels:
        """Models for every hand and object of ``episode``.

        ``glove_urdfs`` / ``dexh13_urdfs``: ``{side: URDF}`` overrides (default: ours in ``assets/``);
        ``gloves`` / ``dexh13``: ``{side: model}`` already loaded (e.g. a retargeting session's), used as given.
        ``correspondences``: ``{side: Correspondence}`` (default: :func:`build_default_correspondence`).
        ``object_meshes``: ``{track name: mesh file}``; other tracks look for ``<name>.<obj|ply|stl|glb|off>``
        then ``<object_id>.*`` in ``mesh_dirs`` (the sample's tracks are named after ``assets/objects``).
        """
        sides = [s for s in SIDES if s in episode.hands]
        glove_urdfs, dexh13_urdfs, correspondences = glove_urdfs or {}, dexh13_urdfs or {}, correspondences or {}
        given_gloves, given_dex = gloves or {}, dexh13 or {}
        gloves = {
            s: given_gloves[s] if s in given_gloves else GloveModel.load(side=s, urdf_path=glove_urdfs.get(s))
            for s in sides
        }
        dex: dict[str, DexH13Model] = {
            s: given_dex[s] if s in given_dex else DexH13Model.load(side=s, urdf_path=dexh13_urdfs.get(s))
            for s in sides
        }
        corr: dict[str, Correspondence] = {
            s: correspondences.get(s) or build_default_correspondence(gloves[s], dex[s]) for s in sides
        }
        layouts: dict[tuple[str, str], ModelLayout] = {}
        for s in sides:
            layouts[("glove", s)] = ModelLayout.from_model(gloves[s], kind="glove")
            layouts[("dexh13", s)] = ModelLayout.from_model(dex[s], kind="dexh13")
        meshes: dict[str, ObjectMesh | None] = {}
        dirs = [Path(d) for d in mesh_dirs]
        for obj in episode.objects:
            given = (object_meshes or {}).get(obj.name)
            path = Path(given) if given is not None else find_object_mesh([obj.name, obj.object_id], dirs)
            meshes[obj.name] = load_object_mesh(path) if path is not None else None
        return cls(gloves, dex, corr, layouts, meshes)

    @classmethod
    def for_session(cls, episode: Episode, session: RetargetSession) -> OverlayModels:
        """The models of a :class:`~robopaint_studio.retarget.jobs.RetargetSession` on ``episode`` (its glove,
        DexH13 and correspondence per hand: the overlays draw exactly what was retargeted)."""
        problems = session.problems
        return cls.for_episode(
            episode,
            gloves={s: p.glove for s, p in problems.items() if p.glove is not None},
            dexh13={s: p.dex for s, p in problems.items()},
            correspondences={s: p.correspondence for s, p in problems.items()},
        )

    def layout(self, kind: HandKind, side: str) -> ModelLayout:
        return self.layouts[(kind, side)]
