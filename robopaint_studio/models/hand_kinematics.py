"""DexH13 forward kinematics and Jacobians for the retargeting solver: the points the objective reads, each
rigidly attached to a body, and one pinocchio evaluation per solver iteration (mink's ``Configuration``,
specialised to a floating hand).

Frames: pinocchio's model is rooted at the palm (``{side}_palm_link``), so its joint placements and the
spatial Jacobian ``data.J`` (column k = joint k's twist, linear rows first, velocity at the palm origin) are
palm-frame. The palm sits at ``T_world_wrist @ T_WRIST_PALM``; the solver relies on the palm origin being the
wrist origin (:data:`PALM_AT_WRIST`), so a wrist rotation is a palm rotation about the same point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robopaint_studio.models.collision_points import collision_surface_points
from robopaint_studio.models.dexh13 import DEXH13_FINGERS, NQ, NX, T_WRIST_PALM, DexH13Model

__all__ = ["PALM_AT_WRIST", "R_WRIST_PALM", "HandKinematics", "PointSet"]

#: ``R_wrist_palm`` (3, 3): the rotation of :data:`~robopaint_studio.models.dexh13.T_WRIST_PALM`.
R_WRIST_PALM: np.ndarray = np.ascontiguousarray(T_WRIST_PALM[:3, :3])
R_WRIST_PALM.setflags(write=False)
#: Whether the palm origin is the wrist origin (``T_WRIST_PALM`` has no translation): true for the DexH13.
PALM_AT_WRIST: bool = bool(np.allclose(T_WRIST_PALM[:3, 3], 0.0))


@dataclass(frozen=True)
class PointSet:
    """Points (or directions) rigidly attached to the hand's bodies: ``body`` (n,) indexes
    :attr:`HandKinematics.bodies`, ``local`` (n, 3) are coordinates in that body's joint frame, ``mask`` (n, 22)
    is 1 where the solver's unknowns move the point (ancestor joints and the 6 wrist columns)."""

    body: np.ndarray
    local: np.ndarray
    mask: np.ndarray

    def __len__(self) -> int:
        return len(self.body)

    def take(self, idx: np.ndarray) -> PointSet:
        return PointSet(self.body[idx], self.local[idx], self.mask[idx])

    @staticmethod
    def concat(*sets: PointSet) -> PointSet:
        return PointSet(
            np.concatenate([s.body for s in sets]),
            np.concatenate([s.local for s in sets]),
            np.concatenate([s.mask for s in sets]),
        )


class HandKinematics:
    """Pinocchio FK + Jacobians of one DexH13 hand for the solver, with the point sets the objective uses:
    the 4 fingertip sites (index, middle, ring, thumb), their pointing directions (the distal pad's +y axis:
    along the finger, base -> tip, as on the glove's distal pads), every taxel (``pad_names`` order,
    concatenated: the ``dex_flat`` index space of a correspondence) and the collision surface samples
    (:attr:`collision_points`, :mod:`~robopaint_studio.models.collision_points`; notes on geometry left out in
    :attr:`collision_notes`).

    Owns one pinocchio ``Data``: one instance serves one thread at a time."""

    #: the distal pad of each finger (direction keypoint), same order as the tips
    DISTAL_PADS = ("index_tactile_link_2", "middle_tactile_link_2", "ring_tactile_link_2", "thumb_tactile_link_1")

    def __init__(self, dex: DexH13Model) -> None:
        self.dex = dex
        self.side = dex.side
        model = dex.pin_model
        self.model: pin.Model = model
        self.data: pin.Data = model.createData()
        joint_ids = [model.getJointId(n) for n in dex.joint_names]
        #: pinocchio configuration / velocity index of each of our 16 joints
        self.pin_q_index = np.array([model.joints[j].idx_q for j in joint_ids])
        self.pin_v_index = np.array([model.joints[j].idx_v for j in joint_ids])
        #: whether pinocchio's joint order is ours (then q goes to pinocchio as is, no scatter)
        self.identity_order = bool(
            np.array_equal(self.pin_q_index, np.arange(NQ))
            and np.array_equal(self.pin_v_index, np.arange(NQ))
            and model.nq == NQ
        )
        self._qp = np.zeros(model.nq)
        self.lower = dex.lower.copy()
        self.upper = dex.upper.copy()

        def frame(name: str) -> pin.Frame:
            return model.frames[model.getFrameId(name)]

        tips = [frame(n) for n in dex.tip_names]
        dpads = [frame(f"{self.side}_{p}") for p in self.DISTAL_PADS]
        pads = [frame(p) for p in dex.pad_names]
        surfaces, self.collision_notes = collision_surface_points(dex.urdf_path)
        surfaces = [s for s in surfaces if model.existFrame(s.link)]
        links = [frame(s.link) for s in surfaces]
        used = sorted({f.parentJoint for f in tips + dpads + pads + links})
        #: pinocchio joint ids whose placement the solver reads each iteration (the "bodies" of point sets)
        self.bodies = np.array(used)
        #: :attr:`bodies` as Python ints (pinocchio's ``data.oMi`` index)
        self.body_joint_ids: list[int] = [int(j) for j in used]
        body_of = {j: i for i, j in enumerate(used)}
        # ancestor mask (our column order) per body, wrist columns always on
        col_of_joint = {j: c for c, j in enumerate(joint_ids)}
        masks = np.zeros((len(used), NX))
        for i, j in enumerate(used):
            jj = j
            while jj > 0:
                if jj in col_of_joint:
                    masks[i, col_of_joint[jj]] = 1.0
                jj = model.parents[jj]
            masks[i, NQ:] = 1.0
        #: (B, 22) 1 where an unknown moves body b: its ancestor joints (our column order) and the wrist twist
        self.body_mask = masks

        def point_set(bodies: list[int], local: np.ndarray) -> PointSet:
            b = np.array([body_of[j] for j in bodies], dtype=np.intp)
            return PointSet(b, np.asarray(local, dtype=np.float64).reshape(-1, 3), masks[b])

        self.tips = point_set([f.parentJoint for f in tips], np.array([f.placement.translation for f in tips]))
        self.tip_dirs = point_set([f.parentJoint for f in dpads], np.array([f.placement.rotation[:, 1] for f in dpads]))
        tax_b: list[int] = []
        tax_p: list[np.ndarray] = []
        for name, f in zip(dex.pad_names, pads, strict=True):
            T = dex.taxel_poses(name)
            tax_p.append(T[:, :3, 3] @ f.placement.rotation.T + f.placement.translation)
            tax_b.extend([f.parentJoint] * len(T))
        self.taxels = point_set(tax_b, np.concatenate(tax_p))
        col_b: list[int] = []
        col_p: list[np.ndarray] = []
        for surface, f in zip(surfaces, links, strict=True):
            col_p.append(surface.points @ f.placement.rotation.T + f.placement.translation)
            col_b.extend([f.parentJoint] * len(surface.points))
        #: points on the collision geometry's surface (palm and every link), in their bodies' joint frames
        self.collision_points = point_set(col_b, np.concatenate(col_p) if col_p else np.zeros((0, 3)))
        self.n_taxels = len(self.taxels)
        self.finger_names = DEXH13_FINGERS
        # forward(): tips, taxels (points, w = 1), then the tip directions (w = 0), on the bodies they use
        rows = PointSet.concat(self.tips, self.taxels, self.tip_dirs)
        used_rows, self._fwd_body = np.unique(rows.body, return_inverse=True)
        self._fwd_joint_ids = [int(j) for j in self.bodies[used_rows]]
        n_pts = len(self.tips) + len(self.taxels)
        is_point = np.concatenate([np.ones(n_pts), np.zeros(len(self.tip_dirs))])
        self._fwd_local_h = np.concatenate([rows.local, is_point[:, None]], axis=1)
        self._fwd_n_points = n_pts

    # ------------------------------------------------------------------------------------------------
    def update(self, q: np.ndarray, joint_ids: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """FK + Jacobians at q (16,): ``(H (nb, 4, 4), J6 (6, 16))`` with H the palm-frame placements of the
        pinocchio joints ``joint_ids`` and J6 the palm-frame spatial Jacobian (velocity at the palm origin;
        our column order)."""
        if self.identity_order:
            qp = q
        else:
            qp = self._qp
            qp[self.pin_q_index] = q
        pin.computeJointJacobians(self.model, self.data, qp)
        oMi = self.data.oMi
        H = np.array([oMi[j].homogeneous for j in joint_ids])
        J6 = self.data.J if self.identity_order else self.data.J[:, self.pin_v_index]
        return H, J6

    def forward(self, q: np.ndarray, T_world_wrist: np.ndarray) -> dict[str, np.ndarray]:
        """World keypoints at (q, wrist): ``tip_pos`` (4, 3), ``tip_dir`` (4, 3), ``taxels`` (n_taxels, 3)."""
        Hb, _ = self.update(np.asarray(q, dtype=np.float64), self._fwd_joint_ids)
        T_wp = np.asarray(T_world_wrist, dtype=np.float64) @ T_WRIST_PALM
        P = np.einsum("nij,nj->ni", (T_wp @ Hb)[self._fwd_body], self._fwd_local_h)[:, :3]
        n = self._fwd_n_points
        return {"tip_pos": P[:4].copy(), "tip_dir": P[n:].copy(), "taxels": P[4:n].copy()}

    def batch_forward(self, Q: np.ndarray, T_world_wrist: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`forward` over frames: Q (n, 16), T (n, 4, 4) -> (n, ...) arrays."""
        outs = [self.forward(q, T) for q, T in zip(Q, T_world_wrist, strict=True)]
        return {k: np.stack([o[k] for o in outs]) for k in ("tip_pos", "tip_dir", "taxels")}
