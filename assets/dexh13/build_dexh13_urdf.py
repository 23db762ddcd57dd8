"""Generate the project's own Paxini DexH13 robot-hand models: URDFs (right/left) and taxel layouts.

Run ``python assets/dexh13/build_dexh13_urdf.py`` from the repository root; it rewrites
``dexh13_{right,left}.urdf`` and ``taxels_{right,left}.npz`` beside this file. ``... build_dexh13_urdf.py --fit
VENDOR_DIR`` re-fits the pad-surface constants below to the vendor's taxel grids and prints them (nothing is
written; the fitted numbers are typed into ``PAD_SURFACES`` by hand).

What is a fact and what is ours:
- The kinematic tables (joint names, parent/child links, origins xyz/rpy, limits; every revolute axis is +z) were
  typed in once from the vendor's dexh13_hand_{right,left}_description URDFs (the left one from
  ``urdf/dexh13_hand_left_description.urdf``; ``urdf/urdf/dex13_hand_left_description.urdf`` is a byte-identical
  stray copy whose ``../meshes`` paths do not resolve). Names are stored without the ``{side}_`` prefix. The left
  hand has its own numbers (not a mirror of the right).
- Everything else is authored here: boxes sized from the vendor meshes' bounding boxes (measured once with
  trimesh, rounded to 0.1 mm), inertials of those boxes at nominal densities, colours, effort/velocity limits
  (the vendor writes 0), the fingertip sites, and the taxel layouts: a grid of columns x rows on a parametric
  pad surface whose constants were least-squares fitted to the vendor's grids (``--fit``); no vendor point is
  stored.

Frames: metres, radians. Tactile (pad) frames are the vendor's: z = outward normal of the pad, y along the finger
(base -> tip), x across. Taxel poses are ``T_pad_taxel`` (N, 4, 4) with z = outward normal and x along +u.

Taxel order and (u, v): column-major like the vendor's anchors (index = column * rows + row; columns from pad -x
to +x, rows from base to tip), so our taxel i sits near the vendor's taxel i. ``<pad>__uv`` (N, 2): u = the
normalised arc coordinate across the pad (0 at the -x edge, 1 at the +x edge), v = the normalised arc length
along the pad from base (0) to tip (1): the glove's convention (u across, v base -> tip).

Fingertip sites ``{side}_{finger}_tip`` (fixed, child of the distal link ``{finger}_link_3``): origin = the end of
the distal pad's mid-line (pad x = 0) at its distal edge (the last taxel row), i.e. the most distal point of the
taxel-covered fingertip surface; axes: x = the distal link's +x (along the finger, pointing distally), z = the
distal link's +y (the palmar direction the pad faces), y = z x x.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # assets/: the shared URDF builder
from urdf_builder import box_link, fixed_joint, revolute_joint, robot_header, site_link  # noqa: E402

Vec3 = tuple[float, float, float]
JointRow = tuple[str, str, str, Vec3, Vec3, "tuple[float, float] | None"]

HERE = Path(__file__).resolve().parent
EFFORT, VELOCITY = 1.0, 5.0  # ours: the vendor's URDF leaves effort/velocity at 0

FINGERS = ("index", "middle", "ring", "thumb")
#: the 11 tactile links (without side prefix), by finger, base to tip
TACTILE_LINKS: tuple[str, ...] = (
    *(f"{f}_tactile_link_{i}" for f in ("index", "middle", "ring") for i in range(3)),
    "thumb_tactile_link_0",
    "thumb_tactile_link_1",
)
#: the distal pad of each finger (carries the fingertip site)
DISTAL_PAD = {"index": "index_tactile_link_2", "middle": "middle_tactile_link_2", "ring": "ring_tactile_link_2",
              "thumb": "thumb_tactile_link_1"}  # fmt: skip

# fmt: off
# (joint, parent, child, xyz, rpy, limits or None for fixed); names without the side prefix; axes all (0, 0, 1)
JOINTS_RIGHT: list[JointRow] = [
    ("index_joint_0", "palm_link", "index_link_0", (0.13528, -0.0315, 0.0017501), (3.1416, 0.0, 3.1416), (-0.35, 0.35)),
    ("index_joint_1", "index_link_0", "index_link_1", (0.0, 0.0, 0.0), (-1.5708, 0.0, 3.1416), (0.0, 1.57)),
    ("index_joint_2", "index_link_1", "index_link_2", (0.039999, 1.0069e-05, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("index_joint_3", "index_link_2", "index_link_3", (0.030001, -1.0072e-05, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("index_tactile_joint_2", "index_link_3", "index_tactile_link_2",
      (0.0029533, -0.0067786, 0.0), (1.3775, -1.5708, 3.1413), None),
    ("index_tactile_joint_1", "index_link_2", "index_tactile_link_1",
      (0.0041708, 0.0024988, 0.0), (1.5708, -1.5708, 3.1413), None),
    ("index_tactile_joint_0", "index_link_1", "index_tactile_link_0",
      (0.0072631065, 0.0025, 0.0), (-1.0683116, -1.5707963, -0.50248483), None),
    ("middle_joint_0", "palm_link", "middle_link_0", (0.13528, 0.0, 0.0017501), (3.1416, 0.0, 3.1416), (-0.35, 0.35)),
    ("middle_joint_1", "middle_link_0", "middle_link_1", (0.0, 0.0, 0.0), (-1.5708, 0.0, 3.1416), (0.0, 1.57)),
    ("middle_joint_2", "middle_link_1", "middle_link_2", (0.039999, 1.0076e-05, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("middle_joint_3", "middle_link_2", "middle_link_3", (0.03, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("middle_tactile_joint_2", "middle_link_3", "middle_tactile_link_2",
      (0.0029543854, -0.0067797356, 0.0), (1.4050964, -1.5707963, 3.1140113), None),
    ("middle_tactile_joint_1", "middle_link_2", "middle_tactile_link_1",
      (0.0041708, 0.0024988, 0.0), (1.5705, -1.5708, 3.1413), None),
    ("middle_tactile_joint_0", "middle_link_1", "middle_tactile_link_0",
      (0.0072631065, 0.0025, 0.0), (-0.84788408, -1.5707963, -0.72291236), None),
    ("ring_joint_0", "palm_link", "ring_link_0", (0.13528, 0.0315, 0.0017501), (3.1416, 0.0, 3.1416), (-0.35, 0.35)),
    ("ring_joint_1", "ring_link_0", "ring_link_1", (0.0, 0.0, 0.0), (-1.5708, 0.0, 3.1416), (0.0, 1.57)),
    ("ring_joint_2", "ring_link_1", "ring_link_2", (0.039998, 1.0704e-05, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("ring_joint_3", "ring_link_2", "ring_link_3", (0.03, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("ring_tactile_joint_2", "ring_link_3", "ring_tactile_link_2",
      (0.0029555711, -0.0067847425, 0.0), (1.4053113, -1.5707963, 3.1138122), None),
    ("ring_tactile_joint_1", "ring_link_2", "ring_tactile_link_1",
      (0.00417038, 0.0024994003, 0.0), (1.570793, -1.5707963, 3.1414522), None),
    ("ring_tactile_joint_0", "ring_link_1", "ring_tactile_link_0",
      (0.0072631065, 0.0025, 0.0), (-0.5180483, -1.5707963, -1.0527482), None),
    ("thumb_joint_0", "palm_link", "thumb_link_0",
      (0.039278, -0.0365, 0.0017501), (3.1416, 0.0, 3.1416), (-0.35, 0.35)),
    ("thumb_joint_1", "thumb_link_0", "thumb_link_1", (0.0, 0.0, 0.0), (-1.5708, 0.0, -1.584), (0.0, 1.57)),
    ("thumb_joint_2", "thumb_link_1", "thumb_link_2",
      (0.038999, 0.015063, -0.0215), (-1.5708, -0.013237, 0.0), (0.0, 1.57)),
    ("thumb_joint_3", "thumb_link_2", "thumb_link_3", (0.065494, 0.00086701, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("thumb_tactile_joint_1", "thumb_link_3", "thumb_tactile_link_1",
      (0.0044234, -0.0069828, -0.0060631), (1.4007, -1.5708, 3.1413), None),
    ("thumb_tactile_joint_0", "thumb_link_2", "thumb_tactile_link_0",
      (0.0063893, 0.004585, -0.0060631), (1.584, -1.5708, 3.1413), None),
]
# measured vendor mesh bounding boxes (min xyz, max xyz) in the link frame, metres, 0.1 mm
LINK_EXTENTS_RIGHT: dict[str, tuple[Vec3, Vec3]] = {
    "palm_link": ((0.0, -0.0514, -0.0399), (0.1378, 0.0514, 0.0335)),
    "index_link_0": ((-0.004, -0.0075, -0.0015), (0.0025, 0.0075, 0.0015)),
    "index_link_1": ((-0.0101, -0.0264, -0.0135), (0.054, 0.0025, 0.0135)),
    "index_link_2": ((-0.0067, -0.0206, -0.0127), (0.0325, 0.0025, 0.0126)),
    "index_link_3": ((-0.0125, -0.017, -0.0127), (0.0298, 0.0024, 0.0126)),
    "index_tactile_link_2": ((-0.0128, -0.0022, -0.0019), (0.0129, 0.0257, 0.0125)),
    "index_tactile_link_1": ((-0.0117, -0.0004, -0.0061), (0.0117, 0.0224, 0.0032)),
    "index_tactile_link_0": ((-0.0124, -0.0009, -0.0061), (0.0124, 0.0293, 0.0032)),
    "middle_link_0": ((-0.004, -0.0075, -0.0015), (0.0025, 0.0075, 0.0015)),
    "middle_link_1": ((-0.0101, -0.0264, -0.0135), (0.054, 0.0025, 0.0135)),
    "middle_link_2": ((-0.0067, -0.0206, -0.0127), (0.0325, 0.0025, 0.0126)),
    "middle_link_3": ((-0.0125, -0.017, -0.0127), (0.0298, 0.0024, 0.0126)),
    "middle_tactile_link_2": ((-0.0128, -0.0022, -0.0019), (0.0129, 0.0257, 0.0125)),
    "middle_tactile_link_1": ((-0.0117, -0.0004, -0.0061), (0.0117, 0.0224, 0.0032)),
    "middle_tactile_link_0": ((-0.0124, -0.0009, -0.0061), (0.0124, 0.0293, 0.0032)),
    "ring_link_0": ((-0.004, -0.0075, -0.0015), (0.0025, 0.0075, 0.0015)),
    "ring_link_1": ((-0.0101, -0.0264, -0.0135), (0.054, 0.0025, 0.0135)),
    "ring_link_2": ((-0.0067, -0.0206, -0.0127), (0.0325, 0.0025, 0.0126)),
    "ring_link_3": ((-0.0125, -0.017, -0.0127), (0.0298, 0.0024, 0.0126)),
    "ring_tactile_link_2": ((-0.0128, -0.0022, -0.0019), (0.0129, 0.0257, 0.0125)),
    "ring_tactile_link_1": ((-0.0117, -0.0004, -0.0061), (0.0117, 0.0224, 0.0032)),
    "ring_tactile_link_0": ((-0.0124, -0.0009, -0.0061), (0.0124, 0.0293, 0.0032)),
    "thumb_link_0": ((-0.0075, -0.0041, -0.0015), (0.0075, 0.0026, 0.0015)),
    "thumb_link_1": ((-0.0101, -0.01, -0.0245), (0.0467, 0.018, 0.0135)),
    "thumb_link_2": ((-0.0029, -0.0367, -0.0217), (0.0709, 0.0053, 0.0096)),
    "thumb_link_3": ((-0.0085, -0.0262, -0.0211), (0.0388, 0.003, 0.009)),
    "thumb_tactile_link_1": ((-0.0151, -0.0021, -0.0019), (0.0151, 0.0332, 0.0132)),
    "thumb_tactile_link_0": ((-0.0123, -0.0003, -0.0058), (0.0123, 0.0523, 0.0036)),
}
JOINTS_LEFT: list[JointRow] = [
    ("index_joint_0", "palm_link", "index_link_0", (0.13528, 0.0315, 0.0017506), (0.0, 0.0, 0.0), (-0.35, 0.35)),
    ("index_joint_1", "index_link_0", "index_link_1", (0.0, 0.0, 0.0), (1.5708, 0.00014676, 0.0), (0.0, 1.57)),
    ("index_joint_2", "index_link_1", "index_link_2", (0.040003, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("index_joint_3", "index_link_2", "index_link_3", (0.03, 0.0, 0.0), (0.0, 0.0, 0.00014676), (0.0, 1.57)),
    ("index_tactile_joint_2", "index_link_3", "index_tactile_link_2",
      (0.0029506, -0.0067666, 0.0), (1.3775, -1.5708, 3.1414), None),
    ("index_tactile_joint_1", "index_link_2", "index_tactile_link_1",
      (0.0041704027, 0.0024993624, 0.0), (1.5707963, -1.5707937, 3.1414398), None),
    ("index_tactile_joint_0", "index_link_1", "index_tactile_link_0",
      (0.0072627396, 0.0025010659, 0.0), (-1.5705826, -1.5707955, -6.6983687e-05), None),
    ("middle_joint_0", "palm_link", "middle_link_0", (0.13528, 0.0, 0.0017506), (0.0, 0.0, 0.0), (-0.35, 0.35)),
    ("middle_joint_1", "middle_link_0", "middle_link_1", (0.0, 0.0, 0.0), (1.5708, 0.0, 0.0), (0.0, 1.57)),
    ("middle_joint_2", "middle_link_1", "middle_link_2",
      (0.039999, 1.0076e-05, 0.0), (0.0, 0.0, -0.00014676), (0.0, 1.57)),
    ("middle_joint_3", "middle_link_2", "middle_link_3", (0.03, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("middle_tactile_joint_2", "middle_link_3", "middle_tactile_link_2",
      (0.0029553803, -0.0067793019, 0.0), (-1.5707978, -1.5707963, -0.19313311), None),
    ("middle_tactile_joint_1", "middle_link_2", "middle_tactile_link_1",
      (0.0041704, 0.0024994, 0.0), (1.5708, -1.5708, 3.1414), None),
    ("middle_tactile_joint_0", "middle_link_1", "middle_tactile_link_0",
      (0.0072631, 0.0025, 0.0), (-1.5706, -1.5708, -0.00021374), None),
    ("ring_joint_0", "palm_link", "ring_link_0", (0.13528, -0.0315, 0.0017506), (0.0, 0.0, 0.0), (-0.35, 0.35)),
    ("ring_joint_1", "ring_link_0", "ring_link_1", (0.0, 0.0, 0.0), (1.5708, 0.00014676, 0.0), (0.0, 1.57)),
    ("ring_joint_2", "ring_link_1", "ring_link_2", (0.040002, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("ring_joint_3", "ring_link_2", "ring_link_3", (0.03, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("ring_tactile_joint_2", "ring_link_3", "ring_tactile_link_2",
      (0.0029528, -0.0067712, 0.0), (1.3777, -1.5708, 3.1414), None),
    ("ring_tactile_joint_1", "ring_link_2", "ring_tactile_link_1",
      (0.00417, 0.0025, 0.0), (-1.5708, -1.5708, 0.0), None),
    ("ring_tactile_joint_0", "ring_link_1", "ring_tactile_link_0",
      (0.0072627396, 0.0025010659, 0.0), (-1.5705826, -1.5707955, -6.6985923e-05), None),
    ("thumb_joint_0", "palm_link", "thumb_link_0", (0.039278, 0.0365, 0.0017506), (0.0, 0.0, 0.0), (-0.35, 0.35)),
    ("thumb_joint_1", "thumb_link_0", "thumb_link_1", (0.0, 0.0, 0.0), (1.5708, 0.0, 1.5576), (0.0, 1.57)),
    ("thumb_joint_2", "thumb_link_1", "thumb_link_2",
      (0.038999, 0.0090001, 0.0215), (1.5708, 0.013237, 0.0), (0.0, 1.57)),
    ("thumb_joint_3", "thumb_link_2", "thumb_link_3", (0.065494, 0.00086701, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("thumb_tactile_joint_1", "thumb_link_3", "thumb_tactile_link_1",
      (0.0044234, -0.0069828, 0.0), (1.4007, -1.5708, 3.1414), None),
    ("thumb_tactile_joint_0", "thumb_link_2", "thumb_tactile_link_0",
      (0.0063893, 0.004585, 0.0), (1.584, -1.5708, 3.1414), None),
]
# measured vendor mesh bounding boxes (min xyz, max xyz) in the link frame, metres, 0.1 mm
LINK_EXTENTS_LEFT: dict[str, tuple[Vec3, Vec3]] = {
    "palm_link": ((0.0, -0.0514, -0.0399), (0.1378, 0.0514, 0.0335)),
    "index_link_0": ((-0.0025, -0.0075, -0.0015), (0.004, 0.0075, 0.0015)),
    "index_link_1": ((-0.0101, -0.0264, -0.0135), (0.054, 0.0025, 0.0135)),
    "index_link_2": ((-0.0067, -0.0206, -0.0126), (0.0325, 0.0025, 0.0127)),
    "index_link_3": ((-0.0125, -0.017, -0.0126), (0.0298, 0.0025, 0.0127)),
    "index_tactile_link_2": ((-0.0128, -0.0022, -0.0019), (0.0129, 0.0257, 0.0125)),
    "index_tactile_link_1": ((-0.0117, -0.0004, -0.0061), (0.0117, 0.0224, 0.0032)),
    "index_tactile_link_0": ((-0.0124, -0.0009, -0.0061), (0.0124, 0.0293, 0.0032)),
    "middle_link_0": ((-0.0025, -0.0075, -0.0015), (0.004, 0.0075, 0.0015)),
    "middle_link_1": ((-0.0101, -0.0264, -0.0135), (0.054, 0.0025, 0.0135)),
    "middle_link_2": ((-0.0067, -0.0206, -0.0126), (0.0325, 0.0025, 0.0127)),
    "middle_link_3": ((-0.0125, -0.017, -0.0126), (0.0298, 0.0024, 0.0127)),
    "middle_tactile_link_2": ((-0.0128, -0.0022, -0.0019), (0.0129, 0.0257, 0.0125)),
    "middle_tactile_link_1": ((-0.0117, -0.0004, -0.0061), (0.0117, 0.0224, 0.0032)),
    "middle_tactile_link_0": ((-0.0124, -0.0009, -0.0061), (0.0124, 0.0293, 0.0032)),
    "ring_link_0": ((-0.0025, -0.0075, -0.0015), (0.004, 0.0075, 0.0015)),
    "ring_link_1": ((-0.0101, -0.0264, -0.0135), (0.054, 0.0025, 0.0135)),
    "ring_link_2": ((-0.0067, -0.0206, -0.0126), (0.0325, 0.0025, 0.0127)),
    "ring_link_3": ((-0.0125, -0.017, -0.0126), (0.0298, 0.0025, 0.0127)),
    "ring_tactile_link_2": ((-0.0128, -0.0022, -0.0019), (0.0129, 0.0257, 0.0125)),
    "ring_tactile_link_1": ((-0.0117, -0.0004, -0.0061), (0.0117, 0.0224, 0.0032)),
    "ring_tactile_link_0": ((-0.0124, -0.0009, -0.0061), (0.0124, 0.0293, 0.0032)),
    "thumb_link_0": ((-0.0075, -0.0026, -0.0015), (0.0075, 0.0041, 0.0015)),
    "thumb_link_1": ((-0.0101, -0.01, -0.0135), (0.0467, 0.018, 0.0245)),
    "thumb_link_2": ((-0.0029, -0.0367, -0.0157), (0.0709, 0.0053, 0.0157)),
    "thumb_link_3": ((-0.0085, -0.0262, -0.015), (0.0388, 0.003, 0.015)),
    "thumb_tactile_link_1": ((-0.0151, -0.0021, -0.0019), (0.0151, 0.0332, 0.0132)),
    "thumb_tactile_link_0": ((-0.0123, -0.0003, -0.0058), (0.0123, 0.0523, 0.0036)),
}
# fmt: on

# ---------------------------------------------------------------------------------------------------------------
# Authored parts.

#: Parametric pad surfaces in the pad frame (metres, radians). A surface point for cross angle phi and column
#: coordinate w (0..1: the straight part from y0 to y1; 1..2: the end cap, alpha = (w - 1) * pi / 2) is
#:   y = y0 + min(w, 1) * (y1 - y0) + a * sin(alpha),   c = cos(alpha),
#:   x = c * rx * sin(phi),   z = zc + c * rz * cos(phi)
#: (an elliptic cross-section, shrinking towards the tip over the cap). Columns: t evenly in [-1, 1],
#: phi = phimax * (t + kappa t^3) / (1 + kappa); each column runs from w = 0 to 1 + alpha0 (1 - tau t^2) / (pi / 2)
#: and carries ``rows`` taxels evenly spaced in arc length. Only the two tip pads have a cap (a, alpha0, tau).
#: Constants: least-squares fits (``--fit``) of this grid to the vendor's, taxel to taxel, positions and normals
#: (mean / max position error: proximal 0.2 / 0.7 mm, middle 0.3 / 1.2, finger tip 1.0 / 2.3, thumb proximal
#: 0.7 / 2.5, thumb tip 0.8 / 1.6; normals within 7, 5, 20, 9, 16 deg).
# fmt: off
PAD_SURFACES: dict[str, dict[str, float]] = {
    # finger proximal pads (on link_1): 10 x 12 = 120
    "finger_proximal": dict(rx=0.01391, rz=0.003592, zc=-0.0003399, phimax=0.922, kappa=0.04518, y0=0.001592,
                            y1=0.02677, a=0.0, alpha0=0.0, tau=0.0, cols=10, rows=12),
    # finger middle pads (on link_2): 10 x 6 = 60
    "finger_middle": dict(rx=0.01892, rz=0.009208, zc=-0.005918, phimax=0.6097, kappa=0.02581, y0=0.002548,
                          y1=0.01947, a=0.0, alpha0=0.0, tau=0.0, cols=10, rows=6),
    # finger tip pads (on link_3): 10 x 12 = 120, wrapping round the tip
    "finger_distal": dict(rx=0.01457, rz=0.02114, zc=-0.007676, phimax=1.204, kappa=-0.067, y0=-0.0004814,
                          y1=0.005607, a=0.02194, alpha0=1.167, tau=0.3173, cols=10, rows=12),
    # thumb proximal pad (on thumb link_2): 10 x 12 = 120
    "thumb_proximal": dict(rx=0.01589, rz=0.007855, zc=-0.00404, phimax=0.9081, kappa=-0.1416, y0=0.002553,
                           y1=0.05028, a=0.0, alpha0=0.0, tau=0.0, cols=10, rows=12),
    # thumb tip pad (on thumb link_3): 10 x 12 = 120, wrapping round the tip
    "thumb_distal": dict(rx=0.01733, rz=0.02484, zc=-0.01105, phimax=1.106, kappa=-0.1052, y0=0.002521,
                         y1=0.009473, a=0.02683, alpha0=1.172, tau=0.5335, cols=10, rows=12),
}
# fmt: on
SURFACE_PARAMS = ("rx", "rz", "zc", "phimax", "kappa", "y0", "y1", "a", "alpha0", "tau")
#: which vendor grid (``dexh13_tactile/grid_coords.json``) each surface was fitted to
VENDOR_GRID_KEY = {"finger_proximal": "jd_s", "finger_middle": "zd_s", "finger_distal": "yd_s",
                   "thumb_proximal": "mzzd_s", "thumb_distal": "mzyd_s"}  # fmt: skip


def pad_surface_key(pad: str) -> str:
    """The PAD_SURFACES entry of a tactile link (with or without side prefix)."""
    finger, i = pad.split("_tactile_link_")[0].split("_")[-1], pad[-1]
    if finger == "thumb":
        return "thumb_proximal" if i == "0" else "thumb_distal"
    return ("finger_proximal", "finger_middle", "finger_distal")[int(i)]


def surface_point(p: dict[str, float], phi: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(..., 3) pad-surface points for cross angle phi and column coordinate w (broadcast)."""
    phi, w = np.broadcast_arrays(np.asarray(phi, dtype=np.float64), np.asarray(w, dtype=np.float64))
    alpha = np.clip(w - 1.0, 0.0, None) * (math.pi / 2)
    y = p["y0"] + np.clip(w, 0.0, 1.0) * (p["y1"] - p["y0"]) + p["a"] * np.sin(alpha)
    c = np.cos(alpha)
    return np.stack([c * p["rx"] * np.sin(phi), y, p["zc"] + c * p["rz"] * np.cos(phi)], axis=-1)


def _column_end(p: dict[str, float], t: np.ndarray | float) -> np.ndarray:
    return 1.0 + p["alpha0"] * (1.0 - p["tau"] * np.asarray(t) ** 2) / (math.pi / 2)


def grid_parameters(p: dict[str, float], cols: int, rows: int, dense: int = 400) -> tuple[np.ndarray, ...]:
    """(phi, w, u, v), each (cols * rows,), column-major, of the taxel grid on surface ``p``."""
    t = np.linspace(-1.0, 1.0, cols)
    phis = p["phimax"] * (t + p["kappa"] * t**3) / (1.0 + p["kappa"])
    # u: arc coordinate across the straight part (w = 0), normalised over [-phimax, phimax]
    ph_d = np.linspace(-p["phimax"], p["phimax"], 2001)
    sec = surface_point(p, ph_d, np.zeros_like(ph_d))
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(sec, axis=0), axis=1))])
    u_col = np.interp(phis, ph_d, arc / arc[-1])
    W = np.zeros((cols, rows))
    for j, (tj, ph) in enumerate(zip(t, phis, strict=True)):
        ws = np.linspace(0.0, float(_column_end(p, tj)), dense)
        P = surface_point(p, np.full_like(ws, ph), ws)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
        W[j] = np.interp(np.linspace(0.0, s[-1], rows), s, ws)
    phi = np.repeat(phis, rows)
    u = np.repeat(u_col, rows)
    v = np.tile(np.linspace(0.0, 1.0, rows), cols)
    return phi, W.ravel(), u, v


def surface_layout(p: dict[str, float], cols: int, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, 4, 4) ``T_pad_taxel`` (z = outward normal, x along +u) and (N, 2) (u, v) of a grid on surface p."""
    phi, w, u, v = grid_parameters(p, cols, rows)
    pos = surface_point(p, phi, w)
    eps = 1e-6
    dphi = surface_point(p, phi + eps, w) - surface_point(p, phi - eps, w)
    dw = surface_point(p, phi, w + eps) - surface_point(p, phi, w - eps)
    n = np.cross(dphi, dw)
    n /= np.linalg.norm(n, axis=1, keepdims=True)  # dphi x dw: +z at the apex, outward everywhere
    x = dphi - (dphi * n).sum(1, keepdims=True) * n
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    T = np.tile(np.eye(4), (len(phi), 1, 1))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2], T[:, :3, 3] = x, np.cross(n, x), n, pos
    return T, np.stack([u, v], axis=1)


def taxel_layout(pad: str) -> tuple[np.ndarray, np.ndarray]:
    """Our taxel layout of a tactile link: (N, 4, 4) ``T_pad_taxel`` and (N, 2) (u, v)."""
    p = PAD_SURFACES[pad_surface_key(pad)]
    return surface_layout(p, int(p["cols"]), int(p["rows"]))


def _rpy_to_matrix(rpy: Vec3) -> np.ndarray:
    r, p, y = rpy
    cx, sx, cy, sy, cz, sz = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _joint_row(side: str, child: str) -> JointRow:
    rows = JOINTS_RIGHT if side == "right" else JOINTS_LEFT
    for row in rows:
        if row[2] == child:
            return row
    raise KeyError(child)


#: tip-site axes in the distal link: x = link +x (distal), y = -link z, z = link +y (palmar); rpy of that matrix
TIP_RPY: Vec3 = (-math.pi / 2, 0.0, 0.0)


def tip_site(side: str, finger: str) -> tuple[str, Vec3, Vec3]:
    """(parent link without prefix, xyz, rpy) of the fingertip site ``{side}_{finger}_tip``."""
    pad = DISTAL_PAD[finger]
    _, parent, _, xyz, rpy, _ = _joint_row(side, pad)
    p = PAD_SURFACES[pad_surface_key(pad)]
    tip_pad = surface_point(p, np.zeros(1), np.array([float(_column_end(p, 0.0))]))[0]
    tip_link = _rpy_to_matrix(rpy) @ tip_pad + np.asarray(xyz)
    return parent, tuple(float(round(c, 7)) for c in tip_link), TIP_RPY  # type: ignore[return-value]


FINGER_RGBA = {  # fmt: skip
    "palm": (0.55, 0.57, 0.60, 1.0),
    "index": (0.30, 0.55, 0.80, 1.0),
    "middle": (0.35, 0.70, 0.45, 1.0),
    "ring": (0.75, 0.65, 0.30, 1.0),
    "thumb": (0.80, 0.45, 0.30, 1.0),
}
PAD_RGBA = (0.95, 0.60, 0.20, 1.0)
DENSITY = 300.0  # kg/m^3, nominal (an aluminium-and-plastic hand is denser, but its links are not solid boxes)
#: The palm's collision boxes (min xyz, max xyz; palm frame, metres; both sides): its bounding box stands 15-20 mm
#: proud of the palmar face where the fingers start (the wrist end is thick, the finger end thin), so a grasped
#: object would hit a palm that is not there. Measured once by casting rays at the vendor mesh (1 mm).
PALM_COLLISION_BOXES: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.0, -0.045, -0.036), (0.058, 0.045, 0.032)),
    ((0.058, -0.0514, -0.037), (0.1378, 0.0514, 0.017)),
)
PAD_DENSITY = 50.0  # kg/m^3: the pad skins' boxes enclose mostly air
MIN_BOX = 0.001  # m: the smallest box edge


def build_urdf(side: str) -> str:
    """Our URDF text for ``side`` ("right" or "left")."""
    joints = JOINTS_RIGHT if side == "right" else JOINTS_LEFT
    extents = LINK_EXTENTS_RIGHT if side == "right" else LINK_EXTENTS_LEFT
    out = robot_header(f"robopaint_dexh13_{side}", "assets/dexh13/build_dexh13_urdf.py")

    def link(name: str) -> str:
        lo, hi = extents[name]
        size = tuple(max(h - lo_, MIN_BOX) for lo_, h in zip(lo, hi, strict=True))
        centre = tuple((lo_ + h) / 2 for lo_, h in zip(lo, hi, strict=True))
        pad = "tactile" in name
        rgba = PAD_RGBA if pad else FINGER_RGBA[name.split("_")[0]]
        boxes = None
        if name == "palm_link":
            boxes = [
                (
                    tuple((a + b) / 2 for a, b in zip(lo_, hi_, strict=True)),
                    tuple(b - a for a, b in zip(lo_, hi_, strict=True)),
                )
                for lo_, hi_ in PALM_COLLISION_BOXES
            ]
        density = PAD_DENSITY if pad else DENSITY
        return box_link(f"{side}_{name}", centre, size, rgba, density, collision_boxes=boxes)  # type: ignore[arg-type]

    out.append(link("palm_link"))
    for jname, parent, child, xyz, rpy, lim in joints:
        out.append(link(child))
        j, pa, ch = f"{side}_{jname}", f"{side}_{parent}", f"{side}_{child}"
        if lim is None:
            out.append(fixed_joint(j, pa, ch, xyz, rpy))
        else:
            out.append(revolute_joint(j, pa, ch, xyz, rpy, lim, effort=EFFORT, velocity=VELOCITY))
    out.append("  <!-- Fingertip sites (ours): see assets/dexh13/build_dexh13_urdf.py. -->")
    for finger in FINGERS:
        parent, xyz, rpy = tip_site(side, finger)
        out.append(site_link(f"{side}_{finger}_tip"))
        out.append(fixed_joint(f"{side}_{finger}_tip_joint", f"{side}_{parent}", f"{side}_{finger}_tip", xyz, rpy))
    out.append("</robot>\n")
    return "\n".join(out)


def build_taxels(side: str) -> dict[str, np.ndarray]:
    """npz content: ``<pad>`` -> (N, 4, 4) T_pad_taxel and ``<pad>__uv`` -> (N, 2), for the 11 tactile links."""
    arrays: dict[str, np.ndarray] = {}
    names = [f"{side}_{pad}" for pad in TACTILE_LINKS]
    for pad in names:
        T, uv = taxel_layout(pad)
        arrays[pad] = T
        arrays[f"{pad}__uv"] = uv
    arrays["pad_names"] = np.array(names)
    return arrays


#: the vendor tactile link (right hand; the left hand's anchors are the same) each surface was fitted to
VENDOR_ANCHOR_LINK = {"finger_proximal": "right_index_tactile_link_0", "finger_middle": "right_index_tactile_link_1",
                      "finger_distal": "right_index_tactile_link_2", "thumb_proximal": "right_thumb_tactile_link_0",
                      "thumb_distal": "right_thumb_tactile_link_1"}  # fmt: skip
CAPPED = ("finger_distal", "thumb_distal")  # the other pads are straight: a = alpha0 = tau = 0
NORMAL_WEIGHT = 0.003  # m per unit normal difference in the fit (3 mm ~ 1 rad)


def fit(vendor_dir: Path) -> dict[str, dict[str, float]]:
    """Least-squares fit of every surface's constants to the vendor grid it stands for, taxel to taxel
    (positions from ``dexh13_tactile/grid_coords.json``, normals from the right hand's anchor poses); prints them."""
    from scipy.optimize import least_squares

    grids = json.loads((vendor_dir / "dexh13_tactile" / "grid_coords.json").read_text())
    anchors = vendor_dir / "urdfs" / "dexh13_hand_right_description" / "anchor_points"
    lo = dict(rx=0.003, rz=0.003, zc=-0.2, phimax=0.05, kappa=-0.3, y0=-0.01, y1=0.0, a=0.0, alpha0=0.0, tau=0.0)
    hi = dict(rx=0.3, rz=0.3, zc=0.05, phimax=1.75, kappa=3.0, y0=0.02, y1=0.06, a=0.03, alpha0=1.5707, tau=1.0)
    out = {}
    for key, p0 in PAD_SURFACES.items():
        target = np.asarray(grids[VENDOR_GRID_KEY[key]], dtype=np.float64).T * 1e-3
        normals = np.load(anchors / f"{VENDOR_ANCHOR_LINK[key]}.npy")[:, :3, 2]
        cols, rows = int(p0["cols"]), int(p0["rows"])
        free = [n for n in SURFACE_PARAMS if key in CAPPED or n not in ("a", "alpha0", "tau")]
        fixed = {n: (p0[n] if key in CAPPED else 0.0) for n in SURFACE_PARAMS if n not in free}
        l_b, h_b = np.array([lo[n] for n in free]), np.array([hi[n] for n in free])
        x0 = np.clip([p0[n] for n in free], l_b + 1e-9, h_b - 1e-9)

        def params(x: np.ndarray, free: list[str] = free, fixed: dict[str, float] = fixed) -> dict[str, float]:
            return {**fixed, **dict(zip(free, x, strict=True))}

        def resid(x: np.ndarray, cols: int = cols, rows: int = rows, target=target, normals=normals, params=params):  # type: ignore[no-untyped-def]
            T, _ = surface_layout(params(x), cols, rows)
            return np.concatenate([(T[:, :3, 3] - target).ravel(), NORMAL_WEIGHT * (T[:, :3, 2] - normals).ravel()])

        sol = least_squares(resid, x0, bounds=(l_b, h_b), x_scale="jac", diff_step=1e-4, max_nfev=400)
        T, _ = surface_layout(params(sol.x), cols, rows)
        err = np.linalg.norm(T[:, :3, 3] - target, axis=1)
        ang = np.degrees(np.arccos(np.clip((T[:, :3, 2] * normals).sum(1), -1.0, 1.0)))
        out[key] = {n: float(f"{v:.4g}") for n, v in params(sol.x).items()}
        print(
            f"{key}: position mean {err.mean() * 1e3:.2f} max {err.max() * 1e3:.2f} mm, "
            f"normal mean {ang.mean():.1f} max {ang.max():.1f} deg: {out[key]}"
        )
    return out


def main(argv: list[str] | None = None) -> int:
    argv = list(argv or [])
    if argv[:1] == ["--fit"]:
        fit(Path(argv[1]))
        return 0
    out_dir = Path(argv[0]) if argv else HERE
    out_dir.mkdir(parents=True, exist_ok=True)
    for side in ("right", "left"):
        (out_dir / f"dexh13_{side}.urdf").write_text(build_urdf(side))
        np.savez_compressed(out_dir / f"taxels_{side}.npz", **build_taxels(side))
        print(f"wrote {out_dir / f'dexh13_{side}.urdf'} and taxels_{side}.npz")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
