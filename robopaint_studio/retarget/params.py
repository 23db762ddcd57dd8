"""Every weight and setting of the retargeting, in one frozen, hashable, serialisable dataclass.

Units follow the project (metres, radians, newtons) except where a field says otherwise: the tactile
attenuation's ``alpha`` / ``beta`` are per millimetre / millimetres, because the paper states them in mm.

Objective (per frame, see issue 3)::

    L = lambda_pos * L_pos + lambda_dir * L_dir            fingertip keypoints (L_kin)
      + tactile_weight * 1/M sum_j w_j |g_j - NN_Dex(g_j)|   (L_tac, w_j = sigmoid(force_k * (F_j - force_f0)))
      + wrist_prior_pos * |p_wrist - p_wrist_measured| + wrist_prior_rot * angle(R_wrist, R_measured)
      + smoothness * |x_t - x_{t-1}|  + coupling * |q3 - c(q2)|   (coupling_mode "soft")

Each weight multiplies its residual's norm in the units stated on the field; a least-squares solver that
squares residuals applies them to the squared norms (equivalently scales residuals by sqrt(weight)), which
keeps the relative balance of terms at the operating point. Field metadata (``unit``, ``doc``, ``range``)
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

__all__ = ["COUPLING_MODES", "ParamInfo", "RetargetParams", "describe"]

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
        1.0,
        "1/m",
        "Weight of L_tac (force-weighted glove-taxel to DexH13-taxel distance, metres). Vendor "
        "anchor_position_cost 1.0 (its anchors are the taxels).",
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
        0.01, "1/m", "Keeps the floating wrist near the measured wrist position (metres). Vendor wrist_cost 0.01.", 0.0
    )
    wrist_prior_rot: float = _f(
        0.01, "1/rad", "Keeps the floating wrist near the measured orientation (radians). Vendor wrist_cost 0.01.", 0.0
    )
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
