"""Step a :class:`~.scene.PhysicsScene` along an episode: the wrist target and finger set-points follow the
retargeted trajectory (interpolated within each observation frame), the objects only feel contacts and gravity.

What is recorded at the end of every frame, from ``start`` on (earlier frames are NaN / empty):
simulated object poses, the palm's pose, the pads' poses and the hand's contacts with the manipulated object.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from ..models.dexh13 import T_WRIST_PALM
from .errors import PhysicsCancelled, PhysicsInputError
from .params import PhysicsParams
from .scene import PhysicsScene

__all__ = ["FrameContacts", "Replay", "replay", "servo_leads"]


@dataclass(frozen=True)
class FrameContacts:
    """Hand-object contacts at the end of one frame: ``pos`` (k, 3) world metres (MuJoCo's contact point, midway
    between the surfaces), ``depth`` (k,) metres (> 0: penetration), ``pad`` (k,) pad index (-1: a non-pad
    hand geom)."""

    pos: np.ndarray
    depth: np.ndarray
    pad: np.ndarray


_NO_CONTACT = FrameContacts(np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=np.int64))


@dataclass
class Replay:
    """The recorded simulation (n = episode frames). ``T_world_obj``: name -> (n, 4, 4) simulated object poses;
    ``T_world_palm`` (n, 4, 4) the simulated palm; ``pad_pos`` (n, P, 3) and ``pad_rot`` (n, P, 3, 3) the pads'
    frames; ``contacts``: per frame, the hand's contacts with ``object_name``; ``start``: the first simulated
    frame; ``steps``: MuJoCo steps taken."""

    object_name: str
    start: int
    T_world_obj: dict[str, np.ndarray]
    T_world_palm: np.ndarray
    pad_pos: np.ndarray
    pad_rot: np.ndarray
    contacts: list[FrameContacts]
    steps: int


def _pose(pos: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat_wxyz)
    T[:3, :3] = mat.reshape(3, 3)
    T[:3, 3] = pos
    return T


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).reshape(9))
    return q


def _set_free(qpos: np.ndarray, adr: int, T: np.ndarray) -> None:
    qpos[adr : adr + 3] = T[:3, 3]
    qpos[adr + 3 : adr + 7] = _quat_wxyz(T[:3, :3])


def _contacts(scene: PhysicsScene, is_target: np.ndarray) -> FrameContacts:
    d = scene.data
    if d.ncon == 0:
        return _NO_CONTACT
    geoms = d.contact.geom[: d.ncon]
    g1, g2 = geoms[:, 0], geoms[:, 1]
    is_obj1, is_obj2 = is_target[g1], is_target[g2]
    hand1, hand2 = scene.hand_geom[g1], scene.hand_geom[g2]
    pick = (is_obj1 & hand2) | (is_obj2 & hand1)
    if not pick.any():
        return _NO_CONTACT
    hand_g = np.where(hand1, g1, g2)[pick]
    return FrameContacts(
        pos=d.contact.pos[: d.ncon][pick], depth=-d.contact.dist[: d.ncon][pick], pad=scene.geom_pad[hand_g]
    )


def servo_leads(params: PhysicsParams, *, frame_period_s: float) -> tuple[float, float]:
    """How far ahead (frames) the wrist and finger targets run: each servo's steady lag behind a target moving
    at constant velocity. The weld (MuJoCo's reference acceleration ``-b v - k x``, b = 2 / timeconst, k = 1 /
    (timeconst dampratio)^2, against a mocap body that has no velocity) lags by ``2 timeconst dampratio^2``;
    a position actuator on a damped joint by ``damping / kp``; each one step less (a step is already given the target
    of its end). Measured: 16 mm behind a 1 m/s target without, under 1 mm with (tests)."""
    step = frame_period_s / max(1, int(np.ceil(frame_period_s / params.timestep_s - 1e-9)))
    wrist = 2.0 * params.wrist_timeconst_s * params.wrist_dampratio**2 - step
    fingers = params.finger_damping / params.finger_kp - step
    return wrist / frame_period_s, fingers / frame_period_s


def _along(values: np.ndarray, t: np.ndarray, start: int) -> np.ndarray:
    """``values`` (n, ...) interpolated linearly at the fractional frames ``t`` (k,), held within [start, n-1]."""
    t = np.clip(t, start, len(values) - 1)
    j = np.minimum(np.floor(t).astype(np.intp), len(values) - 2) if len(values) > 1 else np.zeros(len(t), np.intp)
    f = (t - j).reshape(-1, *([1] * (values.ndim - 1)))
    return (1 - f) * values[j] + f * values[np.minimum(j + 1, len(values) - 1)]


def replay(
    scene: PhysicsScene,
    *,
    q: np.ndarray,
    T_world_wrist: np.ndarray,
    start: int,
    object_name: str,
    cancel: Callable[[], bool] | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> Replay:
    """Simulate frames ``start .. n-1``. ``q`` (n, 16) DexH13 joints (rad, set-points; joint_3 follows the
    coupling), ``T_world_wrist`` (n, 4, 4) the robot wrist (metres; frames with a non-finite pose hold the
    previous target). ``cancel()`` polled every 30 frames (:class:`PhysicsCancelled`); ``progress(done, total)``."""
    m, d = scene.model, scene.data
    q = np.array(q, dtype=np.float64)  # a copy: bad frames are overwritten below
    n = len(q)
    T_palm_target = np.asarray(T_world_wrist, np.float64) @ T_WRIST_PALM
    ok = np.isfinite(T_palm_target).all(axis=(1, 2)) & np.isfinite(q).all(axis=1)
    if not ok[start]:
        ok_after = np.flatnonzero(ok[start:])
        if not len(ok_after):
            raise PhysicsInputError("no frame with a finite wrist pose and joints from the start frame on")
        start += int(ok_after[0])
    last = start
    for i in range(start, n):  # hold the last good target over bad frames
        if ok[i]:
            last = i
        else:
            T_palm_target[i], q[i] = T_palm_target[last], q[last]
    mujoco.mj_resetData(m, d)
    _set_free(d.qpos, scene.hand_root_qadr, T_palm_target[start])
    d.qpos[scene.hand_joint_qadr] = q[start]
    d.mocap_pos[scene.mocap_id] = T_palm_target[start][:3, 3]
    d.mocap_quat[scene.mocap_id] = _quat_wxyz(T_palm_target[start][:3, :3])
    d.ctrl[:] = q[start, scene.actuated]
    mujoco.mj_forward(m, d)

    P = len(scene.pad_names)
    T_obj = {name: np.full((n, 4, 4), np.nan) for name in scene.object_qadr}
    T_palm = np.full((n, 4, 4), np.nan)
    pad_pos, pad_rot = np.full((n, P, 3), np.nan), np.full((n, P, 3, 3), np.nan)
    contacts = [_NO_CONTACT] * n
    is_target = np.zeros(m.ngeom, dtype=bool)
    is_target[scene.object_geoms[object_name]] = True
    palm_qadr = scene.hand_root_qadr
    k = scene.steps_per_frame
    steps = 0
    # every step's targets, interpolated along the trajectory (linear; quaternions normalised, sign-aligned) and
    # led by each servo's steady lag (:func:`servo_leads`): at constant velocity the simulated hand is then where
    # the retargeting puts it, not behind it
    quats = np.array([_quat_wxyz(T[:3, :3]) for T in T_palm_target])
    flip = np.einsum("ij,ij->i", quats[1:], quats[:-1]) < 0
    quats[1:][np.cumsum(flip) % 2 == 1] *= -1
    lead_wrist, lead_fingers = servo_leads(scene.params, frame_period_s=scene.frame_period_s)
    alpha = np.arange(1, k + 1) / k
    mocap_pos, mocap_quat, ctrl = d.mocap_pos[scene.mocap_id], d.mocap_quat[scene.mocap_id], d.ctrl
    for i in range(start, n):
        t = (i - 1 + alpha) if i > start else np.full(k, float(i))
        step_pos = _along(T_palm_target[:, :3, 3], t + lead_wrist, start)
        step_quat = _along(quats, t + lead_wrist, start)
        step_quat /= np.linalg.norm(step_quat, axis=1, keepdims=True)
        step_ctrl = _along(q, t + lead_fingers, start)[:, scene.actuated]
        for s in range(k):
            mocap_pos[:] = step_pos[s]
            mocap_quat[:] = step_quat[s]
            ctrl[:] = step_ctrl[s]
            mujoco.mj_step(m, d)
        steps += k
        for name, adr in scene.object_qadr.items():
            T_obj[name][i] = _pose(d.qpos[adr : adr + 3], d.qpos[adr + 3 : adr + 7])
        T_palm[i] = _pose(d.qpos[palm_qadr : palm_qadr + 3], d.qpos[palm_qadr + 3 : palm_qadr + 7])
        pad_pos[i] = d.xpos[scene.pad_body]
        pad_rot[i] = d.xmat[scene.pad_body].reshape(P, 3, 3)
        contacts[i] = _contacts(scene, is_target)
        if (i - start) % 30 == 29:
            if cancel is not None and cancel():
                raise PhysicsCancelled(f"physics replay cancelled at frame {i} of {n}")
            if progress is not None:
                progress(i - start + 1, n - start)
    if progress is not None:
        progress(n - start, n - start)
    return Replay(object_name, start, T_obj, T_palm, pad_pos, pad_rot, contacts, steps)
