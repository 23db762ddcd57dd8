"""Display order of an HEVC Annex-B stream without decoding it: picture order counts from slice headers.

A bare elementary stream carries no timestamps, so muxing it into MP4 needs each access unit's
presentation slot. HEVC states it in every slice header (``slice_pic_order_cnt_lsb``, H.265 7.3.6.1); with
the SPS's ``log2_max_pic_order_cnt_lsb`` and the PPS flags that precede it, :func:`hevc_display_order`
rebuilds the full POC (8.3.1) of each access unit and ranks them: POC restarts at every IRAP with
``NoRaslOutputFlag`` (IDR, BLA, the first CRA), so display order is (segment, POC).

Only the header bits up to the POC are read; emulation-prevention bytes are removed first. Supports one
SPS/PPS set per id (the last seen wins), ``sps_max_sub_layers`` up to 7, and streams whose pictures are
single or multi slice (the first slice segment of each access unit is used).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from ..video import iter_nals

__all__ = ["HevcPocParser", "hevc_display_order"]

_IDR = (19, 20)
_BLA = (16, 17, 18)
_CRA = 21
_RADL_RASL = (6, 7, 8, 9)


def _unescape(buf: bytes) -> bytes:
    """Remove emulation-prevention bytes (00 00 03 -> 00 00)."""
    return buf.replace(b"\x00\x00\x03", b"\x00\x00") if b"\x00\x00\x03" in buf else buf


class _Bits:
    """MSB-first bit reader with Exp-Golomb ``ue``."""

    def __init__(self, data: bytes) -> None:
        self.value = int.from_bytes(data, "big")
        self.n = len(data) * 8
        self.pos = 0

    def u(self, k: int) -> int:
        if k == 0:
            return 0
        if self.pos + k > self.n:
            raise ValueError("HEVC header ends early")
        out = (self.value >> (self.n - self.pos - k)) & ((1 << k) - 1)
        self.pos += k
        return out

    def ue(self) -> int:
        zeros = 0
        while self.u(1) == 0:
            zeros += 1
            if zeros > 31:
                raise ValueError("bad Exp-Golomb code in an HEVC header")
        return (1 << zeros) - 1 + self.u(zeros)


def _skip_profile_tier_level(b: _Bits, max_sub_layers_minus1: int) -> None:
    b.u(96)  # general profile (88 bits) + general_level_idc (8)
    present = [(b.u(1), b.u(1)) for _ in range(max_sub_layers_minus1)]
    if max_sub_layers_minus1 > 0:
        b.u(2 * (8 - max_sub_layers_minus1))
    for profile, level in present:
        b.u(88 * profile + 8 * level)


@dataclass
class HevcPocParser:
    """Feeds access units in decode order; :meth:`push` returns each one's full POC and whether it starts a
    new POC segment (an IRAP with NoRaslOutputFlag)."""

    sps_poc_bits: dict[int, int] = field(default_factory=dict)  # sps id -> log2_max_pic_order_cnt_lsb
    sps_sep_colour: dict[int, bool] = field(default_factory=dict)
    pps: dict[int, tuple[int, bool, bool, int]] = field(default_factory=dict)  # id -> (sps, dep, out, extra)
    prev_tid0_poc: int = 0
    first: bool = True

    def _sps(self, rbsp: bytes) -> None:
        b = _Bits(rbsp)
        b.u(4)
        max_sub = b.u(3)
        b.u(1)
        _skip_profile_tier_level(b, max_sub)
        sps_id = b.ue()
        chroma = b.ue()
        sep = bool(b.u(1)) if chroma == 3 else False
        b.ue()
        b.ue()
        if b.u(1):
            for _ in range(4):
                b.ue()
        b.ue()
        b.ue()
        self.sps_poc_bits[sps_id] = b.ue() + 4
        self.sps_sep_colour[sps_id] = sep

    def _pps(self, rbsp: bytes) -> None:
        b = _Bits(rbsp)
        pps_id = b.ue()
        sps_id = b.ue()
        dep = bool(b.u(1))
        out = bool(b.u(1))
        extra = b.u(3)
        self.pps[pps_id] = (sps_id, dep, out, extra)

    def push(self, au: bytes) -> tuple[int, bool]:
        """``(poc, new_segment)`` of one access unit (bytes of the whole AU, Annex-B)."""
        for s, e in iter_nals(au):
            if e - s < 3:
                continue
            t = (au[s] >> 1) & 0x3F
            tid = (au[s + 1] & 0x7) - 1
            if t == 33:
                self._sps(_unescape(au[s + 2 : e]))
            elif t == 34:
                self._pps(_unescape(au[s + 2 : e]))
            elif t < 32:
                return self._slice(t, tid, _unescape(au[s + 2 : min(e, s + 2 + 64)]))
        raise ValueError("access unit without a slice")

    def _slice(self, t: int, tid: int, rbsp: bytes) -> tuple[int, bool]:
        b = _Bits(rbsp)
        if not b.u(1):
            raise ValueError("access unit does not start with its first slice segment")
        if 16 <= t <= 23:
            b.u(1)  # no_output_of_prior_pics_flag
        sps_id, _dep, out_flag, extra = self.pps[b.ue()]
        max_lsb_bits = self.sps_poc_bits[sps_id]
        b.u(extra)
        b.ue()  # slice_type
        if out_flag:
            b.u(1)
        if self.sps_sep_colour.get(sps_id):
            b.u(2)
        irap = 16 <= t <= 23
        no_rasl = t in _IDR or t in _BLA or (t == _CRA and self.first)
        self.first = False
        if t in _IDR:
            poc, lsb = 0, 0
        else:
            lsb = b.u(max_lsb_bits)
            max_lsb = 1 << max_lsb_bits
            if irap and no_rasl:
                msb = 0
            else:
                prev_lsb = self.prev_tid0_poc & (max_lsb - 1)
                prev_msb = self.prev_tid0_poc - prev_lsb
                if lsb < prev_lsb and prev_lsb - lsb >= max_lsb // 2:
                    msb = prev_msb + max_lsb
                elif lsb > prev_lsb and lsb - prev_lsb > max_lsb // 2:
                    msb = prev_msb - max_lsb
                else:
                    msb = prev_msb
            poc = msb + lsb
        sub_layer_non_ref = t <= 14 and t % 2 == 0
        if tid == 0 and t not in _RADL_RASL and not sub_layer_non_ref:
            self.prev_tid0_poc = poc
        return poc, bool(irap and no_rasl)


def hevc_display_order(access_units: Iterable[bytes]) -> np.ndarray:
    """(m,) int64 display rank of each access unit given in decode order (0 = shown first)."""
    seg, keys = -1, []
    parser = HevcPocParser()
    for au in access_units:
        poc, new = parser.push(au)
        seg += int(new or seg < 0)
        keys.append((seg, poc))
    if not keys:
        return np.zeros(0, np.int64)
    arr = np.asarray(keys, dtype=np.int64)
    order = np.lexsort((arr[:, 1], arr[:, 0]))  # decode indices in display order
    rank = np.empty(len(arr), np.int64)
    rank[order] = np.arange(len(arr))
    return rank
