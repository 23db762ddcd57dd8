"""An MJPEG proxy per stream, built once in a background thread into the user cache, for fast random access.

Layout: ``<digest>_w<width>_q<quality>.mjpg`` (concatenated JPEGs, full decode in display order) and a
``.npz`` beside it with the byte offsets (written last, atomically: its presence marks a complete proxy).
Frames served from the proxy are the right frames (numbered by a full sequential decode) at JPEG quality.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import cv2
import numpy as np

from ..atomic import atomic_open
from ..cpus import cpu_budget
from ..paths import cache_dir as user_cache_dir
from ._decode import DecodeCursor, IndexedPayload, scaled_size
from .h5io import H5ByteReader
from .index import payload_digest

__all__ = ["ProxyBuilder"]

_REDUCED = ((8, cv2.IMREAD_REDUCED_COLOR_8), (4, cv2.IMREAD_REDUCED_COLOR_4), (2, cv2.IMREAD_REDUCED_COLOR_2))


class ProxyBuilder:
    """Builds (or finds) the proxy of one payload in the background and serves frames from it.

    ``open_payload`` returns the payload with its frame index (called in the builder's thread: the index may
    still have to be built); ``key`` is the payload's cache key, ``cache_dir`` the stream's cache folder (None:
    the user cache) and ``threads`` its decoder threads.
    """

    def __init__(
        self,
        open_payload: Callable[[], IndexedPayload],
        *,
        key: str,
        cache_dir: Path | None,
        threads: int,
        max_width: int | None,
        quality: int,
    ) -> None:
        self._open_payload = open_payload
        self._key = key
        self._cache_dir = cache_dir
        self._threads = threads
        self._max_width = max_width
        self._quality = int(quality)
        self._payload: IndexedPayload | None = None
        self._stop = threading.Event()
        self._done = threading.Event()
        self._io_lock = threading.Lock()
        self.ready = False
        self.error: BaseException | None = None
        self.width = self.height = 0
        self._offsets: np.ndarray | None = None
        self._fh: BinaryIO | None = None
        self._thread = threading.Thread(target=self._run, name="video-proxy", daemon=True)
        self._thread.start()

    # -- building ---------------------------------------------------------------------------------------
    def _paths(self, payload: IndexedPayload) -> tuple[Path, Path]:
        if self._cache_dir is not None:
            root = Path(self._cache_dir) / "proxy"
            root.mkdir(parents=True, exist_ok=True)
        else:
            root = user_cache_dir("video_proxy")
        digest = payload_digest(H5ByteReader(payload.src), self._key)
        stem = f"{digest}_w{self.width}_q{self._quality}"
        return root / f"{stem}.mjpg", root / f"{stem}.npz"

    def _run(self) -> None:
        try:
            payload = self._payload = self._open_payload()
            idx = payload.index
            w = idx.width if self._max_width is None else min(idx.width, int(self._max_width))
            self.width, self.height = w, max(2, round(idx.height * w / idx.width))
            data, meta = self._paths(payload)
            if not self._try_open(data, meta, idx.num_frames):
                self._build(payload, data, meta)
                self._try_open(data, meta, idx.num_frames)
        except BaseException as e:  # surfaced through .error; the stream keeps decoding directly
            self.error = e
        finally:
            self._done.set()

    def _try_open(self, data: Path, meta: Path, num_frames: int) -> bool:
        try:
            with np.load(meta) as z:
                offsets = np.array(z["offsets"], dtype=np.int64)
            if len(offsets) != num_frames + 1 or not data.is_file():
                return False
            if data.stat().st_size != int(offsets[-1]):
                return False
        except Exception:
            return False
        self._offsets = offsets
        self._fh = open(data, "rb")  # noqa: SIM115 - closed in close()
        self.ready = True
        return True

    def _build(self, payload: IndexedPayload, data: Path, meta: Path) -> None:
        n = payload.index.num_frames
        offsets = np.full(n + 1, -1, dtype=np.int64)
        cur = DecodeCursor(payload, 0, False, threads=self._threads)
        try:
            with atomic_open(data, "wb") as f:
                pos = 0
                for d, vf in cur.frames or ():
                    if self._stop.is_set():
                        raise InterruptedError("proxy build stopped")
                    if not 0 <= d < n or offsets[d] >= 0:
                        continue
                    img = vf.reformat(
                        width=self.width, height=self.height, format="bgr24", interpolation="AREA",
                        threads=cpu_budget(),
                    ).to_ndarray()
                    ok, jpg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, self._quality])
                    if not ok:
                        raise RuntimeError("JPEG encoding failed")
                    offsets[d] = pos
                    f.write(jpg.tobytes())
                    pos += len(jpg)
                offsets[n] = pos
            # Frames that never decoded (damaged tail) get zero-length entries.
            for i in range(n - 1, -1, -1):
                if offsets[i] < 0:
                    offsets[i] = offsets[i + 1]
        finally:
            cur.close()
        with atomic_open(meta, "wb") as f:
            np.savez(f, offsets=offsets)

    # -- serving ----------------------------------------------------------------------------------------
    def wait(self, timeout: float | None = None) -> None:
        """Block until the build finished (or failed: :attr:`error`), at most ``timeout`` seconds."""
        self._done.wait(timeout)

    def frame(self, k: int, mw: int | None) -> np.ndarray | None:
        """Frame ``k`` as RGB at width ``mw`` (None: full) if the proxy is ready and sharp enough, else None."""
        if not self.ready or self._offsets is None or self._fh is None or self._payload is None:
            return None
        idx = self._payload.index
        tw, th = scaled_size(idx.width, idx.height, mw)
        if self.width < tw:
            return None
        a, b = int(self._offsets[k]), int(self._offsets[k + 1])
        if b <= a:
            return None
        with self._io_lock:
            self._fh.seek(a)
            buf = np.frombuffer(self._fh.read(b - a), dtype=np.uint8)
        flag = cv2.IMREAD_COLOR
        for factor, f in _REDUCED:
            if self.width // factor >= tw:
                flag = f
                break
        img = cv2.imdecode(buf, flag)
        if img is None:
            return None
        if img.shape[1] != tw or img.shape[0] != th:
            img = cv2.resize(img, (tw, th), interpolation=cv2.INTER_AREA)
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)

    def close(self) -> None:
        """Stop a build in progress and close the proxy file."""
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join()
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        self.ready = False
