"""Where the table is: a guess from an episode's objects (no DF-2 file records the table)."""

from __future__ import annotations

import numpy as np

from ..geometry import make_transform
from .reader import Episode

__all__ = ["estimate_table_pose"]


def estimate_table_pose(episode: Episode) -> np.ndarray:
    """``T_world_table`` (4, 4): a guess of the table top (z = up normal, origin on the surface).

    Objects are taken to rest upright on the table (object frame z up, origin at the base, as the sample's
    meshes are) where their track starts and where it ends: the manipulation in between (a bottle lifted and
    tilted to pour) says nothing about the table. Normal = mean z axis, origin = mean origin of each object's
    first and last valid pose. Without a valid object pose: normal = world -y (the ``RGBD_0`` camera held
    roughly level), origin 15 cm below the mean wrist. x = the world x axis projected onto the table.
    """
    z_axes, origins = [], []
    for obj in episode.objects:
        valid = np.flatnonzero(obj.valid())
        if not len(valid):
            continue
        ends = np.unique(valid[[0, -1]])
        T = obj.T_world_obj(ends)
        z_axes.append(T[:, :3, 2])
        origins.append(T[:, :3, 3])
    zs = np.concatenate(z_axes) if z_axes else np.zeros((0, 3))
    if len(zs):
        normal = zs.mean(axis=0)
        origin = np.concatenate(origins).mean(axis=0)
    else:
        normal = np.array([0.0, -1.0, 0.0])
        frames = np.unique(np.linspace(0, episode.n_frames - 1, min(10, episode.n_frames)).astype(int))
        wrists = [h.handpose(frames)[:, :3] for h in episode.hands.values() if h.paths.handpose is not None]
        w = np.concatenate(wrists) if wrists else np.zeros((0, 3))
        w = w[np.isfinite(w).all(axis=1)]
        origin = (w.mean(axis=0) if len(w) else np.array([0.0, 0.0, 1.0])) - 0.15 * normal
    z = normal / np.linalg.norm(normal)
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 0.0, 1.0]) - z[2] * z
    x /= np.linalg.norm(x)
    return make_transform(np.stack([x, np.cross(z, x), z], axis=1), origin)
