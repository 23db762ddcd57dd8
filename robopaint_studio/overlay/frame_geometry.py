"""One observation frame's world-space geometry, computed once and shared by every camera view and the 3D scene.

::

    models = OverlayModels.for_episode(episode)                   # once per episode (:mod:`.overlay_models`)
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
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np

from ..models.kinematic_model import KinematicModel
from ..retarget.tactile import CONTACT_THRESHOLD
from .overlay_models import HandKind, ModelLayout, ObjectMesh, OverlayModels

if TYPE_CHECKING:
    from ..episode import Episode, Hand

__all__ = [
    "UNIT_BOX_FACES",
    "UNIT_BOX_VERTICES",
    "CorrespondenceLines",
    "CorrespondenceMode",
    "DexPose",
    "DexPoseLike",
    "FrameGeometry",
    "HandGeometry",
    "ObjectGeometry",
    "frame_geometry",
    "pose_hand",
    "with_solution",
]

CorrespondenceMode = Literal["contact", "all", "none"]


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
