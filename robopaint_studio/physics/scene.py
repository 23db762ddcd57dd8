"""The MuJoCo scene of a physics check: one DexH13, the episode's objects as free bodies, and the table.

Frames: the MuJoCo world *is* the DF-2 world (as in :mod:`robopaint_studio.render.robot`); gravity points along
the table's -z (9.81 m/s^2), since the DF-2 world is a camera frame, not z-up.

- **Hand**: our DexH13 URDF (or the user's), its collision geometry the URDF's ``<collision>`` boxes (the palm
  as two boxes following its palmar face, the phalanges, and one box per tactile pad: the pads are what
  touches), its weight compensated (the arm carries it). The palm is a free body welded to
  :data:`WRIST_TARGET` (a mocap body) at ``T_world_wrist @ T_WRIST_PALM``: the weld is stiff but finite (time
  constant ``PhysicsParams.wrist_timeconst_s``), so the table or the object can push back. The twelve
  independent joints are position actuators (gain ``finger_kp``, torque limit ``finger_max_torque``) within the
  URDF limits; each finger's joint_3 follows joint_2 through a joint equality with :func:`coupling_polynomial`
  (the vendor's linkage table, :data:`~robopaint_studio.models.dexh13.COUPLING_Q2` / ``COUPLING_Q3``). Hand
  geoms do not collide with each other.
- **Objects**: free bodies ``object/<name>`` of their convex pieces (:mod:`robopaint_studio.models.convex_pieces`), mass
  ``object_mass_kg`` at uniform density (MuJoCo computes the inertia), friction ``friction`` with torsional
  friction (condim 4).
- **Table**: a 2 m x 2 m x 5 cm box whose top face is ``T_world_table`` (z up).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ..models.convex_pieces import ObjectMeshError, convex_pieces
from ..models.dexh13 import (
    COUPLING_Q2,
    COUPLING_Q3,
    DEXH13_ASSETS,
    DEXH13_JOINT_NAMES,
    DEXH13_PAD_NAMES,
    J2_IDX,
    J3_IDX,
    palm_link,
)
from ..render.arms import pos_quat_wxyz, urdf_to_spec
from .errors import PhysicsInputError
from .params import PhysicsParams

__all__ = ["HAND_PREFIX", "OBJECT_PREFIX", "TABLE_SIZE_M", "WRIST_TARGET", "PhysicsScene", "coupling_polynomial"]

HAND_PREFIX = "hand/"
OBJECT_PREFIX = "object/"
WRIST_TARGET = "wrist_target"
#: vertices of each object piece's collision hull at most (MuJoCo's ``maxhullvert``): contact cost grows with them;
#: a smooth object keeps its shape with 64 (the bundled bottle's hull has 192)
MAX_HULL_VERTICES = 64
#: the table box (x, y, thickness), metres
TABLE_SIZE_M = (2.0, 2.0, 0.05)
GRAVITY = 9.81
# contype / conaffinity bits: hands touch objects and the table, never themselves; objects touch everything
_HAND_BITS = (2, 1)
_OBJECT_BITS = (1, 3)
_TABLE_BITS = (1, 2)


def coupling_polynomial() -> np.ndarray:
    """(5,) ``a0..a4`` of ``joint_3 = sum a_k joint_2^k`` (a0 = 0), least squares through the linkage table
    (MuJoCo's joint equality takes a quartic)."""
    x, y = COUPLING_Q2, COUPLING_Q3
    A = np.stack([x**k for k in range(1, 5)], axis=1)
    coef = np.linalg.lstsq(A, y, rcond=None)[0]
    return np.concatenate([[0.0], coef])


def _add_hand(spec: mujoco.MjSpec, side: str, hand_urdf: Path, params: PhysicsParams) -> None:
    hand_spec, _ = urdf_to_spec(hand_urdf, geometry="collision")
    spec.worldbody.add_frame().attach_body(hand_spec.worldbody.first_body(), HAND_PREFIX, "")
    palm = spec.body(HAND_PREFIX + palm_link(side))
    if palm is None:
        raise PhysicsInputError(f"{hand_urdf}: no link {palm_link(side)!r} (expected a DexH13 {side} hand)")
    palm.add_freejoint(name=HAND_PREFIX + "root")
    spec.worldbody.add_body(name=WRIST_TARGET, mocap=True)
    weld = spec.add_equality(name="wrist_weld", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY)
    weld.name1, weld.name2 = WRIST_TARGET, palm.name
    weld.data = np.array([0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0], dtype=np.float64)[: len(weld.data)]
    weld.solref = [params.wrist_timeconst_s, params.wrist_dampratio]
    names = DEXH13_JOINT_NAMES(side)
    poly = coupling_polynomial()
    coupled = {names[j3]: names[j2] for j2, j3 in zip(J2_IDX, J3_IDX, strict=True)}
    for name in names:
        joint = spec.joint(HAND_PREFIX + name)
        if joint is None:
            raise PhysicsInputError(f"{hand_urdf}: no joint {name!r} (expected the DexH13's 16 joints)")
        joint.damping = [params.finger_damping, 0.0, 0.0]  # MuJoCo 4: linear term first
        joint.armature = params.finger_armature
        if name in coupled:
            eq = spec.add_equality(name=f"coupling/{name}", type=mujoco.mjtEq.mjEQ_JOINT)
            eq.objtype = mujoco.mjtObj.mjOBJ_JOINT
            eq.name1, eq.name2 = HAND_PREFIX + name, HAND_PREFIX + coupled[name]
            data = np.zeros(len(eq.data))
            data[:5] = poly
            eq.data = data
            continue
        act = spec.add_actuator(name=HAND_PREFIX + name, target=HAND_PREFIX + name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=params.finger_kp)
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-params.finger_max_torque, params.finger_max_torque]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = joint.range
    for geom in _hand_geoms(spec):
        geom.contype, geom.conaffinity = _HAND_BITS
        geom.group = 1
    for body in spec.bodies:  # the arm carries the hand's weight: the weld only has to move it
        if str(body.name).startswith(HAND_PREFIX):
            body.gravcomp = 1.0


def _hand_geoms(spec: mujoco.MjSpec) -> list[mujoco.MjsGeom]:
    return [g for g in spec.geoms if _body_name(g).startswith(HAND_PREFIX)]


def _body_name(geom: mujoco.MjsGeom) -> str:
    parent = geom.parent
    return str(parent.name) if parent is not None else ""


def _hull_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Volume (m^3) of a closed triangle mesh (a convex piece), from its signed tetrahedra about the centroid."""
    tri = vertices[faces] - vertices.mean(axis=0)
    return abs(float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()) / 6.0)


def _add_object(
    spec: mujoco.MjSpec, name: str, mesh_path: Path, params: PhysicsParams, T_world_obj: np.ndarray
) -> None:
    try:
        pieces = convex_pieces(mesh_path)
    except ObjectMeshError as exc:
        raise PhysicsInputError(str(exc)) from None
    total = sum(_hull_volume(p.vertices, p.faces) for p in pieces)
    if not total > 0:
        raise PhysicsInputError(f"{mesh_path}: its convex pieces have no volume (expected a solid object mesh)")
    pos, quat = pos_quat_wxyz(T_world_obj)
    body = spec.worldbody.add_body(name=OBJECT_PREFIX + name, pos=pos, quat=quat)
    body.add_freejoint(name=OBJECT_PREFIX + name)
    density = params.object_mass_kg / total
    for k, piece in enumerate(pieces):
        mesh_name = f"{OBJECT_PREFIX}{name}/piece{k}"
        spec.add_mesh(
            name=mesh_name,
            uservert=piece.vertices.ravel().tolist(),
            userface=piece.faces.ravel().tolist(),
            maxhullvert=MAX_HULL_VERTICES,
        )
        body.add_geom(
            name=mesh_name,
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=mesh_name,
            density=density,
            friction=[params.friction, params.torsional_friction, 1e-4],
            condim=4,
            contype=_OBJECT_BITS[0],
            conaffinity=_OBJECT_BITS[1],
            group=2,
        )


@dataclass
class PhysicsScene:
    """A compiled check scene. ``hand_joint_qadr`` (16,): qpos address per DexH13 joint (DexH13 order);
    ``actuated`` (12,): DexH13 joint indices with an actuator, in actuator order; ``pad_names`` (P,): the
    DexH13 pads (``DEXH13_PAD_NAMES`` order); ``geom_pad`` (ngeom,): pad index of each geom, -1 for other
    geoms; ``hand_geom`` (ngeom,) bool; ``object_geoms``: name -> (k,) geom ids; ``object_qadr``: name ->
    qpos address of its free joint; ``pad_body`` (P,) body id per pad."""

    model: mujoco.MjModel
    data: mujoco.MjData
    side: str
    hand_root_qadr: int
    hand_joint_qadr: np.ndarray
    actuated: np.ndarray
    pad_names: tuple[str, ...]
    pad_body: np.ndarray
    geom_pad: np.ndarray
    hand_geom: np.ndarray
    object_geoms: dict[str, np.ndarray]
    object_qadr: dict[str, int]
    mocap_id: int
    #: MuJoCo steps per observation frame
    steps_per_frame: int
    #: the observation period (s) and the parameters the scene was built with
    frame_period_s: float
    params: PhysicsParams

    @classmethod
    def build(
        cls,
        *,
        side: str,
        objects: Mapping[str, tuple[Path, np.ndarray]],
        T_world_table: np.ndarray,
        params: PhysicsParams,
        frame_period_s: float,
        hand_urdf: str | Path | None = None,
    ) -> PhysicsScene:
        """``objects``: name -> (mesh file, ``T_world_obj`` where it starts). ``frame_period_s``: the
        observation period (the step is ``timestep_s`` or just under, a whole number of steps per frame)."""
        urdf = Path(hand_urdf) if hand_urdf is not None else DEXH13_ASSETS / f"dexh13_{side}.urdf"
        spec = mujoco.MjSpec()
        spec.modelname = "robopaint_physics_check"
        steps = max(1, int(np.ceil(frame_period_s / params.timestep_s - 1e-9)))
        spec.option.timestep = frame_period_s / steps
        spec.option.gravity = (-GRAVITY * np.asarray(T_world_table, np.float64)[:3, 2]).tolist()
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = 10.0
        _add_hand(spec, side, urdf, params)
        for name, (mesh, T_start) in objects.items():
            _add_object(spec, name, Path(mesh), params, np.asarray(T_start, np.float64))
        pos, quat = pos_quat_wxyz(np.asarray(T_world_table, np.float64))
        table = spec.worldbody.add_body(name="table", pos=pos, quat=quat)
        table.add_geom(
            name="table",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[TABLE_SIZE_M[0] / 2, TABLE_SIZE_M[1] / 2, TABLE_SIZE_M[2] / 2],
            pos=[0, 0, -TABLE_SIZE_M[2] / 2],
            contype=_TABLE_BITS[0],
            conaffinity=_TABLE_BITS[1],
        )
        try:
            model = spec.compile()
        except ValueError as exc:
            raise PhysicsInputError(f"{urdf}: the physics scene does not compile: {exc}") from None
        names = DEXH13_JOINT_NAMES(side)
        pads = DEXH13_PAD_NAMES(side)
        pad_body = np.array([model.body(HAND_PREFIX + p).id for p in pads])
        body_pad = {int(b): k for k, b in enumerate(pad_body)}
        geom_pad = np.array([body_pad.get(int(model.geom_bodyid[g]), -1) for g in range(model.ngeom)])
        hand_bodies = {model.body(i).id for i in range(model.nbody) if model.body(i).name.startswith(HAND_PREFIX)}
        hand_geom = np.array([int(model.geom_bodyid[g]) in hand_bodies for g in range(model.ngeom)])
        object_geoms = {
            n: np.flatnonzero(model.geom_bodyid == model.body(OBJECT_PREFIX + n).id) for n in objects
        }
        actuated = np.array([names.index(model.actuator(a).name.removeprefix(HAND_PREFIX)) for a in range(model.nu)])
        return cls(
            model=model,
            data=mujoco.MjData(model),
            side=side,
            hand_root_qadr=int(model.joint(HAND_PREFIX + "root").qposadr[0]),
            hand_joint_qadr=np.array([model.joint(HAND_PREFIX + n).qposadr[0] for n in names]),
            actuated=actuated,
            pad_names=tuple(pads),
            pad_body=pad_body,
            geom_pad=geom_pad,
            hand_geom=hand_geom,
            object_geoms=object_geoms,
            object_qadr={n: int(model.joint(OBJECT_PREFIX + n).qposadr[0]) for n in objects},
            mocap_id=int(model.body(WRIST_TARGET).mocapid[0]),
            steps_per_frame=steps,
            frame_period_s=float(frame_period_s),
            params=params,
        )
