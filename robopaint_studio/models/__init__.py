"""Hand and object models: the glove and the DexH13 robot hand (URDF kinematics through pinocchio, taxel
layouts, the DexH13's joint_3/joint_2 linkage), the hand kinematics the retargeting solver evaluates, the
fixed wrist frames, the bundled objects (bottle, cup) and object meshes' convex pieces."""

from .convex_pieces import ConvexPiece, ObjectMeshError, convex_pieces, decomposition_key
from .dexh13 import (
    COUPLING_PCHIP_C,
    COUPLING_PCHIP_X,
    COUPLING_Q2,
    COUPLING_Q3,
    DEXH13_ASSETS,
    DEXH13_FINGERS,
    DEXH13_JOINT_NAMES,
    DEXH13_PAD_NAMES,
    DEXH13_TIP_NAMES,
    J2_IDX,
    J3_IDX,
    NQ,
    NX,
    T_WRIST_PALM,
    DexH13Model,
    apply_coupling,
    coupled_joint3,
    coupled_joint3_derivative,
    coupling_jacobian,
    coupling_value_and_slope,
)
from .frames import T_WRIST_BASE
from .glove import GLOVE_JOINT_NAMES, GLOVE_PAD_NAMES, GloveModel
from .hand_kinematics import PALM_AT_WRIST, R_WRIST_PALM, HandKinematics, PointSet
from .kinematic_model import GeomPrimitive, KinematicModel, urdf_side, urdfs_by_side
from .objects import MESH_SUFFIXES, RevolvedShape, bottle_shape, cup_shape, find_object_mesh

__all__ = [
    "MESH_SUFFIXES",
    "find_object_mesh",
    "ConvexPiece",
    "ObjectMeshError",
    "convex_pieces",
    "decomposition_key",
    "COUPLING_PCHIP_C",
    "COUPLING_PCHIP_X",
    "COUPLING_Q2",
    "COUPLING_Q3",
    "DEXH13_ASSETS",
    "DEXH13_FINGERS",
    "DEXH13_JOINT_NAMES",
    "DEXH13_PAD_NAMES",
    "DEXH13_TIP_NAMES",
    "GLOVE_JOINT_NAMES",
    "GLOVE_PAD_NAMES",
    "J2_IDX",
    "J3_IDX",
    "NQ",
    "NX",
    "PALM_AT_WRIST",
    "R_WRIST_PALM",
    "T_WRIST_BASE",
    "T_WRIST_PALM",
    "DexH13Model",
    "GeomPrimitive",
    "GloveModel",
    "HandKinematics",
    "KinematicModel",
    "PointSet",
    "RevolvedShape",
    "apply_coupling",
    "bottle_shape",
    "coupled_joint3",
    "coupled_joint3_derivative",
    "coupling_jacobian",
    "coupling_value_and_slope",
    "cup_shape",
    "urdf_side",
    "urdfs_by_side",
]
