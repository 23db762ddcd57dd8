"""Cameras of an episode in Rerun: pose and pinhole (static), and the video as an MP4 ``AssetVideo`` with a
frame reference per video frame (JPEG images per observation frame where the payload cannot be remuxed)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

from ..video.errors import VideoError
from ._columns import frame_column, time_column
from .blueprint import camera_entity
from .images import log_image_frames
from .remux import RemuxError, mp4_for_rerun
from .transcode import TranscodeProgress, VideoMode, transcode_for_rerun

if TYPE_CHECKING:
    from ..episode import CameraStream, Episode

__all__ = ["camera_fps", "is_main_stream", "log_camera_static", "log_camera_video"]


def is_main_stream(cam: CameraStream) -> bool:
    """RGB cameras and RGB-D colour streams (not the stereo eyes)."""
    return cam.kind == "rgb" or cam.stream == "color"


def log_camera_static(rec: rr.RecordingStream, cam: CameraStream) -> None:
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


def camera_fps(cam: CameraStream) -> float:
    ts = cam.timestamps_us
    if len(ts) < 2:
        return 30.0
    step = float(np.median(np.diff(ts)))
    return 1e6 / step if step > 0 else 30.0


def log_camera_video(
    rec: rr.RecordingStream,
    ep: Episode,
    cam: CameraStream,
    *,
    image_max_width: int,
    jpeg_quality: int,
    video: VideoMode = "copy",
    progress: TranscodeProgress | None = None,
) -> tuple[str, str]:
    """AssetVideo + frame references (returns ("video", source container)) or JPEG frames ("images", why).

    ``video``: "copy" puts the payload in as it is (remuxed to MP4), "h264" / "av1" re-encode it
    (:mod:`.transcode`; ``progress(done, total)`` per picture) unless it already is that codec.
    """
    ent = camera_entity(cam.name) + "/video"
    ds = cam.payload()  # the payload dataset, read in blocks by the remuxer
    cam_ts = cam.timestamps_us
    obs_ts = ep.timestamps_us
    try:
        if video in ("h264", "av1") and video != cam.video().codec:
            mp4 = transcode_for_rerun(ds, codec=video, fps=camera_fps(cam), n_frames=cam.video().num_frames,
                                      progress=progress)  # fmt: skip
        else:
            mp4 = mp4_for_rerun(ds, fps=camera_fps(cam))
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
            indexes=[frame_column(near), time_column(cam_ts[:m])],
            columns=rr.VideoFrameReference.columns_nanos(pts_ns[:m]),
        )
        return "video", mp4.container
    except (RemuxError, VideoError, RuntimeError, ValueError) as exc:
        why = str(exc)
    stream = cam.video()  # a payload that cannot be decoded at all fails here, naming the file and HDF5 path
    al = cam.alignment()
    frames = np.arange(ep.n_frames)
    images = (stream.frame(int(k), max_width=image_max_width) for k in al.frame)
    log_image_frames(rec, ent, images, frames=frames, times_us=obs_ts, jpeg_quality=jpeg_quality)
    return "images", why
