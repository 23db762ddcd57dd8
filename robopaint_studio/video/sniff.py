"""Identify a bare video payload from its first bytes."""

from __future__ import annotations

from typing import Literal

from .errors import VideoError

Container = Literal["hevc", "h264", "matroska", "mp4"]

_HEVC_FIRST = {32, 33, 34, 35, 39, 40, 16, 17, 18, 19, 20, 21, 0, 1}
_H264_FIRST = {1, 5, 6, 7, 8, 9}


def _annexb_nal(data: bytes) -> tuple[int, int] | None:
    """The two bytes after a leading Annex-B start code (any number of zero bytes, then 01)."""
    i = 0
    while i < len(data) and data[i] == 0:
        i += 1
    if i < 2 or i >= len(data) - 2 or data[i] != 1:
        return None
    return data[i + 1], data[i + 2]


def detect_container(first_bytes: bytes) -> Container:
    """``"hevc"``/``"h264"`` (Annex-B), ``"matroska"`` (EBML) or ``"mp4"`` ('ftyp' at offset 4)."""
    head = bytes(first_bytes[:64])
    if head[:4] == b"\x1a\x45\xdf\xa3":
        return "matroska"
    if head[4:8] == b"ftyp":
        return "mp4"
    nal = _annexb_nal(head)
    if nal is not None:
        b0, b1 = nal
        hevc_type = (b0 >> 1) & 0x3F
        if b0 & 0x81 == 0 and 1 <= b1 <= 7 and hevc_type in _HEVC_FIRST:
            return "hevc"
        if b0 & 0x80 == 0 and (b0 & 0x1F) in _H264_FIRST:
            return "h264"
    raise VideoError(
        "unrecognised video payload: expected an H.265/H.264 Annex-B stream (00 00 01 start code), "
        "Matroska (1A 45 DF A3) or MP4 ('ftyp' at byte 4); first bytes are " + head[:16].hex(" ")
    )
