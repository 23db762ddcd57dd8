"""One observation frame's world-space geometry, computed once and shared by every camera view and the 3D scene.

::

    models = OverlayModels.for_episode(episode)                   # once per episode: URDFs, meshes, maps
    geom = frame_geometry(episode, i, models=models, solution={"right": sol.frame(i)})
    geom.gloves["right"].taxels, geom.dexh13["right"].T_world_links, geom.correspondences["right"].starts

Frames and units: everything is in the DF-2 world (metres, radians), transforms are ``T_world_x`` (4, 4).
A glove's ``base_link`` is at ``T_world_wrist @ T_WRIST_BASE`` and a DexH13 palm at ``T_world_wrist @
T_WRIST_PALM`` (:mod:`robopaint_studio.models.frames`). Per-taxel forces are the normal component (N, taxel
frame z = outward normal) of the decoded tactile vectors; flat taxel arrays follow the model's ``pad_names``
order (the rows of ``KinematicModel.taxel_positions(q)``), as the correspondence's ``glove_flat`` / ``dex_flat``
do. :func:`frame_geometry` reads one row of each per-frame dataset and nothing else; link poses come from our
own FK (no URDF is parsed per frame).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Protocol

import numpy as np

from ..models.dexh13 import T_WRIST_PALM, DexH13Model
from ..models.frames import T_WRIST_BASE
from ..models.glove import GloveModel
from ..models.kinematic_model import KinematicModel
from ..paths import ASSETS_DIR
from ..retarget.correspondence import Correspondence, build_default_correspondence
from ..retarget.tactile import CONTACT_THRESHOLD

if TYPE_CHECKING:
    from ..episode.reader import Episode, Hand

__all__ = [
    "CorrespondenceLines",
    "DexPose",
    "FrameGeometry",
    "HandGeometry",
    "ModelLayout",
    "ObjectGeometry",
    "ObjectMesh",
    "OverlayModels",
    "frame_geometry",
    "load_object_mesh",
]

HandKind = Literal["glove", "dexh13"]
Side = Literal["right", "left"]
SIDES: tuple[Side, Side] = ("right", "left")
CorrespondenceMode = Literal["contact", "all", "none"]

#: Object mesh file suffixes looked for, in order, beside a track's name (``assets/objects/bottle.obj``).
MESH_SUFFIXES: tuple[str, ...] = (".obj", ".ply", ".stl", ".glb", ".off")


def _unit_box() -> tuple[np.ndarray, np.ndarray]:
    """(8, 3) corners of the unit cube centred at 0 and (12, 3) outward-wound triangles."""
    v = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], dtype=np.float64)
    f = np.array(
        [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
         [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]],
        dtype=np.int64,
    )  # fmt: skip
    return v, f


UNIT_BOX_VERTICES, UNIT_BOX_FACES = _unit_box()


# ---------------------------------------------------------------------------------------------------------------
# Per-model constants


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


# ---------------------------------------------------------------------------------------------------------------
# Per-frame results


@dataclass(frozen=True, eq=False)
class HandGeometry:
    """One posed hand model (glove or DexH13) in the world at one frame.

    ``q`` joints in the model's ``joint_names`` order (rad); ``T_world_wrist`` / ``T_world_base`` (4, 4);
    ``T_world_links`` (L, 4, 4) in ``link_names`` order; ``taxels`` (N, 3) and ``taxel_forces`` (N,) normal
    force in N (flat ``pad_names`` order); per pad (``pad_names`` order): ``pad_force`` (P,) total normal force
    in N, ``pad_center`` (P, 3) the mean of its taxels, ``pad_normal`` (P, 3) unit outward normal (pad z).
    """

    kind: HandKind
    side: str
    layout: ModelLayout = field(repr=False)
    q: np.ndarray = field(repr=False)
    T_world_wrist: np.ndarray = field(repr=False)
    T_world_base: np.ndarray = field(repr=False)
    T_world_links: np.ndarray = field(repr=False)
    taxels: np.ndarray = field(repr=False)
    taxel_forces: np.ndarray = field(repr=False)
    pad_force: np.ndarray = field(repr=False)
    pad_center: np.ndarray = field(repr=False)
    pad_normal: np.ndarray = field(repr=False)

    @property
    def link_names(self) -> tuple[str, ...]:
        return self.layout.link_names

    @property
    def pad_names(self) -> tuple[str, ...]:
        return self.layout.pad_names

    @property
    def edges(self) -> np.ndarray:
        """(E, 2) (parent, child) indices into ``link_names``."""
        return self.layout.edges

    @property
    def link_positions(self) -> np.ndarray:
        """(L, 3) link origins in the world."""
        return self.T_world_links[:, :3, 3]

    def link_pose(self, name: str) -> np.ndarray:
        """``T_world_link`` (4, 4) of one link."""
        return self.T_world_links[self.layout.link_names.index(name)]

    def skeleton_segments(self) -> np.ndarray:
        """(E, 2, 3) world start / end points of the kinematic tree's edges."""
        return self.link_positions[self.layout.edges]

    def box_poses(self) -> np.ndarray:
        """(B, 4, 4) ``T_world_box`` of the link boxes (box centre, box axes; sizes in ``layout.box_size``)."""
        lay = self.layout
        return self.T_world_links[lay.box_link] @ lay.T_link_box

    def box_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """All link boxes as one triangle soup in the world: (8 B, 3) vertices and (12 B, 3) faces."""
        T = self.box_poses()
        corners = UNIT_BOX_VERTICES[None] * self.layout.box_size[:, None, :]  # (B, 8, 3) box frame
        verts = np.einsum("bij,bkj->bki", T[:, :3, :3], corners) + T[:, None, :3, 3]
        faces = UNIT_BOX_FACES[None] + 8 * np.arange(len(T))[:, None, None]
        return verts.reshape(-1, 3), faces.reshape(-1, 3)


@dataclass(frozen=True, eq=False)
class ObjectMesh:
    """A triangle mesh in its object frame: ``vertices`` (V, 3) metres, ``faces`` (F, 3) int."""

    path: Path
    vertices: np.ndarray = field(repr=False)
    faces: np.ndarray = field(repr=False)


@dataclass(frozen=True, eq=False)
class ObjectGeometry:
    """One tracked object at one frame: ``T_world_obj`` (4, 4) as stored; ``valid`` the tracker's flag and a
    finite pose; ``mesh`` None where no mesh was found for ``name``."""

    name: str
    object_id: str
    T_world_obj: np.ndarray = field(repr=False)
    valid: bool
    mesh: ObjectMesh | None = field(repr=False)

    def vertices_world(self) -> np.ndarray | None:
        """(V, 3) mesh vertices in the world (None without a mesh or a valid pose)."""
        if self.mesh is None or not self.valid:
            return None
        return self.mesh.vertices @ self.T_world_obj[:3, :3].T + self.T_world_obj[:3, 3]


@dataclass(frozen=True, eq=False)
class CorrespondenceLines:
    """Glove taxel -> DexH13 taxel segments of one side: ``starts`` / ``ends`` (K, 3) world, ``force`` (K,) the
    glove taxel's normal force (N), ``pair_index`` (K,) rows of the correspondence's M pairs."""

    side: str
    starts: np.ndarray = field(repr=False)
    ends: np.ndarray = field(repr=False)
    force: np.ndarray = field(repr=False)
    pair_index: np.ndarray = field(repr=False)

    def __len__(self) -> int:
        return len(self.pair_index)

    def segments(self) -> np.ndarray:
        """(K, 2, 3) start / end pairs (viser's line-segment layout)."""
        return np.stack([self.starts, self.ends], axis=1)


@dataclass(frozen=True, eq=False)
class FrameGeometry:
    """Everything the overlays and the 3D scene show at observation frame ``frame`` (``time_us`` on the
    episode's reference clock). Hands are keyed by side and present only where the frame has a finite wrist
    pose (gloves) or a solution was given (DexH13)."""

    frame: int
    time_us: int
    gloves: dict[str, HandGeometry]
    dexh13: dict[str, HandGeometry]
    objects: tuple[ObjectGeometry, ...]
    correspondences: dict[str, CorrespondenceLines]

    def hands(self) -> list[HandGeometry]:
        """Gloves then DexH13s."""
        return [*self.gloves.values(), *self.dexh13.values()]


class DexPoseLike(Protocol):
    """Anything with a DexH13 ``q`` (16,) and robot ``T_world_wrist`` (4, 4), e.g. ``FrameSolution``."""

    q: np.ndarray
    T_world_wrist: np.ndarray


@dataclass(frozen=True)
class DexPose:
    """A DexH13 pose: ``q`` (16,) rad in ``DEXH13_JOINT_NAMES`` order, ``T_world_wrist`` (4, 4)."""

    q: np.ndarray
    T_world_wrist: np.ndarray


# ---------------------------------------------------------------------------------------------------------------
# Models cache (once per episode)


@lru_cache(maxsize=64)
def _load_mesh_cached(path: str, mtime_ns: int) -> ObjectMesh:
    import trimesh

    mesh = trimesh.load(path, force="mesh", process=False)
    return ObjectMesh(Path(path), np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, np.int64))


def load_object_mesh(path: str | Path) -> ObjectMesh:
    """Load a mesh file (metres, object frame) once; later calls return the cached arrays."""
    p = Path(path).resolve()
    return _load_mesh_cached(str(p), p.stat().st_mtime_ns)


def _find_mesh(names: Sequence[str], dirs: Sequence[Path]) -> Path | None:
    for d in dirs:
        for name in names:
            for suffix in MESH_SUFFIXES:
                p = Path(d) / f"{name}{suffix}"
                if name and p.is_file():
                    return p
    return None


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
        dex = {
            s: given_dex[s] if s in given_dex else DexH13Model.load(side=s, urdf_path=dexh13_urdfs.get(s))
            for s in sides
        }
        corr = {s: correspondences.get(s) or build_default_correspondence(gloves[s], dex[s]) for s in sides}
        layouts: dict[tuple[str, str], ModelLayout] = {}
        for s in sides:
            layouts[("glove", s)] = ModelLayout.from_model(gloves[s], kind="glove")
            layouts[("dexh13", s)] = ModelLayout.from_model(dex[s], kind="dexh13")
        meshes: dict[str, ObjectMesh | None] = {}
        dirs = [Path(d) for d in mesh_dirs]
        for obj in episode.objects:
            given = (object_meshes or {}).get(obj.name)
            path = Path(given) if given is not None else _find_mesh([obj.name, obj.object_id], dirs)
            meshes[obj.name] = load_object_mesh(path) if path is not None else None
        return cls(gloves, dex, corr, layouts, meshes)

    @classmethod
    def for_session(cls, episode: Episode, session: Any) -> OverlayModels:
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


# ---------------------------------------------------------------------------------------------------------------
# Building one frame


def pose_hand(
    model: KinematicModel,
    layout: ModelLayout,
    *,
    q: np.ndarray,
    T_world_wrist: np.ndarray,
    taxel_forces: np.ndarray | None = None,
    pad_force: np.ndarray | None = None,
) -> HandGeometry:
    """FK of one hand model at ``q`` with its wrist at ``T_world_wrist`` (4, 4).

    ``taxel_forces`` (N,) normal forces in N (None: zeros); ``pad_force`` (P,) per-pad totals (None: the sum
    of each pad's taxel forces).
    """
    q = np.asarray(q, dtype=np.float64)
    T_world_wrist = np.asarray(T_world_wrist, dtype=np.float64)
    T_world_base = T_world_wrist @ layout.T_wrist_base
    T_frames = T_world_base @ model.frame_poses(q, layout.fk_frames)  # (F, 4, 4) world
    T_pads = T_frames[layout.pad_frame]
    R = T_pads[layout.taxel_pad, :3, :3]
    taxels = np.einsum("nij,nj->ni", R, layout.taxel_local) + T_pads[layout.taxel_pad, :3, 3]
    n = layout.n_taxels
    forces = np.zeros(n) if taxel_forces is None else np.asarray(taxel_forces, dtype=np.float64).reshape(n)
    sums = np.add.reduceat(forces, layout.pad_slices[:-1]) if n else np.zeros(len(layout.pad_names))
    counts = np.diff(layout.pad_slices)
    sums = np.where(counts > 0, sums, 0.0)  # reduceat repeats a value for empty pads
    centres = np.add.reduceat(taxels, layout.pad_slices[:-1], axis=0) if n else np.zeros((0, 3))
    centres = np.where(counts[:, None] > 0, centres / np.maximum(counts, 1)[:, None], T_pads[:, :3, 3])
    return HandGeometry(
        kind=layout.kind,
        side=layout.side,
        layout=layout,
        q=q,
        T_world_wrist=T_world_wrist,
        T_world_base=T_world_base,
        T_world_links=T_frames[: len(layout.link_names)],
        taxels=taxels,
        taxel_forces=forces,
        pad_force=sums if pad_force is None else np.asarray(pad_force, dtype=np.float64),
        pad_center=centres,
        pad_normal=T_pads[:, :3, 2].copy(),
    )


def _glove_forces(hand: Hand, layout: ModelLayout, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """(N,) per-taxel normal force and (P,) per-pad total (N) of one glove at ``frame`` (one tactile row).

    Pads the file lacks read 0; a pad stored as a total only (undecodable width) or with another taxel count
    than the model's has zero taxel forces and its stored total as ``pad_force``."""
    forces = np.zeros(layout.n_taxels)
    totals = np.zeros(len(layout.pad_names))
    if hand.tactile_layout is None or hand.paths.tactile is None:
        return forces, totals
    decoded = hand.tactile(frame)
    for i, pad in enumerate(layout.pad_names):
        pf = decoded.get(pad)
        if pf is None:
            continue
        a, b = int(layout.pad_slices[i]), int(layout.pad_slices[i + 1])
        if pf.forces is not None and pf.forces.shape[1] == b - a:
            forces[a:b] = pf.forces[0, :, 2]
            totals[i] = float(forces[a:b].sum())
        else:
            totals[i] = float(pf.total[0])
    return forces, totals


def frame_geometry(
    episode: Episode,
    frame: int,
    *,
    models: OverlayModels,
    solution: Mapping[str, DexPoseLike] | None = None,
    correspondence: CorrespondenceMode = "contact",
    contact_threshold: float = CONTACT_THRESHOLD,
) -> FrameGeometry:
    """The world-space geometry of observation frame ``frame`` (0-based).

    Reads one row of each hand's joints, handpose and tactile and of each object track. ``solution``:
    ``{side: pose}`` with a DexH13 ``q`` (16,) and robot ``T_world_wrist`` (4, 4) (e.g. ``FrameSolution``);
    the DexH13 taxels carry the glove forces through the correspondence (max where several glove taxels
    share one; no attenuation). ``correspondence``: which glove -> DexH13 lines to build: pairs whose glove
    taxel's normal force exceeds ``contact_threshold`` N (``"contact"``), every pair, or none.
    """
    n = episode.n_frames
    if not -n <= int(frame) < n:
        raise IndexError(f"frame {frame} out of range for {n} frames")
    frame = int(frame) % n
    gloves: dict[str, HandGeometry] = {}
    for side, glove in models.gloves.items():
        hand = episode.hands.get(side)
        if hand is None or hand.paths.handpose is None:
            continue
        T_wrist = hand.T_world_wrist(frame)[0]
        if not np.isfinite(T_wrist).all():
            continue
        if hand.paths.joints is not None:
            q = glove.q_from_named(hand.joints(frame)[0], hand.joint_names)
        else:
            q = np.zeros(len(glove.joint_names))
        layout = models.layout("glove", side)
        forces, totals = _glove_forces(hand, layout, frame)
        gloves[side] = pose_hand(glove, layout, q=q, T_world_wrist=T_wrist, taxel_forces=forces, pad_force=totals)

    objects = []
    for obj in episode.objects:
        T, valid = obj.pose_and_valid(frame)  # one read of the row for both
        mesh = models.object_meshes.get(obj.name)
        objects.append(ObjectGeometry(obj.name, obj.object_id, T[0], bool(valid[0]), mesh))
    geometry = FrameGeometry(
        frame=frame,
        time_us=int(episode.timestamps_us[frame]),
        gloves=gloves,
        dexh13={},
        objects=tuple(objects),
        correspondences={},
    )
    if not solution:
        return geometry
    return with_solution(
        geometry, models=models, solution=solution, correspondence=correspondence, contact_threshold=contact_threshold
    )


def with_solution(
    geometry: FrameGeometry,
    *,
    models: OverlayModels,
    solution: Mapping[str, DexPoseLike],
    correspondence: CorrespondenceMode = "contact",
    contact_threshold: float = CONTACT_THRESHOLD,
) -> FrameGeometry:
    """``geometry`` with the DexH13 hands (and correspondence lines) of ``solution`` ``{side: pose}``,
    everything else kept: what a parameter edit changes, without reading the episode again."""
    gloves = geometry.gloves
    dexh13: dict[str, HandGeometry] = {}
    lines: dict[str, CorrespondenceLines] = {}
    for side, pose in (solution or {}).items():
        if side not in models.dexh13:
            raise KeyError(f"no DexH13 model for the {side} hand; models have {sorted(models.dexh13)}")
        layout = models.layout("dexh13", side)
        corr = models.correspondences.get(side)
        g = gloves.get(side)
        dex_forces = np.zeros(layout.n_taxels)
        if g is not None and corr is not None and len(corr):
            np.maximum.at(dex_forces, corr.dex_flat, g.taxel_forces[corr.glove_flat])
        dex = pose_hand(
            models.dexh13[side], layout, q=pose.q, T_world_wrist=pose.T_world_wrist, taxel_forces=dex_forces
        )
        dexh13[side] = dex
        if g is not None and corr is not None and correspondence != "none":
            f = g.taxel_forces[corr.glove_flat]
            idx = np.flatnonzero(f > contact_threshold) if correspondence == "contact" else np.arange(len(corr))
            lines[side] = CorrespondenceLines(
                side, g.taxels[corr.glove_flat[idx]], dex.taxels[corr.dex_flat[idx]], f[idx], idx
            )

    return dataclasses.replace(geometry, dexh13=dexh13, correspondences=lines)
