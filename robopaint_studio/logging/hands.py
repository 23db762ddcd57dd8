"""Posed hand models in Rerun (the glove, the retargeted DexH13): link boxes, skeleton and taxel pads in 3D,
and the glove's skeleton and in-contact taxels projected into every camera."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

from ..episode.tactile import decode_pad
from ..geometry import project_points
from ..overlay.draw import force_colors
from ..retarget.tactile import CONTACT_THRESHOLD
from ._columns import frame_column, matrix_to_xyzw, rgba8, send_transforms, time_column
from .blueprint import camera_entity

if TYPE_CHECKING:
    from ..episode import CameraStream, Hand
    from ..models.kinematic_model import KinematicModel
    from ..overlay.overlay_models import ModelLayout

__all__ = ["DEX_RGB", "FORCE_VMAX", "GLOVE_RGB", "HandLog", "glove_forces", "log_glove_overlays"]

#: Force (N) at the top of the taxel colour map.
FORCE_VMAX = 2.0
GLOVE_RGB = {"right": (255, 215, 0), "left": (0, 215, 255)}
DEX_RGB = {"right": (255, 70, 200), "left": (170, 110, 255)}


@dataclass
class HandLog:
    """One posed hand model logged per chunk: link transforms, skeleton, pad transforms + taxel colours."""

    prefix: str  # world/glove/right
    model: KinematicModel
    layout: ModelLayout
    rgb: tuple[int, int, int]
    taxels: bool

    def log_static(self, rec: rr.RecordingStream) -> None:
        lay = self.layout
        for li, link in enumerate(lay.link_names):
            sel = np.flatnonzero(lay.box_link == li)
            if not len(sel):
                continue
            T = lay.T_link_box[sel]
            rec.log(
                f"{self.prefix}/links/{link}",
                rr.Boxes3D(
                    centers=T[:, :3, 3],
                    half_sizes=lay.box_size[sel] / 2,
                    quaternions=matrix_to_xyzw(T[:, :3, :3]),
                    colors=rgba8(lay.box_rgba[sel]),
                    fill_mode="solid",
                ),
                static=True,
            )
        rec.log(f"{self.prefix}/skeleton", rr.LineStrips3D.from_fields(colors=[self.rgb], radii=0.0015), static=True)
        if self.taxels:
            for pi, pad in enumerate(lay.pad_names):
                a, b = int(lay.pad_slices[pi]), int(lay.pad_slices[pi + 1])
                if b > a:
                    rec.log(f"{self.prefix}/pads/{pad}", rr.Points3D(lay.taxel_local[a:b], radii=0.0015), static=True)

    def pose(self, q: np.ndarray, T_world_wrist: np.ndarray) -> np.ndarray:
        """(k, F, 4, 4) world poses of ``layout.fk_frames`` for (k, J) ``q`` and (k, 4, 4) wrists."""
        lay = self.layout
        out = np.empty((len(q), len(lay.fk_frames), 4, 4))
        for i in range(len(q)):
            out[i] = (T_world_wrist[i] @ lay.T_wrist_base) @ self.model.frame_poses(q[i], lay.fk_frames)
        return out

    def log_chunk(
        self,
        rec: rr.RecordingStream,
        frames: np.ndarray,
        times_us: np.ndarray,
        T_frames: np.ndarray,
        forces: np.ndarray | None,
    ) -> None:
        """``T_frames`` (k, F, 4, 4) from :meth:`pose`; ``forces`` (k, N) normal force (N) or None."""
        lay = self.layout
        k = len(frames)
        if k == 0:
            return
        for li, link in enumerate(lay.link_names):
            if np.any(lay.box_link == li):
                send_transforms(rec, f"{self.prefix}/links/{link}", frames, times_us, T_frames[:, li])
        if len(lay.edges):
            seg = T_frames[:, :, :3, 3][:, lay.edges]  # (k, E, 2, 3)
            rec.send_columns(
                f"{self.prefix}/skeleton",
                indexes=[frame_column(frames), time_column(times_us)],
                columns=rr.LineStrips3D.columns(strips=seg.reshape(-1, 2, 3)).partition(np.full(k, len(lay.edges))),
            )
        if not self.taxels:
            return
        for pi, pad in enumerate(lay.pad_names):
            a, b = int(lay.pad_slices[pi]), int(lay.pad_slices[pi + 1])
            if b <= a:
                continue
            ent = f"{self.prefix}/pads/{pad}"
            send_transforms(rec, ent, frames, times_us, T_frames[:, lay.pad_frame[pi]])
            if forces is not None:
                colors = force_colors(forces[:, a:b].reshape(-1), vmax=FORCE_VMAX)
                rec.send_columns(
                    ent,
                    indexes=[frame_column(frames), time_column(times_us)],
                    columns=rr.Points3D.columns(colors=colors).partition(np.full(k, b - a)),
                )


def glove_forces(hand: Hand, layout: ModelLayout, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(k, N) per-taxel normal force and (k, P) per-pad totals (N) from (k, width) tactile rows."""
    k = len(rows)
    forces = np.zeros((k, layout.n_taxels))
    totals = np.zeros((k, len(layout.pad_names)))
    if hand.tactile_layout is None:
        return forces, totals
    by_name = {p.name: p for p in hand.tactile_layout.pads}
    for i, pad in enumerate(layout.pad_names):
        p = by_name.get(pad)
        if p is None:
            continue
        pf = decode_pad(rows, p)
        a, b = int(layout.pad_slices[i]), int(layout.pad_slices[i + 1])
        if pf.forces is not None and pf.forces.shape[1] == b - a:
            forces[:, a:b] = pf.forces[:, :, 2]
            totals[:, i] = forces[:, a:b].sum(axis=1)
        else:
            totals[:, i] = pf.total
    return forces, totals


def log_glove_overlays(
    rec: rr.RecordingStream,
    views: list[tuple[CameraStream, np.ndarray]],
    layout: ModelLayout,
    frames: np.ndarray,
    times_us: np.ndarray,
    T_frames: np.ndarray,
    forces: np.ndarray | None,
    side: str,
) -> None:
    """Glove skeleton (LineStrips2D) and in-contact taxels (Points2D) in every camera's pixel frame."""
    k = len(frames)
    if k == 0:
        return
    L = len(layout.link_names)
    links = T_frames[:, :L, :3, 3].reshape(-1, 3)
    contact = None
    if forces is not None and layout.n_taxels:
        T_pads = T_frames[:, layout.pad_frame]  # (k, P, 4, 4)
        T_tax = T_pads[:, layout.taxel_pad]  # (k, N, 4, 4)
        taxels = np.einsum("knij,nj->kni", T_tax[..., :3, :3], layout.taxel_local) + T_tax[..., :3, 3]
        mask = forces > CONTACT_THRESHOLD
        contact = (taxels[mask], forces[mask], mask.sum(axis=1))
    for cam, T_wc in views:
        base = camera_entity(cam.name) + f"/overlay/glove_{side}"
        uv, _ = project_points(links, T_world_cam=T_wc, K=cam.K, dist=cam.dist)
        uv = uv.reshape(k, L, 2) + 0.5  # OpenCV pixel centres at integers; Rerun's at +0.5
        seg = uv[:, layout.edges]  # (k, E, 2, 2)
        good = np.isfinite(seg).all(axis=(2, 3))
        rec.send_columns(
            base + "/skeleton",
            indexes=[frame_column(frames), time_column(times_us)],
            # float32: what Rerun stores 2D points as (it would convert them itself)
            columns=rr.LineStrips2D.columns(strips=seg[good].astype(np.float32)).partition(good.sum(axis=1)),
        )
        if contact is not None:
            pts, f, counts = contact
            puv, _ = project_points(pts, T_world_cam=T_wc, K=cam.K, dist=cam.dist)
            puv = np.nan_to_num(puv + 0.5, nan=-1e4)
            rec.send_columns(
                base + "/contacts",
                indexes=[frame_column(frames), time_column(times_us)],
                columns=rr.Points2D.columns(positions=puv, colors=force_colors(f, vmax=FORCE_VMAX)).partition(counts),
            )
