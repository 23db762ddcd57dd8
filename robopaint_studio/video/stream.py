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
from pathlib import Path
from typing import Any

import av
import numpy as np

from ..cpus import cpu_budget
from ._decode import DecodeCursor, IndexedPayload, scaled_size
from .errors import VideoError
from .h5io import ByteSource, H5ByteReader
from .index import FrameIndex, build_index, load_or_build_index
from .proxy import ProxyBuilder
from .sniff import detect_container

__all__ = ["VideoStream"]


def _byte_source(source: Any) -> tuple[ByteSource, str, str]:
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
        self._payload: IndexedPayload | None = None
        self._cursor: DecodeCursor | None = None
        self._held: tuple[int, av.VideoFrame] | None = None  # the last decoded frame
        self._lock = threading.RLock()
        self._closed = False
        self._proxy_opts = (proxy_max_width, proxy_quality)
        self._proxy: ProxyBuilder | None = None
        n = len(self.src)
        if n < 8:
            raise VideoError(self._msg(f"expected a video payload, got {n} bytes"))
        try:
            self.container = detect_container(np.asarray(self.src[:64], dtype=np.uint8).tobytes())
        except VideoError as e:
            raise VideoError(self._msg(str(e))) from None
        if proxy:
            self._proxy = ProxyBuilder(self._indexed_payload, key=self.key, cache_dir=self.cache_dir,
                                       threads=threads, max_width=proxy_max_width, quality=proxy_quality)

    @property
    def proxy_requested(self) -> bool:
        """Whether this stream builds / serves an MJPEG proxy."""
        return self._proxy is not None

    # -- index ------------------------------------------------------------------------------------------
    def _msg(self, text: str) -> str:
        return f"{self.label}: {text}"

    def ensure_index(self) -> FrameIndex:
        """Build or load the frame index (idempotent)."""
        return self._indexed_payload().index

    def _indexed_payload(self) -> IndexedPayload:
        """The payload with its frame index, built or loaded on the first call."""
        with self._lock:
            if self._payload is None:
                rd = H5ByteReader(self.src)
                try:
                    if self.index_cache:
                        idx = load_or_build_index(rd, self.container, key=self.key, cache_dir=self.cache_dir)
                    else:
                        idx = build_index(rd, self.container)
                except VideoError as e:
                    raise VideoError(self._msg(str(e))) from None
                self._payload = IndexedPayload.build(self.src, idx)
            return self._payload

    @property
    def index(self) -> FrameIndex:
        """The frame index (built on first access)."""
        return self._payload.index if self._payload is not None else self.ensure_index()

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

    def _convert(self, vf: av.VideoFrame, mw: int | None) -> np.ndarray:
        # swscale's threads (PyAV >= 17 reformats multithreaded) keep to the process's CPU budget, when it has one
        threads = cpu_budget()
        if mw is None:
            return vf.to_ndarray(format="rgb24", threads=threads)
        w, h = scaled_size(self.width, self.height, mw)
        return vf.reformat(width=w, height=h, format="rgb24", interpolation="AREA", threads=threads).to_ndarray()

    def _decode_to(self, k: int) -> av.VideoFrame:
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
                    cur = self._cursor = DecodeCursor(self._indexed_payload(), start, skip and not idx.annexb,
                                                      threads=self.threads)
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

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self._drop_cursor()
