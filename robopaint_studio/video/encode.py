"""Incremental H.265/H.264/AV1 encoding to Annex-B, Matroska or MP4 through PyAV (closed, long GOPs)."""

from __future__ import annotations

import io
import os
from collections.abc import Iterable
from fractions import Fraction
from pathlib import Path
from typing import Any, BinaryIO, Literal

import av
import numpy as np
from av.video.stream import VideoStream as AvVideoStream

from ..cpus import cpu_budget, drop_realtime, realtime_threads
from .errors import VideoError

_ENCODER = {"hevc": "libx265", "h264": "libx264", "av1": "libsvtav1"}
#: SVT-AV1's speed presets for x26x's names (13 is its fastest; "ultrafast" maps to 12, nearly as fast and
#: noticeably smaller)
_SVT_PRESET = {"ultrafast": "12", "superfast": "11", "veryfast": "10", "faster": "9", "fast": "8", "medium": "6"}


class VideoEncoder:
    """Encode RGB frames one by one.

    Closed GOPs of exactly ``gop`` frames (x265 ``open-gop=0``, x264 ``open_gop=0``, scene-cut keyframes off
    unless ``scenecut=True``), so decoding from any keyframe yields that keyframe's display index onwards.
    ``bframes=None`` keeps the encoder's preset default. AV1 (SVT-AV1, MP4 or Matroska only): key frames every
    ``gop`` frames, ``preset`` as x26x names it (mapped to SVT's numbers) or SVT's own number, no ``bframes``.
    """

    def __init__(
        self,
        out: BinaryIO | str | Path,
        *,
        codec: Literal["hevc", "h264", "av1"],
        container: Literal["annexb", "matroska", "mp4"],
        width: int,
        height: int,
        fps: float,
        gop: int = 250,
        crf: int = 28,
        preset: str = "ultrafast",
        bframes: int | None = None,
        scenecut: bool = False,
        threads: int | None = None,
    ) -> None:
        if codec not in _ENCODER:
            raise VideoError(f"expected codec 'hevc', 'h264' or 'av1', got {codec!r}")
        if codec == "av1" and container == "annexb":
            raise VideoError("AV1 has no Annex-B stream here: expected container 'matroska' or 'mp4'")
        if container not in ("annexb", "matroska", "mp4"):
            raise VideoError(f"expected container 'annexb', 'matroska' or 'mp4', got {container!r}")
        if width % 2 or height % 2 or width <= 0 or height <= 0:
            raise VideoError(f"expected positive even frame sizes for yuv420p, got {width}x{height}")
        self.width, self.height = int(width), int(height)
        fmt = codec if container == "annexb" else container
        self._own = isinstance(out, str | Path)
        self._out: BinaryIO = open(out, "wb") if isinstance(out, str | Path) else out  # noqa: SIM115 - close()
        # bitexact: no random segment UID or muxing date, so the same frames always give the same bytes.
        self._oc = av.open(self._out, mode="w", format=fmt, options={"fflags": "+bitexact"})
        rate = Fraction(fps).limit_denominator(1001)
        st = self._oc.add_stream(_ENCODER[codec], rate=rate)
        if not isinstance(st, AvVideoStream):  # a video codec always gives a video stream; said for the checker
            raise VideoError(f"{_ENCODER[codec]} did not open a video stream")
        st.width, st.height, st.pix_fmt = self.width, self.height, "yuv420p"
        st.time_base = 1 / rate
        self._time_base = 1 / rate
        threads = threads if threads is not None else cpu_budget()
        if threads is not None:
            st.codec_context.thread_count = threads
        opts: dict[str, str] = {"preset": preset, "crf": str(crf)}
        if codec == "hevc":
            params = [f"keyint={gop}", f"min-keyint={gop}", "open-gop=0", "log-level=error"]
            if not scenecut:
                params.append("scenecut=0")
            if bframes is not None:
                params += [f"bframes={bframes}", "b-adapt=0"]
            opts["x265-params"] = ":".join(params)
            if container == "mp4":
                st.codec_context.codec_tag = "hvc1"
        elif codec == "av1":
            os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints its whole configuration at level 3 (info)
            opts["preset"] = _SVT_PRESET.get(preset, preset)
            # SVT-AV1 keyframes: every gop frames, no scene-change ones (so every GOP is the same length)
            opts["svtav1-params"] = f"keyint={gop}:scd={int(scenecut)}"
        else:
            params = [f"keyint={gop}", f"min-keyint={gop}", "open-gop=0"]
            if not scenecut:
                params.append("scenecut=0")
            if bframes is not None:
                params += [f"bframes={bframes}", "b-adapt=0"]
            opts["x264-params"] = ":".join(params)
        st.options = dict(opts)
        self._st = st
        self._n = 0
        self._closed = False
        # SVT-AV1 opens (at the first frame) with real-time threads when run as root: put back after it
        self._realtime_before = realtime_threads() if codec == "av1" else None

    @property
    def frames_added(self) -> int:
        """Frames passed to :meth:`add` so far."""
        return self._n

    def add(self, frame_rgb: np.ndarray) -> None:
        """Encode one (height, width, 3) uint8 RGB frame."""
        if self._closed:
            raise VideoError("encoder already closed")
        a = np.asarray(frame_rgb)
        if a.shape != (self.height, self.width, 3) or a.dtype != np.uint8:
            raise VideoError(f"expected a ({self.height}, {self.width}, 3) uint8 RGB frame, got {a.shape} {a.dtype}")
        vf = av.VideoFrame.from_ndarray(np.ascontiguousarray(a), format="rgb24")
        vf.pts = self._n
        self._n += 1
        self._encode(vf)

    def _encode(self, frame: av.VideoFrame | None) -> None:
        for pkt in self._st.encode(frame):
            self._oc.mux(pkt)
        if self._realtime_before is not None and (self._n == 1 or frame is None):
            drop_realtime(keep=self._realtime_before)

    def add_video_frame(self, frame: av.VideoFrame) -> None:
        """Encode one decoded picture as it is (no RGB round trip: a transcode's frames go straight in)."""
        if self._closed:
            raise VideoError("encoder already closed")
        if (frame.width, frame.height) != (self.width, self.height):
            raise VideoError(f"expected a {self.width}x{self.height} picture, got {frame.width}x{frame.height}")
        vf = frame if frame.format.name == "yuv420p" else frame.reformat(format="yuv420p")
        vf.pts = self._n
        vf.time_base = self._time_base  # else PyAV rescales the pts from the source's clock
        vf.pict_type = av.video.frame.PictureType.NONE  # the source's I/P/B choice is not ours to keep
        self._n += 1
        self._encode(vf)

    def close(self) -> None:
        """Flush the encoder and finish the container (closes ``out`` only if it was a path)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._encode(None)
        finally:
            self._oc.close()
            if self._own:
                self._out.close()

    def __enter__(self) -> VideoEncoder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def encode_frames(frames: Iterable[np.ndarray], **kw: Any) -> bytes:
    """Encode ``frames`` into bytes; ``width``/``height`` default to the first frame's size."""
    it = iter(frames)
    try:
        first = np.asarray(next(it))
    except StopIteration:
        raise VideoError("expected at least one frame to encode") from None
    kw.setdefault("height", first.shape[0])
    kw.setdefault("width", first.shape[1])
    kw.setdefault("fps", 30.0)
    buf = io.BytesIO()
    with VideoEncoder(buf, **kw) as enc:
        enc.add(first)
        for f in it:
            enc.add(f)
    return buf.getvalue()
