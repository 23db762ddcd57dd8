"""A frame index of a bare video payload, built by one demux pass (no decoding), cached as .npz.

Display-order numbering
-----------------------
* Matroska / MP4: packets carry pts; display order is the packets sorted by pts.  Every keyframe packet is a
  seek point; its display index is its rank in pts order.  Decoding after a seek matches frames by pts, so
  open GOPs are handled too.
* Annex-B (no timestamps): a full decode outputs pictures in display order, so display index = output count.
  Pictures before an IRAP/IDR in decode order are all displayed before it, hence for an access unit at decode
  position ``i``:  display(IRAP) = i + number of leading pictures (HEVC RADL/RASL) that follow it, and decoding
  started at that IRAP first outputs display index ``i + n_RASL`` (RASL pictures are undecodable there and
  are dropped; with closed GOPs, as written by :mod:`.encode`, both equal ``i``).  H.264 seek points are IDRs
  only (x264 open-GOP I-frames are not used as seek points).  Non-key frames' display positions inside a GOP
  are not known without decoding; ``packet_pos`` for Annex-B lists packets in decode order (exact on keyframe
  rows when GOPs are closed).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import threading
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import numpy as np

from ..atomic import atomic_open
from ._nal import (
    H264_IDR,
    H264_PARAMS,
    HEVC_IRAP,
    HEVC_PARAMS,
    HEVC_RADL,
    HEVC_RASL,
    is_vcl,
    iter_nals,
    nal_type,
    params_bytes,
)
from .errors import VideoError
from .h5io import SeekableReader

INDEX_VERSION = 2
_HASH_SPAN = 64 * 1024
_AV_FORMAT = {"hevc": "hevc", "h264": "h264", "matroska": "matroska", "mp4": "mp4"}
_ARRAYS = (
    "pts",
    "keyframe",
    "packet_pos",
    "decode_index",
    "decode_pos",
    "seek_display",
    "seek_pos",
    "seek_pts",
    "seek_has_params",
)

#: Incremented by every :func:`build_index` call (tests and benchmarks read it to see cache hits).
build_count = 0
_count_lock = threading.Lock()


@dataclass
class FrameIndex:
    """Per-frame arrays in DISPLAY order plus the seek points of one video payload."""

    container: str
    codec: str
    width: int
    height: int
    num_frames: int
    time_base: Fraction | None
    fps: float | None
    pts: np.ndarray  # int64 (display order; synthetic 0..m-1 for Annex-B)
    keyframe: np.ndarray  # bool
    packet_pos: np.ndarray  # int64 byte offset of the frame's packet
    decode_index: np.ndarray  # int64 decode-order packet index of each display frame (identity for Annex-B)
    decode_pos: np.ndarray  # int64 byte offset of every packet in decode order
    seek_display: np.ndarray  # int64 first display index output when decoding starts at the seek point
    seek_pos: np.ndarray  # int64 byte offset of the seek point's packet
    seek_pts: np.ndarray  # int64 pts of the seek point (== seek_display for Annex-B)
    seek_has_params: np.ndarray  # bool: the seek packet carries its own parameter sets (Annex-B)
    header: bytes = b""  # Annex-B VPS/SPS/PPS (or SPS/PPS) to prefix when a seek packet lacks them
    truncated: bool = False  # demux stopped on an error before a clean end of stream
    from_cache: bool = field(default=False, compare=False)

    @property
    def annexb(self) -> bool:
        """True for bare elementary streams (no timestamps)."""
        return self.container in ("hevc", "h264")

    def seek_for(self, k: int) -> int:
        """Index of the last seek point whose first output frame is <= display frame ``k``."""
        j = int(np.searchsorted(self.seek_display, k, side="right")) - 1
        return max(j, 0)


def _streams(reader: SeekableReader, container: str) -> tuple[av.container.InputContainer, av.VideoStream]:
    reader.seek(0)
    try:
        c = av.open(reader, format=_AV_FORMAT[container], mode="r")
    except (av.FFmpegError, EOFError, ValueError) as e:
        raise VideoError(f"cannot open the payload as {container} (truncated or damaged?): {e}") from e
    if not c.streams.video:
        c.close()
        raise VideoError(f"expected a video stream in the {container} payload, found none")
    return c, c.streams.video[0]


def build_index(reader: SeekableReader, container: str) -> FrameIndex:
    """One demux pass over ``reader`` (an :class:`~.h5io.H5ByteReader` or any seekable binary file)."""
    global build_count
    with _count_lock:
        build_count += 1
    c, st = _streams(reader, container)
    try:
        codec = st.codec_context.name
        if codec not in ("hevc", "h264"):
            raise VideoError(f"expected an HEVC or H.264 video stream, found codec {codec!r}")
        width, height = int(st.codec_context.width), int(st.codec_context.height)
        tb = st.time_base
        rate = st.average_rate or st.guessed_rate
        fps = float(rate) if rate and container not in ("hevc", "h264") else None
        pos: list[int] = []
        sizes: list[int] = []
        pts: list[int | None] = []
        key: list[bool] = []
        types: list[int] = []
        params: list[bool] = []
        header = b""
        truncated = False
        annexb = container in ("hevc", "h264")
        try:
            for p in c.demux(st):
                if p.size == 0:
                    continue
                pos.append(-1 if p.pos is None else int(p.pos))
                sizes.append(int(p.size))
                key.append(bool(p.is_keyframe))
                pts.append(p.pts if p.pts is not None else p.dts)
                if annexb:
                    t, has_params, buf = _vcl_info(codec, p)
                    types.append(t)
                    params.append(has_params)
                    if has_params and not header:
                        header = params_bytes(codec, buf if buf is not None else bytes(p))
        except (av.FFmpegError, EOFError) as e:
            if not pos:
                raise VideoError(f"no video packets could be demuxed from the {container} payload: {e}") from e
            truncated = True
        if not annexb and c.duration and pts and tb and pts[-1] is not None:
            # Declared duration well past the last packet: the payload was cut short.
            last = max(p for p in pts if p is not None)
            truncated = truncated or c.duration / 1e6 > float(last * tb) + 1.0 / max(fps or 1.0, 1.0) * 2 + 0.05
    finally:
        c.close()
    if not pos:
        raise VideoError(f"expected video packets in the {container} payload, found none")
    if width <= 0 or height <= 0:
        raise VideoError(f"could not read the frame size of the {container} payload")
    if annexb:
        ends = np.asarray(pos[1:]) - np.asarray(pos[:-1])
        if pos[0] < 0 or np.any(ends != np.asarray(sizes[:-1])):
            raise VideoError(f"expected contiguous access units in the {container} stream (packet positions unknown)")
        return _annexb_index(container, codec, width, height, pos, types, params, header, truncated)
    return _container_index(container, codec, width, height, tb, fps, pos, pts, key, truncated)


def _vcl_info(codec: str, p: av.Packet) -> tuple[int, bool, bytes | None]:
    """(first VCL NAL type, has parameter sets, the bytes if fully copied) of an Annex-B packet."""
    mv = memoryview(p)
    head = bytes(mv[:96])
    want = HEVC_PARAMS if codec == "hevc" else H264_PARAMS
    for buf in (head, None):
        if buf is None:
            buf = bytes(mv)
        has_params = False
        for s, e in iter_nals(buf):
            if e <= s:
                continue
            t = nal_type(codec, buf[s])
            if t in want:
                has_params = True
            if is_vcl(codec, t) and e - s > 2:
                return t, has_params, buf
    return -1, has_params, buf


def _annexb_index(container, codec, width, height, pos, types, params, header, truncated) -> FrameIndex:
    n = len(pos)
    t = np.asarray(types, dtype=np.int64)
    seek_dec: list[int] = []
    seek_disp: list[int] = []
    key_disp: list[int] = []
    for i in range(n):
        is_seek = t[i] in HEVC_IRAP if codec == "hevc" else t[i] == H264_IDR
        if not is_seek:
            continue
        n_lead = n_rasl = 0
        if codec == "hevc":
            j = i + 1
            while j < n and t[j] in (*HEVC_RADL, *HEVC_RASL):
                n_rasl += int(t[j] in HEVC_RASL)
                n_lead += 1
                j += 1
        seek_dec.append(i)
        seek_disp.append(i + n_rasl)
        key_disp.append(i + n_lead)
    if not seek_dec:
        raise VideoError(f"expected at least one keyframe (IRAP/IDR) in the {codec} stream, found none")
    # RASL pictures of the very first IRAP are never output, even by a full decode.
    shift = seek_disp[0]
    m = n - shift
    keyframe = np.zeros(m, dtype=bool)
    keyframe[np.asarray(key_disp, dtype=np.int64) - shift] = True
    dec = np.arange(shift, n, dtype=np.int64)
    sd = np.asarray(seek_disp, dtype=np.int64) - shift
    return FrameIndex(
        container=container,
        codec=codec,
        width=width,
        height=height,
        num_frames=m,
        time_base=None,
        fps=None,
        pts=np.arange(m, dtype=np.int64),
        keyframe=keyframe,
        packet_pos=np.asarray(pos, np.int64)[dec],
        decode_index=dec,
        decode_pos=np.asarray(pos, np.int64),
        seek_display=sd,
        seek_pos=np.asarray(pos, np.int64)[seek_dec],
        seek_pts=sd.copy(),
        seek_has_params=np.asarray(params, dtype=bool)[seek_dec],
        header=header,
        truncated=truncated,
    )


def _container_index(container, codec, width, height, tb, fps, pos, pts, key, truncated) -> FrameIndex:
    n = len(pos)
    if any(p is None for p in pts):
        raise VideoError(f"expected timestamps on every packet of the {container} payload")
    p = np.asarray(pts, dtype=np.int64)
    order = np.argsort(p, kind="stable")  # display k -> decode index
    if len(np.unique(p)) != n:
        raise VideoError(f"expected distinct packet timestamps in the {container} payload")
    keyd = np.asarray(key, dtype=bool)[order]
    seek_disp = np.flatnonzero(keyd)
    if len(seek_disp) == 0 or seek_disp[0] != 0:
        raise VideoError(f"expected the {container} payload to start with a keyframe")
    if truncated and n > 2:
        # Pictures missing after the cut leave pts gaps in the last GOP; keep only the gap-free prefix so
        # display numbering stays exact.
        ps = p[order]
        dur = np.diff(ps)
        last_kf = int(seek_disp[-1])
        gaps = np.flatnonzero(dur[last_kf:] > 1.5 * np.median(dur))
        if len(gaps):
            m = last_kf + int(gaps[0]) + 1
            order, keyd = order[:m], keyd[:m]
            seek_disp = seek_disp[seek_disp < m]
            n = m
    ppos = np.asarray(pos, dtype=np.int64)[order]
    p_sorted = p[order]
    return FrameIndex(
        container=container,
        codec=codec,
        width=width,
        height=height,
        num_frames=n,
        time_base=tb,
        fps=fps,
        pts=p_sorted,
        keyframe=keyd,
        packet_pos=ppos,
        decode_index=order.astype(np.int64),
        decode_pos=np.asarray(pos, dtype=np.int64),
        seek_display=seek_disp.astype(np.int64),
        seek_pos=ppos[seek_disp],
        seek_pts=p_sorted[seek_disp],
        seek_has_params=np.ones(len(seek_disp), dtype=bool),
        truncated=truncated,
    )


# -- cache ------------------------------------------------------------------------------------------------
def payload_digest(reader: SeekableReader, key: str) -> str:
    """sha1 over ``key``, the payload size and its first and last 64 KiB."""
    size = reader.seek(0, os.SEEK_END)
    h = hashlib.sha1()
    h.update(key.encode())
    h.update(str(size).encode())
    reader.seek(0)
    h.update(reader.read(_HASH_SPAN) or b"")
    reader.seek(max(0, size - _HASH_SPAN))
    h.update(reader.read(_HASH_SPAN) or b"")
    reader.seek(0)
    return h.hexdigest()


def _save(index: FrameIndex, path: Path) -> None:
    meta = {
        "version": INDEX_VERSION,
        "container": index.container,
        "codec": index.codec,
        "width": index.width,
        "height": index.height,
        "num_frames": index.num_frames,
        "fps": index.fps,
        "truncated": index.truncated,
        "time_base": None if index.time_base is None else [index.time_base.numerator, index.time_base.denominator],
    }
    arrays = {name: getattr(index, name) for name in _ARRAYS}
    with atomic_open(path, "wb") as f:
        np.savez(
            f,
            meta=np.frombuffer(json.dumps(meta).encode(), np.uint8),
            header=np.frombuffer(index.header, np.uint8),
            **arrays,
        )


def _load(path: Path) -> FrameIndex:
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(z["meta"].tobytes().decode())
        if meta.get("version") != INDEX_VERSION:
            raise ValueError("index cache version mismatch")
        arrays: dict[str, Any] = {name: np.array(z[name]) for name in _ARRAYS}
        header = z["header"].tobytes()
    tb = meta.pop("time_base")
    meta.pop("version")
    idx = FrameIndex(time_base=None if tb is None else Fraction(*tb), header=header, from_cache=True, **meta, **arrays)
    if len(idx.pts) != idx.num_frames or len(idx.seek_display) == 0:
        raise ValueError("inconsistent index cache")
    return idx


def load_or_build_index(reader: SeekableReader, container: str, *, key: str, cache_dir: Path | None) -> FrameIndex:
    """Load the cached index of this payload or build and cache it (a corrupt cache file is rebuilt)."""
    if cache_dir is None:
        from robopaint_studio.paths import cache_dir as _user_cache

        cache_dir = _user_cache("video_index")
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    path = cache_dir / f"{payload_digest(reader, key)}.npz"
    if path.exists():
        try:
            idx = _load(path)
            if idx.container == container:
                return idx
        except Exception:  # corrupt or stale: rebuild below
            pass
    idx = build_index(reader, container)
    with contextlib.suppress(OSError):  # an unwritable cache only costs a rebuild next time
        _save(idx, path)
    return idx


__all__ = ["FrameIndex", "build_index", "load_or_build_index", "payload_digest"]
