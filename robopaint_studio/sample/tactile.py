"""Synthetic glove tactile readings from taxel-to-object signed distances.

Per taxel a 3-vector in the taxel frame (z = outward surface normal of the pad, see
:meth:`GloveModel.taxel_poses`): ``[shear_x, shear_y, normal]`` in newtons. The normal force grows linearly
with the taxel's penetration below ``CONTACT_OFFSET`` above the object surface (so it starts rising while the
pad is within a millimetre of the surface); the shear is a small fraction of it along the object's -z axis
(the load of a held bottle) projected on the pad's tangent plane. Seeded Gaussian noise is added everywhere.

Synthetic 30-value pad header (the real header's meaning is unknown): all zeros except ``[0]`` = the pad's
total normal force (N) and ``[1]`` = the number of taxels in contact (normal force > ``CONTACT_THRESHOLD``).

One pad can be "stuck": it returns the same (seeded, non-zero) values at every call, which the inspect tool's
stuck-sensor check must find. By default that is ``X22L`` on the right glove.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from robopaint_studio.geometry import invert_transform

#: Distance above the surface (metres) where the force starts rising.
__all__ = ["CONTACT_THRESHOLD", "DEFAULT_STUCK", "glove_tactile", "stuck_values"]

CONTACT_OFFSET = 0.001
#: Normal stiffness (N per metre of penetration per taxel).
STIFFNESS = 400.0
#: Shear as a fraction of the normal force.
SHEAR_RATIO = 0.15
NOISE_STD = 0.004
CONTACT_THRESHOLD = 0.05
HEADER_LEN = 30
#: Pads stuck at a constant value per glove side.
DEFAULT_STUCK = {"right": ("X22L",), "left": ()}


def _sdf(shape, points_obj: np.ndarray) -> np.ndarray:
    if hasattr(shape, "sdf"):
        return np.asarray(shape.sdf(points_obj), dtype=np.float64)
    import trimesh  # a mesh: trimesh's signed distance is positive inside

    return -np.asarray(trimesh.proximity.signed_distance(shape, points_obj), dtype=np.float64)


def _radius(shape) -> float:
    if hasattr(shape, "profile"):
        p = np.asarray(shape.profile)
        return float(np.hypot(p[:, 0].max(), p[:, 1].max()))
    if hasattr(shape, "bounds"):
        return float(np.abs(np.asarray(shape.bounds)).max() * np.sqrt(3))
    return np.inf


def stuck_values(pad: str, n_taxels: int, seed: int = 0) -> np.ndarray:
    """The constant (n, 3) reading of a stuck pad."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, sum(map(ord, pad)), 0x57C]))
    out = np.zeros((n_taxels, 3))
    out[:, 2] = np.abs(rng.normal(0.35, 0.1, n_taxels))
    out[:, :2] = rng.normal(0.0, 0.02, (n_taxels, 2))
    return out


def glove_tactile(
    model,
    q: np.ndarray,
    T_world_base: np.ndarray,
    objects: Sequence[tuple[object, np.ndarray]],
    *,
    rng: np.random.Generator | None = None,
    stuck_pads: Sequence[str] | None = None,
    seed: int = 0,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Per-pad taxel forces and synthetic headers.

    ``model``: a :class:`robopaint_studio.models.glove.GloveModel`; ``q`` (29,) in its ``joint_names`` order;
    ``T_world_base`` the glove base_link pose; ``objects``: (shape, T_world_obj) pairs, shape either with an
    ``sdf(points_obj) -> (N,)`` method (negative inside, e.g. :class:`RevolvedShape`) or a ``trimesh.Trimesh``.
    ``rng``: noise source (None: no noise). ``stuck_pads``: None = :data:`DEFAULT_STUCK` of the model's side.

    Returns ``(forces, headers)``: ``{pad: (N_taxels, 3)}`` (taxel frame, newtons) and ``{pad: (30,)}``, for
    every pad in ``model.pad_names``.
    """
    if stuck_pads is None:
        stuck_pads = DEFAULT_STUCK.get(getattr(model, "side", "right"), ())
    T_base_pads = model.pad_poses(q)
    forces: dict[str, np.ndarray] = {}
    headers: dict[str, np.ndarray] = {}
    objs = [(shape, invert_transform(T), np.asarray(T, dtype=np.float64), _radius(shape)) for shape, T in objects]
    for pad, T_bp in zip(model.pad_names, T_base_pads, strict=True):
        T_pt = model.taxel_poses(pad)
        n = len(T_pt)
        if pad in stuck_pads:
            f = stuck_values(pad, n, seed)
        else:
            T_wt = np.asarray(T_world_base) @ T_bp @ T_pt  # (n, 4, 4)
            pos = T_wt[:, :3, 3]
            f = np.zeros((n, 3))
            for shape, T_ow, T_wo, rad in objs:
                centre = T_wo[:3, 3]
                if np.linalg.norm(pos - centre, axis=1).min() > rad + 0.02:
                    continue
                p_obj = pos @ T_ow[:3, :3].T + T_ow[:3, 3]
                sd = _sdf(shape, p_obj)
                pen = np.maximum(CONTACT_OFFSET - sd, 0.0)
                if not pen.any():
                    continue
                fn = STIFFNESS * pen
                # Shear: the object's -z (its load) in each taxel frame, tangential part.
                load_w = -T_wo[:3, 2]
                load_t = np.einsum("nji,j->ni", T_wt[:, :3, :3], load_w)
                f[:, 0] += SHEAR_RATIO * fn * load_t[:, 0]
                f[:, 1] += SHEAR_RATIO * fn * load_t[:, 1]
                f[:, 2] += fn
            if rng is not None:
                f = f + rng.normal(0.0, NOISE_STD, f.shape)
                f[:, 2] = np.abs(f[:, 2])
        forces[pad] = f
        h = np.zeros(HEADER_LEN)
        h[0] = f[:, 2].sum()
        h[1] = float((f[:, 2] > CONTACT_THRESHOLD).sum())
        headers[pad] = h
    return forces, headers
