"""The sample's designed grasp: the right glove's fingers closed around the bottle.

:func:`design_grasp` closes each finger and the thumb (joint by joint, with the glove's own forward kinematics)
by least squares until its pads' deepest taxels sit :data:`GRASP_SQUEEZE` inside the bottle surface while the
links' boxes stay out of it. Metres, radians; ``T_base_obj`` maps the bottle frame to the glove's ``base_link``.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.optimize import least_squares

from robopaint_studio.geometry import invert_transform, make_transform, transform_points
from robopaint_studio.models.glove import GloveModel, Side
from robopaint_studio.models.objects import bottle_shape

__all__ = ["GRASP_SQUEEZE", "OPEN_CLEARANCE", "design_grasp"]

#: Pads in contact with the bottle in the designed grasp (per finger chain) and the joints that move them.
_CHAINS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "S": (("S2J", "S3J", "S4J", "S5J"), ("S22L", "S32L", "S6L")),
    "Z": (("Z2J", "Z3J", "Z4J", "Z5J"), ("Z22L", "Z32L", "Z6L")),
    "W": (("W2J", "W3J", "W4J", "W5J"), ("W22L", "W32L", "W6L")),
    "X": (("X2J", "X3J", "X4J", "X5J"), ("X22L", "X6L")),
    "M": (("M1J", "M2J", "M3J", "M4J", "M5J"), ("M42L", "M6L")),
}
#: Penetration of the deepest taxel of each contact pad at full grasp (metres).
GRASP_SQUEEZE = 0.0015
#: Clearance of the open hand's distal pads from the bottle at the grasp pose (metres).
OPEN_CLEARANCE = 0.015


def _keepout_points(model: GloveModel, chain_links: set[str]) -> dict[str, np.ndarray]:
    """Per link of a chain: (8, 3) corners of its box (link frame), which must stay outside the object."""
    out: dict[str, np.ndarray] = {}
    for g in model.geometry():
        if g.link not in chain_links or g.kind != "box":
            continue
        h = np.asarray(g.size) / 2 * 0.8
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
        out[g.link] = transform_points(g.T_link_geom, corners)
    return out


def _chain_links(prefix: str) -> set[str]:
    return {f"{prefix}{i}L" for i in range(2, 6)}


@functools.lru_cache(maxsize=8)
def design_grasp(side: Side = "right") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q_open (29,), q_grasp (29,), T_base_obj (4, 4)): a cylindrical grasp of the bottle.

    Bottle axis along the base -y axis (thumb side up), pressed into the palm (+z side of the base); each finger
    and the thumb is closed by least squares until its pads' deepest taxels sit ``GRASP_SQUEEZE`` inside the
    bottle surface while the links' boxes stay out of it.
    """
    model = GloveModel.load(side=side)
    shape = bottle_shape()
    sgn = 1.0 if side == "right" else -1.0
    # Base frame: fingers +x, palm normal +z, thumb at -y (right) / +y (left).
    R_base_obj = np.stack([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -sgn, 0.0]], axis=1)
    R_base_obj = np.stack([np.cross(R_base_obj[:, 1], R_base_obj[:, 2]), R_base_obj[:, 1], R_base_obj[:, 2]],
                          axis=1)
    q0 = np.zeros(29)
    tp0 = {p: model.taxel_positions(q0, p) for p in ("S22L", "Z22L", "W22L", "J42L", "palm_sensor1")}
    palm_z = float(np.max([tp0[p][:, 2].max() for p in tp0]))
    grip_x = float(np.mean([tp0[p][:, 0].mean() for p in ("S22L", "Z22L", "W22L")])) - 0.01
    mid_y = float(tp0["Z22L"][:, 1].mean())
    grasp_height = 0.085  # object z of the grip line
    centre = np.array([grip_x, mid_y, palm_z + shape.radius - GRASP_SQUEEZE])
    T_base_obj = make_transform(R_base_obj, centre - R_base_obj @ np.array([0.0, 0.0, grasp_height]))
    T_obj_base = invert_transform(T_base_obj)

    names = list(model.joint_names)
    q_grasp = np.zeros(29)
    q_open = np.zeros(29)
    # A relaxed open hand: a little flexion everywhere.
    for prefix in "SZWX":
        q_open[names.index(f"{prefix}2J")] = 0.15
        q_open[names.index(f"{prefix}3J")] = 0.1
    q_open[names.index("M2J")] = 0.2
    q_grasp[:] = q_open
    q_open = q_open.copy()

    for prefix, (joints, pads) in _CHAINS.items():
        idx = [names.index(j) for j in joints]
        links = _chain_links(prefix) | ({"M1L", "M2L", "M3L", "M4L", "M5L"} if prefix == "M" else set())
        keep = _keepout_points(model, links)
        lo, hi = model.lower[idx], model.upper[idx]
        x0 = np.clip(q_open[idx] + 0.3, lo, hi)

        def residual(x, idx=idx, pads=pads, keep=keep, lo=lo, hi=hi):
            q = q_grasp.copy()
            q[idx] = x
            res = []
            for p in pads:
                sd = shape.sdf(transform_points(T_obj_base, model.taxel_positions(q, p)))
                res.append((sd.min() + GRASP_SQUEEZE) * (3.0 if p.endswith("6L") else 1.0))
            lp = model.link_poses(q)
            for link, pts in keep.items():
                sd = shape.sdf(transform_points(T_obj_base @ lp[link], pts))
                res.extend(np.minimum(sd - 0.001, 0.0) * 5.0)
            res.extend(0.002 * (x - (lo + hi) / 2))
            return np.asarray(res)

        sol = least_squares(residual, x0, bounds=(lo, hi), diff_step=1e-3, max_nfev=200)
        q_grasp[idx] = sol.x

        # The open hand: the same chain opened until its distal pads and links clear the bottle by
        # OPEN_CLEARANCE at the grasp pose (so the approach never passes through it).
        x_relax = q_open[idx].copy()

        def residual_open(x, idx=idx, pads=pads, keep=keep, x_relax=x_relax):
            q = q_grasp.copy()
            q[idx] = x
            res = []
            for p in pads:
                if p.endswith("22L"):
                    continue
                sd = shape.sdf(transform_points(T_obj_base, model.taxel_positions(q, p)))
                res.append(max(OPEN_CLEARANCE - sd.min(), 0.0) * 3.0)
            lp = model.link_poses(q)
            for link, pts in keep.items():
                sd = shape.sdf(transform_points(T_obj_base @ lp[link], pts))
                res.extend(np.maximum(0.6 * OPEN_CLEARANCE - sd, 0.0))
            res.extend(0.003 * (x - x_relax))
            return np.asarray(res)

        sol = least_squares(residual_open, x_relax, bounds=(lo, hi), diff_step=1e-3, max_nfev=200)
        q_open[idx] = sol.x
    return q_open, q_grasp, T_base_obj
