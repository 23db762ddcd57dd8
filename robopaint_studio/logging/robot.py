"""The robot in Rerun: the arm and DexH13 as the renderer's MuJoCo scene draws them, posed per frame with the
arm IK's errors, and painted renders of a camera as a camera of their own."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

from ._columns import rgba8, send_series, send_transforms, series_names
from .blueprint import camera_entity
from .images import log_image_frames

if TYPE_CHECKING:
    from ..episode.reader import Episode
    from ..render.playback import RobotPlayback
    from ..render.preview import Painter

__all__ = ["log_painted", "log_robot"]


def log_robot(rec: rr.RecordingStream, playback: RobotPlayback, obs_ts: np.ndarray, *, chunk: int) -> None:
    """Every robot geom of the playback's MuJoCo scene as a static mesh under ``world/robot/geom_<id>`` with
    per-frame ``T_world_geom``, and the arm IK's wrist errors and reach under ``series/robot/ik``."""
    from ..render.geom_mesh import geom_mesh, geom_poses

    model = playback.scene.model
    geoms = []
    for g in sorted(playback.scene.segment_ids["robot"]):
        mesh = geom_mesh(model, g)
        if mesh is None:
            continue
        rgb = rgba8(model.geom_rgba[g])[:3]
        rec.log(f"world/robot/geom_{g}", rr.Mesh3D(vertex_positions=mesh[0], triangle_indices=mesh[1],
                                                   albedo_factor=rgb), static=True)  # fmt: skip
        geoms.append(g)
    n = playback.n_frames
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        T = np.empty((b - a, len(geoms), 4, 4))
        for k, i in enumerate(range(a, b)):
            playback.set_frame(i)
            T[k] = geom_poses(playback.scene.data, geoms)
        fr, ts = np.arange(a, b), obs_ts[a:b]
        for j, g in enumerate(geoms):
            send_transforms(rec, f"world/robot/geom_{g}", fr, ts, T[:, j])
    arm = playback.arm
    values = np.stack([arm.pos_err_m * 1000.0, np.degrees(arm.rot_err_rad), arm.reachable.astype(np.float64)], 1)
    series_names(rec, "series/robot/ik", ["wrist error (mm)", "wrist error (deg)", "reachable"])
    send_series(rec, "series/robot/ik", np.arange(n), obs_ts[:n], np.where(np.isfinite(values), values, np.nan))


def log_painted(rec: rr.RecordingStream, ep: Episode, name: str, painter: Painter, *, jpeg_quality: int) -> None:
    """The painted render of camera ``name`` at every observation frame, as a camera of its own beside the
    real one (``<camera entity>_painted``: same pose, its pinhole at the render size)."""
    view = ep.camera(name).camera().scaled(painter.max_width)
    entity = camera_entity(name) + "_painted"
    rec.log(entity, rr.Transform3D(translation=view.T_world_cam[:3, 3], mat3x3=view.T_world_cam[:3, :3]), static=True)
    rec.log(entity, rr.Pinhole(image_from_camera=view.K, resolution=[view.width, view.height],
                               camera_xyz=rr.ViewCoordinates.RDF), static=True)  # fmt: skip
    n = ep.n_frames
    images = (painter.frame(i, view) for i in range(n))
    log_image_frames(rec, entity + "/image", images, frames=range(n), times_us=ep.timestamps_us[:n],
                     jpeg_quality=jpeg_quality)  # fmt: skip
