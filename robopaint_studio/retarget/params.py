"""Every weight and setting of the retargeting, in one frozen, hashable, serialisable dataclass.

Units follow the project (metres, radians, newtons) except where a field says otherwise: the tactile
attenuation's ``alpha`` / ``beta`` are per millimetre / millimetres, because the paper states them in mm.

The objective these weights enter, term by term with its norms, frames and units, is documented once, at
the top of :mod:`robopaint_studio.retarget.kernels` (the norm terms take a weight times a norm, the
regularisers a weight times a squared norm). Field metadata (``unit``, ``doc``, ``range``)
lets a GUI build one slider per field: see :func:`describe`.

Choices made here (documented again on the fields):

- ``lambda_dir = 0.01``: the vendor's ``anchor_direction_cost`` (0.01 against ``anchor_position_cost`` 1.0),
  which is also the paper's balance. With positions in metres and directions as unit-vector differences, a
  1 cm tip error costs as much as a unit-vector difference of 1 (about 57 deg): position dominates and the
  direction only settles what the position leaves free (finger roll, tip pointing).
- ``alpha`` in 1/mm, ``beta`` in mm. The paper's "alpha ~ 20" cannot be per mm (a 10-90 % transition of
  0.2 mm: a step) nor per metre (a transition of 0.2 m: no effect over the mm-scale misalignments); read as
  20 per cm it is 2 per mm, a 10-90 % transition of 2.2 mm around ``beta``. Default ``alpha = 2.0`` /mm,
  ``beta = 5.0`` mm (the lower end of the paper's 5-10 mm: the robot signal is kept only where the
  alignment is good).
- Wrist: the glove's wrist is not the DexH13's, so the wrist prior pulls the robot wrist to
  ``T_world_wrist_measured @ T_offset`` (``wrist_offset_*``), not to the measured wrist. The default offset is
  model-only: ``estimate_wrist_offset(glove, dex)`` (:mod:`~robopaint_studio.retarget.keypoints`), the
  straight-finger index/middle/ring tip offset between our glove and DexH13, right hand (40.8, 22.6, 3.2) mm,
  no rotation. ``estimate_grasp_wrist_offset`` fits a rigid offset (translation and rotation) to a given
  grasp closure instead (all four fingertips, thumb included, plus the contact pairs): right hand on the
  sample's own cylindrical grasp (-4.2, -48.3, 33.9) mm, roll/pitch/yaw (-25.5, 4.4, -11.7) deg. It reaches
  the opposed thumb (with a firm prior the thumb tip is 17 mm off there, ~64 mm at the straight offset), but
  it is fitted to that one grasp, and on the sample it traded contact error for direction error, so it is a
  per-object calibration tool, not the default. Tuned on the sample episode (5 s, right hand; fingertip
  position mean (p50) / direction mean / tactile contact error mean, robot wrist vs the prior target, mean
  distance / angle)::

      setting                                        tip mm        dir deg  contact mm  wrist mm / deg
      vendor weights, no offset, tactile 1            3.67         28.4     16.6        69.7 / 23.3  (original)
      straight offset, prior 0.01/0.01, tactile 5     6.05 (2.95)  27.2     12.07       99.0 / 24.9
      straight offset, prior 0.01/0.01, tactile 10    7.89 (5.99)  27.5     10.83       96.3 / 24.6  (defaults)
      straight offset, prior 0.01/0.01, tactile 15    9.13 (7.94)  28.6     10.31       94.3 / 23.7
      straight offset, prior 30/0.3, tactile 5       18.4          19.6     10.8         3.9 /  0.9  (earlier run)
      straight offset, prior 10/0.1, tactile 10      18.68 (7.25)  20.8      9.72        8.8 /  1.9
      grasp offset, prior 0.01/0.01, tactile 5        3.90 (0.99)  35.0     12.95       50.3 / 10.8
      grasp offset, prior 0.01/0.01, tactile 10       5.71 (2.58)  34.9     11.81       55.3 / 13.1
      grasp offset, prior 0.01/0.01, tactile 15       6.65 (2.80)  35.6     10.67       57.9 / 15.8
      grasp offset, prior 0.01/0.01, tactile 20       7.59 (3.00)  36.1     10.27       60.6 / 17.3
      grasp offset, 0.01/0.01, tactile 15, dir 0.02   9.75 (7.83)  25.2     10.58       42.3 / 17.8
      grasp offset, prior 1/0.03, tactile 15          8.41 (5.34)  30.9     11.63       28.1 /  4.4
      grasp offset, prior 30/0.3, tactile 5          10.69 (3.29)  20.6     13.03        5.6 /  2.0
      grasp offset, prior 30/0.3, tactile 10         11.47 (3.63)  21.4     12.09        6.8 /  2.5

  Defaults: the straight, model-only offset with the vendor's weak wrist prior (0.01), which lets the wrist
  move to where all four fingertips can be matched, and tactile weight 10: contact error 16.6 (vendor
  weights) -> 10.8 mm for +4.2 mm mean fingertip error, direction error unchanged. The contact error's floor
  here is geometric: most in-contact glove taxels sit on the proximal pads (S22L/Z22L/W22L, ~11-12 mm each),
  whose phalanges differ in length between the two hands. The numbers are one 5 s episode with the solver of
  2026-12.
- ``force_full_scale = 1.0`` N: the per-taxel normal force mapped to F = 1. The sample episodes' taxels reach
  ~1.0-1.2 N in firm contact (sample stiffness 400 N/m, ~2.5 mm penetration), noise is ~0.004 N; with
  ``force_f0 = 0.5`` the force weight is 0.5 at 0.5 N and below 1e-4 for the noise floor.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["COUPLING_MODES", "ParamInfo", "RetargetParams", "describe", "wrist_offset_matrix"]

COUPLING_MODES: tuple[str, ...] = ("off", "soft", "hard")


def _f(default: Any, unit: str, doc: str, lo: float | None = None, hi: float | None = None) -> Any:
    return field(default=default, metadata={"unit": unit, "doc": doc, "range": (lo, hi)})


@dataclass(frozen=True)
class RetargetParams:
    """All retargeting weights and solver settings (immutable; derive variants with :meth:`replace`)."""

    # -- kinematic term (fingertip keypoints) -----------------------------------------------------------
    lambda_pos: float = _f(1.0, "1/m", "Fingertip position weight (residual in metres). Paper/vendor: 1.0.", 0.0)
    lambda_dir: float = _f(
        0.01,
        "1 (unit-vector difference)",
        "Fingertip pointing-direction weight (residual = difference of unit vectors). Vendor "
        "anchor_direction_cost 0.01 vs position 1.0: a 1 cm tip error weighs like a 57 deg direction error.",
        0.0,
    )
    # -- tactile term -------------------------------------------------------------------------------------
    tactile_weight: float = _f(
        10.0,
        "1/m",
        "Weight of L_tac (force-weighted glove-taxel to DexH13-taxel distance, metres). Vendor "
        "anchor_position_cost 1.0 (its anchors are the taxels); 10 tuned on the sample with the straight wrist "
        "offset and the weak wrist prior: contact error 12.1 -> 10.8 mm for +1.8 mm mean fingertip error "
        "against 5 (see the table in the module docstring).",
        0.0,
    )
    force_k: float = _f(20.0, "1 (per unit normalised force)", "Steepness k of the force weight. Paper: 20.", 0.0)
    force_f0: float = _f(0.5, "1 (normalised force)", "Midpoint F0 of the force weight. Paper: 0.5.", 0.0, 1.0)
    force_full_scale: float = _f(
        1.0,
        "N",
        "Per-taxel normal force mapped to normalised F = 1 (clipped above). The sample's firm contacts reach "
        "~1.0-1.2 N per taxel, its noise ~0.004 N.",
        1e-9,
    )
    # -- tactile synthesis (attenuation of the robot signal by misalignment) -----------------------------
    alpha: float = _f(
        2.0,
        "1/mm",
        "Sensitivity of the attenuation g(d) = 1/(1+exp(alpha*(d-beta))), d in mm. The paper's 20 read as "
        "per cm (per mm would be a step, per metre no effect).",
        1e-9,
    )
    beta: float = _f(5.0, "mm", "Misalignment (mm) at which the robot signal is halved. Paper: 5-10 mm.", 0.0)
    tactile_gain: float = _f(1.0, "1", "Gain (the paper's gamma) applied to the synthesised robot tactile signal.", 0.0)
    # -- regularisers -------------------------------------------------------------------------------------
    smoothness: float = _f(
        0.01,
        "1/rad, 1/m",
        "Temporal smoothness to frame t-1 (joint change in rad, wrist change in m / rad). Vendor consistent_cost 0.01.",
        0.0,
    )
    wrist_prior_pos: float = _f(
        0.01,
        "1/m",
        "Keeps the robot wrist near the prior target T_world_wrist_measured @ T_offset (squared distance, "
        "metres). Vendor wrist_cost 0.01: weak, the fingertips and contacts place the wrist (~58 mm / 16 deg "
        "from the grasp-offset target on the sample). 30 holds it within ~6 mm of the target, where every "
        "fingertip is reachable but the direction-poor fit costs tip and contact error (see the table above).",
        0.0,
    )
    wrist_prior_rot: float = _f(
        0.01,
        "1/rad",
        "Keeps the robot wrist near the prior target's orientation (squared angle, radians). Vendor wrist_cost "
        "0.01 (the default); 0.3 holds it within ~2 deg of the target on the sample.",
        0.0,
    )
    # -- penetration ----------------------------------------------------------------------------------------
    penetration_weight: float = _f(
        1000.0,
        "1/m^2",
        "Weight of L_pen: the squared depth (m) of the DexH13's collision surface inside the episode's objects "
        "(their meshes' convex pieces at the recorded pose); 0 = off. Without it the sample's thumb went 28 mm "
        "into the bottle and the physics check's bottle was pushed out of the grasp.",
        0.0,
    )
    penetration_margin: float = _f(
        0.0,
        "m",
        "Clearance kept between the hand's collision surface and the objects (0: touching is free). A small "
        "margin keeps the replayed hand from starting inside an object.",
    )
    # glove wrist -> robot wrist offset T_gloveWrist_robotWrist: the wrist prior's target is
    # T_world_wrist_measured @ T_offset. Right-hand wrist frame; the left hand uses its mirror image (see
    # :meth:`RetargetParams.T_wrist_offset`). Defaults: ``estimate_grasp_wrist_offset(glove, dex)`` of our right
    # glove and DexH13 models (keypoints.py; ``offset_xyz_rpy`` of it), rounded to 0.1 mm / 0.001 rad:
    # (-4.2, -48.3, 33.9) mm, roll/pitch/yaw (-0.445, 0.077, -0.204) rad. Left models: (4.0, 50.4, 36.4) mm,
    # (0.447, 0.059, 0.161) rad, the mirror image within 8 mm / 3 deg. The straight-finger estimate
    # (``estimate_wrist_offset``, thumb left out) was (40.8, 22.6, 3.2) mm, no rotation.
    wrist_offset_x: float = _f(
        0.0408,
        "m",
        "x of the fixed glove-wrist -> robot-wrist offset, in the measured wrist frame (right hand; the left "
        "hand mirrors y, roll, yaw). The wrist prior pulls the robot wrist to T_world_wrist @ T_offset. "
        "Default: estimate_wrist_offset of our models (straight fingers, index/middle/ring), rounded to "
        "0.1 mm; estimate_grasp_wrist_offset calibrates one to a recorded grasp.",
    )
    wrist_offset_y: float = _f(
        0.0226, "m", "y of the glove-wrist -> robot-wrist offset (wrist frame, right hand). See wrist_offset_x."
    )
    wrist_offset_z: float = _f(
        0.0032, "m", "z of the glove-wrist -> robot-wrist offset (wrist frame, right hand). See wrist_offset_x."
    )
    wrist_offset_roll: float = _f(
        0.0,
        "rad",
        "Rotation of the offset about the wrist x axis (R = Rz(yaw) Ry(pitch) Rx(roll)). Default 0: the straight "
        "fingers of our two models point within 0.5 deg of each other. See wrist_offset_x.",
    )
    wrist_offset_pitch: float = _f(0.0, "rad", "Rotation of the offset about the wrist y axis. See wrist_offset_roll.")
    wrist_offset_yaw: float = _f(0.0, "rad", "Rotation of the offset about the wrist z axis. See wrist_offset_roll.")
    coupling: float = _f(
        0.0,
        "1/rad",
        "Weight of the soft joint_3 = c(joint_2) linkage residual (rad); 0 = off. Used when coupling_mode is 'soft'.",
        0.0,
    )
    coupling_mode: str = _f(
        "off",
        "",
        "'off': the 16 joints are free; 'soft': a residual weighted by `coupling`; 'hard': joint_3 is "
        "eliminated and driven by joint_2 through the vendor's linkage.",
    )
    # -- solver -------------------------------------------------------------------------------------------
    iterations: int = _f(50, "", "Maximum solver iterations per frame. Vendor max_iterations 50.", 1)
    tolerance: float = _f(1e-5, "1 (rad / m)", "Stop when the norm of the solver's update falls below this.", 0.0)
    damping: float = _f(1e-3, "1", "Levenberg-Marquardt damping added to the normal equations' diagonal.", 0.0)
    # -- input --------------------------------------------------------------------------------------------
    hand_scale: float = _f(
        1.0,
        "1",
        "Scale applied to the glove keypoints and taxels about the wrist origin before retargeting "
        "(p' = p_wrist + s (p - p_wrist)); >1 enlarges the human hand towards the larger DexH13. Default 1.0: "
        "measured wrist-to-fingertip distances with straight fingers are glove 243/246/236/185 mm vs DexH13 "
        "236/234/236/185 mm (index/middle/ring/thumb, ratio 0.98), so the glove model needs no scaling; the "
        "hands differ by an offset of the fingers in the wrist frame (~41 mm along x, ~23 mm along y), "
        "which a scale cannot absorb. Vendor src_hand_scale / tgt_hand_scale (1.0).",
        1e-6,
    )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            _check_type(f.name, f.type, value, coerce_ok=True)
            if str(f.type) == "float" and not isinstance(value, float):
                value = float(value)
                object.__setattr__(self, f.name, value)  # ints given for float fields: hash-stable floats
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"{f.name} must be finite, got {value!r}")
            lo, hi = f.metadata.get("range", (None, None))
            if lo is not None and value < lo:
                raise ValueError(f"{f.name} must be >= {lo}, got {value!r}")
            if hi is not None and value > hi:
                raise ValueError(f"{f.name} must be <= {hi}, got {value!r}")
        if self.coupling_mode not in COUPLING_MODES:
            raise ValueError(f"coupling_mode must be one of {', '.join(COUPLING_MODES)}, got {self.coupling_mode!r}")

    # ------------------------------------------------------------------------------------------------
    @property
    def coupling_active(self) -> bool:
        """Whether the linkage is imposed: 'hard', or 'soft' with a positive weight."""
        return self.coupling_mode == "hard" or (self.coupling_mode == "soft" and self.coupling > 0.0)

    @property
    def has_wrist_offset(self) -> bool:
        """Whether the glove-wrist -> robot-wrist offset is not the identity."""
        return any(getattr(self, f"wrist_offset_{a}") != 0.0 for a in _OFFSET_AXES)

    def T_wrist_offset(self, side: str = "right") -> np.ndarray:
        """``T_gloveWrist_robotWrist`` (4, 4) of ``side``: translation (x, y, z), rotation Rz(yaw) Ry(pitch)
        Rx(roll). The fields are in the right hand's wrist frame; the left hand is its mirror image about the
        wrist x-z plane (y, roll and yaw change sign), as the left models mirror the right ones."""
        return wrist_offset_matrix(
            (self.wrist_offset_x, self.wrist_offset_y, self.wrist_offset_z),
            (self.wrist_offset_roll, self.wrist_offset_pitch, self.wrist_offset_yaw),
            side,
        )

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def to_dict(self) -> dict[str, Any]:
        """``{field: value}`` (plain floats, ints and strings), in field order."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RetargetParams:
        """Build from a (possibly partial) mapping; missing fields keep their defaults.

        Raises ``ValueError`` naming unknown keys (and listing the valid ones) or a value of the wrong type.
        Ints are accepted for float fields; bools never count as numbers.
        """
        valid = cls.field_names()
        unknown = sorted(set(d) - set(valid))
        if unknown:
            raise ValueError(f"unknown retarget parameter(s) {', '.join(unknown)}; valid: {', '.join(valid)}")
        return cls(**dict(d))

    def replace(self, **kw: Any) -> RetargetParams:
        """A copy with the given fields changed (same checks as :meth:`from_dict`)."""
        d = self.to_dict()
        unknown = sorted(set(kw) - set(d))
        if unknown:
            raise ValueError(f"unknown retarget parameter(s) {', '.join(unknown)}; valid: {', '.join(d)}")
        d.update(kw)
        return RetargetParams.from_dict(d)

    def with_overrides(self, items: Iterable[str]) -> RetargetParams:
        """Apply CLI ``--set key=value`` strings; values are parsed by the field's type (float, int, bool, str)."""
        types = {f.name: f.type for f in dataclasses.fields(self)}
        kw: dict[str, Any] = {}
        for item in items:
            key, sep, raw = str(item).partition("=")
            key, raw = key.strip(), raw.strip()
            if not sep or not key:
                raise ValueError(f"--set expects key=value, got {item!r}")
            if key not in types:
                raise ValueError(f"unknown retarget parameter {key!r}; valid: {', '.join(types)}")
            kw[key] = _parse(key, types[key], raw)
        return self.replace(**kw)

    def canonical_json(self) -> str:
        """The values as compact JSON with sorted keys (floats by ``repr``): the input of :meth:`hash`."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)

    def hash(self) -> str:
        """A stable 16-hex-digit digest of the values (same values -> same hash in any process or run)."""
        return hashlib.sha256(self.canonical_json().encode("utf-8")).hexdigest()[:16]


_OFFSET_AXES = ("x", "y", "z", "roll", "pitch", "yaw")


def wrist_offset_matrix(
    xyz: Iterable[float], rpy: Iterable[float] = (0.0, 0.0, 0.0), side: str = "right"
) -> np.ndarray:
    """(4, 4) offset from a translation (m) and roll/pitch/yaw (rad, R = Rz Ry Rx) given in the right hand's
    wrist frame; ``side == "left"`` mirrors it about the x-z plane (M T M, M = diag(1, -1, 1))."""
    x, y, z = (float(v) for v in xyz)
    r, p, w = (float(v) for v in rpy)
    cr, sr, cp, sp, cw, sw = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(w), math.sin(w)
    T = np.eye(4)
    T[:3, :3] = [
        [cw * cp, cw * sp * sr - sw * cr, cw * sp * cr + sw * sr],
        [sw * cp, sw * sp * sr + cw * cr, sw * sp * cr - cw * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = (x, y, z)
    if side == "left":
        M = np.diag([1.0, -1.0, 1.0, 1.0])
        T = M @ T @ M
    return T


# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ParamInfo:
    """One field, for GUIs and docs: ``range`` = (min, max), None where open."""

    name: str
    type: str
    default: Any
    unit: str
    doc: str
    range: tuple[float | None, float | None]


def describe() -> list[ParamInfo]:
    """Every :class:`RetargetParams` field with its type, default, unit, doc and allowed range."""
    return [
        ParamInfo(f.name, str(f.type), f.default, f.metadata["unit"], f.metadata["doc"], f.metadata["range"])
        for f in dataclasses.fields(RetargetParams)
    ]


_TYPE_NAMES = {"float": "a number", "int": "an integer", "bool": "true/false", "str": "a string"}


def _check_type(name: str, type_name: Any, value: Any, *, coerce_ok: bool = False) -> None:
    t = str(type_name)
    ok = {
        "float": (isinstance(value, float) or (coerce_ok and isinstance(value, int))) and not isinstance(value, bool),
        "int": isinstance(value, int) and not isinstance(value, bool),
        "bool": isinstance(value, bool),
        "str": isinstance(value, str),
    }.get(t, True)
    if not ok:
        raise ValueError(f"{name} must be {_TYPE_NAMES.get(t, t)}, got {type(value).__name__} {value!r}")


def _parse(name: str, type_name: Any, raw: str) -> Any:
    t = str(type_name)
    try:
        if t == "float":
            return float(raw)
        if t == "int":
            return int(raw)
    except ValueError:
        raise ValueError(f"{name} must be {_TYPE_NAMES[t]}, got {raw!r}") from None
    if t == "bool":
        low = raw.lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"{name} must be true/false, got {raw!r}")
    if len(raw) >= 2 and raw[0] == raw[-1] and raw[0] in "'\"":
        raw = raw[1:-1]
    return raw
