"""Glove-side targets of the retargeting, precomputed for a whole episode (independent of the parameters).

Matched fingertip keypoints (the glove's little finger X has no DexH13 counterpart), in DexH13 tip order:

    DexH13 index <- glove S,   middle <- Z,   ring <- W,   thumb <- M

- position: the glove's distal pad (S6L, Z6L, W6L, M6L) at its last taxel row's centre (the taxel(s) of the
  row v = 1 nearest u = 0.5, averaged), mirroring the DexH13 ``{side}_{finger}_tip`` sites, which sit at the
  end of the distal pad's mid-line at its last taxel row;
- pointing direction: the distal pad's +y axis (along the finger, base -> tip) on both hands (DexH13: the
  distal tactile link's +y, see :class:`~robopaint_studio.models.hand_kinematics.HandKinematics`).

All world positions: the glove base_link is at ``T_world_wrist @ T_WRIST_BASE``. Glove taxels are every
taxel of the glove model, concatenated in ``pad_names`` order (the ``glove_flat`` index space of a
correspondence).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robopaint_studio.models.dexh13 import DexH13Model
from robopaint_studio.models.frames import T_WRIST_BASE
from robopaint_studio.models.glove import GLOVE_JOINT_NAMES, GloveModel
from robopaint_studio.models.hand_kinematics import HandKinematics
from robopaint_studio.retarget.correspondence import Correspondence, build_default_correspondence

__all__ = [
    "GRASP_CLOSURE",
    "GLOVE_TIP_PADS",
    "GloveFrames",
    "GloveKeypointModel",
    "estimate_grasp_wrist_offset",
    "estimate_wrist_offset",
    "glove_frames",
    "offset_xyz_rpy",
]

#: glove distal pads matched to the DexH13 tips (index, middle, ring, thumb)
GLOVE_TIP_PADS: tuple[str, ...] = ("S6L", "Z6L", "W6L", "M6L")


@dataclass
class GloveFrames:
    """Per-frame glove targets (world frame, metres): ``tip_pos`` / ``tip_dir`` (n, 4, 3) in DexH13 tip
    order, ``taxels`` (n, M, 3) every glove taxel (``pad_names`` order), ``T_world_wrist`` (n, 4, 4)."""

    tip_pos: np.ndarray
    tip_dir: np.ndarray
    taxels: np.ndarray
    T_world_wrist: np.ndarray

    def __len__(self) -> int:
        return len(self.tip_pos)


def _last_row_centre(T_pad_taxel: np.ndarray, uv: np.ndarray | None) -> np.ndarray:
    """The pad-frame point at the centre of the last (most distal) taxel row."""
    p = T_pad_taxel[:, :3, 3]
    if uv is not None:
        last = np.isclose(uv[:, 1], uv[:, 1].max(), atol=1e-6)
        du = np.abs(uv[last, 0] - 0.5)
        pts = p[last][du <= du.min() + 1e-6]
    else:  # vendor anchors: the row within 0.5 mm of the most distal (pad +y) taxel, its most central taxels
        last = p[:, 1] >= p[:, 1].max() - 5e-4
        row = p[last]
        dx = np.abs(row[:, 0] - np.median(row[:, 0]))
        pts = row[dx <= dx.min() + 1e-4]
    return pts.mean(axis=0)


class GloveKeypointModel:
    """The glove's keypoint and taxel definitions, as points fixed in pad frames, for fast batched FK."""

    def __init__(self, glove: GloveModel) -> None:
        self.glove = glove
        self.side = glove.side
        model: pin.Model = glove.pin_model
        self._model = model
        self._data = model.createData()
        self.pads = tuple(glove.pad_names)
        self._pad_fids = [model.getFrameId(p) for p in self.pads]
        pad_index = {p: i for i, p in enumerate(self.pads)}
        self.tip_pad_index = np.array([pad_index[p] for p in GLOVE_TIP_PADS])
        self.tip_local = np.stack([_last_row_centre(glove.taxel_poses(p), glove.taxel_uv(p)) for p in GLOVE_TIP_PADS])
        counts = [len(glove.taxel_poses(p)) for p in self.pads]
        self.taxel_offsets = np.concatenate([[0], np.cumsum(counts)])
        self.taxel_local = [glove.taxel_poses(p)[:, :3, 3] for p in self.pads]
        self.n_taxels = int(self.taxel_offsets[-1])
        self._q_idx = glove.pin_q_index
        self._qp = np.zeros(model.nq)

    def pad_poses(self, Q: np.ndarray) -> np.ndarray:
        """(n, n_pads, 4, 4) ``T_base_pad`` for glove joints Q (n, 29) (``GLOVE_JOINT_NAMES`` order)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=np.float64))
        out = np.empty((len(Q), len(self.pads), 4, 4))
        m, d, qp, fids = self._model, self._data, self._qp, self._pad_fids
        oMf = d.oMf
        for i, q in enumerate(Q):
            qp[self._q_idx] = q
            pin.framesForwardKinematics(m, d, qp)
            out[i] = [oMf[f].homogeneous for f in fids]
        return out

    def frames(self, Q: np.ndarray, T_world_wrist: np.ndarray, *, taxels: bool = True) -> GloveFrames:
        """World keypoints and taxels for glove joints Q (n, 29) and wrists (n, 4, 4)."""
        T_wr = np.asarray(T_world_wrist, dtype=np.float64).reshape(-1, 4, 4)
        T_bp = self.pad_poses(Q)
        T_wb = T_wr @ T_WRIST_BASE
        T_wp = np.einsum("nij,npjk->npik", T_wb, T_bp)  # (n, pads, 4, 4) world pad poses
        tp = T_wp[:, self.tip_pad_index]  # (n, 4, 4, 4)
        tip_pos = np.einsum("nkij,kj->nki", tp[:, :, :3, :3], self.tip_local) + tp[:, :, :3, 3]
        tip_dir = tp[:, :, :3, 1].copy()
        n = len(T_wr)
        tax = np.empty((n, self.n_taxels if taxels else 0, 3))
        if taxels:
            for k, loc in enumerate(self.taxel_local):
                a, b = self.taxel_offsets[k], self.taxel_offsets[k + 1]
                tax[:, a:b] = np.einsum("nij,mj->nmi", T_wp[:, k, :3, :3], loc) + T_wp[:, k, None, :3, 3]
        return GloveFrames(tip_pos, tip_dir, tax, T_wr.copy())


def glove_frames(glove: GloveModel, Q: np.ndarray, T_world_wrist: np.ndarray) -> GloveFrames:
    """Convenience: :meth:`GloveKeypointModel.frames` with a one-off keypoint model."""
    return GloveKeypointModel(glove).frames(Q, T_world_wrist)


def estimate_wrist_offset(
    glove: GloveModel, dex: DexH13Model, *, fingers: tuple[int, ...] = (0, 1, 2)
) -> np.ndarray:
    """The glove-wrist -> robot-wrist translation (3,) (metres, in ``glove``'s side's wrist frame) that puts
    the DexH13's straight fingertips on the glove's: the mean, over ``fingers`` (DexH13 tip order; default
    index, middle, ring), of glove tip minus DexH13 tip with every joint of both hands at 0.

    The thumb is left out: the two thumbs' rest poses differ in opposition (a joint-space difference, not
    a wrist offset). Both models put the fingers' straight pointing directions within 0.5 deg of each other,
    so no rotation is estimated. Right models: (40.8, 22.6, 3.2) mm. It was the default of
    ``RetargetParams.wrist_offset_*`` until :func:`estimate_grasp_wrist_offset` (thumb included) replaced it,
    and is that one's starting point; ``dex`` is a :class:`~robopaint_studio.models.dexh13.DexH13Model` of
    the same side.
    """
    zero = np.zeros((1, len(GLOVE_JOINT_NAMES)))
    g_tips = GloveKeypointModel(glove).frames(zero, np.eye(4)[None], taxels=False).tip_pos[0]
    d_tips = HandKinematics(dex).forward(np.zeros(16), np.eye(4))["tip_pos"]
    idx = list(fingers)
    return (g_tips[idx] - d_tips[idx]).mean(axis=0)


#: Closure fractions of the designed grasp (q_open + f (q_grasp - q_open)) over which
#: :func:`estimate_grasp_wrist_offset` fits the offset: open hand, half closed, full grasp.
GRASP_CLOSURE: tuple[float, ...] = (0.0, 0.5, 1.0)


def offset_xyz_rpy(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(xyz (3,) m, rpy (3,) rad)`` of a (4, 4) offset in the convention of ``RetargetParams.wrist_offset_*``
    (R = Rz(yaw) Ry(pitch) Rx(roll)); the inverse of :func:`~robopaint_studio.retarget.params.wrist_offset_matrix`."""
    from scipy.spatial.transform import Rotation

    T = np.asarray(T, dtype=np.float64)
    yaw, pitch, roll = Rotation.from_matrix(T[:3, :3]).as_euler("ZYX")
    return T[:3, 3].copy(), np.array([roll, pitch, yaw])


def estimate_grasp_wrist_offset(
    glove: GloveModel,
    dex: DexH13Model,
    *,
    glove_poses: np.ndarray,
    lambda_dir: float = 0.01,
    contact_weight: float = 5.0,
    correspondence: Correspondence | None = None,
) -> np.ndarray:
    """The glove-wrist -> robot-wrist offset ``T_gloveWrist_robotWrist`` (4, 4) (translation AND rotation, in
    ``glove``'s side's wrist frame) from which the DexH13 best reproduces a grasp closure of the glove.

    Unknowns: the offset (6-DoF) and one DexH13 configuration per glove pose (16 joints each, within the
    limits). Least squares over, per pose, all four fingertips (thumb included): position difference (m) and,
    scaled by ``sqrt(lambda_dir)``, pointing-direction difference (unit vectors); at the last pose (the full
    grasp) also every correspondence pair's glove-taxel -> DexH13-taxel distance, scaled by
    ``sqrt(contact_weight / M)`` (M glove taxels): the retargeting objective's L_kin + L_tac with every pad
    in contact, solved jointly over the poses with one wrist offset. Unlike :func:`estimate_wrist_offset`
    (straight fingers, thumb left out) this puts the prior's target where the opposed thumb is reachable.

    ``glove_poses`` (K, 29): glove configurations of a grasp closure, e.g. a recorded grasp's open, half and
    closed frames (the last is taken as the full grasp). ``correspondence``: default
    :func:`~robopaint_studio.retarget.correspondence.build_default_correspondence`. Deterministic (fixed start:
    the straight-finger offset, mid-range joints). A per-object calibration tool: the defaults of
    ``RetargetParams.wrist_offset_*`` stay the model-only :func:`estimate_wrist_offset`, because an offset fitted
    to one grasp favours that grasp (on the sample's own grasp it traded 1.4 mm of contact error for +8 deg of
    direction error; see the table in :mod:`~robopaint_studio.retarget.params`). ``dex``: a
    :class:`~robopaint_studio.models.dexh13.DexH13Model` of the same side.
    """
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    Qg = np.atleast_2d(np.asarray(glove_poses, dtype=np.float64))
    n_poses = len(Qg)
    gk = GloveKeypointModel(glove).frames(Qg, np.repeat(np.eye(4)[None], n_poses, axis=0), taxels=contact_weight > 0)
    kin = HandKinematics(dex)
    corr = correspondence if correspondence is not None else build_default_correspondence(glove, dex)
    g_flat = np.asarray(corr.glove_flat, dtype=np.intp)
    d_flat = np.asarray(corr.dex_flat, dtype=np.intp)
    w_dir = float(np.sqrt(lambda_dir))
    w_tac = float(np.sqrt(contact_weight / max(len(np.unique(g_flat)), 1))) if len(g_flat) else 0.0
    nq = len(kin.lower)

    def offset(x: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = Rotation.from_rotvec(x[3:6]).as_matrix()
        T[:3, 3] = x[:3]
        return T

    def residual(x: np.ndarray) -> np.ndarray:
        T = offset(x)
        out = []
        for k in range(n_poses):
            fk = kin.forward(x[6 + nq * k : 6 + nq * (k + 1)], T)
            out.append((fk["tip_pos"] - gk.tip_pos[k]).ravel())
            out.append(w_dir * (fk["tip_dir"] - gk.tip_dir[k]).ravel())
            if k == n_poses - 1 and w_tac > 0.0:
                out.append(w_tac * (fk["taxels"][d_flat] - gk.taxels[k][g_flat]).ravel())
        return np.concatenate(out)

    x0 = np.r_[estimate_wrist_offset(glove, dex), np.zeros(3), np.tile((kin.lower + kin.upper) / 2, n_poses)]
    lo = np.r_[np.full(3, -0.2), np.full(3, -np.pi), np.tile(kin.lower, n_poses)]
    hi = np.r_[np.full(3, 0.2), np.full(3, np.pi), np.tile(kin.upper, n_poses)]
    sol = least_squares(residual, x0, bounds=(lo, hi))
    return offset(sol.x)
