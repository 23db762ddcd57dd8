"""Which HEVC access units an MP4 may call sync samples, and which can never be shown.

An MP4 ``stss`` box lists the samples a player may start decoding at; without the box *every* sample counts
as one (ISO/IEC 14496-12 8.6.2). Rerun's viewer marks each sync sample's chunk ``key`` for WebCodecs, which
refuses a ``key`` chunk that is not an IRAP picture ("An EncodedVideoChunk was marked as type `key` but wasn't
a key frame"). A bare Annex-B stream carries no key flags, so they are derived here from NAL unit types.

Sync sample = SAP type 1 or 2 (ISO/IEC 14496-15 for HEVC): an IDR, or a CRA / BLA picture with no RASL
picture after it. RASL pictures reference pictures before their IRAP, so starting at a CRA that has them
(SAP type 3) would give pictures the decoder drops; such a CRA stays a non-sync sample. The first IRAP of a
stream (and a BLA, a splice point) is where decoding restarts: its RASL pictures, and anything before the
first IRAP, are never output by a decoder, so they are left out of the MP4.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..video import iter_nals, nal_type

__all__ = ["HevcSyncPlan", "hevc_sync_plan", "hevc_vcl_types"]

_IRAP = range(16, 24)  # BLA 16-18, IDR 19-20, CRA 21, reserved IRAP 22-23
_RASL = (8, 9)
_IDR = (19, 20)
_BLA = (16, 17, 18)


@dataclass(frozen=True)
class HevcSyncPlan:
    """Per access unit in decode order: ``sync`` (a start point a fresh decoder shows every later picture
    from) and ``keep`` (False: never decodable, left out of the MP4)."""

    sync: np.ndarray  # (m,) bool
    keep: np.ndarray  # (m,) bool


def hevc_vcl_types(au: bytes, *, length_size: int | None = None) -> list[int]:
    """NAL unit types of the picture data of one access unit, in order.

    ``length_size``: None for Annex-B bytes (start codes), else the byte count of each NAL's length prefix
    (MP4 / Matroska samples, ``hvcC`` ``lengthSizeMinusOne + 1``).
    """
    if length_size is None:
        spans = [(s, e) for s, e in iter_nals(au) if e > s]
    else:
        spans, pos = [], 0
        while pos + length_size <= len(au):
            n = int.from_bytes(au[pos : pos + length_size], "big")
            spans.append((pos + length_size, pos + length_size + n))
            pos += length_size + n
    return [t for s, e in spans if s < len(au) and (t := nal_type("hevc", au[s])) < 32]


def hevc_sync_plan(vcl_types: Sequence[Sequence[int]]) -> HevcSyncPlan:
    """The sync / keep flags of access units given by their VCL NAL types (:func:`hevc_vcl_types`)."""
    m = len(vcl_types)
    first = np.asarray([types[0] if types else -1 for types in vcl_types], np.int64)
    irap = np.isin(first, list(_IRAP))
    rasl = np.isin(first, _RASL)
    sync = np.zeros(m, bool)
    keep = np.zeros(m, bool)
    starts = np.flatnonzero(irap)
    for k, i in enumerate(starts):
        end = starts[k + 1] if k + 1 < len(starts) else m
        # leading pictures follow their IRAP in decode order, before the next IRAP
        has_rasl = bool(rasl[i + 1 : end].any())
        keep[i:end] = True
        if k == 0 or first[i] in _BLA:
            # decoding (re)starts here (NoRaslOutputFlag = 1): a decoder skips these RASL pictures anyway
            sync[i] = True
            keep[i + 1 : end] &= ~rasl[i + 1 : end]
        else:
            sync[i] = first[i] in _IDR or not has_rasl  # a CRA with RASL pictures is SAP type 3
    return HevcSyncPlan(sync=sync, keep=keep)
