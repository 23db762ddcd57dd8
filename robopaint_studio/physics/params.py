"""How an object is simulated and what counts as success: :class:`PhysicsParams`, read from a preset's
``[physics]`` table (any field below; missing fields keep these defaults).

The defaults are for a hand-sized household object (a filled 0.5 l bottle is about 0.35 kg with its water; an
empty cup 0.1-0.2 kg): 0.2 kg, rubber-on-plastic friction 1.0. Inertia is MuJoCo's, from the object's convex
pieces at the uniform density that gives ``object_mass_kg``. The hand's finger gains are those of a small
position-controlled hand (about 1 N at a fingertip 5 cm from the joint per 0.1 rad of error); the wrist follows
its target through a weld with time constant ``wrist_timeconst_s`` (stiff, but finite: a table or the object
can push it back).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from ..retarget import list_presets, load_preset_physics
from .errors import PhysicsInputError

__all__ = ["PhysicsParams", "physics_params_for_preset"]


@dataclass(frozen=True)
class PhysicsParams:
    """Simulation and success-rule parameters (SI units: kg, m, s, rad; tolerances in mm and degrees)."""

    #: mass of the simulated object (kg)
    object_mass_kg: float = 0.2
    #: sliding friction coefficient of object contacts (MuJoCo's, the larger of the pair is used)
    friction: float = 1.0
    #: torsional friction (m): resists spinning about the contact normal (condim 4), what a pinch relies on
    torsional_friction: float = 0.01
    #: finger position-actuator gain (N m / rad) and its torque limit (N m)
    finger_kp: float = 2.0
    finger_max_torque: float = 1.0
    #: finger joint damping (N m s / rad) and armature (kg m^2): keep the light phalanges stable at this step
    finger_damping: float = 0.05
    finger_armature: float = 1e-4
    #: the wrist weld's time constant (s) and damping ratio
    wrist_timeconst_s: float = 0.01
    wrist_dampratio: float = 1.0
    #: MuJoCo's step (s); each observation frame is split into ceil(frame period / timestep) steps
    timestep_s: float = 0.004
    #: success: the object's deviation from the recorded pose during the manipulation (95th percentile) ...
    follow_pos_mm: float = 30.0
    follow_rot_deg: float = 30.0
    #: ... and at the last recorded frame
    final_pos_mm: float = 30.0
    #: a drop: deviation over this with no hand contact
    drop_pos_mm: float = 60.0
    #: the recorded object counts as manipulated once it is this far from where it started (mm)
    moved_mm: float = 20.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
                raise ValueError(f"{f.name} must be a finite number, got {value!r}")
            if value < 0 or (value == 0 and f.name in _POSITIVE):
                raise ValueError(f"{f.name} must be {'> 0' if f.name in _POSITIVE else '>= 0'}, got {value!r}")

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> PhysicsParams:
        """From a ``[physics]`` table; ``ValueError`` naming an unknown or bad key."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        return cls(**{k: float(v) if isinstance(v, int) and not isinstance(v, bool) else v for k, v in values.items()})

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    def hash(self) -> str:
        """12 hex digits of the parameters (what a stored physics result was computed with)."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:12]


_POSITIVE = {"object_mass_kg", "finger_kp", "finger_max_torque", "wrist_timeconst_s", "timestep_s"}


def physics_params_for_preset(name: str, *, unknown_ok: bool = False) -> PhysicsParams:
    """The :class:`PhysicsParams` of preset ``name`` (its ``[physics]`` table over the defaults).
    :class:`PhysicsInputError` naming the file when the table is bad, or when the preset does not exist unless
    ``unknown_ok`` (then the defaults: a retargeting made with "custom" or "approved values" names no preset
    file)."""
    if unknown_ok and name not in {p.name for p in list_presets()}:
        return PhysicsParams()
    try:
        table, path = load_preset_physics(name)
    except (KeyError, ValueError) as exc:
        raise PhysicsInputError(str(exc.args[0]) if exc.args else str(exc)) from None
    try:
        return PhysicsParams.from_dict(table)
    except (TypeError, ValueError) as exc:
        raise PhysicsInputError(f"{path}: [physics] {exc}") from None
