"""Reading an MP4 back the way a player does (a helper module, not a test file): its samples in decode order
with the sync flags the ``stss`` box gives, and decoding from one sample with a fresh decoder, as WebCodecs
does after ``configure()``."""

from __future__ import annotations

import io
import struct
from typing import NamedTuple

import av
import numpy as np


class Mp4Sample(NamedTuple):
    """One sample of the MP4's video track, in decode order."""

    data: bytes  # length-prefixed NAL units
    pts: int  # in the stream's time base
    sync: bool  # listed in stss (or every sample when stss is absent)


class Mp4Track(NamedTuple):
    codec: str
    extradata: bytes  # avcC / hvcC: the sample description's decoder configuration
    samples: list[Mp4Sample]
    has_stss: bool


def _find_box(data: bytes, path: tuple[bytes, ...], start: int = 0, end: int | None = None) -> bytes | None:
    """Payload of the first box at ``path`` (e.g. moov/trak/mdia/minf/stbl/stss), or None."""
    end = len(data) if end is None else end
    pos = start
    while pos + 8 <= end:
        size, kind = struct.unpack(">I4s", data[pos : pos + 8])
        head = 8
        if size == 1:
            size, head = struct.unpack(">Q", data[pos + 8 : pos + 16])[0], 16
        elif size == 0:
            size = end - pos
        if kind == path[0]:
            if len(path) == 1:
                return data[pos + head : pos + size]
            return _find_box(data, path[1:], pos + head, pos + size)
        pos += size
    return None


def read_track(mp4: bytes) -> Mp4Track:
    """The video track: samples (with stss flags read from the box itself) and the decoder configuration."""
    with av.open(io.BytesIO(mp4), format="mp4") as c:
        st = c.streams.video[0]
        packets = [(bytes(p), int(p.pts)) for p in c.demux(st) if p.size]
        codec, extra = str(st.codec_context.name), bytes(st.codec_context.extradata or b"")
    stss = _find_box(mp4, (b"moov", b"trak", b"mdia", b"minf", b"stbl", b"stss"))
    if stss is None:
        sync_numbers = set(range(1, len(packets) + 1))
    else:
        n = struct.unpack(">I", stss[4:8])[0]
        sync_numbers = set(struct.unpack(f">{n}I", stss[8 : 8 + 4 * n]))
    samples = [Mp4Sample(d, pts, i + 1 in sync_numbers) for i, (d, pts) in enumerate(packets)]
    return Mp4Track(codec, extra, samples, stss is not None)


def nal_types(sample: bytes, *, codec: str) -> list[int]:
    """NAL unit types of a length-prefixed (4-byte) sample."""
    out, pos = [], 0
    while pos + 4 <= len(sample):
        n = struct.unpack(">I", sample[pos : pos + 4])[0]
        b = sample[pos + 4]
        out.append((b >> 1) & 0x3F if codec == "hevc" else b & 0x1F)
        pos += 4 + n
    return out


def decode_from(track: Mp4Track, start: int, stop: int | None = None) -> dict[int, np.ndarray]:
    """RGB pictures by pts from decoding samples ``start:stop`` with a fresh decoder (none before them)."""
    ctx = av.CodecContext.create(track.codec, "r")
    ctx.extradata = track.extradata
    out: dict[int, np.ndarray] = {}
    for s in [*track.samples[start:stop], None]:
        pkt = None
        if s is not None:
            pkt = av.Packet(s.data)
            pkt.pts = s.pts
        for f in ctx.decode(pkt):
            out[int(f.pts)] = f.to_ndarray(format="rgb24")
    return out
