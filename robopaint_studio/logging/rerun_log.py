"""Log a DF-2 episode to Rerun: an ``.rrd`` file (written atomically) or a spawned viewer.

::

    log_episode("episode_..._glove.hdf5", Path("out.rrd"))            # -> Path("out.rrd")
    log_episode(episode, None, spawn=True, solution="solve")          # viewer, with the retargeted DexH13

Timelines: ``frame`` (sequence: observation frame index) and ``time`` (timestamp from the episode's
microsecond clock; video frames carry their own camera clock). Entity tree (``<cam>`` is ``CameraStream.name``,
``<side>`` ``right``/``left``)::

    world/cameras/<cam>                  Transform3D T_world_cam (static), Pinhole (K, size, RDF = OpenCV)
    world/cameras/<cam>/video            AssetVideo (MP4, stream copy) + VideoFrameReference per video frame
                                         (or EncodedImage JPEGs per observation frame where remux is impossible)
    world/cameras/<cam>/overlay/glove_<side>/skeleton   LineStrips2D per frame (pixels, distorted image)
    world/cameras/<cam>/overlay/glove_<side>/contacts   Points2D of taxels in contact, coloured by force
    world/glove/<side>/links/<link>      Transform3D T_world_link per frame + static Boxes3D (link frame)
    world/glove/<side>/skeleton          LineStrips3D per frame (world)
    world/glove/<side>/pads/<pad>        Transform3D T_world_pad per frame + static Points3D (pad frame),
                                         per-frame colours = normal force (turbo, 0..force_vmax N)
    world/objects/<name>                 Transform3D T_world_obj per valid frame + static Asset3D mesh
    world/dexh13/<side>/links/<link>     as the glove, when a solution is given
    series/glove/<side>/joints           Scalars (n, 29) named by the episode's joint names (rad)
    series/tactile/<side>                Scalars (n, P) per-pad totals (N), named by pad
    series/retarget/<side>/losses        Scalars per loss term; .../iterations, .../metrics (when solved)
    images/...                           hook for painted renders: :func:`log_image_frames`

Transforms are ``T_world_x`` 4x4 (metres) sent as translation + 3x3 matrix (no quaternion crosses the
boundary; the few box rotations sent are ``xyzw`` as Rerun wants). Per-frame data is computed and sent in
chunks of frames with ``rr.send_columns``: memory is bounded by one chunk plus one camera's MP4 payload.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import cv2
import numpy as np
import rerun as rr

from ..atomic import atomic_path
from ..geometry import project_points
from ..overlay.draw import force_colors
from ..retarget.tactile import CONTACT_THRESHOLD
from ..video.errors import VideoError
from .blueprint import APPLICATION_ID, camera_entity, episode_blueprint
from .remux import RemuxError, mp4_for_rerun

if TYPE_CHECKING:
    from ..episode import CameraStream, Episode
    from ..models.kinematic_model import KinematicModel
    from ..overlay.overlay_models import ModelLayout

__all__ = ["LogStats", "log_episode", "log_image_frames"]

ProgressFn = Callable[[int, int], Any]
SolutionArg = Literal["solve"] | Mapping[str, Any] | None

#: Force (N) at the top of the taxel colour map.
FORCE_VMAX = 2.0
GLOVE_RGB = {"right": (255, 215, 0), "left": (0, 215, 255)}
DEX_RGB = {"right": (255, 70, 200), "left": (170, 110, 255)}


@dataclass
class LogStats:
    """What one :func:`log_episode` call did: seconds per stage, cameras by how their video went in."""

    seconds: dict[str, float]
    video_assets: list[str]
    image_cameras: list[str]
    remuxed: dict[str, str]
    n_frames: int


# ---------------------------------------------------------------------------------------------------------------
# small helpers


def _time_col(times_us: np.ndarray) -> rr.TimeColumn:
    """The ``time`` timeline from microseconds since the Unix epoch."""
    return rr.TimeColumn("time", timestamp=np.asarray(times_us, np.int64).astype("datetime64[us]"))


def _frame_col(frames: np.ndarray) -> rr.TimeColumn:
    return rr.TimeColumn("frame", sequence=np.asarray(frames, np.int64))


def _send_transforms(
    rec: rr.RecordingStream, entity: str, frames: np.ndarray, times_us: np.ndarray, T: np.ndarray
) -> None:
    """Per-frame ``T_world_x`` (k, 4, 4) as Transform3D columns (translation + mat3x3)."""
    if len(frames) == 0:
        return
    rec.send_columns(
        entity,
        indexes=[_frame_col(frames), _time_col(times_us)],
        columns=rr.Transform3D.columns(translation=T[:, :3, 3], mat3x3=T[:, :3, :3]),
    )


def _matrix_to_xyzw(R: np.ndarray) -> np.ndarray:
    """(B, 3, 3) rotations -> (B, 4) quaternions ``xyzw`` (Rerun's order)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(np.asarray(R, np.float64).reshape(-1, 3, 3)).as_quat()


def _rgba8(rgba: np.ndarray) -> np.ndarray:
    return np.clip(np.round(np.asarray(rgba, np.float64) * 255), 0, 255).astype(np.uint8)


# ---------------------------------------------------------------------------------------------------------------
# images hook (painted renders, JPEG fallback)


def log_image_frames(
    rec: rr.RecordingStream,
    entity: str,
    images: Iterable[np.ndarray],
    *,
    frames: Sequence[int],
    times_us: Sequence[int],
    jpeg_quality: int = 80,
    chunk: int = 32,
) -> int:
    """Log (H, W, 3) uint8 RGB images as JPEG ``EncodedImage`` at observation ``frames`` / ``times_us``.

    ``images`` is consumed lazily (an iterator of an (n, H, W, 3) stream is fine): at most ``chunk`` encoded
    JPEGs are held at a time. Returns the number of images logged. This is the hook painted renders use:
    ``log_image_frames(rec, "world/cameras/RGB_Camera0/painted", renders, frames=..., times_us=...)``.
    """
    blobs: list[bytes] = []
    idx: list[int] = []
    n = 0
    frames = list(frames)
    times = list(times_us)

    def flush() -> None:
        if not blobs:
            return
        rec.send_columns(
            entity,
            indexes=[_frame_col(np.asarray([frames[i] for i in idx])), _time_col(np.asarray([times[i] for i in idx]))],
            columns=rr.EncodedImage.columns(blob=blobs, media_type=["image/jpeg"] * len(blobs)),
        )
        blobs.clear()
        idx.clear()

    for i, img in enumerate(images):
        if i >= len(frames):
            raise ValueError(f"more images than frames ({len(frames)}) for {entity}")
        ok, enc = cv2.imencode(".jpg", cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR),
                               [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])  # fmt: skip
        if not ok:
            raise ValueError(f"JPEG encoding failed for {entity} frame {frames[i]}")
        blobs.append(enc.tobytes())
        idx.append(i)
        n += 1
        if len(blobs) >= chunk:
            flush()
    flush()
    return n


# ---------------------------------------------------------------------------------------------------------------
# cameras


def _is_main_stream(cam: CameraStream) -> bool:
    """RGB cameras and RGB-D colour streams (not the stereo eyes)."""
    return cam.kind == "rgb" or cam.stream == "color"


def _log_camera_static(rec: rr.RecordingStream, cam: CameraStream) -> None:
    ent = camera_entity(cam.name)
    try:
        T = cam.camera().T_world_cam
        rec.log(ent, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]), static=True)
    except Exception:  # noqa: BLE001 - a camera without extrinsics still shows its images
        pass
    rec.log(
        ent,
        rr.Pinhole(
            image_from_camera=np.asarray(cam.K, np.float64),
            resolution=[cam.width, cam.height],
            camera_xyz=rr.ViewCoordinates.RDF,
            image_plane_distance=0.15,
        ),
        static=True,
    )


def _camera_fps(cam: CameraStream) -> float:
    ts = cam.timestamps_us
    if len(ts) < 2:
        return 30.0
    step = float(np.median(np.diff(ts)))
    return 1e6 / step if step > 0 else 30.0


def _log_camera_video(
    rec: rr.RecordingStream, ep: Episode, cam: CameraStream, *, image_max_width: int, jpeg_quality: int
) -> tuple[str, str]:
    """AssetVideo + frame references (returns ("video", source container)) or JPEG frames ("images", why)."""
    ent = camera_entity(cam.name) + "/video"
    ds = cam.payload()  # the payload dataset, read in blocks by the remuxer
    cam_ts = cam.timestamps_us
    obs_ts = ep.timestamps_us
    try:
        mp4 = mp4_for_rerun(ds, fps=_camera_fps(cam))
        asset = rr.AssetVideo(contents=mp4.data, media_type="video/mp4")
        pts_ns = np.asarray(asset.read_frame_timestamps_nanos(), np.int64)
        stream_frames = cam.video().num_frames
        if len(pts_ns) < stream_frames:
            raise RemuxError(f"MP4 has {len(pts_ns)} frames, stream {stream_frames}")
        pts_ns = pts_ns[len(pts_ns) - stream_frames :]  # leading undecodable pictures are not counted
        m = min(stream_frames, len(cam_ts))
        rec.log(ent, asset, static=True)
        near = np.clip(np.searchsorted(obs_ts, cam_ts[:m] - (np.diff(obs_ts).mean() / 2 if len(obs_ts) > 1 else 0)),
                       0, len(obs_ts) - 1)  # fmt: skip
        rec.send_columns(
            ent,
            indexes=[_frame_col(near), _time_col(cam_ts[:m])],
            columns=rr.VideoFrameReference.columns_nanos(pts_ns[:m]),
        )
        return "video", mp4.container
    except (RemuxError, VideoError, RuntimeError, ValueError) as exc:
        why = str(exc)
    video = cam.video()  # a payload that cannot be decoded at all fails here, naming the file and HDF5 path
    al = cam.alignment()
    frames = np.arange(ep.n_frames)
    images = (video.frame(int(k), max_width=image_max_width) for k in al.frame)
    log_image_frames(rec, ent, images, frames=frames, times_us=obs_ts, jpeg_quality=jpeg_quality)
    return "images", why


# ---------------------------------------------------------------------------------------------------------------
# hands


@dataclass
class _HandLog:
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
                    quaternions=_matrix_to_xyzw(T[:, :3, :3]),
                    colors=_rgba8(lay.box_rgba[sel]),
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
                _send_transforms(rec, f"{self.prefix}/links/{link}", frames, times_us, T_frames[:, li])
        if len(lay.edges):
            seg = T_frames[:, :, :3, 3][:, lay.edges]  # (k, E, 2, 3)
            rec.send_columns(
                f"{self.prefix}/skeleton",
                indexes=[_frame_col(frames), _time_col(times_us)],
                columns=rr.LineStrips3D.columns(strips=seg.reshape(-1, 2, 3)).partition(np.full(k, len(lay.edges))),
            )
        if not self.taxels:
            return
        for pi, pad in enumerate(lay.pad_names):
            a, b = int(lay.pad_slices[pi]), int(lay.pad_slices[pi + 1])
            if b <= a:
                continue
            ent = f"{self.prefix}/pads/{pad}"
            _send_transforms(rec, ent, frames, times_us, T_frames[:, lay.pad_frame[pi]])
            if forces is not None:
                colors = force_colors(forces[:, a:b].reshape(-1), vmax=FORCE_VMAX)
                rec.send_columns(
                    ent,
                    indexes=[_frame_col(frames), _time_col(times_us)],
                    columns=rr.Points3D.columns(colors=colors).partition(np.full(k, b - a)),
                )


def _glove_forces(hand: Any, layout: ModelLayout, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(k, N) per-taxel normal force and (k, P) per-pad totals (N) from (k, width) tactile rows."""
    from ..episode.tactile import decode_pad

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


# ---------------------------------------------------------------------------------------------------------------
# time series


def _send_series(
    rec: rr.RecordingStream, entity: str, frames: np.ndarray, times_us: np.ndarray, values: np.ndarray
) -> None:
    """(k, C) values as one Scalars entity with C series per row."""
    values = np.asarray(values, np.float64).reshape(len(frames), -1)
    rec.send_columns(
        entity,
        indexes=[_frame_col(frames), _time_col(times_us)],
        columns=rr.Scalars.columns(scalars=values.reshape(-1)).partition(np.full(len(frames), values.shape[1])),
    )


def _series_names(rec: rr.RecordingStream, entity: str, names: Sequence[str]) -> None:
    rec.log(entity, rr.SeriesLines(names=list(names)), static=True)


# ---------------------------------------------------------------------------------------------------------------
# the episode


def _solve(ep: Episode, solution: SolutionArg, progress: ProgressFn | None) -> dict[str, Any]:
    if solution is None:
        return {}
    if isinstance(solution, str):
        if solution != "solve":
            raise ValueError(f"solution must be None, 'solve' or {{side: EpisodeSolution}}, not {solution!r}")
        from ..retarget.jobs import RetargetSession
        from ..retarget.params import RetargetParams

        return dict(RetargetSession(ep).solve_episode(RetargetParams(), progress=progress))
    return dict(solution)


@contextlib.contextmanager
def _opened(episode: str | Path | Episode) -> Any:
    from ..episode.reader import Episode as _Episode
    from ..episode.reader import open_episode

    if isinstance(episode, _Episode):
        yield episode
        return
    ep = open_episode(episode)
    try:
        yield ep
    finally:
        ep.close()


def log_episode(
    episode: str | Path | Episode,
    out: str | Path | None = None,
    *,
    spawn: bool = False,
    cameras: Sequence[str] | None = None,
    solution: SolutionArg = None,
    progress: ProgressFn | None = None,
    max_memory_mb: int = 512,
    overlays: bool | Sequence[str] = True,
    taxels: bool = True,
    chunk_frames: int = 150,
    image_max_width: int = 640,
    jpeg_quality: int = 80,
    stats: dict[str, Any] | None = None,
    robot: Any = None,
    painted: Sequence[tuple[str, Any]] = (),
) -> Path | None:
    """Log ``episode`` (a path or an open :class:`Episode`) to ``out`` (``.rrd``) and/or a spawned viewer.

    ``cameras``: camera names to include (default: every camera with video). ``solution``: ``"solve"`` runs
    :meth:`RetargetSession.solve_episode` with default parameters, or ``{side: EpisodeSolution}``; None: no
    DexH13. ``progress(done, total)``: observation frames logged. ``max_memory_mb``: the spawned viewer's
    memory limit (the writer itself holds one chunk of ``chunk_frames`` frames and one camera's MP4).
    ``overlays``: 2D glove skeleton and contact taxels per camera: True for the RGB cameras and RGB-D colour
    streams (not the stereo eyes), False for none, or a list of camera names; ``taxels``: 3D taxel points.
    ``stats``: filled with a :class:`LogStats` under ``"stats"``. ``robot``: a
    :class:`~robopaint_studio.render.playback.RobotPlayback` (the arm and DexH13 as MuJoCo draws them, and the
    arm IK's errors); ``painted``: ``[(camera name, Painter)]`` painted renders logged under that camera.
    Returns the ``.rrd`` path (written atomically: temporary name, then rename) or None when only spawning.
    """
    if out is None and not spawn:
        raise ValueError("log_episode needs an output path, spawn=True, or both")
    out_path = None if out is None else Path(out)
    with _opened(episode) as ep, contextlib.ExitStack() as stack:
        cams = [c for c in ep.cameras if c.has_video and (cameras is None or c.name in cameras)]
        if cameras is not None:
            missing = set(cameras) - {c.name for c in cams}
            if missing:
                raise KeyError(f"{ep.label}: no cameras {sorted(missing)} with video")
        bp = episode_blueprint([c.name for c in cams if c.kind == "rgb" or c.stream == "color"] or
                               [c.name for c in cams], sides=list(ep.hands))  # fmt: skip
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=ep.stem, send_properties=False)
        tmp = None
        if out_path is not None:
            tmp = stack.enter_context(atomic_path(out_path))
        if spawn and tmp is not None:
            rr.spawn(connect=False, memory_limit=f"{max_memory_mb}MB")
            rec.set_sinks(rr.GrpcSink(), rr.FileSink(tmp))
            rec.send_blueprint(bp)
        elif spawn:
            rec.spawn(memory_limit=f"{max_memory_mb}MB", default_blueprint=bp)
        else:
            rec.save(tmp, default_blueprint=bp)  # type: ignore[arg-type]
        try:
            st = _log_all(
                rec, ep, cams, solution=solution, progress=progress, overlays=overlays, taxels=taxels,
                chunk_frames=max(8, chunk_frames), image_max_width=image_max_width,
                jpeg_quality=jpeg_quality,
            )  # fmt: skip
            if robot is not None:
                _log_robot(rec, robot, ep.timestamps_us, chunk=max(8, chunk_frames))
            for name, painter in painted:
                _log_painted(rec, ep, name, painter, jpeg_quality=jpeg_quality)
        finally:
            rec.flush()
            if tmp is not None:
                rec.disconnect()
        if stats is not None:
            stats["stats"] = st
    return out_path


def _log_all(
    rec: rr.RecordingStream,
    ep: Episode,
    cams: list[CameraStream],
    *,
    solution: SolutionArg,
    progress: ProgressFn | None,
    overlays: bool | Sequence[str],
    taxels: bool,
    chunk_frames: int,
    image_max_width: int,
    jpeg_quality: int,
) -> LogStats:
    from ..overlay.overlay_models import OverlayModels

    secs: dict[str, float] = {}
    t0 = time.perf_counter()
    n = ep.n_frames
    obs_ts = ep.timestamps_us
    frames_all = np.arange(n)
    sols = _solve(ep, solution, None)
    secs["solve"] = time.perf_counter() - t0

    # -- static: cameras, videos -----------------------------------------------------------------------------
    t = time.perf_counter()
    video_assets, image_cams, how = [], [], {}
    for cam in cams:
        _log_camera_static(rec, cam)
        kind, info = _log_camera_video(rec, ep, cam, image_max_width=image_max_width, jpeg_quality=jpeg_quality)
        (video_assets if kind == "video" else image_cams).append(cam.name)
        how[cam.name] = info
    secs["cameras"] = time.perf_counter() - t

    # -- models -------------------------------------------------------------------------------------------------
    t = time.perf_counter()
    models = OverlayModels.for_episode(ep)
    gloves: dict[str, _HandLog] = {}
    dexes: dict[str, _HandLog] = {}
    for side in models.gloves:
        if side not in ep.hands or ep.hands[side].paths.handpose is None:
            continue
        gloves[side] = _HandLog(f"world/glove/{side}", models.gloves[side], models.layout("glove", side),
                                GLOVE_RGB.get(side, (255, 255, 255)), taxels)  # fmt: skip
        gloves[side].log_static(rec)
        if side in sols:
            dexes[side] = _HandLog(f"world/dexh13/{side}", models.dexh13[side], models.layout("dexh13", side),
                                   DEX_RGB.get(side, (255, 255, 255)), False)  # fmt: skip
            dexes[side].log_static(rec)
    for obj in ep.objects:
        mesh = models.object_meshes.get(obj.name)
        if mesh is not None:
            rec.log(f"world/objects/{obj.name}", rr.Asset3D(path=mesh.path), static=True)
    for side, hand in ep.hands.items():
        if hand.paths.joints is not None:
            _series_names(rec, f"series/glove/{side}/joints", hand.joint_names)
        if hand.tactile_layout is not None:
            _series_names(rec, f"series/tactile/{side}", [p.name for p in hand.tactile_layout.pads])
    views = []
    for cam in cams:
        wanted = _is_main_stream(cam) if overlays is True else bool(overlays) and cam.name in overlays
        if not wanted:
            continue
        with contextlib.suppress(Exception):
            views.append((cam, cam.camera().T_world_cam))
            for side in gloves:
                base = camera_entity(cam.name) + f"/overlay/glove_{side}"
                rgb = GLOVE_RGB.get(side, (255, 255, 255))
                rec.log(base + "/skeleton", rr.LineStrips2D.from_fields(colors=[rgb], radii=1.5), static=True)
                rec.log(base + "/contacts", rr.Points2D.from_fields(radii=2.5), static=True)
    secs["models"] = time.perf_counter() - t

    # -- per chunk ------------------------------------------------------------------------------------------------
    t = time.perf_counter()
    for a in range(0, n, chunk_frames):
        b = min(n, a + chunk_frames)
        fr, ts = frames_all[a:b], obs_ts[a:b]
        for side, hand in ep.hands.items():
            if hand.paths.joints is not None:
                _send_series(rec, f"series/glove/{side}/joints", fr, ts, hand.joints(slice(a, b)))
            rows = hand.tactile_rows(slice(a, b)) if hand.tactile_layout is not None else None
            if rows is not None:
                pads = hand.tactile(slice(a, b))
                _send_series(rec, f"series/tactile/{side}", fr, ts,
                             np.stack([pads[p.name].total for p in hand.tactile_layout.pads], axis=1))  # fmt: skip
            gl = gloves.get(side)
            if gl is None:
                continue
            T_wrist = hand.T_world_wrist(slice(a, b))
            ok = np.isfinite(T_wrist).all(axis=(1, 2))
            q_raw = hand.joints(slice(a, b)) if hand.paths.joints is not None else None
            q = (gl.model.q_from_named(q_raw, hand.joint_names) if q_raw is not None
                 else np.zeros((b - a, len(gl.model.joint_names))))  # fmt: skip
            forces = _glove_forces(hand, gl.layout, rows)[0] if rows is not None else None
            T_frames = gl.pose(q[ok], T_wrist[ok])
            f_ok = None if forces is None else forces[ok]
            gl.log_chunk(rec, fr[ok], ts[ok], T_frames, f_ok)
            if views:
                _log_overlays(rec, views, gl.layout, fr[ok], ts[ok], T_frames, f_ok, side)
            if side in dexes:
                sol = sols[side]
                m = min(b, int(getattr(sol, "n_solved", len(sol.q))))
                if m > a:
                    dx = dexes[side]
                    Tq = dx.pose(np.asarray(sol.q[a:m]), np.asarray(sol.T_world_wrist[a:m]))
                    dx.log_chunk(rec, fr[: m - a], ts[: m - a], Tq, None)
        for obj in ep.objects:
            T, valid = obj.pose_and_valid(slice(a, b))
            _send_transforms(rec, f"world/objects/{obj.name}", fr[valid], ts[valid], T[valid])
        if progress is not None:
            progress(b, n)
    secs["frames"] = time.perf_counter() - t

    t = time.perf_counter()
    for side, sol in sols.items():
        _log_solution_series(rec, side, sol, models.dexh13.get(side), obs_ts)
    secs["series"] = time.perf_counter() - t
    return LogStats(secs, video_assets, image_cams, how, n)


def _log_overlays(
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
            indexes=[_frame_col(frames), _time_col(times_us)],
            columns=rr.LineStrips2D.columns(strips=seg[good]).partition(good.sum(axis=1)),
        )
        if contact is not None:
            pts, f, counts = contact
            puv, _ = project_points(pts, T_world_cam=T_wc, K=cam.K, dist=cam.dist)
            puv = np.nan_to_num(puv + 0.5, nan=-1e4)
            rec.send_columns(
                base + "/contacts",
                indexes=[_frame_col(frames), _time_col(times_us)],
                columns=rr.Points2D.columns(positions=puv, colors=force_colors(f, vmax=FORCE_VMAX)).partition(counts),
            )


def _log_solution_series(
    rec: rr.RecordingStream, side: str, sol: Any, dex: KinematicModel | None, obs_ts: np.ndarray
) -> None:
    """Losses per term, iterations and per-frame metrics of one hand's :class:`EpisodeSolution`."""
    m = int(getattr(sol, "n_solved", len(sol.q)))
    if m == 0:
        return
    fr = np.arange(m)
    ts = obs_ts[:m]
    losses = getattr(sol, "losses", {}) or {}
    if losses:
        names = sorted(losses)
        _series_names(rec, f"series/retarget/{side}/losses", names)
        _send_series(rec, f"series/retarget/{side}/losses", fr, ts,
                     np.stack([np.asarray(losses[k][:m], np.float64) for k in names], axis=1))  # fmt: skip
    if getattr(sol, "iterations", None) is not None:
        _series_names(rec, f"series/retarget/{side}/iterations", ["iterations"])
        _send_series(rec, f"series/retarget/{side}/iterations", fr, ts, np.asarray(sol.iterations[:m], np.float64))
    metrics: dict[str, np.ndarray] = {}
    if dex is not None:
        from ..retarget.metrics import coupling_violation, joints_at_limits

        q = np.asarray(sol.q[:m], np.float64)
        metrics["joints_at_limits"] = np.asarray(joints_at_limits(q, dex.lower, dex.upper), np.float64).reshape(m)
        metrics["coupling_violation_rad"] = np.asarray(coupling_violation(q), np.float64).reshape(m)
    if getattr(sol, "converged", None) is not None:
        metrics["converged"] = np.asarray(sol.converged[:m], np.float64)
    if metrics:
        names = list(metrics)
        _series_names(rec, f"series/retarget/{side}/metrics", names)
        _send_series(rec, f"series/retarget/{side}/metrics", fr, ts, np.stack([metrics[k] for k in names], axis=1))


# ---------------------------------------------------------------------------------------------------------------
# the robot (arm + DexH13 as the renderer draws them) and painted renders


def _log_robot(rec: rr.RecordingStream, playback: Any, obs_ts: np.ndarray, *, chunk: int) -> None:
    """Every robot geom of the playback's MuJoCo scene as a static mesh under ``world/robot/geom_<id>`` with
    per-frame ``T_world_geom``, and the arm IK's wrist errors and reach under ``series/robot/ik``."""
    from ..render.geom_mesh import geom_mesh, geom_poses

    model = playback.scene.model
    geoms = []
    for g in sorted(playback.scene.segment_ids["robot"]):
        mesh = geom_mesh(model, g)
        if mesh is None:
            continue
        rgb = _rgba8(model.geom_rgba[g])[:3]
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
            _send_transforms(rec, f"world/robot/geom_{g}", fr, ts, T[:, j])
    arm = playback.arm
    values = np.stack([arm.pos_err_m * 1000.0, np.degrees(arm.rot_err_rad), arm.reachable.astype(np.float64)], 1)
    _series_names(rec, "series/robot/ik", ["wrist error (mm)", "wrist error (deg)", "reachable"])
    _send_series(rec, "series/robot/ik", np.arange(n), obs_ts[:n], np.where(np.isfinite(values), values, np.nan))


def _log_painted(rec: rr.RecordingStream, ep: Episode, name: str, painter: Any, *, jpeg_quality: int) -> None:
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
