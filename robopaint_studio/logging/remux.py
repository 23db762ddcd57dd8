"""Video payloads as MP4 for Rerun's ``AssetVideo``, by stream copy (never re-encoded).

Rerun plays MP4 with H.264 / H.265 / AV1. :func:`mp4_for_rerun` returns an MP4 payload unchanged, and
remuxes Matroska (packet timestamps kept) and HEVC Annex-B (no timestamps: presentation order rebuilt from
the slice headers' picture order counts, :mod:`.hevc_poc`) into an in-memory MP4 with PyAV. H.264 Annex-B
is not remuxed (its POC types are not parsed here): :class:`RemuxError`, and the caller falls back to
images. The returned MP4's frames are in the payload's display order; each one's presentation time is what
``rr.AssetVideo(...).read_frame_timestamps_nanos()`` reports. HEVC sync samples (``stss``) are set from the
NAL unit types (:mod:`.hevc_sync`): only IDR pictures and CRA/BLA pictures a decoder can start at.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import av
import numpy as np

from ..errors import RobopaintError
from ..video.h5io import H5ByteReader
from ..video.sniff import detect_container
from .hevc_poc import hevc_display_order
from .hevc_sync import hevc_sync_plan, hevc_vcl_types

__all__ = ["RemuxError", "RemuxedVideo", "mp4_for_rerun"]

#: MP4 time base of remuxed Annex-B streams (the usual 90 kHz video clock).
ANNEXB_TIME_BASE = Fraction(1, 90_000)


class RemuxError(RobopaintError, RuntimeError):
    """The payload cannot be turned into an MP4 Rerun plays without re-encoding."""


@dataclass(frozen=True)
class RemuxedVideo:
    """An MP4 payload: ``data`` bytes, the source ``container`` ("mp4", "matroska", "hevc"), ``codec``,
    ``remuxed`` (False when the source was used as is) and ``n_frames`` packets muxed."""

    data: bytes
    container: str
    codec: str
    remuxed: bool
    n_frames: int


def _read_all(source: Any) -> bytes:
    if isinstance(source, bytes | bytearray | memoryview):
        return bytes(source)
    return np.asarray(source[()], dtype=np.uint8).tobytes()


def _codec_of(source: Any, container: str) -> str:
    fmt = {"mp4": "mp4", "matroska": "matroska", "hevc": "hevc", "h264": "h264"}[container]
    with av.open(H5ByteReader(source), format=fmt, mode="r") as c:
        return str(c.streams.video[0].codec_context.name)


def _decode_ts(pts: np.ndarray) -> np.ndarray:
    """Monotonic decode timestamps for packets given in decode order with presentation ``pts`` only: the sorted
    pts, shifted back so that ``dts <= pts`` everywhere (how a reorder delay is expressed)."""
    dts = np.sort(pts)
    shift = max(0, int((dts - pts).max())) if len(pts) else 0
    return dts - shift


def _nal_length_size(stream: Any) -> int | None:
    """Bytes of each NAL's length prefix in the stream's packets (``hvcC``), None for Annex-B packets."""
    extra = bytes(stream.codec_context.extradata or b"")
    return (extra[21] & 3) + 1 if len(extra) > 22 and extra[0] == 1 else None


def _open_out(buf: io.BytesIO) -> av.container.OutputContainer:
    return av.open(buf, mode="w", format="mp4")


def _remux_container(source: Any, container: str) -> RemuxedVideo:
    buf = io.BytesIO()
    with av.open(H5ByteReader(source), format=container, mode="r") as src:
        ist = src.streams.video[0]
        codec = str(ist.codec_context.name)
        packets = [p for p in src.demux(ist) if p.size]
        sync = None
        if codec == "hevc":  # the source's key flags may mark a CRA whose RASL pictures need earlier ones
            plan = hevc_sync_plan([hevc_vcl_types(bytes(p), length_size=_nal_length_size(ist)) for p in packets])
            packets = [p for p, k in zip(packets, plan.keep, strict=True) if k]
            sync = plan.sync[plan.keep]
        if any(p.pts is None for p in packets):
            raise RemuxError(f"{container} payload has packets without timestamps")
        pts = np.asarray([p.pts for p in packets], dtype=np.int64)
        dts = (
            _decode_ts(pts)
            if any(p.dts is None for p in packets)
            else np.asarray([p.dts for p in packets], dtype=np.int64)
        )
        with _open_out(buf) as out:
            ost = out.add_stream_from_template(ist)
            if codec == "hevc":
                ost.codec_tag = "hvc1"
            for i, (p, d) in enumerate(zip(packets, dts, strict=True)):
                p.dts = int(d)
                if sync is not None:
                    p.is_keyframe = bool(sync[i])
                p.stream = ost
                out.mux(p)
    return RemuxedVideo(buf.getvalue(), container, codec, True, len(packets))


def _remux_hevc_annexb(source: Any, fps: float) -> RemuxedVideo:
    with av.open(H5ByteReader(source), format="hevc", mode="r") as src:
        ist = src.streams.video[0]
        aus = [bytes(p) for p in src.demux(ist) if p.size]
        try:
            rank = hevc_display_order(aus)
        except (ValueError, KeyError) as exc:
            raise RemuxError(f"cannot read HEVC picture order counts: {exc}") from exc
        plan = hevc_sync_plan([hevc_vcl_types(au) for au in aus])
        if not plan.keep.any():
            raise RemuxError("HEVC payload has no IRAP picture to start decoding at")
        aus = [au for au, k in zip(aus, plan.keep, strict=True) if k]
        sync = plan.sync[plan.keep]
        rank = np.argsort(np.argsort(rank[plan.keep]))  # display ranks among the pictures kept
        step = max(1, round(1.0 / (fps * float(ANNEXB_TIME_BASE)))) if fps > 0 else 3000
        pts = rank * step
        dts = _decode_ts(pts)
        buf = io.BytesIO()
        with _open_out(buf) as out:
            ost = out.add_stream_from_template(ist)
            ost.codec_tag = "hvc1"
            ost.time_base = ANNEXB_TIME_BASE
            for au, p, d, key in zip(aus, pts, dts, sync, strict=True):
                pkt = av.Packet(au)
                pkt.pts, pkt.dts, pkt.duration = int(p), int(d), step
                # the muxer writes stss from these flags; with none set it writes no stss, which makes every
                # sample a sync sample (the viewer then sends P/B pictures to WebCodecs as key chunks)
                pkt.is_keyframe = bool(key)
                pkt.time_base = ANNEXB_TIME_BASE
                pkt.stream = ost
                out.mux(pkt)
    return RemuxedVideo(buf.getvalue(), "hevc", "hevc", True, len(aus))


def mp4_for_rerun(source: Any, *, fps: float = 30.0) -> RemuxedVideo:
    """The payload ``source`` (1-D uint8 ``h5py.Dataset`` / array / bytes) as an MP4 Rerun can play.

    ``fps``: the frame rate given to a remuxed Annex-B stream (it has none of its own). Raises
    :class:`RemuxError` where no stream copy is possible (H.264 Annex-B, damaged payloads).
    """
    if isinstance(source, bytes | bytearray | memoryview):
        source = np.frombuffer(source, dtype=np.uint8)
    container = detect_container(np.asarray(source[:64], dtype=np.uint8).tobytes())
    try:
        if container == "mp4":
            return RemuxedVideo(_read_all(source), "mp4", _codec_of(source, "mp4"), False, 0)
        if container == "matroska":
            return _remux_container(source, "matroska")
        if container == "hevc":
            return _remux_hevc_annexb(source, fps)
    except (av.FFmpegError, EOFError, ValueError) as exc:
        raise RemuxError(f"cannot remux the {container} payload to MP4: {exc}") from exc
    raise RemuxError(f"no stream-copy remux for {container} Annex-B payloads (H.264 POC not parsed)")
