"""The choreography of a sample episode: a right hand pours from a bottle, the left hand rests on the table.

:class:`SampleScript` is a smooth continuous-time function ``state_at(t_s) -> SceneState`` (the episode writer
samples it at each camera's clock and at the observation clock). Poses are ``T_world_x`` in the DF-2 world
frame (the ``RGBD_0`` colour optical frame); the script is authored in the rig's room frame (z up).

The grasp is physically consistent: at build time the fingers of the right glove are closed until their pads'
taxels reach the bottle surface (:func:`~.grasp.design_grasp`), and from the moment the hand closes until it
releases, the bottle moves rigidly with the wrist:
``T_world_obj = T_world_wrist(t) @ T_wrist_obj_grasp``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from robopaint_studio.geometry import invert_transform, make_transform
from robopaint_studio.models.frames import T_WRIST_BASE
from robopaint_studio.models.glove import GloveModel
from robopaint_studio.models.objects import RevolvedShape, bottle_shape, cup_shape
from robopaint_studio.paths import ASSETS_DIR
from robopaint_studio.sample.grasp import design_grasp
from robopaint_studio.sample.rig import TABLE_TOP_Z, Rig

__all__ = ["OBJECTS_DIR", "STANDOFF", "ObjectSpec", "SampleScript", "SceneState", "sample_objects"]

OBJECTS_DIR = ASSETS_DIR / "objects"

#: Stand-off of the palm from the grasp pose along the palm normal at the end of the approach (metres).
STANDOFF = 0.008


@dataclass(frozen=True)
class ObjectSpec:
    name: str
    obj_id: int
    #: Mesh in assets/objects (OBJ, metres, origin at the base centre, z up).
    mesh_path: Path
    #: (diameter, height) in metres.
    size: tuple[float, float]
    shape: RevolvedShape
    rgba: tuple[float, float, float, float]


@dataclass
class SceneState:
    t_s: float
    joints_right: np.ndarray
    joints_left: np.ndarray
    T_world_wrist_right: np.ndarray
    T_world_wrist_left: np.ndarray
    T_world_obj: dict[str, np.ndarray]
    obj_valid: dict[str, bool]
    grasp: float
    #: Phase label (for debugging and captions).
    phase: str = ""
    extras: dict = field(default_factory=dict)

    @property
    def T_world_base_right(self) -> np.ndarray:
        return self.T_world_wrist_right @ T_WRIST_BASE

    @property
    def T_world_base_left(self) -> np.ndarray:
        return self.T_world_wrist_left @ T_WRIST_BASE


def sample_objects() -> list[ObjectSpec]:
    """The bottle and the cup (meshes written to assets/objects/ if missing)."""
    bottle, cup = bottle_shape(), cup_shape()
    specs = [
        ObjectSpec("bottle", 1, OBJECTS_DIR / "bottle.obj", (2 * bottle.radius, bottle.height), bottle,
                   (0.15, 0.55, 0.35, 1.0)),
        ObjectSpec("cup", 2, OBJECTS_DIR / "cup.obj", (2 * cup.radius, cup.height), cup, (0.85, 0.45, 0.2, 1.0)),
    ]
    for s in specs:
        if not s.mesh_path.exists():
            s.mesh_path.parent.mkdir(parents=True, exist_ok=True)
            s.shape.write_obj(s.mesh_path)
    return specs


# ---------------------------------------------------------------------------------------------------- motion
def _smooth(u: float) -> float:
    """Minimum-jerk 0 -> 1 on [0, 1] (clamped)."""
    u = min(max(u, 0.0), 1.0)
    return u * u * u * (10 - 15 * u + 6 * u * u)


def _interp_pose(Ta: np.ndarray, Tb: np.ndarray, s: float) -> np.ndarray:
    rots = Rotation.from_matrix(np.stack([Ta[:3, :3], Tb[:3, :3]]))
    R = Slerp([0.0, 1.0], rots)([s]).as_matrix()[0]
    return make_transform(R, (1 - s) * Ta[:3, 3] + s * Tb[:3, 3])


def _rot(axis, angle: float) -> np.ndarray:
    return Rotation.from_rotvec(np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis) * angle).as_matrix()


class SampleScript:
    """Right hand: reach, grasp the bottle, lift, pour into the cup, put back, release, withdraw.
    Left hand: resting on the table with small motions. Deterministic per ``seed``."""

    #: Phase boundaries as fractions of the duration.
    _PHASES = (
        ("rest", 0.0), ("reach", 0.08), ("approach", 0.22), ("close", 0.30), ("lift", 0.38),
        ("pour", 0.50), ("return", 0.68), ("place", 0.76), ("release", 0.84), ("withdraw", 0.90),
        ("end", 1.0),
    )

    def __init__(self, *, seed: int, duration_s: float, rig: Rig) -> None:
        if duration_s <= 1.0:
            raise ValueError("duration_s must exceed 1 s")
        self.seed = seed
        self.duration_s = float(duration_s)
        self.rig = rig
        self.objects = sample_objects()
        self._model_right = GloveModel.load(side="right")
        self._model_left = GloveModel.load(side="left")
        self.q_open, self.q_grasp, self.T_base_obj_grasp = design_grasp("right")
        self.T_wrist_obj_grasp = T_WRIST_BASE @ self.T_base_obj_grasp
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0xB0771E]))
        T_world_room = rig.T_world_room

        # Phase times (seeded jitter of the inner boundaries).
        fr = np.array([p[1] for p in self._PHASES])
        fr[1:-1] += rng.uniform(-0.012, 0.012, size=len(fr) - 2)
        self._t = {name: f * self.duration_s for (name, _), f in zip(self._PHASES, fr, strict=True)}
        self._names = [p[0] for p in self._PHASES]

        # Object placement on the table (room frame).
        bottle_xy = np.array([0.06, -0.02]) + rng.uniform(-0.03, 0.03, size=2)
        cup_xy = np.array([-0.14, 0.06]) + rng.uniform(-0.02, 0.02, size=2)
        yaw_b = rng.uniform(-np.pi, np.pi)
        self._T_room_bottle0 = make_transform(_rot([0, 0, 1], yaw_b), np.array([*bottle_xy, TABLE_TOP_Z]))
        self._T_room_cup = make_transform(_rot([0, 0, 1], rng.uniform(-np.pi, np.pi)), np.array([*cup_xy, TABLE_TOP_Z]))
        self._T_world_room = T_world_room

        # Grasp: wrist pose in room such that the bottle (at its table pose) sits in the hand; the hand comes
        # from the person's side (-y), fingers pointing forward-left, yawed per seed.
        T_obj_wrist = invert_transform(self.T_wrist_obj_grasp)
        # Orient the hand about the bottle axis: rotate the grasp about the object's z so the fingers point
        # roughly along room +y (forward) with a seeded yaw.
        fingers_obj = (T_obj_wrist @ T_WRIST_BASE)[:3, 0]
        base_yaw = np.arctan2(fingers_obj[1], fingers_obj[0])
        want = np.deg2rad(100.0 + rng.uniform(-10, 10))
        R_fix = make_transform(_rot([0, 0, 1], want - base_yaw))
        # T_room_wrist at grasp = T_room_bottle0_unyawed @ R_fix @ T_obj_wrist; keep bottle yaw independent.
        T_room_bottle_noyaw = make_transform(translation=self._T_room_bottle0[:3, 3])
        self._T_room_wrist_grasp = T_room_bottle_noyaw @ R_fix @ T_obj_wrist
        self._T_obj_wrist_grasp = invert_transform(self._T_room_bottle0) @ self._T_room_wrist_grasp
        self.T_wrist_obj_grasp = invert_transform(self._T_obj_wrist_grasp)
        self.T_base_obj_grasp = invert_transform(T_WRIST_BASE) @ self.T_wrist_obj_grasp

        palm_normal = self._T_room_wrist_grasp[:3, :3] @ T_WRIST_BASE[:3, 2]
        fingers = self._T_room_wrist_grasp[:3, :3] @ T_WRIST_BASE[:3, 0]
        self._T_room_wrist_standoff = self._T_room_wrist_grasp.copy()
        self._T_room_wrist_standoff[:3, 3] -= STANDOFF * palm_normal
        self._T_room_wrist_pre = self._T_room_wrist_grasp.copy()
        self._T_room_wrist_pre[:3, 3] += -0.09 * palm_normal - 0.05 * fingers + [0, 0, 0.03]
        # Resting pose of the right hand before the reach: near the person, above the table, palm down-ish.
        rest = self._T_room_wrist_grasp.copy()
        rest[:3, :3] = _rot([1, 0, 0], 0.25) @ _rot(fingers, -0.9) @ rest[:3, :3]
        rest[:3, 3] = [0.28 + rng.uniform(-0.03, 0.03), -0.33, TABLE_TOP_Z + 0.11]
        self._T_room_wrist_rest = rest

        # Bottle key poses while held (room): lifted, pouring above the cup, back down.
        lift_h = 0.12 + rng.uniform(-0.02, 0.02)
        self._T_room_bottle_lift = self._T_room_bottle0.copy()
        self._T_room_bottle_lift[2, 3] += lift_h
        to_cup = np.array([*(cup_xy - bottle_xy), 0.0])
        to_cup /= np.linalg.norm(to_cup)
        tilt_axis = np.cross([0.0, 0.0, 1.0], to_cup)
        pour_angle = np.deg2rad(95.0 + rng.uniform(-10, 10))
        pour = make_transform(_rot(tilt_axis, pour_angle))
        # Pivot about the grip point, then move the grip so the mouth sits above the cup rim.
        grip_local = np.array([0.0, 0.0, 0.085])
        T_pour = self._T_room_bottle_lift.copy()
        T_pour[:3, :3] = pour[:3, :3] @ self._T_room_bottle_lift[:3, :3]
        mouth = T_pour[:3, :3] @ np.array([0.0, 0.0, bottle_shape().height])
        grip = T_pour[:3, :3] @ grip_local
        cup_top = np.array([*cup_xy, TABLE_TOP_Z + cup_shape().height + 0.05])
        T_pour[:3, 3] = cup_top - (mouth - grip) - grip - 0.025 * to_cup
        self._T_room_bottle_pour = T_pour
        place_xy = bottle_xy + rng.uniform(-0.02, 0.02, size=2)
        self._T_room_bottle_place = make_transform(self._T_room_bottle0[:3, :3], np.array([*place_xy, TABLE_TOP_Z]))
        self._T_room_bottle_place_above = self._T_room_bottle_place.copy()
        self._T_room_bottle_place_above[2, 3] += 0.04
        self._T_room_wrist_after = self._T_room_bottle_place @ self._T_obj_wrist_grasp
        self._T_room_wrist_after_standoff = self._T_room_wrist_after.copy()
        self._T_room_wrist_after_standoff[:3, 3] -= STANDOFF * (self._T_room_wrist_after[:3, :3] @ T_WRIST_BASE[:3, 2])
        withdraw = self._T_room_wrist_after.copy()  # (moved back along the palm normal below)
        pn = withdraw[:3, :3] @ T_WRIST_BASE[:3, 2]
        withdraw[:3, 3] += -0.12 * pn + [0, -0.08, 0.06]
        self._T_room_wrist_withdraw = withdraw

        # Bottle tracking lost for 0.2 s during the lift.
        t_l0, t_l1 = self._t["lift"], self._t["pour"]
        mid = t_l0 + (t_l1 - t_l0) * (0.5 + rng.uniform(-0.1, 0.1))
        self._invalid = (mid - 0.1, mid + 0.1)

        # Left hand: flat on the table, palm down, fingers forward, resting left of the workspace.
        self._left_q0, self._T_room_wrist_left0 = self._left_rest(rng)
        self._phase_left = rng.uniform(0, 2 * np.pi, size=8)
        self._tremor_phase = rng.uniform(0, 2 * np.pi, size=29)

    # -------------------------------------------------------------------------------------------- left hand
    def _left_rest(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        model = self._model_left
        q = np.zeros(29)
        names = list(model.joint_names)
        for prefix in "SZWX":
            q[names.index(f"{prefix}2J")] = 0.12
        q[names.index("M2J")] = 0.3
        q = np.clip(q, model.lower, model.upper)
        tp = model.taxel_positions(q)
        palm_z = float(tp[:, 2].max())
        # Base: fingers (x) forward = room +y, palm normal (z) = room -z (down); y = z cross x.
        x = np.array([0.0, 1.0, 0.0])
        z = np.array([0.0, 0.0, -1.0])
        R = np.stack([x, np.cross(z, x), z], axis=1)
        R = _rot([0, 0, 1], rng.uniform(-0.25, 0.1)) @ R
        # Lowest taxel (max z in base = furthest along palm normal) touches the table top.
        pos = np.array([-0.36 + rng.uniform(-0.03, 0.03), -0.30 + rng.uniform(-0.03, 0.03),
                        TABLE_TOP_Z + palm_z + 0.0005])
        T_room_base = make_transform(R, pos)
        return q, T_room_base @ invert_transform(T_WRIST_BASE)

    # -------------------------------------------------------------------------------------------- timeline
    def phase_at(self, t_s: float) -> tuple[str, float]:
        """(phase name, progress in [0, 1]) at time t."""
        t = min(max(t_s, 0.0), self.duration_s)
        for i in range(len(self._names) - 1):
            a, b = self._t[self._names[i]], self._t[self._names[i + 1]]
            if t < b or i == len(self._names) - 2:
                return self._names[i], (t - a) / max(b - a, 1e-9)
        return "end", 1.0

    def _right(self, phase: str, u: float) -> tuple[np.ndarray, float, bool]:
        """(T_room_wrist, grasp in [0, 1], attached) for the right hand."""
        s = _smooth(u)
        held = lambda T_room_obj: T_room_obj @ self._T_obj_wrist_grasp  # noqa: E731
        if phase == "rest":
            return self._T_room_wrist_rest, 0.0, False
        if phase == "reach":
            return _interp_pose(self._T_room_wrist_rest, self._T_room_wrist_pre, s), 0.0, False
        if phase == "approach":
            return _interp_pose(self._T_room_wrist_pre, self._T_room_wrist_standoff, s), 0.0, False
        if phase == "close":
            # The palm closes the last few millimetres while the fingers close; the bottle stays put.
            T = _interp_pose(self._T_room_wrist_standoff, self._T_room_wrist_grasp, _smooth(u / 0.6))
            return T, s, False
        if phase == "lift":
            return held(_interp_pose(self._T_room_bottle0, self._T_room_bottle_lift, s)), 1.0, True
        if phase == "pour":
            # Move over, tilt, hold, come back upright: a tilt profile peaking in the middle.
            if u < 0.45:
                T = _interp_pose(self._T_room_bottle_lift, self._T_room_bottle_pour, _smooth(u / 0.45))
            elif u < 0.6:
                T = self._T_room_bottle_pour
            else:
                T = _interp_pose(self._T_room_bottle_pour, self._T_room_bottle_lift, _smooth((u - 0.6) / 0.4))
            return held(T), 1.0, True
        if phase == "return":
            return held(_interp_pose(self._T_room_bottle_lift, self._T_room_bottle_place_above, s)), 1.0, True
        if phase == "place":
            return held(_interp_pose(self._T_room_bottle_place_above, self._T_room_bottle_place, s)), 1.0, True
        if phase == "release":
            T = _interp_pose(self._T_room_wrist_after, self._T_room_wrist_after_standoff, _smooth((u - 0.4) / 0.6))
            return T, 1.0 - s, False
        return _interp_pose(self._T_room_wrist_after_standoff, self._T_room_wrist_withdraw, s), 0.0, False

    def state_at(self, t_s: float) -> SceneState:
        t = float(t_s)
        phase, u = self.phase_at(t)
        T_room_wrist, grasp, attached = self._right(phase, u)
        model = self._model_right
        # Fingers: open -> designed grasp. A small tremor while the hand is free (none while holding).
        q = self.q_open + grasp * (self.q_grasp - self.q_open)
        free = 1.0 - grasp
        q = q + free * 0.02 * np.sin(2 * np.pi * 0.7 * t + self._tremor_phase)
        q = np.clip(q, model.lower, model.upper)

        if phase in ("rest", "reach", "approach", "close"):
            T_room_bottle = self._T_room_bottle0
        elif attached:
            T_room_bottle = T_room_wrist @ self.T_wrist_obj_grasp
        else:
            T_room_bottle = self._T_room_bottle_place

        # Left hand: slow small drift and a finger tap.
        pl = self._phase_left
        T_left = self._T_room_wrist_left0.copy()
        T_left[:3, 3] += [0.006 * np.sin(0.4 * t + pl[0]), 0.008 * np.sin(0.3 * t + pl[1]), 0.0]
        T_left[:3, :3] = _rot([0, 0, 1], 0.03 * np.sin(0.35 * t + pl[2])) @ T_left[:3, :3]
        ql = self._left_q0.copy()
        names = self._model_left.joint_names
        tap = 0.5 * (1 - np.cos(2 * np.pi * 0.5 * t + pl[3]))
        ql[names.index("S2J")] += 0.15 * tap
        ql[names.index("S3J")] += 0.1 * tap
        ql[names.index("M2J")] += 0.05 * np.sin(0.6 * t + pl[4])
        # Lift the base by the tap's geometric effect only through flexion (palm stays down).
        ql = np.clip(ql, self._model_left.lower, self._model_left.upper)

        W = self._T_world_room
        a, b = self._invalid
        return SceneState(
            t_s=t,
            joints_right=q,
            joints_left=ql,
            T_world_wrist_right=W @ T_room_wrist,
            T_world_wrist_left=W @ T_left,
            T_world_obj={"bottle": W @ T_room_bottle, "cup": W @ self._T_room_cup},
            obj_valid={"bottle": not (a <= t < b), "cup": True},
            grasp=float(grasp),
            phase=phase,
        )

    def tactile(self, state: SceneState, *, noise_key: int | None = None
                ) -> dict[str, tuple[dict[str, np.ndarray], dict[str, np.ndarray]]]:
        """``{"right"|"left": (forces, headers)}`` of :func:`robopaint_studio.sample.tactile.glove_tactile` for
        ``state`` against the bottle and the cup. ``noise_key`` (e.g. the frame index) seeds the sensor noise
        deterministically (None: no noise)."""
        from robopaint_studio.sample.tactile import glove_tactile

        objs = [(o.shape, state.T_world_obj[o.name]) for o in self.objects]
        out = {}
        for side, model, q, T in (
            ("right", self._model_right, state.joints_right, state.T_world_base_right),
            ("left", self._model_left, state.joints_left, state.T_world_base_left),
        ):
            rng = None
            if noise_key is not None:
                rng = np.random.default_rng(np.random.SeedSequence([self.seed, int(noise_key), side == "right"]))
            out[side] = glove_tactile(model, q, T, objs, rng=rng, seed=self.seed)
        return out

    @property
    def models(self) -> dict[str, GloveModel]:
        return {"right": self._model_right, "left": self._model_left}

    @property
    def invalid_interval(self) -> tuple[float, float]:
        """[start, end) in seconds where the bottle's tracking is flagged invalid."""
        return self._invalid

    @property
    def phase_times(self) -> dict[str, float]:
        return dict(self._t)
