"""``NN_Dex``: which DexH13 taxel stands for each glove taxel.

Pad map (per side; DexH13 names carry the side prefix, e.g. ``right_index_tactile_link_2``)::

    M6L  -> thumb_tactile_link_1          M42L -> thumb_tactile_link_0
    S6L  / Z6L  / W6L  -> {index, middle, ring}_tactile_link_2   (distal)
    S32L / Z32L / W32L -> {index, middle, ring}_tactile_link_1   (middle)
    S22L / Z22L / W22L -> {index, middle, ring}_tactile_link_0   (proximal)
    X6L, X22L (little finger), palm_sensor1, J32L, J42L (palm)   -> no counterpart

The vendor's ``exrh_to_dh13rh_pre.json`` / ``exlh_to_dh13lh_pre.json`` (read by
:mod:`~robopaint_studio.retarget.vendor_correspondence`) agree where they map taxels (M6L, S6L,
Z6L, W6L carry a ``map_index``). Elsewhere they map glove *links*, not pads, without taxel maps: ``M4L`` (the
link carrying M42L) -> thumb_tactile_link_0 and ``S3L``/``Z3L``/``W3L`` (carrying S32L...) ->
tactile_link_1, as above; ``M1L`` -> thumb_link_0 and ``S1L``/``Z1L``/``W1L`` -> {finger}_link_0, non-tactile
links. The vendor has nothing for the proximal pads S22L/Z22L/W22L -> tactile_link_0: that row of the map is
ours (the anatomically matching phalanx).

Default taxel map: each glove taxel goes to the taxel of the mapped DexH13 link with the nearest normalised
pad coordinates (u across the pad, v along the finger base -> tip). Both models store (u, v) per taxel with
that convention (u grows with the pad frame's x, v with its y); we re-normalise each pad's (u, v) to [0, 1]
per axis (min-max) so pads of different extents line up edge to edge. A pad loaded from vendor anchors has no
stored (u, v): its taxels' pad-frame (x, y) are min-max normalised instead.

Flat indices: ``glove_flat`` / ``dex_flat`` index the concatenation of all pads' taxels in each model's
``pad_names`` order, i.e. the rows of ``KinematicModel.taxel_positions(q)`` (pad None).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robopaint_studio.models.dexh13 import DexH13Model
from robopaint_studio.models.glove import GloveModel
from robopaint_studio.models.kinematic_model import KinematicModel

__all__ = [
    "GLOVE_TO_DEX_PADS",
    "UNMAPPED_GLOVE_PADS",
    "Correspondence",
    "build_default_correspondence",
    "default_pad_map",
    "concat_indices",
    "nearest_rows",
    "normalised_pad_uv",
]

#: Glove pad -> DexH13 tactile link, without the side prefix.
GLOVE_TO_DEX_PADS: dict[str, str] = {
    "M6L": "thumb_tactile_link_1",
    "M42L": "thumb_tactile_link_0",
    "S6L": "index_tactile_link_2",
    "S32L": "index_tactile_link_1",
    "S22L": "index_tactile_link_0",
    "Z6L": "middle_tactile_link_2",
    "Z32L": "middle_tactile_link_1",
    "Z22L": "middle_tactile_link_0",
    "W6L": "ring_tactile_link_2",
    "W32L": "ring_tactile_link_1",
    "W22L": "ring_tactile_link_0",
}
#: Glove pads with no DexH13 counterpart (little finger, palm).
UNMAPPED_GLOVE_PADS: tuple[str, ...] = ("X6L", "X22L", "palm_sensor1", "J32L", "J42L")


def default_pad_map(side: str) -> dict[str, str]:
    """``{glove pad: DexH13 tactile link}`` for ``side`` ("right" / "left"), links with their side prefix."""
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', not {side!r}")
    return {g: f"{side}_{d}" for g, d in GLOVE_TO_DEX_PADS.items()}


def _offsets(names: Sequence[str], counts: Mapping[str, int]) -> dict[str, int]:
    out, k = {}, 0
    for n in names:
        out[n] = k
        k += int(counts[n])
    return out


@dataclass
class Correspondence:
    """M glove-taxel -> DexH13-taxel pairs, as parallel arrays.

    ``glove_pad`` (M,) str, ``glove_taxel`` (M,) int (row in that pad's ``taxel_poses``), ``dex_link`` (M,) str,
    ``dex_taxel`` (M,) int, ``weight`` (M,) float prior weight (1 by default; multiplies the force weight).
    ``glove_pads`` / ``dex_links``: the models' full ``pad_names``; ``glove_counts`` / ``dex_counts``: taxels
    per pad. ``meta``: where the map came from and anything the source said that has no field here.
    """

    glove_pad: np.ndarray
    glove_taxel: np.ndarray
    dex_link: np.ndarray
    dex_taxel: np.ndarray
    weight: np.ndarray
    glove_pads: tuple[str, ...]
    dex_links: tuple[str, ...]
    glove_counts: dict[str, int]
    dex_counts: dict[str, int]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.glove_pad = np.asarray(self.glove_pad, dtype=object).reshape(-1)
        self.dex_link = np.asarray(self.dex_link, dtype=object).reshape(-1)
        self.glove_taxel = np.asarray(self.glove_taxel, dtype=np.int64).reshape(-1)
        self.dex_taxel = np.asarray(self.dex_taxel, dtype=np.int64).reshape(-1)
        m = len(self.glove_pad)
        self.weight = (
            np.ones(m) if self.weight is None else np.asarray(self.weight, dtype=np.float64).reshape(-1).copy()
        )
        for name in ("glove_taxel", "dex_link", "dex_taxel", "weight"):
            if len(getattr(self, name)) != m:
                raise ValueError(f"{name} has {len(getattr(self, name))} entries, glove_pad has {m}")
        self.glove_pads, self.dex_links = tuple(self.glove_pads), tuple(self.dex_links)
        self.glove_pad_offsets = _offsets(self.glove_pads, self.glove_counts)
        self.dex_link_offsets = _offsets(self.dex_links, self.dex_counts)
        self.glove_flat = self._flat(
            self.glove_pad, self.glove_taxel, self.glove_pad_offsets, self.glove_counts, "glove"
        )
        self.dex_flat = self._flat(self.dex_link, self.dex_taxel, self.dex_link_offsets, self.dex_counts, "DexH13")

    @staticmethod
    def _flat(
        pads: np.ndarray, idx: np.ndarray, offsets: dict[str, int], counts: Mapping[str, int], what: str
    ) -> np.ndarray:
        out = np.empty(len(pads), dtype=np.int64)
        for pad in set(pads.tolist()):
            if pad not in offsets:
                raise ValueError(f"{what} pad {pad!r} is not in the model's pads {', '.join(offsets)}")
            sel = pads == pad
            bad = (idx[sel] < 0) | (idx[sel] >= counts[pad])
            if bad.any():
                raise ValueError(f"{what} pad {pad}: taxel index {idx[sel][bad][0]} out of range 0..{counts[pad] - 1}")
            out[sel] = offsets[pad] + idx[sel]
        return out

    # ------------------------------------------------------------------------------------------------
    @classmethod
    def from_models(
        cls,
        glove: GloveModel,
        dex: DexH13Model,
        glove_pad: Sequence[str],
        glove_taxel: Sequence[int] | np.ndarray,
        dex_link: Sequence[str],
        dex_taxel: Sequence[int] | np.ndarray,
        weight: Sequence[float] | None = None,
        meta: dict[str, Any] | None = None,
    ) -> Correspondence:
        """Pairs against a glove model and a DexH13 model (their ``pad_names`` and ``taxel_counts()``)."""
        return cls(
            np.asarray(glove_pad, dtype=object),
            np.asarray(glove_taxel),
            np.asarray(dex_link, dtype=object),
            np.asarray(dex_taxel),
            np.ones(len(glove_pad)) if weight is None else np.asarray(weight),  # the default of __post_init__
            tuple(glove.pad_names),
            tuple(dex.pad_names),
            dict(glove.taxel_counts()),
            dict(dex.taxel_counts()),
            dict(meta or {}),
        )

    def __len__(self) -> int:
        return len(self.glove_pad)

    @property
    def n_glove_taxels(self) -> int:
        """Taxels of all glove pads together (length of the flat glove concatenation)."""
        return int(sum(self.glove_counts.values()))

    @property
    def n_dex_taxels(self) -> int:
        return int(sum(self.dex_counts.values()))

    @property
    def pad_map(self) -> dict[str, str]:
        """``{glove pad: DexH13 link}`` of the pads that have pairs (first link where a pad maps to several)."""
        out: dict[str, str] = {}
        for g, d in zip(self.glove_pad.tolist(), self.dex_link.tolist(), strict=True):
            out.setdefault(g, d)
        return out

    def pairs_of(self, glove_pad: str) -> np.ndarray:
        """Indices (into the M pairs) of ``glove_pad``'s pairs."""
        return np.flatnonzero(self.glove_pad == glove_pad)

    def gather_glove(self, values: np.ndarray) -> np.ndarray:
        """(..., n_glove_taxels, ...) -> (..., M, ...): the rows of the pairs' glove taxels (axis -2 for
        (..., T, 3) arrays, axis -1 for (..., T)); pass per-taxel arrays in the flat glove order."""
        values = np.asarray(values)
        axis = -2 if values.ndim >= 2 and values.shape[-1] == 3 and values.shape[-2] == self.n_glove_taxels else -1
        return np.take(values, self.glove_flat, axis=axis)

    def gather_dex(self, values: np.ndarray) -> np.ndarray:
        """As :meth:`gather_glove` for per-taxel DexH13 arrays in the flat DexH13 order."""
        values = np.asarray(values)
        axis = -2 if values.ndim >= 2 and values.shape[-1] == 3 and values.shape[-2] == self.n_dex_taxels else -1
        return np.take(values, self.dex_flat, axis=axis)

    def subset(self, mask: np.ndarray) -> Correspondence:
        """The pairs where ``mask`` (M,) bool (or an index array) selects them."""
        sel = np.asarray(mask)
        return Correspondence(
            self.glove_pad[sel],
            self.glove_taxel[sel],
            self.dex_link[sel],
            self.dex_taxel[sel],
            self.weight[sel],
            self.glove_pads,
            self.dex_links,
            self.glove_counts,
            self.dex_counts,
            dict(self.meta),
        )


# ---------------------------------------------------------------------------------------------------------------
# Default map from normalised pad coordinates


def _minmax01(a: np.ndarray) -> np.ndarray:
    lo, hi = a.min(axis=0), a.max(axis=0)
    span = hi - lo
    return np.where(span > 1e-12, (a - lo) / np.where(span > 1e-12, span, 1.0), 0.5)


def normalised_pad_uv(model: KinematicModel, pad: str) -> np.ndarray:
    """(N, 2) (u across, v base -> tip) of a pad's taxels, min-max normalised to [0, 1] per axis.

    From ``model.taxel_uv(pad)`` where the model has it, else from the taxels' pad-frame (x, y) (x across,
    y along the finger in both hand models).
    """
    uv = model.taxel_uv(pad)
    if uv is None:
        uv = model.taxel_poses(pad)[:, :2, 3]
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    return _minmax01(uv) if len(uv) else uv


def concat_indices(parts: list[np.ndarray]) -> np.ndarray:
    """The index arrays ``parts`` end to end (an empty int64 array for none)."""
    return np.concatenate(parts) if parts else np.zeros(0, np.int64)


def nearest_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For each row of a (N, d), the index of the nearest row of b (K, d) (ties: the lowest index)."""
    d2 = ((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1)
    return np.argmin(d2, axis=1)


def build_default_correspondence(
    glove: GloveModel, dex: DexH13Model, pad_map: Mapping[str, str] | None = None
) -> Correspondence:
    """Every taxel of every mapped glove pad -> the nearest-(u, v) taxel of its DexH13 link.

    ``pad_map``: ``{glove pad: DexH13 link}``; None = :func:`default_pad_map` of the glove's side. Pads absent
    from either model are skipped (and listed in ``meta["skipped_pads"]``).
    """
    if pad_map is None:
        pad_map = default_pad_map(glove.side)
    gp, gt, dl, dt, skipped = [], [], [], [], []
    for gpad, dlink in pad_map.items():
        if gpad not in glove.pad_names or dlink not in dex.pad_names:
            skipped.append(gpad)
            continue
        idx = nearest_rows(normalised_pad_uv(glove, gpad), normalised_pad_uv(dex, dlink))
        gp += [gpad] * len(idx)
        gt.append(np.arange(len(idx)))
        dl += [dlink] * len(idx)
        dt.append(idx)
    return Correspondence.from_models(
        glove,
        dex,
        gp,
        concat_indices(gt),
        dl,
        concat_indices(dt),
        meta={"source": "default (nearest normalised uv)", "skipped_pads": skipped},
    )
