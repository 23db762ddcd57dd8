"""Log a DF-2 episode to Rerun: an ``.rrd`` file (written atomically) or a spawned viewer.

::

    log_episode("episode_..._glove.hdf5", Path("out.rrd"))            # -> Path("out.rrd")
    log_episode(episode, None, spawn=True, solution="solve")          # viewer, with the retargeted DexH13

Timelines: ``frame`` (sequence: observation frame index) and ``time`` (timestamp from the episode's
microsecond clock; video frames carry their own camera clock). Entity tree (``<cam>`` is ``CameraStream.name``,
``<side>`` ``right``/``left``)::

    world/cameras/<cam>                  Transform3D T_world_cam (static), Pinhole (K, size, RDF = OpenCV)
    world/cameras/<cam>/video            AssetVideo (MP4: stream copy or re-encoded, ``video=``) +
                                         VideoFrameReference per video frame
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
import functools
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import rerun as rr

from ..atomic import atomic_path
from ._columns import send_series, send_transforms, series_names
from .blueprint import APPLICATION_ID, camera_entity, episode_blueprint
from .cameras import is_main_stream, log_camera_static, log_camera_video
from .hands import DEX_RGB, GLOVE_RGB, HandLog, glove_forces, log_glove_overlays
from .images import log_image_frames
from .retargeting import SolutionArg, log_solution_series, resolve_solutions
from .robot import log_painted, log_robot
from .transcode import VideoMode

if TYPE_CHECKING:
    from ..episode import CameraStream, Episode
    from ..render.playback import RobotPlayback
    from ..render.preview import Painter

__all__ = ["CameraProgressFn", "LogStats", "ProgressFn", "log_episode", "log_image_frames"]

#: ``progress(done, total)``: observation frames logged so far.
ProgressFn = Callable[[int, int], Any]
#: ``progress(camera, done, total)``: pictures of that camera re-encoded so far.
CameraProgressFn = Callable[[str, int, int], Any]


@dataclass
class LogStats:
    """What one :func:`log_episode` call did: seconds per stage, cameras by how their video went in."""

    seconds: dict[str, float]
    video_assets: list[str]
    image_cameras: list[str]
    remuxed: dict[str, str]
    n_frames: int


@contextlib.contextmanager
def _opened(episode: str | Path | Episode) -> Iterator[Episode]:
    """``episode`` itself when open (the caller closes it), else the file opened for the ``with`` block."""
    from ..episode.reader import Episode as OpenEpisode
    from ..episode.reader import open_episode

    if isinstance(episode, OpenEpisode):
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
    stats: dict[str, LogStats] | None = None,
    robot: RobotPlayback | None = None,
    painted: Sequence[tuple[str, Painter]] = (),
    video: VideoMode = "copy",
    video_progress: CameraProgressFn | None = None,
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
    ``video``: how camera videos go in (:data:`~.transcode.VIDEO_MODES`): "copy" (stream copy, the payload's
    codec), "h264" or "av1" (every camera re-encoded to that codec unless it already is);
    ``video_progress(camera, done, total)``: pictures re-encoded of each camera.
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
        # no retargeting pane without a solution: not solving by default keeps `log` to what was asked (a
        # solve with default parameters would show a DexH13 the reviewed parameters may not give)
        bp = episode_blueprint([c.name for c in cams if c.kind == "rgb" or c.stream == "color"] or
                               [c.name for c in cams], sides=list(ep.hands),
                               retarget=solution is not None)  # fmt: skip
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
                jpeg_quality=jpeg_quality, video=video, video_progress=video_progress,
            )  # fmt: skip
            if robot is not None:
                log_robot(rec, robot, ep.timestamps_us, chunk=max(8, chunk_frames))
            for name, painter in painted:
                log_painted(rec, ep, name, painter, jpeg_quality=jpeg_quality)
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
    video: VideoMode,
    video_progress: CameraProgressFn | None,
) -> LogStats:
    from ..overlay.overlay_models import OverlayModels

    secs: dict[str, float] = {}
    t0 = time.perf_counter()
    n = ep.n_frames
    obs_ts = ep.timestamps_us
    frames_all = np.arange(n)
    sols = resolve_solutions(ep, solution)
    secs["solve"] = time.perf_counter() - t0

    # -- static: cameras, videos -----------------------------------------------------------------------------
    t = time.perf_counter()
    video_assets: list[str] = []
    image_cams: list[str] = []
    how: dict[str, str] = {}
    for cam in cams:
        log_camera_static(rec, cam)
        per_camera = None if video_progress is None else functools.partial(video_progress, cam.name)
        kind, info = log_camera_video(rec, ep, cam, image_max_width=image_max_width, jpeg_quality=jpeg_quality,
                                      video=video, progress=per_camera)  # fmt: skip
        (video_assets if kind == "video" else image_cams).append(cam.name)
        how[cam.name] = info
    secs["cameras"] = time.perf_counter() - t

    # -- models -------------------------------------------------------------------------------------------------
    t = time.perf_counter()
    models = OverlayModels.for_episode(ep)
    gloves: dict[str, HandLog] = {}
    dexes: dict[str, HandLog] = {}
    for side in models.gloves:
        if side not in ep.hands or ep.hands[side].paths.handpose is None:
            continue
        gloves[side] = HandLog(f"world/glove/{side}", models.gloves[side], models.layout("glove", side),
                              GLOVE_RGB.get(side, (255, 255, 255)), taxels)  # fmt: skip
        gloves[side].log_static(rec)
        if side in sols:
            dexes[side] = HandLog(f"world/dexh13/{side}", models.dexh13[side], models.layout("dexh13", side),
                                 DEX_RGB.get(side, (255, 255, 255)), False)  # fmt: skip
            dexes[side].log_static(rec)
    for obj in ep.objects:
        mesh = models.object_meshes.get(obj.name)
        if mesh is not None:
            rec.log(f"world/objects/{obj.name}", rr.Asset3D(path=mesh.path), static=True)
    for side, hand in ep.hands.items():
        if hand.paths.joints is not None:
            series_names(rec, f"series/glove/{side}/joints", hand.joint_names)
        if hand.tactile_layout is not None:
            series_names(rec, f"series/tactile/{side}", [p.name for p in hand.tactile_layout.pads])
    views = []
    for cam in cams:
        wanted = is_main_stream(cam) if overlays is True else not isinstance(overlays, bool) and cam.name in overlays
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
                send_series(rec, f"series/glove/{side}/joints", fr, ts, hand.joints(slice(a, b)))
            tactile = hand.tactile_layout
            rows = hand.tactile_rows(slice(a, b)) if tactile is not None else None
            if rows is not None and tactile is not None:
                pads = hand.tactile(slice(a, b))
                send_series(rec, f"series/tactile/{side}", fr, ts,
                            np.stack([pads[p.name].total for p in tactile.pads], axis=1))  # fmt: skip
            gl = gloves.get(side)
            if gl is None:
                continue
            T_wrist = hand.T_world_wrist(slice(a, b))
            ok = np.isfinite(T_wrist).all(axis=(1, 2))
            q_raw = hand.joints(slice(a, b)) if hand.paths.joints is not None else None
            q = (gl.model.q_from_named(q_raw, hand.joint_names) if q_raw is not None
                 else np.zeros((b - a, len(gl.model.joint_names))))  # fmt: skip
            forces = glove_forces(hand, gl.layout, rows)[0] if rows is not None else None
            T_frames = gl.pose(q[ok], T_wrist[ok])
            f_ok = None if forces is None else forces[ok]
            gl.log_chunk(rec, fr[ok], ts[ok], T_frames, f_ok)
            if views:
                log_glove_overlays(rec, views, gl.layout, fr[ok], ts[ok], T_frames, f_ok, side)
            if side in dexes:
                sol = sols[side]
                m = min(b, int(sol.n_solved))
                if m > a:
                    dx = dexes[side]
                    Tq = dx.pose(np.asarray(sol.q[a:m]), np.asarray(sol.T_world_wrist[a:m]))
                    dx.log_chunk(rec, fr[: m - a], ts[: m - a], Tq, None)
        for obj in ep.objects:
            T, valid = obj.pose_and_valid(slice(a, b))
            send_transforms(rec, f"world/objects/{obj.name}", fr[valid], ts[valid], T[valid])
        if progress is not None:
            progress(b, n)
    secs["frames"] = time.perf_counter() - t

    t = time.perf_counter()
    for side, sol in sols.items():
        log_solution_series(rec, side, sol, models.dexh13.get(side), obs_ts)
    secs["series"] = time.perf_counter() - t
    return LogStats(secs, video_assets, image_cams, how, n)
