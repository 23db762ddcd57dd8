"""Tiny Annex-B helpers: split NAL units and read their types (no bitstream parsing beyond the header)."""

from __future__ import annotations

from collections.abc import Iterator

#: HEVC NAL types.
HEVC_RADL = (6, 7)
HEVC_RASL = (8, 9)
HEVC_IRAP = range(16, 22)  # BLA 16-18, IDR 19-20, CRA 21
HEVC_PARAMS = (32, 33, 34)  # VPS, SPS, PPS
H264_IDR = 5
H264_PARAMS = (7, 8)  # SPS, PPS


def iter_nals(buf: bytes) -> Iterator[tuple[int, int]]:
    """Yield ``(start, end)`` of each NAL payload (header byte first, start code excluded)."""
    n = len(buf)
    i = buf.find(b"\x00\x00\x01")
    while 0 <= i < n:
        s = i + 3
        j = buf.find(b"\x00\x00\x01", s)
        if j < 0:
            yield s, n
            return
        e = j - 1 if buf[j - 1] == 0 else j  # a 4-byte start code's leading zero belongs to the next NAL
        yield s, e
        i = j


def nal_type(codec: str, first_byte: int) -> int:
    """NAL unit type from the first header byte."""
    return (first_byte >> 1) & 0x3F if codec == "hevc" else first_byte & 0x1F


def is_vcl(codec: str, t: int) -> bool:
    """Whether NAL type ``t`` carries picture data."""
    return t < 32 if codec == "hevc" else 1 <= t <= 5


def packet_types(codec: str, buf: bytes) -> list[int]:
    """All NAL types in an access unit, in order."""
    return [nal_type(codec, buf[s]) for s, e in iter_nals(buf) if e > s]


def params_bytes(codec: str, buf: bytes) -> bytes:
    """The parameter-set NALs (VPS/SPS/PPS or SPS/PPS) of an access unit, each with a 4-byte start code."""
    want = HEVC_PARAMS if codec == "hevc" else H264_PARAMS
    out = bytearray()
    for s, e in iter_nals(buf):
        if e > s and nal_type(codec, buf[s]) in want:
            out += b"\x00\x00\x00\x01" + buf[s:e]
    return bytes(out)
