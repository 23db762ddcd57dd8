"""Generate the project's own exoskeleton-glove models: URDFs (right/left) and taxel layouts.

Run ``python assets/glove/build_glove_urdf.py`` from the repository root; it rewrites
``exoskeleton_glove_{right,left}.urdf`` and ``taxels_{right,left}.npz`` beside this file.

What is a fact and what is ours:
- The kinematic tables below (joint names, parent/child links, origins xyz/rpy, limits; every revolute axis is
  +z) were typed in once from the vendor's exoskeleton_hand_{right,left}_description URDFs so that forward
  kinematics matches the vendor's. The left glove has its own numbers (it is not a mirror of the right).
- Everything else is authored here: box primitives sized from measured link extents, inertials computed from
  those boxes at a nominal density, colours, one thin box per pad, the ``palm_sensor1`` pad frame on the palm
  face of base_link, and the taxel layouts (regular rows of taxels on a parametric pad surface whose size and
  curvature were chosen to cover the same area as the vendor's anchors; no vendor points are stored).

Frames: metres, radians; pad frames have z = outward surface normal, y along the finger (towards the tip),
x across it. Taxel poses are ``T_pad_taxel`` (N, 4, 4) with the taxel z axis = outward normal.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # assets/: the shared URDF builder
from urdf_builder import box_link, fixed_joint, revolute_joint, robot_header  # noqa: E402

Vec3 = tuple[float, float, float]
JointRow = tuple[str, str, str, Vec3, Vec3, "tuple[float, float] | None"]

HERE = Path(__file__).resolve().parent
EFFORT, VELOCITY = 1.0, 10.0  # vendor joint effort/velocity limits (the same on every joint)

# right: (joint, parent, child, xyz, rpy, limits or None for fixed); revolute axes are all (0, 0, 1)
JOINTS_RIGHT: list[JointRow] = [
    ("J1J", "base_link", "J1L", (0.0415, 0.038, 0.0069695), (1.5708, 1.5577, 0.0), (-2.19, 0.88)),
    ("J2J", "J1L", "J2L", (-0.032507, 0.023436, 0.038), (1.5708, 0.0, -1.5839), (-0.8, 0.8)),
    ("J3J", "J2L", "J3L", (-0.0167, -0.005, 0.00095), (-1.5708, -1.5577, 0.0), (-1.57, 1.75)),
    ("J4J", "J3L", "J4L", (-0.00050918, -0.038997, -0.00625), (0.0, 0.0, 0.0), (-1.75, 1.41)),
    ("M1J", "J4L", "M1L", (0.0025441, -0.015785, 0.045979), (-1.5708, 0.0, 1.5577), (-0.04, 1.33)),
    ("M2J", "M1L", "M2L", (0.00575, -0.008, 0.0005), (1.5708, 0.0, 1.5708), (-0.37, 1.75)),
    ("M3J", "M2L", "M3L", (-0.00875, 0.0, -0.00575), (1.5708, -0.013056, -1.5708), (-3.14, 3.14)),
    ("M4J", "M3L", "M4L", (0.0072494, -9.4655e-05, 0.008), (1.5708, 0.0, 1.5577), (-1.61, 1.75)),
    ("M5J", "M4L", "M5L", (0.0, 0.0168, 0.0), (0.0, 0.0, 1.5708), (-1.35, 0.95)),
    ("M6J", "M5L", "M6L", (0.0031821, -0.0030538, -0.0072439), (1.5708, -1.5708, 3.1416), None),
    ("M42J", "M4L", "M42L", (0.0030538, 0.019982, -0.0072439), (3.0266, -1.5708, -3.0266), None),
    ("S1J", "J4L", "S1L", (0.0030482, -0.030792, 0.055979), (-1.5708, 0.0, 1.5577), (-0.18, 0.53)),
    ("S2J", "S1L", "S2L", (-0.0038387, -0.0070233, 0.0022), (1.5708, 1.5579, 0.17453), (0.0, 1.57)),
    ("S3J", "S2L", "S3L", (-0.00027001, -0.020998, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("S4J", "S3L", "S4L", (-0.00017553, -0.01365, 1.7002e-05), (0.0, 0.0, 0.0), (-0.7, 2.01)),
    ("S5J", "S4L", "S5L", (-0.026994, 0.00034711, 0.00089646), (0.0, 0.0, 0.0), (-0.27, 0.53)),
    ("S6J", "S5L", "S6L", (0.023695, -0.017904, -0.0072503), (-1.5646, -1.5708, -1.7764), None),
    ("S32J", "S3L", "S32L", (0.0022813, 0.017972, -0.007), (1.5675, -1.5708, 1.5612), None),
    ("S22J", "S2L", "S22L", (0.0020113, -0.0030261, -0.007), (1.5675, -1.5708, 1.5612), None),
    ("Z1J", "J4L", "Z1L", (0.0029438, -0.038792, 0.033979), (-1.5708, 0.0, 1.5577), (-0.18, 0.53)),
    ("Z2J", "Z1L", "Z2L", (-0.005, -0.00625, 0.0022), (1.5708, 1.5708, 0.0), (0.0, 1.57)),
    ("Z3J", "Z2L", "Z3L", (0.0, -0.021, 0.0), (0.0, 0.0, 0.0), (0.0, 1.66)),
    ("Z4J", "Z3L", "Z4L", (0.0, -0.013652, 1.7002e-05), (0.0, 0.0, 0.013056), (-1.05, 2.38)),
    ("Z5J", "Z4L", "Z5L", (-0.026994, 0.00035246, 0.00089646), (0.0, 0.0, 0.0), (-0.27, 0.53)),
    ("Z6J", "Z5L", "Z6L", (0.023691, -0.017908, -0.0072503), (2.942, -1.5708, 0.0), None),
    ("Z32J", "Z3L", "Z32L", (0.00205, 0.018, -0.007), (3.1416, -1.5708, 0.0), None),
    ("Z22J", "Z2L", "Z22L", (0.00205, -0.003, -0.007), (3.1416, -1.5708, 0.0), None),
    ("W1J", "J4L", "W1L", (0.0030482, -0.030792, 0.011979), (-1.5708, 0.0, 1.5577), (-0.11, 0.53)),
    ("W2J", "W1L", "W2L", (-0.0060093, -0.0052868, 0.0022), (1.5708, 1.5579, -0.17453), (0.0, 1.61)),
    ("W3J", "W2L", "W3L", (-0.00027001, -0.020998, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("W4J", "W3L", "W4L", (-0.00017553, -0.01365, 1.7002e-05), (0.0, 0.0, 0.0), (-0.61, 1.57)),
    ("W5J", "W4L", "W5L", (-0.026994, 0.00034711, 0.00089646), (0.0, 0.0, 0.0), (-0.27, 0.53)),
    ("W6J", "W5L", "W6L", (0.023695, -0.017904, -0.0072503), (2.9422, -1.5708, 0.0), None),
    ("W32J", "W3L", "W32L", (0.0022813, 0.017972, -0.007), (-0.40571, -1.5708, -2.7431), None),
    ("W22J", "W2L", "W22L", (0.0020113, -0.0030261, -0.007), (-0.15707, -1.5708, -2.9852), None),
    ("X1J", "J4L", "X1L", (0.0031919, -0.019793, -0.0060214), (1.5708, -1.2217, -1.5839), (-1.05, 0.35)),
    ("X2J", "X1L", "X2L", (0.00625, -0.005, 0.0022), (1.6003, 1.5708, 1.6006), (0.0, 1.57)),
    ("X3J", "X2L", "X3L", (0.0, -0.021, 0.0), (0.0, 0.0, 0.0), (0.0, 1.57)),
    ("X4J", "X3L", "X4L", (0.0, -0.0086516, 1.7002e-05), (0.0, 0.0, 0.012269), (-0.35, 1.05)),
    ("X5J", "X4L", "X5L", (-0.026994, 0.00033121, 0.00089646), (0.0, 0.0, 0.0), (-0.25, 0.46)),
    ("X6J", "X5L", "X6L", (0.023705, -0.01789, -0.0072503), (-1.5641, -1.5708, -1.7762), None),
    ("X22J", "X2L", "X22L", (0.00205, -0.003, -0.007), (1.5675, -1.5708, 1.5612), None),
    ("J42J", "J4L", "J42L", (0.005688, -0.004787, 0.026501), (-1.5708, -1.1345, -1.5839), None),
    ("J32J", "J3L", "J32L", (0.0052965, -0.034772, 0.004985), (0.013056, 1.5708, 0.0), None),
]
# right: measured link extents (min xyz, max xyz) in the link frame, metres, rounded to 0.1 mm
LINK_EXTENTS_RIGHT: dict[str, tuple[Vec3, Vec3]] = {
    "base_link": ((-0.0419, -0.0328, -0.0439), (0.0509, 0.0548, 0.0414)),
    "J1L": ((-0.0399, -0.0083, -0.0), (0.005, 0.0281, 0.076)),
    "J2L": ((-0.0199, -0.0045, -0.0023), (0.0032, 0.0045, 0.0044)),
    "J3L": ((-0.0038, -0.0422, -0.0118), (0.0078, 0.0032, 0.0218)),
    "J4L": ((-0.0037, -0.0416, -0.0087), (0.0079, 0.0032, 0.0615)),
    "M1L": ((-0.0035, -0.0113, -0.0027), (0.0035, 0.0033, 0.0038)),
    "M2L": ((-0.013, -0.0033, -0.0112), (0.0032, 0.0033, 0.0025)),
    "M3L": ((-0.005, -0.0033, 0.0), (0.005, 0.0033, 0.0112)),
    "M4L": ((-0.0054, -0.0032, -0.017), (0.0033, 0.02, 0.0025)),
    "M5L": ((-0.0032, -0.0263, -0.0245), (0.0471, 0.0041, 0.01)),
    "S1L": ((-0.0081, -0.0052, -0.0003), (0.0032, 0.0035, 0.0049)),
    "S2L": ((-0.0035, -0.0242, -0.015), (0.0054, 0.0032, 0.0025)),
    "S3L": ((-0.0034, -0.0169, -0.0131), (0.0054, 0.0032, -0.0014)),
    "S4L": ((-0.0302, -0.0032, -0.0184), (0.0032, 0.0051, 0.0056)),
    "S5L": ((-0.0032, -0.048, -0.02), (0.0293, 0.0032, 0.0056)),
    "Z1L": ((-0.0075, -0.004, -0.0003), (0.0033, 0.004, 0.0049)),
    "Z2L": ((-0.0032, -0.0243, -0.015), (0.0055, 0.0033, 0.0025)),
    "Z3L": ((-0.0033, -0.0169, -0.0131), (0.0054, 0.0033, -0.0014)),
    "Z4L": ((-0.0302, -0.0032, -0.0184), (0.0032, 0.0051, 0.0056)),
    "Z5L": ((-0.0032, -0.048, -0.02), (0.0293, 0.0032, 0.0056)),
    "W1L": ((-0.0081, -0.0035, -0.0003), (0.0032, 0.0052, 0.0049)),
    "W2L": ((-0.0035, -0.0242, -0.015), (0.0054, 0.0032, 0.0025)),
    "W3L": ((-0.0034, -0.0169, -0.0131), (0.0054, 0.0032, -0.0014)),
    "W4L": ((-0.0302, -0.0032, -0.0184), (0.0032, 0.0051, 0.0056)),
    "W5L": ((-0.0032, -0.048, -0.02), (0.0293, 0.0032, 0.0056)),
    "X1L": ((-0.004, -0.0075, -0.0003), (0.004, 0.0033, 0.0049)),
    "X2L": ((-0.0032, -0.0242, -0.015), (0.0055, 0.0032, 0.0025)),
    "X3L": ((-0.0033, -0.0119, -0.0122), (0.0033, 0.0033, -0.0022)),
    "X4L": ((-0.0302, -0.0032, -0.0184), (0.0032, 0.0051, 0.0056)),
    "X5L": ((-0.0032, -0.0479, -0.02), (0.0293, 0.0032, 0.0056)),
}
# left: (joint, parent, child, xyz, rpy, limits or None for fixed); revolute axes are all (0, 0, 1)
JOINTS_LEFT: list[JointRow] = [
    ("J1J", "base_link", "J1L", (0.04591, -0.038, 0.0086285), (-1.5708, -0.51793, -3.1416), (-2.19, 0.88)),
    ("J2J", "J1L", "J2L", (-0.002758, -0.041636, -0.038), (-1.5708, 0.0, 0.51793), (-0.79, 0.79)),
    ("J3J", "J2L", "J3L", (-0.0167, -0.005, 0.00105), (1.5708, 1.5708, 0.0), (-1.57, 1.75)),
    ("J4J", "J3L", "J4L", (0.0, -0.039, -0.007), (0.0, 0.0, 0.0), (-1.75, 1.4)),
    ("M1J", "J4L", "M1L", (0.00325, -0.016022, -0.03273), (1.5708, -0.01098, 1.5708), (-0.04, 1.33)),
    ("M2J", "M1L", "M2L", (0.0, -0.008, -0.001), (3.1416, 1.5708, 0.0), (-0.37, 1.75)),
    ("M3J", "M2L", "M3L", (0.0, 0.00875, 0.0), (-1.5708, 0.0, 3.1416), (-3.14, 3.14)),
    ("M4J", "M3L", "M4L", (0.0, 0.0, -0.008), (1.5708, 0.0, -1.5708), (-1.61, 1.75)),
    ("M5J", "M4L", "M5L", (0.0, -0.0168, 0.0), (0.0, 0.0, 0.0), (-1.35, 0.95)),
    ("M6J", "M5L", "M6L", (-0.0030538, -0.0031821, 0.0), (-1.1788, -1.5708, -1.9627), None),
    ("M42J", "M4L", "M42L", (-0.0030538, -0.019982, 0.0), (-1.1788, -1.5708, -1.9627), None),
    ("X1J", "J4L", "X1L", (0.00455, -0.01975, 0.019271), (-1.5708, 0.92502, -1.5708), (-1.05, 0.35)),
    ("X2J", "X1L", "X2L", (0.0014619, -0.0047815, -0.0033), (2.8449, 1.5708, 0.0), (0.0, 1.57)),
    ("X3J", "X2L", "X3L", (0.0, 0.021, 0.0), (0.0, 0.0, 3.1416), (0.0, 1.57)),
    ("X4J", "X3L", "X4L", (0.0, -0.0086516, 0.001), (0.0, 0.0, -1.5708), (-0.35, 1.05)),
    ("X5J", "X4L", "X5L", (0.0, -0.026996, -0.00091346), (0.0, 0.0, 0.0), (-0.25, 0.46)),
    ("X6J", "X5L", "X6L", (0.017598, 0.023923, -0.0001734), (-0.18649, -1.5708, -1.5708), None),
    ("X22J", "X2L", "X22L", (-0.00205, 0.003, -0.00075), (0.0, -1.5708, 0.0), None),
    ("S1J", "J4L", "S1L", (0.00185, -0.03075, -0.042729), (-1.5708, -1.3963, -1.5708), (-0.18, 0.53)),
    ("S2J", "S1L", "S2L", (0.0, 0.005, -0.0006), (0.0, 1.5708, 0.0), (0.0, 1.57)),
    ("S3J", "S2L", "S3L", (0.0, 0.021, 0.0), (0.0, 0.0, 3.1416), (0.0, 1.57)),
    ("S4J", "S3L", "S4L", (0.0, -0.013652, 0.001), (0.0, 0.0, -1.5708), (-0.7, 2.01)),
    ("S5J", "S4L", "S5L", (0.0, -0.026996, -0.00091346), (0.0, 0.0, -0.046275), (-0.27, 0.53)),
    ("S6J", "S5L", "S6L", (0.016472, 0.024711, -0.0001734), (-0.18649, -1.5708, -1.5708), None),
    ("S32J", "S3L", "S32L", (0.00205, 0.018, -0.00075), (3.1416, -1.5708, 0.0), None),
    ("S22J", "S2L", "S22L", (-0.00205, 0.003, -0.00075), (0.0, -1.5708, 0.0), None),
    ("Z1J", "J4L", "Z1L", (0.00455, -0.03875, -0.020729), (-1.5708, 1.3439, -1.5708), (-0.18, 0.53)),
    ("Z2J", "Z1L", "Z2L", (0.0011248, -0.0048719, -0.0033), (2.9147, 1.5708, 0.0), (0.0, 1.57)),
    ("Z3J", "Z2L", "Z3L", (0.0, 0.021, 0.0), (0.0, 0.0, -3.1416), (0.0, 1.66)),
    ("Z4J", "Z3L", "Z4L", (0.0, -0.013652, 0.001), (0.0, 0.0, -1.5708), (-1.05, 2.38)),
    ("Z5J", "Z4L", "Z5L", (0.0, -0.026996, -0.00091346), (0.0, 0.0, -0.046275), (-0.27, 0.53)),
    ("Z6J", "Z5L", "Z6L", (0.016472, 0.024711, -0.0001734), (-0.18649, -1.5708, -1.5708), None),
    ("Z32J", "Z3L", "Z32L", (0.00205, 0.018, -0.00075), (1.575, -1.5708, 1.5666), None),
    ("Z22J", "Z2L", "Z22L", (-0.00205, 0.003, -0.00075), (-1.5665, -1.5708, 1.5665), None),
    ("W1J", "J4L", "W1L", (-0.00045, -0.03075, 0.0012714), (1.5708, -1.3963, 1.5708), (-0.11, 0.53)),
    ("W2J", "W1L", "W2L", (0.0, 0.005, 0.0017), (0.0, 1.5708, 0.0), (0.0, 1.61)),
    ("W3J", "W2L", "W3L", (0.0, 0.021, 0.0), (0.0, 0.0, 3.1416), (0.0, 1.57)),
    ("W4J", "W3L", "W4L", (0.0, -0.013652, 0.001), (0.0, 0.0, -1.5708), (-0.61, 1.57)),
    ("W5J", "W4L", "W5L", (0.0, -0.026996, -0.00091346), (0.0, 0.0, -0.046275), (-0.27, 0.53)),
    ("W6J", "W5L", "W6L", (0.016472, 0.024711, -0.0001734), (1.4791, -1.5708, 3.093), None),
    ("W32J", "W3L", "W32L", (0.00205, 0.018, -0.00075), (1.575, -1.5708, 1.5666), None),
    ("W22J", "W2L", "W22L", (-0.00205, 0.003, -0.00075), (0.0, -1.5708, 0.0), None),
    ("J42J", "J4L", "J42L", (0.00575, -0.0047123, -0.013251), (1.5708, -1.1345, 1.5708), None),
    ("J32J", "J3L", "J32L", (0.00575, -0.0347, -0.005015), (0.0, 1.5708, 0.0), None),
]
# left: measured link extents (min xyz, max xyz) in the link frame, metres, rounded to 0.1 mm
LINK_EXTENTS_LEFT: dict[str, tuple[Vec3, Vec3]] = {
    "base_link": ((-0.0419, -0.0438, -0.0439), (0.0509, 0.0438, 0.0414)),
    "J1L": ((-0.005, -0.048, -0.076), (0.0088, 0.005, 0.0)),
    "J2L": ((-0.0199, -0.0045, -0.0024), (0.0032, 0.0045, 0.0043)),
    "J3L": ((-0.0032, -0.0422, -0.0218), (0.0079, 0.0032, 0.0118)),
    "J4L": ((-0.0033, -0.0415, -0.0483), (0.008, 0.0033, 0.022)),
    "M1L": ((-0.0035, -0.0113, -0.0043), (0.0035, 0.0033, 0.0023)),
    "M2L": ((-0.0033, -0.0032, -0.0082), (0.0033, 0.013, 0.0055)),
    "M3L": ((-0.005, -0.0033, -0.0112), (0.005, 0.0033, -0.0)),
    "M4L": ((-0.0033, -0.02, -0.0097), (0.0054, 0.0032, 0.0098)),
    "M5L": ((-0.0263, -0.0471, -0.0173), (0.0041, 0.0032, 0.0173)),
    "X1L": ((-0.0032, -0.0084, -0.006), (0.006, 0.0032, -0.0008)),
    "X2L": ((-0.0055, -0.0032, -0.0088), (0.0032, 0.0242, 0.0088)),
    "X3L": ((-0.0033, -0.0119, -0.006), (0.0033, 0.0033, 0.004)),
    "X4L": ((-0.005, -0.0302, -0.0131), (0.0032, 0.0032, 0.0109)),
    "X5L": ((-0.0032, -0.0032, -0.0129), (0.0477, 0.0296, 0.0127)),
    "S1L": ((-0.004, -0.0033, -0.0033), (0.004, 0.0075, 0.0019)),
    "S2L": ((-0.0055, -0.0033, -0.0088), (0.0032, 0.0243, 0.0088)),
    "S3L": ((-0.0033, -0.0169, -0.0068), (0.0054, 0.0033, 0.0048)),
    "S4L": ((-0.0048, -0.0302, -0.0131), (0.0033, 0.0032, 0.0109)),
    "S5L": ((-0.0032, -0.0032, -0.0129), (0.0469, 0.0305, 0.0127)),
    "Z1L": ((-0.0034, -0.0082, -0.006), (0.0056, 0.0032, -0.0008)),
    "Z2L": ((-0.0055, -0.0033, -0.0088), (0.0032, 0.0243, 0.0088)),
    "Z3L": ((-0.0033, -0.0169, -0.0068), (0.0054, 0.0033, 0.0048)),
    "Z4L": ((-0.005, -0.0302, -0.0131), (0.0032, 0.0032, 0.0109)),
    "Z5L": ((-0.0032, -0.0032, -0.0129), (0.0469, 0.0305, 0.0127)),
    "W1L": ((-0.004, -0.0033, -0.001), (0.004, 0.0075, 0.0042)),
    "W2L": ((-0.0055, -0.0032, -0.0088), (0.0032, 0.0242, 0.0088)),
    "W3L": ((-0.0033, -0.0169, -0.0068), (0.0054, 0.0033, 0.0048)),
    "W4L": ((-0.005, -0.0302, -0.0131), (0.0032, 0.0032, 0.0109)),
    "W5L": ((-0.0032, -0.0032, -0.0129), (0.0469, 0.0305, 0.0127)),
}

# ---------------------------------------------------------------------------------------------------------------
# Authored parts.

#: palm_sensor1 (ours; no vendor link): on the palm-side (+z) face of base_link, z = outward normal,
#: x towards the fingers. (xyz, rpy) of the fixed joint base_link -> palm_sensor1.
PALM_PAD_ORIGIN: dict[str, tuple[Vec3, Vec3]] = {
    "right": ((0.0, 0.011, 0.0415), (0.0, 0.0, 0.0)),
    "left": ((0.0, 0.0, 0.0415), (0.0, 0.0, 0.0)),
}

#: Parametric pad surfaces in the pad frame (metres). A surface point for lateral arc coordinate s and
#: row parameter v in [0, 1] is
#:   y = y0 + v * length,  theta = s / ru,  x = xc + ru * sin(theta),
#:   z = z0 - ru * (1 - cos(theta)) - (y - ym)^2 / (2 rv) - drop * v^p_drop,   ym = y0 + length / 2,
#: with |s| <= half_width * (1 - taper * v^p_taper). Rows are evenly spaced in v, taxels evenly spaced in s.
#: ru / rv = 0 means flat in that direction. The numbers of the five vendor-anchored pad types were fitted once
#: (least squares, both-way nearest-point distance) to the vendor anchors' spread; the rest are chosen by hand.
#: ``rows`` lists the taxel count of every row (base to tip).
# fmt: off
PAD_SURFACES: dict[str, dict[str, object]] = {
    # thumb tip (116)
    "M6L": dict(xc=0.0, y0=0.0043, length=0.0379, half_width=0.0271, ru=0.0172, z0=0.0064, rv=0.0,
                drop=0.0071, p_drop=3.0, taper=0.57, p_taper=2.0,
                rows=(11, 11, 11, 11, 11, 10, 10, 9, 9, 8, 8, 7)),
    # thumb proximal (25)
    "M42L": dict(xc=-0.0009, y0=-0.0160, length=0.0088, half_width=0.0066, ru=0.0, z0=0.0085, rv=0.0075,
                 drop=0.0, p_drop=1.0, taper=0.0, p_taper=1.0, rows=(5, 5, 5, 5, 5)),
    # finger tips S6L/Z6L/W6L/X6L (96)
    "F6L": dict(xc=0.0, y0=-0.0006, length=0.0284, half_width=0.0219, ru=0.0140, z0=0.0074, rv=0.0,
                drop=0.0097, p_drop=2.5, taper=0.68, p_taper=1.7,
                rows=(11, 11, 11, 11, 10, 10, 9, 9, 8, 6)),
    # finger proximal S22L/Z22L/W22L/X22L (55)
    "F22L": dict(xc=0.0004, y0=0.0023, length=0.0100, half_width=0.0082, ru=0.0266, z0=0.0035, rv=0.0,
                 drop=0.0, p_drop=1.0, taper=0.0, p_taper=1.0, rows=(11, 11, 11, 11, 11)),
    # finger middle S32L/Z32L/W32L (25)
    "F32L": dict(xc=-0.00025, y0=0.0232, length=0.0068, half_width=0.0047, ru=0.0084, z0=0.0035, rv=0.0,
                 drop=0.0, p_drop=1.0, taper=0.0, p_taper=1.0, rows=(5, 5, 5, 5, 5)),
    # palm-linkage pads (no vendor anchors): sized from the parent link's pad-side face
    "J32L": dict(xc=0.0003, y0=0.0015, length=0.0260, half_width=0.0150, ru=0.0, z0=0.0015, rv=0.0,
                 drop=0.0, p_drop=1.0, taper=0.0, p_taper=1.0, rows=(9,) * 7),
    "J42L": dict(xc=0.0001, y0=0.0015, length=0.0200, half_width=0.0260, ru=0.0, z0=0.0015, rv=0.0,
                 drop=0.0, p_drop=1.0, taper=0.0, p_taper=1.0, rows=(14,) * 6),
    "palm_sensor1": dict(xc=0.0, y0=-0.0135, length=0.0270, half_width=0.0180, ru=0.0, z0=0.0005, rv=0.0,
                         drop=0.0, p_drop=1.0, taper=0.0, p_taper=1.0, rows=(9,) * 7),
}

PAD_LINKS = ("M6L", "M42L", "S6L", "S32L", "S22L", "Z6L", "Z32L", "Z22L",
             "W6L", "W32L", "W22L", "X6L", "X22L", "J42L", "J32L")
PALM_PAD = "palm_sensor1"
# fmt: on


def pad_surface_key(pad: str) -> str:
    """The PAD_SURFACES entry that describes ``pad``."""
    if pad in PAD_SURFACES:
        return pad
    if pad[0] in "SZWX" and pad[1:] in ("6L", "22L", "32L"):
        return "F" + pad[1:]
    raise KeyError(pad)


def _surface_point(p: dict[str, object], s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(..., 3) surface points for arc coordinate s and row parameter v (broadcast)."""
    f = {k: float(val) for k, val in p.items() if k != "rows"}  # type: ignore[arg-type]
    y = f["y0"] + v * f["length"]
    ym = f["y0"] + 0.5 * f["length"]
    if f["ru"] > 0:
        th = s / f["ru"]
        x = f["xc"] + f["ru"] * np.sin(th)
        z = f["z0"] - f["ru"] * (1.0 - np.cos(th))
    else:
        x = f["xc"] + s
        z = np.full_like(s, f["z0"])
    if f["rv"] > 0:
        z = z - (y - ym) ** 2 / (2.0 * f["rv"])
    z = z - f["drop"] * np.maximum(v, 0.0) ** f["p_drop"]
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def taxel_layout(pad: str) -> tuple[np.ndarray, np.ndarray]:
    """Our taxel layout for ``pad``: (N, 4, 4) ``T_pad_taxel`` (z = outward normal, x along the row) and
    (N, 2) normalised pad coordinates (u across the pad, v from base row to tip row, both in [0, 1])."""
    p = PAD_SURFACES[pad_surface_key(pad)]
    rows: tuple[int, ...] = p["rows"]  # type: ignore[assignment]
    hw, taper, pt = float(p["half_width"]), float(p["taper"]), float(p["p_taper"])  # type: ignore[arg-type]
    s_list, v_list = [], []
    for r, n in enumerate(rows):
        v = r / (len(rows) - 1)
        w = hw * (1.0 - taper * v**pt)
        s = np.linspace(-w, w, n) if n > 1 else np.zeros(1)
        s_list.append(s)
        v_list.append(np.full(n, v))
    s = np.concatenate(s_list)
    v = np.concatenate(v_list)
    pos = _surface_point(p, s, v)
    eps = 1e-6
    du = _surface_point(p, s + eps, v) - _surface_point(p, s - eps, v)
    dv = _surface_point(p, s, v + eps) - _surface_point(p, s, v - eps)
    n = np.cross(du, dv)
    n /= np.linalg.norm(n, axis=1, keepdims=True)  # du x dv: +z at the apex, outward everywhere
    x = du - (du * n).sum(1, keepdims=True) * n
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(n, x)
    T = np.tile(np.eye(4), (len(s), 1, 1))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2], T[:, :3, 3] = x, y, n, pos
    uv = np.stack([0.5 + s / (2.0 * hw), v], axis=1)
    return T, uv


def pad_box(pad: str) -> tuple[Vec3, Vec3]:
    """(centre, size) of the thin visual box of a pad, in the pad frame (at the pad's apex height)."""
    p = PAD_SURFACES[pad_surface_key(pad)]
    hw, ln = float(p["half_width"]), float(p["length"])  # type: ignore[arg-type]
    ru = float(p["ru"])  # type: ignore[arg-type]
    width = 2 * ru * math.sin(min(hw / ru, math.pi / 2)) if ru > 0 else 2 * hw
    centre = (float(p["xc"]), float(p["y0"]) + ln / 2, float(p["z0"]) - 0.0004)  # type: ignore[arg-type]
    return centre, (width, ln, 0.0008)


FINGER_RGBA = {  # fmt: skip
    "J": (0.35, 0.37, 0.40, 1.0),
    "M": (0.80, 0.45, 0.30, 1.0),
    "S": (0.30, 0.55, 0.80, 1.0),
    "Z": (0.35, 0.70, 0.45, 1.0),
    "W": (0.75, 0.65, 0.30, 1.0),
    "X": (0.60, 0.40, 0.75, 1.0),
}
BASE_RGBA = (0.55, 0.57, 0.60, 1.0)
PAD_RGBA = (0.95, 0.60, 0.20, 1.0)
DENSITY = 250.0  # kg/m^3, nominal (a printed-plastic shell with voids)
MIN_BOX = 0.001  # m: the smallest box edge


def build_urdf(side: str) -> str:
    """Our URDF text for ``side`` ("right" or "left")."""
    joints: list[JointRow] = JOINTS_RIGHT if side == "right" else JOINTS_LEFT
    extents = LINK_EXTENTS_RIGHT if side == "right" else LINK_EXTENTS_LEFT
    out = robot_header(f"robopaint_exoskeleton_glove_{side}", "assets/glove/build_glove_urdf.py")

    def body_link(name: str) -> str:
        lo, hi = extents[name]
        size = tuple(max(h - lo_, MIN_BOX) for lo_, h in zip(lo, hi, strict=True))
        centre = tuple((lo_ + h) / 2 for lo_, h in zip(lo, hi, strict=True))
        rgba = BASE_RGBA if name == "base_link" else FINGER_RGBA[name[0]]
        return box_link(name, centre, size, rgba, DENSITY)  # type: ignore[arg-type]

    def pad_link(name: str) -> str:
        centre, size = pad_box(name)
        return box_link(name, centre, size, PAD_RGBA, 50.0)

    out.append(body_link("base_link"))
    for jname, parent, child, xyz, rpy, lim in joints:
        out.append(pad_link(child) if lim is None else body_link(child))
        if lim is None:
            out.append(fixed_joint(jname, parent, child, xyz, rpy))
        else:
            out.append(revolute_joint(jname, parent, child, xyz, rpy, lim, effort=EFFORT, velocity=VELOCITY))
    xyz, rpy = PALM_PAD_ORIGIN[side]
    out.append(pad_link(PALM_PAD))
    out.append(fixed_joint("palm_sensor1_joint", "base_link", PALM_PAD, xyz, rpy))
    out.append("</robot>\n")
    return "\n".join(out)


def build_taxels() -> dict[str, np.ndarray]:
    """npz content: ``<pad>`` -> (N, 4, 4) T_pad_taxel and ``<pad>__uv`` -> (N, 2), for all 16 pads."""
    arrays: dict[str, np.ndarray] = {}
    for pad in (*PAD_LINKS, PALM_PAD):
        T, uv = taxel_layout(pad)
        arrays[pad] = T
        arrays[f"{pad}__uv"] = uv
    arrays["pad_names"] = np.array((*PAD_LINKS, PALM_PAD))
    return arrays


def main(argv: list[str] | None = None) -> int:
    out_dir = Path(argv[0]) if argv else HERE
    out_dir.mkdir(parents=True, exist_ok=True)
    taxels = build_taxels()
    for side in ("right", "left"):
        (out_dir / f"exoskeleton_glove_{side}.urdf").write_text(build_urdf(side))
        np.savez_compressed(out_dir / f"taxels_{side}.npz", **taxels)
        print(f"wrote {out_dir / f'exoskeleton_glove_{side}.urdf'} and taxels_{side}.npz")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
