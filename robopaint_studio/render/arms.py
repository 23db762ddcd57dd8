"""Robot arms from URDF, as MuJoCo specs: :class:`ArmSpec` (a URDF, its flange link, a home posture), the
named arms of :data:`ARMS` (URDFs shipped by the PyPI package ``example-robot-data``) and :func:`urdf_to_spec`.

Mesh paths (``package://``, relative) are resolved to files; visual meshes MuJoCo cannot read (COLLADA ``.dae``)
are dropped and those links show their collision meshes (STL) instead; links below the flange (a gripper) can be
removed. Metres, radians; quaternions ``wxyz`` (MuJoCo's order).
"""

from __future__ import annotations

import importlib.metadata
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

__all__ = ["ARMS", "ArmSpec", "example_robot_data_dir", "pos_quat_wxyz", "resolve_arm", "urdf_to_spec"]

#: Mesh formats MuJoCo reads.
_MJ_MESH_EXT = (".stl", ".obj", ".msh")


@dataclass(frozen=True)
class ArmSpec:
    """An arm URDF: ``urdf`` path, ``flange`` link (the hand mounts there), ``home`` posture (rad, one per arm
    joint in URDF order; None: mid-range) used as the IK start."""

    urdf: Path
    flange: str
    home: tuple[float, ...] | None = None


def example_robot_data_dir() -> Path:
    """``.../share/example-robot-data/robots`` of the installed ``example-robot-data`` package (located through
    the package's metadata; it has no importable module)."""
    dist = importlib.metadata.distribution("example-robot-data")
    path = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    if not path.is_dir():
        raise FileNotFoundError(f"example-robot-data is installed but {path} is missing")
    return path


#: Named arms: (URDF path inside example-robot-data's ``robots/``, flange link, home posture (rad)).
ARMS: dict[str, tuple[str, str, tuple[float, ...]]] = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", (0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0)),
    "panda": ("panda_description/urdf/panda.urdf", "panda_link8", (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)),
}


def resolve_arm(arm: str | Path | ArmSpec, flange: str | None = None) -> ArmSpec:
    """An :class:`ArmSpec` from a name in :data:`ARMS`, a URDF path or a spec. ``flange`` overrides the flange
    link; for a path without one, the URDF's single leaf link is used."""
    if isinstance(arm, ArmSpec):
        return arm if flange is None else ArmSpec(arm.urdf, flange, arm.home)
    if isinstance(arm, str) and arm in ARMS:
        rel, default_flange, home = ARMS[arm]
        return ArmSpec(example_robot_data_dir() / rel, flange or default_flange, home)
    path = Path(arm)
    if not path.is_file():
        raise ValueError(f"arm {arm!r} is neither a name in {sorted(ARMS)} nor a URDF file")
    if flange is None:
        root = ET.parse(path).getroot()
        parents = {parent.get("link") for j in root.iter("joint") if (parent := j.find("parent")) is not None}
        # a <link> without a name is no URDF link (and no flange)
        names = (link.get("name") for link in root.findall("link"))
        leaves = [name for name in names if name is not None and name not in parents]
        if len(leaves) != 1:
            raise ValueError(f"{path}: cannot guess the flange among leaf links {leaves}; pass flange=")
        flange = leaves[0]
    return ArmSpec(path, flange)


# ---------------------------------------------------------------------------------------------------------------
# URDF -> MjSpec


def _resolve_mesh(filename: str, urdf_dir: Path) -> Path:
    """A URDF mesh ``filename`` (``package://pkg/rest``, ``file://``, relative or absolute) as a file path."""
    if filename.startswith("file://"):
        return Path(filename[len("file://") :])
    if filename.startswith("package://"):
        pkg, _, rest = filename[len("package://") :].partition("/")
        candidates = [p / rest for p in (urdf_dir, *urdf_dir.parents) if p.name == pkg]
        if pkg == "example-robot-data":
            candidates.insert(0, example_robot_data_dir().parent / rest)
        candidates += [p / pkg / rest for p in (urdf_dir, *urdf_dir.parents)]
        for c in candidates:
            if c.is_file():
                return c
        raise FileNotFoundError(f"cannot resolve mesh {filename!r} from {urdf_dir}")
    path = Path(filename)
    return path if path.is_absolute() else urdf_dir / path


def _mesh_ok(elem: ET.Element) -> bool:
    mesh = elem.find("geometry/mesh")
    return mesh is None or Path(mesh.get("filename", "")).suffix.lower() in _MJ_MESH_EXT


def _joint_link(joint: ET.Element, end: str) -> str:
    """The ``link`` attribute of ``joint``'s ``end`` (``"parent"`` or ``"child"``) element."""
    elem = joint.find(end)
    link = elem.get("link") if elem is not None else None
    if link is None:
        raise ValueError(f"URDF joint {joint.get('name')!r} has no {end} link")
    return link


def _prune_below(root: ET.Element, link: str) -> None:
    """Remove every link (and joint) below ``link``."""
    children: dict[str, list[ET.Element]] = {}
    for j in root.findall("joint"):
        children.setdefault(_joint_link(j, "parent"), []).append(j)
    doomed: set[str] = set()
    stack = [link]
    while stack:
        for j in children.get(stack.pop(), []):
            root.remove(j)
            child = _joint_link(j, "child")
            doomed.add(child)
            stack.append(child)
    for elem in root.findall("link"):
        if elem.get("name") in doomed:
            root.remove(elem)
    for tag in ("transmission", "gazebo"):
        for elem in root.findall(tag):
            root.remove(elem)


def urdf_to_spec(
    urdf: Path, *, prune_below: str | None = None, geometry: Literal["visual", "collision"] = "visual"
) -> tuple[mujoco.MjSpec, dict[str, float]]:
    """Load a URDF as an MjSpec with mesh paths resolved, every link its own body, and per link: its readable
    visuals (else its collision geoms), or with ``geometry="collision"`` its collision geoms (else its
    visuals), what a contact simulation needs. Also returns the URDF velocity limits (rad/s or m/s) by joint
    name."""
    root = ET.parse(urdf).getroot()
    if prune_below is not None:
        if prune_below not in {link.get("name") for link in root.findall("link")}:
            raise ValueError(f"{urdf}: no link {prune_below!r}")
        _prune_below(root, prune_below)
    for mesh in root.iter("mesh"):
        mesh.set("filename", str(_resolve_mesh(mesh.get("filename", ""), urdf.parent).resolve()))
    first, second = ("visual", "collision") if geometry == "visual" else ("collision", "visual")
    for link in root.findall("link"):
        kept = [v for v in link.findall(first) if _mesh_ok(v)]
        drop = link.findall(first) if not kept else [v for v in link.findall(first) if not _mesh_ok(v)]
        drop += link.findall(second) if kept else [c for c in link.findall(second) if not _mesh_ok(c)]
        for elem in drop:
            link.remove(elem)
    for elem in root.findall("mujoco"):
        root.remove(elem)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(mj, "compiler", strippath="false", fusestatic="false", discardvisual="false", balanceinertia="true")
    vmax: dict[str, float] = {}
    for j in root.findall("joint"):
        lim = j.find("limit")
        name = j.get("name")
        if j.get("type") != "fixed" and lim is not None and name is not None:
            velocity = float(lim.get("velocity", 0) or 0)
            if velocity > 0:
                vmax[name] = velocity
    return mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode")), vmax


def pos_quat_wxyz(T: NDArray) -> tuple[list[float], list[float]]:
    """(4, 4) -> position (3,) and unit quaternion wxyz (4,), as MjSpec frames want them."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T[:3, :3], dtype=np.float64).reshape(9))
    return list(map(float, T[:3, 3])), list(map(float, quat))
