"""The robot scene: an arm with the DexH13 on its flange, the episode's objects and a table, as one MuJoCo model.

Frames (4x4, metres):
- The MuJoCo world *is* the DF-2 world, so object poses, hand targets and cameras need no conversion. The arm's
  base link sits at ``T_world_robotbase = inv(T_robotbase_world)`` (``T_robotbase_world`` is the issue's M).
- ``T_flange_wrist``: the DexH13 wrist frame (the frame of DF-2R's ``T_world_wrist``) in the arm's flange frame
  (UR5 ``tool0``, Panda ``panda_link8``). The palm link is at ``T_flange_wrist @ T_WRIST_PALM``. A site
  :data:`WRIST_SITE` marks the wrist frame, and one site per fingertip sits on the tip links.
- Objects are mocap bodies (no joints); ``set_state`` poses them with ``T_world_object``. They are drawn with
  their mesh file's own colour or texture (:mod:`.painted_mesh`); those without are coloured as the episode's
  cameras see them once the episode is known (:meth:`~robopaint_studio.render.playback.RobotPlayback.solve`).

Names: arm elements carry the prefix ``arm/`` and hand elements ``hand/`` (``hand/right_index_joint_0``).
Geom groups: 0 table, 1 robot (arm + hand), 2 objects; :attr:`RobotScene.segment_ids` lists geom ids per class.

Arms come from URDF (any path, or a name in :data:`~.arms.ARMS`; see :mod:`.arms`); links below the flange (a
gripper) are removed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from robopaint_studio.geometry import invert_transform, make_transform
from robopaint_studio.models.dexh13 import DEXH13_ASSETS, DEXH13_JOINT_NAMES, DEXH13_TIP_NAMES, T_WRIST_PALM
from robopaint_studio.render.arms import ArmSpec, pos_quat_wxyz, resolve_arm, urdf_to_spec
from robopaint_studio.render.painted_mesh import PaintedMesh, load_painted_mesh

__all__ = ["ARM_PREFIX", "GEOM_GROUPS", "HAND_PREFIX", "OBJECT_PREFIX", "TABLE_BODY", "UNSEEN_OBJECT_RGBA",
           "WRIST_SITE", "RobotScene", "default_T_flange_wrist"]  # fmt: skip

ARM_PREFIX = "arm/"
HAND_PREFIX = "hand/"
OBJECT_PREFIX = "object/"
TABLE_BODY = "table"
#: The site on the flange at ``T_flange_wrist``: the DexH13 wrist frame, the arm-IK target frame.
WRIST_SITE = "wrist"
#: Geom group per segmentation class.
GEOM_GROUPS: dict[str, int] = {"table": 0, "robot": 1, "object": 2}
#: An object whose mesh file gives no colour, until it is coloured as the cameras see it: a neutral grey says
#: "colour unknown" rather than inventing one.
UNSEEN_OBJECT_RGBA = (0.6, 0.6, 0.6, 1.0)


def _attach_arm(parent: mujoco.MjsBody, spec: ArmSpec, T_world_robotbase: NDArray) -> dict[str, float]:
    """Attach the arm (prefixed :data:`ARM_PREFIX`) under ``parent`` at ``T_world_robotbase``; velocity limits."""
    arm_spec, vmax = urdf_to_spec(spec.urdf, prune_below=spec.flange)
    pos, quat = pos_quat_wxyz(T_world_robotbase)
    frame = parent.add_frame(pos=pos, quat=quat)
    frame.attach_body(arm_spec.worldbody.first_body(), ARM_PREFIX, "")
    return {ARM_PREFIX + k: v for k, v in vmax.items()}


def _add_wrist_site(spec: mujoco.MjSpec, flange: str, T_flange_wrist: NDArray) -> mujoco.MjsBody:
    body = spec.body(ARM_PREFIX + flange)
    if body is None:
        raise ValueError(f"flange link {flange!r} is not a body of the arm (fixed-joint links must survive)")
    pos, quat = pos_quat_wxyz(T_flange_wrist)
    body.add_site(name=WRIST_SITE, pos=pos, quat=quat, size=[0.005, 0.005, 0.005], group=4)
    return body


# ---------------------------------------------------------------------------------------------------------------


@dataclass
class RobotScene:
    """The compiled scene. ``model``/``data``: MuJoCo; ``ik_model``: the arm alone with the same base and wrist
    site (the arm-IK model; its qpos is the arm's joints in :attr:`arm_joint_names` order).

    ``arm_joint_names``: (n_arm,) scene joint names in URDF order; ``hand_joint_names``: (16,) in DexH13 order
    (``DEXH13_JOINT_NAMES``, prefixed ``hand/``); ``tip_site_names``: (4,) index, middle, ring, thumb;
    ``segment_ids``: geom ids per class ``robot`` / ``object`` / ``table`` (disjoint; every geom is in one);
    ``object_geom_ids``: geom ids per object name. ``arm_velocity_limits``: rad/s per arm joint (URDF).
    ``object_mesh_files``: mesh file per object name; ``objects_without_appearance``: objects whose mesh file
    gives no colour or texture, drawn :data:`UNSEEN_OBJECT_RGBA` until coloured as the cameras see them
    (:meth:`~robopaint_studio.render.playback.RobotPlayback.solve` does).
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    ik_model: mujoco.MjModel
    arm: ArmSpec
    hand_side: str
    T_flange_wrist: NDArray
    T_robotbase_world: NDArray
    arm_joint_names: tuple[str, ...]
    hand_joint_names: tuple[str, ...]
    tip_site_names: tuple[str, ...]
    object_names: tuple[str, ...]
    segment_ids: dict[str, set[int]]
    object_geom_ids: dict[str, set[int]]
    arm_velocity_limits: dict[str, float]
    _arm_qadr: NDArray = field(repr=False)
    _hand_qadr: NDArray = field(repr=False)
    _mocap: dict[str, int] = field(repr=False)
    object_mesh_files: dict[str, Path] = field(default_factory=dict)
    objects_without_appearance: tuple[str, ...] = ()

    @classmethod
    def build(
        cls,
        *,
        arm: str | Path | ArmSpec = "ur5",
        flange: str | None = None,
        hand_side: str = "right",
        hand_urdf: str | Path | None = None,
        T_flange_wrist: NDArray | None = None,
        T_robotbase_world: NDArray | None = None,
        objects: Mapping[str, str | Path] | None = None,
        table: tuple[NDArray, tuple[float, float, float]] | None = None,
        tip_markers: bool = False,
    ) -> RobotScene:
        """Build the scene.

        ``arm``: a name in :data:`.arms.ARMS` or a URDF path (``flange`` names its flange link). ``hand_urdf``: a DexH13
        URDF (default ours, ``assets/dexh13/dexh13_{hand_side}.urdf``). ``T_flange_wrist``: default
        :func:`default_T_flange_wrist` (identity). ``T_robotbase_world``: default identity. ``objects``: name ->
        mesh file (any format trimesh reads, metres, object frame), drawn with the file's own colour or texture
        (see :mod:`.appearance`), else :data:`UNSEEN_OBJECT_RGBA`. ``table``: ``(T_world_table, (sx, sy, sz))`` with
        ``T_world_table`` the centre of the top face (z up) and the box's full extents (m), or None.
        ``tip_markers``: a 4 mm sphere geom ``<tip site>/marker`` on every fingertip site.
        """
        spec_arm = resolve_arm(arm, flange)
        T_fw = default_T_flange_wrist() if T_flange_wrist is None else np.asarray(T_flange_wrist, dtype=np.float64)
        T_bw = np.eye(4) if T_robotbase_world is None else np.asarray(T_robotbase_world, dtype=np.float64)
        T_world_base = invert_transform(T_bw)
        hand_path = Path(hand_urdf) if hand_urdf is not None else DEXH13_ASSETS / f"dexh13_{hand_side}.urdf"

        scene = mujoco.MjSpec()
        scene.modelname = "robopaint_robot_scene"
        vmax = _attach_arm(scene.worldbody, spec_arm, T_world_base)
        flange_body = _add_wrist_site(scene, spec_arm.flange, T_fw)
        hand_spec, _ = urdf_to_spec(hand_path)
        pos, quat = pos_quat_wxyz(T_fw @ T_WRIST_PALM)
        flange_body.add_frame(pos=pos, quat=quat).attach_body(hand_spec.worldbody.first_body(), HAND_PREFIX, "")
        tips = tuple(HAND_PREFIX + t for t in DEXH13_TIP_NAMES(hand_side))
        for tip in tips:
            body = scene.body(tip)
            if body is None:
                raise ValueError(f"{hand_path}: fingertip link {tip.removeprefix(HAND_PREFIX)!r} missing")
            body.add_site(name=tip, size=[0.004, 0.004, 0.004], group=4)
            if tip_markers:  # a visible sphere centred on the site (checks of renders against projections)
                body.add_geom(name=f"{tip}/marker", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.004, 0, 0],
                              rgba=[1, 0, 1, 1], contype=0, conaffinity=0)  # fmt: skip

        unpainted = []
        for name, mesh_path in (objects or {}).items():
            if not _add_object(scene, name, load_painted_mesh(mesh_path)):
                unpainted.append(name)
        if table is not None:
            T_wt, size = np.asarray(table[0], dtype=np.float64), np.asarray(table[1], dtype=np.float64)
            pos, quat = pos_quat_wxyz(T_wt)
            body = scene.worldbody.add_body(name=TABLE_BODY, pos=pos, quat=quat)
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX, size=list(size / 2), pos=[0, 0, -size[2] / 2], rgba=[0.6, 0.5, 0.4, 1]
            )
        model = scene.compile()

        ik = mujoco.MjSpec()
        _attach_arm(ik.worldbody, spec_arm, T_world_base)
        _add_wrist_site(ik, spec_arm.flange, T_fw)
        ik_model = ik.compile()

        arm_joints = tuple(ik_model.joint(i).name for i in range(ik_model.njnt))
        hand_joints = tuple(HAND_PREFIX + n for n in DEXH13_JOINT_NAMES(hand_side))
        names = tuple((objects or {}).keys())
        segments, per_object = _segment(model, names)
        return cls(
            model=model,
            data=mujoco.MjData(model),
            ik_model=ik_model,
            arm=spec_arm,
            hand_side=hand_side,
            T_flange_wrist=T_fw,
            T_robotbase_world=T_bw,
            arm_joint_names=arm_joints,
            hand_joint_names=hand_joints,
            tip_site_names=tips,
            object_names=names,
            segment_ids=segments,
            object_geom_ids=per_object,
            arm_velocity_limits={n: vmax[n] for n in arm_joints if n in vmax},
            _arm_qadr=np.array([model.joint(n).qposadr[0] for n in arm_joints]),
            _hand_qadr=np.array([model.joint(n).qposadr[0] for n in hand_joints]),
            _mocap={n: int(model.body(OBJECT_PREFIX + n).mocapid[0]) for n in names},
            object_mesh_files={n: Path(p).resolve() for n, p in (objects or {}).items()},
            objects_without_appearance=tuple(unpainted),
        )

    @property
    def n_arm(self) -> int:
        """Number of arm joints."""
        return len(self.arm_joint_names)

    @property
    def T_world_robotbase(self) -> NDArray:
        """(4, 4) the arm's base link in the world."""
        return invert_transform(self.T_robotbase_world)

    def home(self) -> NDArray:
        """(n_arm,) the arm's home posture (rad): the registry's, else the middle of each joint's range."""
        if self.arm.home is not None and len(self.arm.home) == self.n_arm:
            return np.array(self.arm.home, dtype=np.float64)
        lo, hi = self.ik_model.jnt_range[:, 0], self.ik_model.jnt_range[:, 1]
        return np.where(self.ik_model.jnt_limited.astype(bool), (lo + hi) / 2, 0.0)

    def set_state(
        self,
        *,
        q_arm: NDArray | None = None,
        q_hand: NDArray | None = None,
        T_world_objects: dict[str, NDArray] | None = None,
    ) -> None:
        """Set arm joints (n_arm,) rad, hand joints (16,) rad in DexH13 order, object poses ``T_world_object``
        (4, 4) by name (unlisted ones keep their pose); then run forward kinematics."""
        d = self.data
        if q_arm is not None:
            d.qpos[self._arm_qadr] = np.asarray(q_arm, dtype=np.float64).reshape(self.n_arm)
        if q_hand is not None:
            d.qpos[self._hand_qadr] = np.asarray(q_hand, dtype=np.float64).reshape(16)
        for name, T in (T_world_objects or {}).items():
            i = self._mocap[name]
            d.mocap_pos[i], d.mocap_quat[i] = pos_quat_wxyz(np.asarray(T, dtype=np.float64))
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_camlight(self.model, d)

    def T_world_site(self, name: str) -> NDArray:
        """(4, 4) pose of a site (e.g. :data:`WRIST_SITE`, a fingertip) at the last ``set_state``."""
        s = self.data.site(name)
        return make_transform(s.xmat.reshape(3, 3), s.xpos)

    def T_world_body(self, name: str) -> NDArray:
        """(4, 4) pose of a body (e.g. ``arm/tool0``, ``hand/right_palm_link``) at the last ``set_state``."""
        b = self.data.body(name)
        return make_transform(b.xmat.reshape(3, 3), b.xpos)


def _add_object(scene: mujoco.MjSpec, name: str, mesh: PaintedMesh) -> bool:
    """Add object ``name`` as a mocap body with ``mesh`` drawn in its own appearance; False when the mesh has
    none (it gets :data:`UNSEEN_OBJECT_RGBA`)."""
    key = OBJECT_PREFIX + name
    look = mesh.appearance
    textured = look is not None and look.texture is not None and mesh.uv is not None
    # The arrays trimesh read (not the file): any format trimesh reads, and UVs that match the texture
    spec_mesh = scene.add_mesh(name=key, uservert=mesh.vertices.ravel().tolist(), userface=mesh.faces.ravel().tolist())
    body = scene.worldbody.add_body(name=key, mocap=True)
    if not textured:
        rgba = UNSEEN_OBJECT_RGBA if look is None else look.rgba
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=key, rgba=list(rgba))
        return look is not None
    assert look is not None and look.texture is not None and mesh.uv is not None
    spec_mesh.usertexcoord = mesh.uv.ravel().tolist()
    h, w = look.texture.shape[:2]
    tex = scene.add_texture(name=key, type=mujoco.mjtTexture.mjTEXTURE_2D, width=w, height=h, nchannel=3)
    # MuJoCo's texture rows run from v = 0 up; image files (and trimesh) store the v = 1 row first
    tex.data = np.ascontiguousarray(look.texture[::-1]).tobytes()
    mat = scene.add_material(name=key, rgba=list(look.rgba))
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = key
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=key, material=key)
    return True


def default_T_flange_wrist() -> NDArray:
    """The default mount (4, 4): identity. ``T_WRIST_PALM`` puts the palm's proximal face at the wrist origin with
    the fingers along wrist +z, so the identity mounts the palm flush on the flange face with the fingers along
    the tool axis (flange +z), the usual arrangement for a flange-mounted hand."""
    return np.eye(4)


def _segment(model: mujoco.MjModel, objects: tuple[str, ...]) -> tuple[dict[str, set[int]], dict[str, set[int]]]:
    """Geom ids per class (from the owning body's name) and per object; sets ``model.geom_group``."""
    seg: dict[str, set[int]] = {k: set() for k in GEOM_GROUPS}
    per_object: dict[str, set[int]] = {n: set() for n in objects}
    for g in range(model.ngeom):
        body = model.body(model.geom_bodyid[g]).name
        if body.startswith((ARM_PREFIX, HAND_PREFIX)):
            cls = "robot"
        elif body.startswith(OBJECT_PREFIX):
            cls = "object"
            per_object[body.removeprefix(OBJECT_PREFIX)].add(g)
        elif body == TABLE_BODY:
            cls = "table"
        else:
            raise AssertionError(f"geom {g} on unexpected body {body!r}")
        seg[cls].add(g)
        model.geom_group[g] = GEOM_GROUPS[cls]
    return seg, per_object
