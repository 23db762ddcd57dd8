"""Decoding the per-pad tactile layout of a DF-2 / DF-2R ``tactile/data`` row.

Each pad's slice is hypothesised to be ``30 + 3 * taxels`` wide: a 30-value header, then three values per
taxel (taken as a force vector). That layout is undocumented; where a pad's width does not fit it, the pad
falls back to one per-pad total (the sum of its slice) and says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

HEADER_WIDTH = 30
VALUES_PER_TAXEL = 3


@dataclass(frozen=True)
class PadLayout:
    """Where one pad lives in a tactile row."""

    name: str
    offset: int
    width: int
    #: Taxel count under the ``30 + 3N`` rule, or ``None`` when the width does not fit it.
    taxels: int | None

    @property
    def decoded(self) -> bool:
        return self.taxels is not None


@dataclass(frozen=True)
class TactileLayout:
    """The pads of one hand's tactile stream, in stored order."""

    pads: tuple[PadLayout, ...]
    width: int

    @classmethod
    def from_attributes(cls, names: Sequence[str], lengths: Sequence[int], width: int) -> TactileLayout:
        """Build from ``sensor_names`` / ``sensor_lengths``; raises ``ValueError`` when they disagree with ``width``."""
        lengths = [int(x) for x in lengths]
        if len(names) != len(lengths):
            raise ValueError(f"{len(names)} sensor_names but {len(lengths)} sensor_lengths")
        if sum(lengths) != width:
            raise ValueError(f"sensor_lengths sum to {sum(lengths)} but the dataset is {width} wide")
        pads = []
        offset = 0
        for name, length in zip(names, lengths, strict=True):
            body = length - HEADER_WIDTH
            taxels = body // VALUES_PER_TAXEL if body > 0 and body % VALUES_PER_TAXEL == 0 else None
            pads.append(PadLayout(name=name, offset=offset, width=length, taxels=taxels))
            offset += length
        return cls(pads=tuple(pads), width=width)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.pads)

    def pad(self, name: str) -> PadLayout:
        for p in self.pads:
            if p.name == name:
                return p
        raise KeyError(f"no tactile pad {name!r}; pads are {', '.join(self.names)}")


@dataclass(frozen=True)
class PadFrames:
    """One pad over a range of frames.

    ``forces``: (n, taxels, 3) per-taxel values, or ``None`` for a pad that fell back to totals.
    ``header``: (n, 30) header values (``None`` likewise). ``total``: (n,) per-pad total: the sum of the
    taxels' force magnitudes when decoded, else the plain sum of the pad's slice.
    """

    name: str
    forces: np.ndarray | None
    header: np.ndarray | None
    total: np.ndarray


def decode_pad(rows: np.ndarray, pad: PadLayout) -> PadFrames:
    """Decode ``pad`` from (n, width) tactile rows."""
    block = np.asarray(rows[:, pad.offset : pad.offset + pad.width], dtype=np.float32)
    if pad.taxels is None:
        return PadFrames(pad.name, None, None, block.sum(axis=1, dtype=np.float64))
    header = block[:, :HEADER_WIDTH]
    forces = block[:, HEADER_WIDTH:].reshape(block.shape[0], pad.taxels, VALUES_PER_TAXEL)
    total = np.linalg.norm(forces.astype(np.float64), axis=2).sum(axis=1)
    return PadFrames(pad.name, forces, header, total)


def encode_pads(layout: TactileLayout, pads: dict[str, tuple[np.ndarray, np.ndarray]], n: int) -> np.ndarray:
    """Inverse of :func:`decode_pad` for writers: ``{name: (header (n,30), forces (n,N,3))}`` -> (n, width)."""
    out = np.zeros((n, layout.width), dtype=np.float32)
    for pad in layout.pads:
        if pad.name not in pads:
            continue
        header, forces = pads[pad.name]
        if pad.taxels is None:
            raise ValueError(f"pad {pad.name} width {pad.width} does not fit 30 + 3N")
        out[:, pad.offset : pad.offset + HEADER_WIDTH] = header
        out[:, pad.offset + HEADER_WIDTH : pad.offset + pad.width] = np.asarray(forces).reshape(n, -1)
    return out
