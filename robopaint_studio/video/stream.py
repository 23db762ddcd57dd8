"""Frame-exact random and sequential access to one bare video payload (HDF5 dataset, file or bytes).

How frames are numbered is described in :mod:`.index`.  Annex-B streams are decoded by feeding the indexed
access units straight to a codec context (no demuxer, no probing per seek); Matroska/MP4 use the container's
seek and match frames by pts (non-reference frames before the target are skipped with ``skip_frame=NONREF``).

Truncated payloads: the index counts what is there.  Matroska/MP4 trim pts gaps after the cut, so every
counted frame is exact (an MP4 whose moov was cut off raises VideoError).  A cut Annex-B stream has a partial
last access unit and, with B-frames, pictures whose display slot is unknowable without timestamps, so its last
few (<= B-frames + 2) frames may be damaged or misnumbered, or raise VideoError.
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections import OrderedDict
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import av
import numpy as np

from .errors import VideoError
from .h5io import H5ByteReader
from .index import FrameIndex, build_index, load_or_build_index
from .sniff import detect_container

_AV_FORMAT = {"matroska": "matroska", "mp4": "mp4"}


def _byte_source(source: Any) -> tuple[Any, str, str]:
    """(1-D uint8 sliceable, default cache key, default label) for a dataset, path or bytes-like."""
    if hasattr(source, "id") and hasattr(source, "file") and hasattr(source, "shape"):  # h5py.Dataset
        fname = os.path.abspath(source.file.filename)
        return source, f"h5:{fname}:{source.name}", f"{os.path.basename(fname)}:{source.name}"
    if isinstance(source, str | Path):
        p = Path(source)
        if not p.is_file():
            raise VideoError(f"{p}: expected a video file, found none")
        if p.stat().st_size == 0:
            return np.zeros(0, np.uint8), f"file:{p.resolve()}", str(p)
        st = p.stat()
        return np.memmap(p, dtype=np.uint8, mode="r"), f"file:{p.resolve()}:{st.st_mtime_ns}", str(p)
    try:
        arr = np.frombuffer(memoryview(source).cast("B"), dtype=np.uint8)
    except TypeError as e:
        raise VideoError(f"expected an h5py.Dataset, a path or a bytes-like payload, got {type(source)}") from e
    return arr, "bytes", "<bytes>"


class _Cursor:
    """An open decoder positioned somewhere in the stream, yielding (display index, av.VideoFrame)."""

    def __init__(self, stream: VideoStream, j: int, skip_nonref: bool) -> None:
        self.last = int(stream.index.seek_display[j]) - 1  # display index of the last frame produced
        self.target = self.last + 1
        self.skip_nonref = skip_nonref
        self.frames: Iterator[tuple[int, Any]] | None = None
        self._s = stream
        self._j = j
        self.frames = self._annexb() if stream.index.annexb else self._container()

    def _ctx(self, ctx: Any) -> Any:
        if self._s.threads != 1:
            ctx.thread_type = "AUTO"
            ctx.thread_count = self._s.threads
        return ctx

    def _annexb(self) -> Iterator[tuple[int, Any]]:
        idx, s = self._s.index, self._s
        ctx = self._ctx(av.CodecContext.create(idx.codec, "r"))
        d0 = int(np.searchsorted(s.decode_pos, idx.seek_pos[self._j]))
        disp = int(idx.seek_display[self._j])
        rd = H5ByteReader(s.src)
        n = len(s.decode_pos)
        for i in range(d0, n + 1):
            if i < n:
                a, b = int(s.decode_pos[i]), int(s.decode_end[i])
                data = rd.read_at(a, b - a)
                if i == d0 and not idx.seek_has_params[self._j]:
                    data = idx.header + data
                pkt: Any = av.Packet(data)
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

    def _container(self) -> Iterator[tuple[int, Any]]:
        idx, s = self._s.index, self._s
        c = av.open(H5ByteReader(s.src), format=_AV_FORMAT[idx.container], mode="r")
        try:
            st = c.streams.video[0]
            self._ctx(st.codec_context)
            if self._j > 0:
                c.seek(int(idx.seek_pts[self._j]), stream=st, backward=True, any_frame=False)
            to_disp = s.pts_to_display
            try:
                for pkt in c.demux(st):
                    if pkt.size and self.skip_nonref:
                        d = to_disp.get(pkt.pts if pkt.pts is not None else pkt.dts, -1)
                        early = d >= 0 and idx.decode_index[d] < idx.decode_index[self.target]
                        st.codec_context.skip_frame = "NONREF" if early else "DEFAULT"
                    elif pkt.size == 0:
                        st.codec_context.skip_frame = "DEFAULT"
                    for f in st.codec_context.decode(pkt):
                        d = to_disp.get(f.pts, -1)
                        if d >= 0:
                            yield d, f
            except (av.FFmpegError, EOFError):
                if not idx.truncated:
                    raise
        finally:
            c.close()

    def close(self) -> None:
        if self.frames is not None:
            self.frames.close()  # type: ignore[attr-defined]
            self.frames = None


class VideoStream:
    """Decode DISPLAY-order frames of an HEVC/H.264 Annex-B, Matroska or MP4 payload, frame-exactly.

    ``source``: an ``h5py.Dataset`` (1-D uint8), a file path or a bytes-like object.  The frame index is built
    (one demux pass, no decoding) or loaded from the cache on first use.  Sequential requests continue the open
    decoder; random requests restart at the nearest seek point <= k.  ``proxy=True`` builds an MJPEG proxy in
    the background (see :mod:`.proxy`) and serves frames from it once ready (JPEG quality, not bit-exact).
    """

    def __init__(
        self,
        source: Any,
        *,
        key: str | None = None,
        cache_dir: str | Path | None = None,
        lru_frames: int = 32,
        lru_bytes: int = 48 << 20,
        label: str | None = None,
        index_cache: bool = True,
        threads: int = 0,
        skip_nonref: bool = True,
        proxy: bool = False,
        proxy_max_width: int | None = None,
        proxy_quality: int = 90,
    ) -> None:
        self.src, default_key, default_label = _byte_source(source)
        self.label = label or default_label
        self.key = key or default_key
        self.cache_dir = None if cache_dir is None else Path(cache_dir)
        self.index_cache = index_cache
        self.threads = threads
        self.skip_nonref = skip_nonref
        self._lru: OrderedDict[tuple[int, int | None], np.ndarray] = OrderedDict()
        self._lru_max = max(0, lru_frames)
        # Bounded in bytes too: 32 full 1920x1200 frames would be 220 MB per camera.
        self._lru_bytes_max = max(0, lru_bytes)
        self._lru_bytes = 0
        self.lru_hits = 0
        self.decoder_restarts = 0  # decoders (re)started at a seek point; sequential access keeps one going
        self._index: FrameIndex | None = None
        self._cursor: _Cursor | None = None
        self._held: tuple[int, Any] | None = None  # the last decoded av.VideoFrame
        self._lock = threading.RLock()
        self._closed = False
        self._proxy_opts = (proxy_max_width, proxy_quality)
        self._proxy: Any = None
        n = len(self.src)
        if n < 8:
            raise VideoError(self._msg(f"expected a video payload, got {n} bytes"))
        try:
            self.container = detect_container(np.asarray(self.src[:64], dtype=np.uint8).tobytes())
        except VideoError as e:
            raise VideoError(self._msg(str(e))) from None
        if proxy:
            from .proxy import ProxyBuilder

            self._proxy = ProxyBuilder(self, max_width=proxy_max_width, quality=proxy_quality)

    @property
    def proxy_requested(self) -> bool:
        """Whether this stream builds / serves an MJPEG proxy."""
        return self._proxy is not None

    # -- index ------------------------------------------------------------------------------------------
    def _msg(self, text: str) -> str:
        return f"{self.label}: {text}"

    def ensure_index(self) -> FrameIndex:
        """Build or load the frame index (idempotent)."""
        with self._lock:
            if self._index is None:
                rd = H5ByteReader(self.src)
                try:
                    if self.index_cache:
                        idx = load_or_build_index(rd, self.container, key=self.key, cache_dir=self.cache_dir)
                    else:
                        idx = build_index(rd, self.container)
                except VideoError as e:
                    raise VideoError(self._msg(str(e))) from None
                self._setup(idx)
            return self._index  # type: ignore[return-value]

    def _setup(self, idx: FrameIndex) -> None:
        if idx.annexb:
            self.decode_pos = idx.decode_pos
            self.decode_end = np.append(self.decode_pos[1:], len(self.src))
        else:
            self.pts_to_display = {int(p): i for i, p in enumerate(idx.pts)}
        self._index = idx

    @property
    def index(self) -> FrameIndex:
        """The frame index (built on first access)."""
        return self._index if self._index is not None else self.ensure_index()

    @property
    def num_frames(self) -> int:
        return self.index.num_frames

    @property
    def width(self) -> int:
        return self.index.width

    @property
    def height(self) -> int:
        return self.index.height

    @property
    def codec(self) -> str:
        return self.index.codec

    @property
    def fps(self) -> float | None:
        return self.index.fps

    @property
    def index_from_cache(self) -> bool:
        """Whether the index was loaded from the cache rather than built."""
        return self.index.from_cache

    def __len__(self) -> int:
        return self.num_frames

    # -- frames -----------------------------------------------------------------------------------------
    def frame(self, k: int, *, max_width: int | None = None) -> np.ndarray:
        """DISPLAY-order frame ``k`` (0-based) as a read-only (H, W, 3) uint8 RGB array.

        ``max_width`` downscales (aspect kept) for thumbnails.
        """
        with self._lock:
            if self._closed:
                raise VideoError(self._msg("stream is closed"))
            n = self.num_frames
            if not isinstance(k, int | np.integer) or not 0 <= k < n:
                raise VideoError(self._msg(f"expected a frame number in 0..{n - 1}, got {k}"))
            k = int(k)
            mw = None if max_width is None or max_width >= self.width else int(max_width)
            hit = self._lru.get((k, mw))
            if hit is not None:
                self._lru.move_to_end((k, mw))
                self.lru_hits += 1
                return hit
            arr = self._proxy.frame(k, mw) if self._proxy is not None else None
            if arr is None:
                arr = self._convert(self._decode_to(k), mw)
            arr.flags.writeable = False
            if self._lru_max and arr.nbytes <= self._lru_bytes_max:
                self._lru[(k, mw)] = arr
                self._lru_bytes += arr.nbytes
                while len(self._lru) > self._lru_max or self._lru_bytes > self._lru_bytes_max:
                    self._lru_bytes -= self._lru.popitem(last=False)[1].nbytes
            return arr

    def _size_for(self, mw: int | None) -> tuple[int, int]:
        if mw is None:
            return self.width, self.height
        w = max(2, mw)
        return w, max(2, round(self.height * w / self.width))

    def _convert(self, vf: Any, mw: int | None) -> np.ndarray:
        if mw is None:
            return vf.to_ndarray(format="rgb24")
        w, h = self._size_for(mw)
        return vf.reformat(width=w, height=h, format="rgb24", interpolation="AREA").to_ndarray()

    def _decode_to(self, k: int) -> Any:
        if self._held is not None and self._held[0] == k:
            return self._held[1]
        idx = self.index
        j = idx.seek_for(k)
        cur = self._cursor
        attempts = [(j, self.skip_nonref), (j, False), (0, False)]
        if cur is not None and cur.frames is not None and cur.last < k and idx.seek_display[j] <= cur.last + 1:
            attempts.insert(0, (-1, cur.skip_nonref))
        tried: set[tuple[int, bool]] = set()
        for start, skip in attempts:
            if (start, skip) in tried:
                continue
            tried.add((start, skip))
            if start >= 0:
                self._drop_cursor()
                self.decoder_restarts += 1
                try:
                    cur = self._cursor = _Cursor(self, start, skip and not idx.annexb)
                except (av.FFmpegError, EOFError) as e:
                    raise VideoError(self._msg(f"cannot open the {idx.container} payload for decoding: {e}")) from e
            assert cur is not None and cur.frames is not None
            cur.target = k
            try:
                for d, f in cur.frames:
                    cur.last = d
                    if d == k:
                        self._held = (k, f)
                        return f
                    if d > k:
                        break
                else:
                    cur.frames = None
            except (av.FFmpegError, EOFError) as e:
                self._drop_cursor()
                raise VideoError(self._msg(f"decoding failed before frame {k} of {idx.num_frames}: {e}")) from e
        self._drop_cursor()
        raise VideoError(
            self._msg(
                f"frame {k} of {idx.num_frames} could not be decoded: the {idx.codec} stream ended or is "
                "damaged before it (truncated payload?)"
            )
        )

    def _drop_cursor(self) -> None:
        if self._cursor is not None:
            self._cursor.close()
            self._cursor = None

    # -- proxy ------------------------------------------------------------------------------------------
    @property
    def proxy_ready(self) -> bool:
        """Whether an MJPEG proxy is built and serving frames."""
        return self._proxy is not None and self._proxy.ready

    def wait_proxy(self, timeout: float | None = None) -> bool:
        """Block until the proxy is built (or failed); returns :attr:`proxy_ready`."""
        if self._proxy is None:
            return False
        self._proxy.wait(timeout)
        return self.proxy_ready

    # -- lifetime ---------------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the proxy builder, close decoders and drop cached frames."""
        if self._proxy is not None:
            self._proxy.close()
        with self._lock:
            self._closed = True
            self._drop_cursor()
            self._held = None
            self._lru.clear()
            self._lru_bytes = 0

    def __enter__(self) -> VideoStream:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self._drop_cursor()
