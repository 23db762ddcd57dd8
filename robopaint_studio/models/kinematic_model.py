"""What every hand model (glove, robot hand) shares: URDF loading into pinocchio, joints by name, FK, frame
Jacobians, taxel layouts and visuals.

Conventions (see :mod:`robopaint_studio.geometry`): metres, radians; poses are ``T_base_x`` (4x4) with base = the
model's fixed root link; joint vectors are in the model's ``joint_names`` order (never pinocchio's internal
order). Models are fixed-base: pinocchio's "world" is the root link.

URDFs are loaded for kinematics only (:func:`load_urdf_kinematics`): ``pin.buildModelFromXML`` never opens a
mesh, so the vendor's URDFs load even where their meshes are absent; visuals are read from the XML separately.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

__all__ = [
    "GeomPrimitive",
    "KinematicModel",
    "add_fixed_frame",
    "apply_anchor_dir",
    "fixed_child_origin",
    "fixed_child_parent",
    "load_taxel_npz",
    "load_urdf_kinematics",
    "parse_visuals",
    "urdf_origin",
    "urdf_side",
    "urdfs_by_side",
]


@dataclass(frozen=True)
class GeomPrimitive:
    """One visual of a link: ``kind`` is "box" (size = full edges), "cylinder" (radius, length), "sphere"
    (radius) or "mesh" (size = scale, ``filename`` as written in the URDF); ``T_link_geom`` is 4x4."""

    link: str
    kind: str
    size: tuple[float, ...]
    T_link_geom: np.ndarray
    rgba: tuple[float, float, float, float]
    filename: str | None = None


# ---------------------------------------------------------------------------------------------------------------
# URDF reading


def urdf_origin(el: ET.Element | None) -> np.ndarray:
    """4x4 from a URDF ``<origin xyz rpy>`` (fixed-axis roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r))."""
    T = np.eye(4)
    if el is None:
        return T
    xyz = [float(v) for v in el.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in el.get("rpy", "0 0 0").split()]
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T[:3, 3] = xyz
    return T


def parse_visuals(root: ET.Element) -> list[GeomPrimitive]:
    """Every ``<visual>`` of every link (box, cylinder, sphere or mesh), with its material colour."""
    materials = {}
    for m in root.findall("material"):
        c = m.find("color")
        if c is not None and m.get("name"):
            materials[m.get("name")] = tuple(float(v) for v in c.get("rgba", "0.7 0.7 0.7 1").split())
    out: list[GeomPrimitive] = []
    for link in root.findall("link"):
        for vis in link.findall("visual"):
            geom = vis.find("geometry")
            if geom is None or len(geom) == 0:
                continue
            g = geom[0]
            rgba: tuple[float, ...] = (0.7, 0.7, 0.7, 1.0)
            mat = vis.find("material")
            if mat is not None:
                c = mat.find("color")
                if c is not None:
                    rgba = tuple(float(v) for v in c.get("rgba", "0.7 0.7 0.7 1").split())
                elif mat.get("name") in materials:
                    rgba = materials[mat.get("name")]
            filename = None
            if g.tag == "box":
                size = tuple(float(v) for v in g.get("size", "0 0 0").split())
            elif g.tag == "cylinder":
                size = (float(g.get("radius", 0)), float(g.get("length", 0)))
            elif g.tag == "sphere":
                size = (float(g.get("radius", 0)),)
            elif g.tag == "mesh":
                size = tuple(float(v) for v in g.get("scale", "1 1 1").split())
                filename = g.get("filename")
            else:
                continue
            T = urdf_origin(vis.find("origin"))
            out.append(GeomPrimitive(link.get("name", ""), g.tag, size, T, rgba, filename))  # type: ignore[arg-type]
    return out


def load_urdf_kinematics(path: str | Path) -> tuple[ET.Element, pin.Model]:
    """(XML root, pinocchio model) of a URDF, kinematics only (meshes are never opened)."""
    root = ET.parse(path).getroot()
    return root, pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))


def fixed_child_origin(root: ET.Element, child: str) -> np.ndarray:
    """``T_parent_child`` (4x4) of the joint whose child link is ``child`` in a URDF's XML."""
    for j in root.findall("joint"):
        c = j.find("child")
        if c is not None and c.get("link") == child:
            return urdf_origin(j.find("origin"))
    raise KeyError(f"no joint with child link {child!r}")


def fixed_child_parent(root: ET.Element, child: str) -> str:
    """The parent link of the joint whose child link is ``child``."""
    for j in root.findall("joint"):
        c, p = j.find("child"), j.find("parent")
        if c is not None and p is not None and c.get("link") == child:
            return p.get("link", "")
    raise KeyError(f"no joint with child link {child!r}")


def add_fixed_frame(model: pin.Model, name: str, parent_frame: str, T_parent_frame: np.ndarray) -> None:
    """Add an operational frame ``name`` rigidly attached to the existing frame ``parent_frame``."""
    pid = model.getFrameId(parent_frame)
    parent = model.frames[pid]
    model.addFrame(
        pin.Frame(name, parent.parentJoint, pid, parent.placement * pin.SE3(T_parent_frame), pin.FrameType.OP_FRAME)
    )


# ---------------------------------------------------------------------------------------------------------------
# Taxels


def load_taxel_npz(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Our taxel file: ``<pad>`` -> (N, 4, 4) ``T_pad_taxel`` and ``<pad>__uv`` -> (N, 2); other keys
    (``pad_names``, any ``__``-suffixed extras) are skipped. Returns (poses, uv)."""
    with np.load(path) as z:
        poses = {k: np.asarray(z[k], dtype=np.float64) for k in z.files if k != "pad_names" and "__" not in k}
        uv = {k[: -len("__uv")]: np.asarray(z[k], dtype=np.float64) for k in z.files if k.endswith("__uv")}
    return poses, uv


def apply_anchor_dir(
    taxels: dict[str, np.ndarray], uv: dict[str, np.ndarray], anchors_dir: str | Path, pads: Iterable[str]
) -> None:
    """Replace (in place) the taxel poses of every pad with a ``<anchors_dir>/<pad>.npy`` ((N, 4, 4)
    ``T_pad_taxel``, the vendor's anchor format); those pads lose their (u, v), which described our layout."""
    for pad in pads:
        f = Path(anchors_dir) / f"{pad}.npy"
        if f.exists():
            taxels[pad] = np.asarray(np.load(f), dtype=np.float64).reshape(-1, 4, 4)
            uv.pop(pad, None)


# ---------------------------------------------------------------------------------------------------------------


class KinematicModel:
    """A fixed-base hand model: pinocchio FK over named 1-dof joints, pad frames with taxel layouts.

    Subclasses provide ``load`` (which URDF, which names); everything else is shared.
    """

    side: str
    urdf_path: Path
    joint_names: tuple[str, ...]
    pad_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray

    def __init__(
        self,
        side: str,
        urdf_path: Path,
        model: pin.Model,
        *,
        joint_names: Sequence[str],
        pad_names: Sequence[str],
        visuals: list[GeomPrimitive],
        taxels: dict[str, np.ndarray],
        taxel_uv: dict[str, np.ndarray],
    ) -> None:
        self.side = side
        self.urdf_path = urdf_path
        self._model = model
        self._data = model.createData()
        self._visuals = visuals
        self._taxels = taxels
        self._taxel_uv = taxel_uv
        self.joint_names = tuple(joint_names)
        self.pad_names = tuple(pad_names)
        missing = [n for n in self.joint_names if not model.existJointName(n)]
        if missing:
            raise ValueError(f"{urdf_path}: joints missing: {missing}")
        joints = [model.joints[model.getJointId(n)] for n in self.joint_names]
        if any(j.nq != 1 or j.nv != 1 for j in joints):
            raise ValueError(f"{urdf_path}: every named joint must be 1-dof")
        # q / v index (pinocchio order) of each of our joints
        self._q_idx = np.array([j.idx_q for j in joints])
        self._v_idx = np.array([j.idx_v for j in joints])
        self._name_to_i = {n: i for i, n in enumerate(self.joint_names)}
        self.lower = np.asarray(model.lowerPositionLimit)[self._q_idx].copy()
        self.upper = np.asarray(model.upperPositionLimit)[self._q_idx].copy()
        self._link_names = tuple(f.name for f in model.frames if f.type == pin.FrameType.BODY)
        self._frame_ids: dict[str, int] = {}

    # ------------------------------------------------------------------------------------------------
    @property
    def pin_model(self) -> pin.Model:
        """The loaded pinocchio model (kinematics only). Callers that run their own FK (the retargeting
        solver, batched keypoints) create their own ``pin_model.createData()``; never modify the model."""
        return self._model

    @property
    def pin_q_index(self) -> np.ndarray:
        """(n,) index into pinocchio's configuration vector of each of our joints (``joint_names`` order)."""
        return self._q_idx.copy()

    @property
    def pin_v_index(self) -> np.ndarray:
        """(n,) index into pinocchio's velocity vector (Jacobian columns) of each of our joints."""
        return self._v_idx.copy()

    def q_from_named(self, values: Mapping[str, float] | np.ndarray, names: Sequence[str] | None = None) -> np.ndarray:
        """(..., n) joint vector in ``joint_names`` order from a name->value mapping, or from an array
        (..., k) whose last axis is ordered as ``names``. Missing joints are 0; unknown names are ignored."""
        if isinstance(values, Mapping):
            q = np.zeros(len(self.joint_names))
            for n, v in values.items():
                i = self._name_to_i.get(n)
                if i is not None:
                    q[i] = float(v)
            return q
        arr = np.asarray(values, dtype=np.float64)
        if names is None:
            if arr.shape[-1] != len(self.joint_names):
                raise ValueError(f"need names for an array of {arr.shape[-1]} values")
            return arr.copy()
        if arr.shape[-1] != len(names):
            raise ValueError(f"{arr.shape[-1]} values but {len(names)} names")
        q = np.zeros((*arr.shape[:-1], len(self.joint_names)))
        for k, n in enumerate(names):
            i = self._name_to_i.get(n)
            if i is not None:
                q[..., i] = arr[..., k]
        return q

    def _pin_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.shape[0] != len(self.joint_names):
            raise ValueError(f"q must have {len(self.joint_names)} values, got {q.shape[0]}")
        qp = np.zeros(self._model.nq)
        qp[self._q_idx] = q
        return qp

    def _fk(self, q: np.ndarray) -> None:
        pin.framesForwardKinematics(self._model, self._data, self._pin_q(q))

    def _fid(self, name: str) -> int:
        fid = self._frame_ids.get(name)
        if fid is None:
            if not self._model.existFrame(name):
                raise KeyError(f"no frame {name!r} in {self.urdf_path.name}")
            fid = self._model.getFrameId(name)
            self._frame_ids[name] = fid
        return fid

    def has_frame(self, name: str) -> bool:
        """Whether ``name`` is a frame (link, joint or added site) of this model."""
        return bool(self._model.existFrame(name))

    def frame_poses(self, q: np.ndarray, frames: Sequence[str]) -> np.ndarray:
        """(len(frames), 4, 4) ``T_base_frame`` at joint vector q (``joint_names`` order)."""
        ids = [self._fid(f) for f in frames]
        self._fk(q)
        return np.stack([self._data.oMf[i].homogeneous for i in ids]) if ids else np.zeros((0, 4, 4))

    def frame_jacobians(self, q: np.ndarray, frames: Sequence[str]) -> np.ndarray:
        """(len(frames), 6, n) frame Jacobians at q, columns in ``joint_names`` order.

        Convention: pinocchio's LOCAL_WORLD_ALIGNED, relative to the base: row 0-2 = d(p_base_frame)/dq (the
        velocity of the frame origin, in base coordinates), rows 3-5 = angular velocity of the frame in base
        coordinates per unit joint rate (``dR R^T = [J_w dq]x``). Joint coupling is not applied: chain with
        the coupling's derivative where the joints are coupled.
        """
        ids = [self._fid(f) for f in frames]
        if not ids:
            return np.zeros((0, 6, len(self.joint_names)))
        qp = self._pin_q(q)
        pin.computeJointJacobians(self._model, self._data, qp)
        pin.updateFramePlacements(self._model, self._data)
        rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        return np.stack([pin.getFrameJacobian(self._model, self._data, i, rf)[:, self._v_idx] for i in ids])

    def pad_poses(self, q: np.ndarray) -> np.ndarray:
        """(n_pads, 4, 4) ``T_base_pad`` in ``pad_names`` order."""
        return self.frame_poses(q, self.pad_names)

    def batch_pad_poses(self, Q: np.ndarray) -> np.ndarray:
        """(n, n_pads, 4, 4) ``T_base_pad`` for joint vectors Q (n, n_joints)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=np.float64))
        return np.stack([self.pad_poses(q) for q in Q]) if len(Q) else np.zeros((0, len(self.pad_names), 4, 4))

    def taxel_poses(self, pad: str) -> np.ndarray:
        """(N, 4, 4) ``T_pad_taxel`` (z = outward normal)."""
        return self._taxels[pad].copy()

    def taxel_uv(self, pad: str) -> np.ndarray | None:
        """(N, 2) normalised pad coordinates (u across, v base->tip, in [0, 1]) of our layout, row-aligned with
        ``taxel_poses(pad)``; None for a pad whose taxels came from ``anchors_dir``."""
        uv = self._taxel_uv.get(pad)
        return None if uv is None else uv.copy()

    def taxel_counts(self) -> dict[str, int]:
        """Number of taxels per pad, ``pad_names`` order."""
        return {p: len(self._taxels[p]) for p in self.pad_names}

    def taxel_positions(self, q: np.ndarray, pad: str | None = None) -> np.ndarray:
        """(N, 3) taxel positions in the base frame; ``pad`` None = all pads concatenated in ``pad_names``
        order."""
        pads = self.pad_names if pad is None else (pad,)
        T = self.frame_poses(q, pads)
        out = [self._taxels[p][:, :3, 3] @ Tp[:3, :3].T + Tp[:3, 3] for p, Tp in zip(pads, T, strict=True)]
        return np.concatenate(out, axis=0)

    @property
    def link_names(self) -> tuple[str, ...]:
        """Every URDF link (pinocchio BODY frame), the root link included."""
        return self._link_names

    def skeleton_edges(self) -> list[tuple[str, str]]:
        """``(parent link, child link)`` for every link but the root: the kinematic tree, for drawing."""
        frames = self._model.frames
        edges = []
        for i, f in enumerate(frames):
            if f.type != pin.FrameType.BODY:
                continue
            parent = f.parentFrame
            while parent > 0 and frames[parent].type != pin.FrameType.BODY:
                parent = frames[parent].parentFrame
            if frames[parent].type == pin.FrameType.BODY and parent != i:
                edges.append((frames[parent].name, f.name))
        return edges

    def link_poses(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """``{link: T_base_link (4, 4)}`` for every link (for drawing)."""
        T = self.frame_poses(q, self._link_names)
        return dict(zip(self._link_names, T, strict=True))

    def geometry(self) -> list[GeomPrimitive]:
        """The URDF's visuals (our models: primitives only), each with ``T_link_geom``, for renderers."""
        return list(self._visuals)


def urdf_side(path: str | Path) -> str | None:
    """``"right"`` / ``"left"`` for a hand URDF, from its joint names (``right_index_joint_0``) or, failing that,
    its robot name (``exoskeleton_hand_left_description``); ``None`` when neither says."""
    root = ET.parse(path).getroot()
    sides = {j.get("name", "").split("_", 1)[0] for j in root.findall("joint")} & {"right", "left"}
    if len(sides) == 1:
        return sides.pop()
    name = root.get("name", "").lower()
    found = [s for s in ("right", "left") if s in name]
    return found[0] if len(found) == 1 else None


def urdfs_by_side(paths: str | Path | Sequence[str | Path] | Mapping[str, str | Path] | None) -> dict[str, Path]:
    """Hand URDFs given by a user, assigned to the hand each describes (see :func:`urdf_side`).

    A mapping is taken as ``{side: path}``; a single URDF whose side cannot be told serves both hands. Raises
    ``ValueError`` when two URDFs describe the same hand or a side cannot be told among several."""
    if paths is None:
        return {}
    if isinstance(paths, Mapping):
        return {side: Path(p) for side, p in paths.items()}
    items = [Path(paths)] if isinstance(paths, str | Path) else [Path(p) for p in paths]
    out: dict[str, Path] = {}
    for p in items:
        side = urdf_side(p)
        if side is None:
            if len(items) > 1:
                raise ValueError(f"{p}: cannot tell whether this URDF is a right or a left hand")
            return {"right": p, "left": p}
        if side in out:
            raise ValueError(f"{out[side]} and {p} both describe the {side} hand")
        out[side] = p
    return out
