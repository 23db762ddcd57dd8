"""Video payloads re-encoded to an MP4 every Rerun viewer plays: H.264 or AV1 (PyAV, x264 / SVT-AV1).

The stream copy of :mod:`.remux` keeps the rig's HEVC, which a web viewer plays only where the browser's
WebCodecs has an HEVC decoder: Debian's Chromium has none (``VideoDecoder.isConfigSupported`` says false for
``hvc1`` / ``hev1`` and true for ``avc1`` / ``av01``), nor do many other browsers. Re-encoding costs time and
some size; :data:`VIDEO_MODES` says which choice does what.

Pictures go decoder -> encoder as they are (no RGB round trip), in display order, numbered 0, 1, ... at the
payload's frame rate, so frame k of the MP4 is frame k of the camera.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from typing import Any, Literal

import av
import numpy as np

from ..cpus import cpu_budget
from ..video import VideoEncoder, VideoError, detect_container
from ..video.h5io import H5ByteReader
from .remux import RemuxedVideo, RemuxError

__all__ = ["DEFAULT_VIDEO_MODE", "VIDEO_MODES", "TranscodeProgress", "VideoMode", "transcode_for_rerun"]

VideoMode = Literal["copy", "h264", "av1"]

#: What each ``video`` choice of ``log`` does, for ``--help`` and errors.
VIDEO_MODES: dict[str, str] = {
    "copy": "stream copy (fastest, no quality loss); HEVC cameras play only where the viewer decodes HEVC",
    "h264": "re-encode to H.264 (x264): plays in every web viewer",
    "av1": "re-encode to AV1 (SVT-AV1): smaller; plays in the web viewer and in the native one without ffmpeg",
}

#: What ``log`` and the workstation's "Write Rerun recording" use: Debian's Chromium decodes AV1 and H.264
#: (not HEVC) with WebCodecs; AV1 also plays in the native viewer with no ffmpeg installed (H.264 and HEVC
#: need one there), and is about the size of the HEVC source where H.264 is several times larger.
DEFAULT_VIDEO_MODE: VideoMode = "av1"

#: ``progress(done, total)``: pictures re-encoded so far of this payload.
TranscodeProgress = Callable[[int, int], Any]

#: Quality per codec: about the same look (x264's and SVT-AV1's CRF scales differ).
_CRF = {"h264": 23, "av1": 35}
#: Key frames every this many seconds: the viewer decodes from the key frame before the time shown.
GOP_SECONDS = 2.0

_DEMUXER = {"hevc": "hevc", "h264": "h264", "matroska": "matroska", "mp4": "mp4"}


def transcode_for_rerun(
    source: Any,
    *,
    codec: Literal["h264", "av1"],
    fps: float,
    n_frames: int | None = None,
    progress: TranscodeProgress | None = None,
) -> RemuxedVideo:
    """Re-encode the payload ``source`` (1-D uint8 dataset / array / bytes) to an MP4 of ``codec``.

    ``fps``: the output's frame rate (the camera's); ``n_frames``: the pictures expected, only for
    ``progress``. Raises :class:`RemuxError` when the payload cannot be decoded.
    """
    if codec not in _CRF:
        raise RemuxError(f"expected codec 'h264' or 'av1' to transcode to, got {codec!r}")
    if isinstance(source, bytes | bytearray | memoryview):
        source = np.frombuffer(source, dtype=np.uint8)
    container = detect_container(np.asarray(source[:64], dtype=np.uint8).tobytes())
    buf = io.BytesIO()
    total = n_frames or 0
    done = 0
    try:
        with av.open(H5ByteReader(source), format=_DEMUXER[container], mode="r") as src:
            ist = src.streams.video[0]
            ist.thread_type = "AUTO"
            threads = cpu_budget()
            if threads is not None:
                ist.codec_context.thread_count = threads
            encoder: VideoEncoder | None = None
            try:
                for frame in src.decode(ist):
                    if encoder is None:  # the size is the first picture's (a payload's header may not say)
                        encoder = VideoEncoder(buf, codec=codec, container="mp4", width=frame.width,
                                               height=frame.height, fps=fps, gop=max(1, round(GOP_SECONDS * fps)),
                                               crf=_CRF[codec], threads=threads)  # fmt: skip
                    encoder.add_video_frame(frame)
                    done += 1
                    if progress is not None and (done % 16 == 0 or done == total):
                        progress(done, max(total, done))
            finally:
                if encoder is not None:
                    encoder.close()
    except (av.FFmpegError, EOFError, ValueError, VideoError) as exc:
        raise RemuxError(f"cannot re-encode the {container} payload to {codec}: {exc}") from exc
    if done == 0:
        raise RemuxError(f"the {container} payload decoded to no pictures")
    if progress is not None:
        progress(done, max(total, done))
    return RemuxedVideo(buf.getvalue(), container, codec, True, done)
