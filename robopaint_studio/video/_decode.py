"""Decoding one payload from a seek point: what :class:`~.stream.VideoStream` and the proxy builder share.

:class:`IndexedPayload` is a payload's bytes with its frame index and the lookups decoding needs (built once
per stream); :class:`DecodeCursor` is an open decoder positioned at a seek point, yielding frames in display
order; :func:`scaled_size` is the size a frame is served at for a ``max_width``. None of it knows the stream,
so the stream and the proxy both build on it (no import loop between them).
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, field

import av
import numpy as np
from av.video.codeccontext import VideoCodecContext

from ..cpus import cpu_budget
from .h5io import ByteSource, H5ByteReader
from .index import FrameIndex

__all__ = ["DecodeCursor", "IndexedPayload", "scaled_size"]

_AV_FORMAT = {"matroska": "matroska", "mp4": "mp4"}


def scaled_size(width: int, height: int, max_width: int | None) -> tuple[int, int]:
    """``(w, h)`` of a ``width`` x ``height`` frame served at ``max_width`` (None: full size; aspect kept,
    both at least 2 px)."""
    if max_width is None:
        return width, height
    w = max(2, max_width)
    return w, max(2, round(height * w / width))


@dataclass(frozen=True)
class IndexedPayload:
    """A payload's bytes (``src``: 1-D uint8), its :class:`FrameIndex` and the per-stream lookups of decoding.

    ``decode_end``: byte end of every access unit in decode order (Annex-B; empty otherwise);
    ``pts_to_display``: display index of every pts (Matroska / MP4; empty for Annex-B).
    """

    src: ByteSource
    index: FrameIndex
    decode_end: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    pts_to_display: dict[int, int] = field(default_factory=dict)

    @classmethod
    def build(cls, src: ByteSource, index: FrameIndex) -> IndexedPayload:
        if index.annexb:
            return cls(src, index, decode_end=np.append(index.decode_pos[1:], len(src)))
        return cls(src, index, pts_to_display={int(p): i for i, p in enumerate(index.pts)})


class DecodeCursor:
    """An open decoder started at seek point ``j`` of ``payload``, yielding (display index, ``av.VideoFrame``).

    ``skip_nonref``: Matroska/MP4 skip non-reference frames decoded before :attr:`target` (set it to the
    frame wanted); ``threads``: decoder threads (0: FFmpeg's choice, 1: none). :attr:`last` is the display
    index of the last frame produced; :attr:`frames` is None once the stream is exhausted or closed.
    """

    def __init__(self, payload: IndexedPayload, j: int, skip_nonref: bool, *, threads: int = 0) -> None:
        self.last = int(payload.index.seek_display[j]) - 1
        self.target = self.last + 1
        self.skip_nonref = skip_nonref
        self._payload = payload
        self._j = j
        self._threads = threads or cpu_budget() or 0
        self.frames: Generator[tuple[int, av.VideoFrame], None, None] | None = (
            self._annexb() if payload.index.annexb else self._container()
        )

    def _ctx(self, ctx: av.CodecContext) -> av.CodecContext:
        if self._threads != 1:
            ctx.thread_type = "AUTO"
        ctx.thread_count = self._threads  # 1 said, not left to FFmpeg's default (a thread per core)
        return ctx

    def _annexb(self) -> Generator[tuple[int, av.VideoFrame], None, None]:
        p = self._payload
        idx = p.index
        ctx = av.CodecContext.create(idx.codec, "r")
        if not isinstance(ctx, VideoCodecContext):  # HEVC / H.264 always give one; said for the type checker
            raise TypeError(f"{idx.codec}: not a video codec")
        self._ctx(ctx)
        decode_pos = idx.decode_pos
        d0 = int(np.searchsorted(decode_pos, idx.seek_pos[self._j]))
        disp = int(idx.seek_display[self._j])
        rd = H5ByteReader(p.src)
        n = len(decode_pos)
        for i in range(d0, n + 1):
            if i < n:
                a, b = int(decode_pos[i]), int(p.decode_end[i])
                data = rd.read_at(a, b - a)
                if i == d0 and not idx.seek_has_params[self._j]:
                    data = idx.header + data
                pkt: av.Packet | None = av.Packet(data)
            else:
                pkt = None
            try:
                out = ctx.decode(pkt)
            except av.FFmpegError:
                if i < n - 1 and not idx.truncated:
                    raise
                out = []  # the partial last access unit of a truncated stream
            for f in out:
                yield disp, f
                disp += 1

    def _container(self) -> Generator[tuple[int, av.VideoFrame], None, None]:
        p = self._payload
        idx = p.index
        c = av.open(H5ByteReader(p.src), format=_AV_FORMAT[idx.container], mode="r")
        try:
            st = c.streams.video[0]
            self._ctx(st.codec_context)
            if self._j > 0:
                c.seek(int(idx.seek_pts[self._j]), stream=st, backward=True, any_frame=False)
            to_disp = p.pts_to_display
            try:
                for pkt in c.demux(st):
                    if pkt.size and self.skip_nonref:
                        pts = pkt.pts if pkt.pts is not None else pkt.dts
                        d = -1 if pts is None else to_disp.get(pts, -1)
                        early = d >= 0 and idx.decode_index[d] < idx.decode_index[self.target]
                        st.codec_context.skip_frame = "NONREF" if early else "DEFAULT"
                    elif pkt.size == 0:
                        st.codec_context.skip_frame = "DEFAULT"
                    for f in st.codec_context.decode(pkt):
                        d = -1 if f.pts is None else to_disp.get(f.pts, -1)
                        if d >= 0:
                            yield d, f
            except (av.FFmpegError, EOFError):
                if not idx.truncated:
                    raise
        finally:
            c.close()

    def close(self) -> None:
        if self.frames is not None:
            self.frames.close()
            self.frames = None
