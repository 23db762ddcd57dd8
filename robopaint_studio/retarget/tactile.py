"""Force weighting of the tactile term, and synthesis of the DexH13 tactile signal from the glove's.

Per-taxel tactile values are 3-vectors ``[shear_x, shear_y, normal]`` in newtons in the taxel frame (z =
outward normal), as decoded by :mod:`robopaint_studio.episode.tactile`.

Force weight (the paper's ``w_j``): ``w = 1 / (1 + exp(-k (F - F0)))`` with F the taxel's normal force
normalised to [0, 1] by ``force_full_scale`` (N).

Attenuation: the paper prints ``gamma / (1 + exp(-alpha (delta - beta)))``, which *grows* with the
misalignment delta, while its text says a smaller delta means higher fidelity. We implement the text:
``g(delta) = 1 / (1 + exp(alpha (delta - beta)))`` (about 1 for delta << beta, 0.5 at beta, -> 0 beyond),
and the robot signal is ``gamma * g(delta) * glove signal`` (gamma = ``tactile_gain``). Units: delta is given
in metres (project convention) and converted to millimetres; ``alpha`` is per millimetre and ``beta`` in
millimetres (see :mod:`robopaint_studio.retarget.params` for why alpha = 2 /mm reads the paper's "20").

Combination: several glove taxels can map to one DexH13 taxel (the nearest-(u, v) map is many-to-one where
the glove pad is denser). The robot taxel takes the attenuated vector of the mapped glove taxel with the
largest attenuated normal force (max, not mean or sum): a mean would dilute a contact felt by one of the
glove taxels, a sum would make the robot force depend on how many glove taxels happen to share the robot
taxel. DexH13 taxels with no counterpart read 0.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from robopaint_studio.episode.tactile import HEADER_WIDTH, VALUES_PER_TAXEL, PadFrames, TactileLayout
from robopaint_studio.models.dexh13 import DexH13Model
from robopaint_studio.retarget.correspondence import Correspondence
from robopaint_studio.retarget.params import RetargetParams

__all__ = [
    "CONTACT_THRESHOLD",
    "attenuation",
    "dex_tactile_headers",
    "dex_tactile_layout",
    "dex_tactile_pads",
    "force_weight",
    "gather_glove_forces",
    "normalised_force",
    "pair_force_weights",
    "synthesize_dex_tactile",
]

#: Normal force (N) above which a taxel counts as "in contact" in the synthetic header (the sample's value).
CONTACT_THRESHOLD = 0.05


def force_weight(F_norm: np.ndarray | float, *, k: float, f0: float) -> np.ndarray:
    """``1 / (1 + exp(-k (F - f0)))`` elementwise, for normalised forces F (any shape, dimensionless)."""
    x = -float(k) * (np.asarray(F_norm, dtype=np.float64) - float(f0))
    return 1.0 / (1.0 + np.exp(np.clip(x, -700.0, 700.0)))


def normalised_force(forces: np.ndarray, *, full_scale: float, totals: bool = False) -> np.ndarray:
    """Normalised force in [0, 1]: ``clip(|normal| / full_scale, 0, 1)``.

    ``forces``: (..., N, 3) per-taxel vectors (the normal is component 2) -> (..., N); or, with
    ``totals=True``, any-shaped force magnitudes (e.g. per-pad totals, N) -> same shape (then ``full_scale``
    is the total that maps to 1). NaN reads as 0.
    """
    if full_scale <= 0:
        raise ValueError(f"full_scale must be > 0 N, got {full_scale}")
    f = np.asarray(forces, dtype=np.float64)
    if not totals:
        if f.ndim < 1 or f.shape[-1] != VALUES_PER_TAXEL:
            raise ValueError(f"per-taxel forces must be (..., N, 3), got shape {f.shape}; pass totals=True for totals")
        f = f[..., 2]
    return np.clip(np.nan_to_num(np.abs(f) / float(full_scale), nan=0.0), 0.0, 1.0)


def attenuation(delta_m: np.ndarray | float, *, alpha: float, beta: float) -> np.ndarray:
    """``1 / (1 + exp(alpha (delta - beta)))`` with ``delta_m`` in METRES, ``alpha`` in 1/mm, ``beta`` in mm.

    Monotone decreasing: about 1 for delta << beta, 0.5 at beta, -> 0 beyond. NaN delta (no counterpart
    position) gives 0.
    """
    d_mm = np.asarray(delta_m, dtype=np.float64) * 1000.0
    x = float(alpha) * (d_mm - float(beta))
    g = 1.0 / (1.0 + np.exp(np.clip(x, -700.0, 700.0)))
    return np.where(np.isnan(g), 0.0, g)


# ---------------------------------------------------------------------------------------------------------------


def gather_glove_forces(
    glove_forces_per_pad: Mapping[str, np.ndarray | PadFrames], corr: Correspondence
) -> np.ndarray:
    """(..., M, 3) glove force vectors of the M pairs from ``{pad: (..., N_pad, 3)}``.

    Values may be arrays or :class:`~robopaint_studio.episode.tactile.PadFrames`. A pad that is missing, or
    fell back to totals (``forces`` None), contributes zeros. Leading axes (frames) must agree across pads.
    """
    arrays: dict[str, np.ndarray] = {}
    lead: tuple[int, ...] | None = None
    for pad in dict.fromkeys(corr.glove_pad.tolist()):
        v = glove_forces_per_pad.get(pad)
        v = getattr(v, "forces", v)
        if v is None:
            continue
        a = np.asarray(v, dtype=np.float64)
        if a.shape[-2:] != (corr.glove_counts[pad], VALUES_PER_TAXEL):
            raise ValueError(f"glove pad {pad}: forces must be (..., {corr.glove_counts[pad]}, 3), got {a.shape}")
        if lead is not None and a.shape[:-2] != lead:
            raise ValueError(f"glove pad {pad}: leading shape {a.shape[:-2]} differs from {lead}")
        lead = a.shape[:-2]
        arrays[pad] = a
    lead = lead or ()
    out = np.zeros((*lead, len(corr), VALUES_PER_TAXEL))
    for pad, a in arrays.items():
        sel = corr.pairs_of(pad)
        out[..., sel, :] = a[..., corr.glove_taxel[sel], :]
    return out


def pair_force_weights(
    glove_forces_per_pad: Mapping[str, np.ndarray | PadFrames], corr: Correspondence, params: RetargetParams
) -> np.ndarray:
    """(..., M) tactile-term weights ``corr.weight * force_weight(normalised_force(...))`` of the pairs."""
    F = normalised_force(gather_glove_forces(glove_forces_per_pad, corr), full_scale=params.force_full_scale)
    return corr.weight * force_weight(F, k=params.force_k, f0=params.force_f0)


def synthesize_dex_tactile(
    glove_forces_per_pad: Mapping[str, np.ndarray | PadFrames],
    corr: Correspondence,
    delta_per_pair: np.ndarray,
    dex_model: DexH13Model,
    params: RetargetParams,
) -> dict[str, np.ndarray]:
    """The DexH13 taxels' signals: ``{link: (..., N_link, 3)}`` for every link in ``dex_model.pad_names``.

    ``glove_forces_per_pad``: ``{glove pad: (..., N_pad, 3)}`` (N, taxel frame; see
    :func:`gather_glove_forces`); ``delta_per_pair``: (..., M) distance in metres between each pair's glove
    taxel and its DexH13 taxel after retargeting; ``params``: a
    :class:`~robopaint_studio.retarget.params.RetargetParams` (``alpha``, ``beta``, ``tactile_gain``).

    Each pair's glove vector is scaled by ``tactile_gain * attenuation(delta)`` and carried to its DexH13
    taxel unchanged in the taxel frame (both models: z = outward normal, x across, y along the finger);
    where several pairs share a DexH13 taxel the one with the largest attenuated |normal| wins.
    """
    g = gather_glove_forces(glove_forces_per_pad, corr)  # (..., M, 3)
    delta = np.asarray(delta_per_pair, dtype=np.float64)
    lead = g.shape[:-2]
    if delta.shape[-1:] != (len(corr),):
        raise ValueError(f"delta_per_pair must be (..., {len(corr)}), got {delta.shape}")
    delta = np.broadcast_to(delta, (*lead, len(corr)))
    att = float(params.tactile_gain) * attenuation(delta, alpha=params.alpha, beta=params.beta)
    sig = g * att[..., None]
    n_frames = int(np.prod(lead)) if lead else 1
    sig2 = sig.reshape(n_frames, len(corr), VALUES_PER_TAXEL)
    T = corr.n_dex_taxels
    out = np.zeros((n_frames, T, VALUES_PER_TAXEL))
    if len(corr):
        mag = np.abs(sig2[..., 2])
        # Order pairs by (frame, dex taxel, magnitude): the last pair of each (frame, taxel) group is the max.
        frame_idx = np.repeat(np.arange(n_frames), len(corr))
        taxel_idx = np.tile(corr.dex_flat, n_frames)
        order = np.lexsort((mag.ravel(), taxel_idx, frame_idx))
        fi, ti = frame_idx[order], taxel_idx[order]
        last = np.ones(len(order), dtype=bool)
        last[:-1] = (fi[1:] != fi[:-1]) | (ti[1:] != ti[:-1])
        out[fi[last], ti[last]] = sig2.reshape(-1, VALUES_PER_TAXEL)[order[last]]
    out = out.reshape(*lead, T, VALUES_PER_TAXEL)
    result: dict[str, np.ndarray] = {}
    for link in dex_model.pad_names:
        if link not in corr.dex_link_offsets:
            raise ValueError(f"DexH13 link {link} is not in the correspondence's links")
        o = corr.dex_link_offsets[link]
        result[link] = out[..., o : o + corr.dex_counts[link], :]
    return result


def dex_tactile_headers(
    dex_tactile: Mapping[str, np.ndarray], *, contact_threshold: float = CONTACT_THRESHOLD
) -> dict[str, np.ndarray]:
    """``{link: (..., 30)}`` synthetic headers, the glove sample's convention: all zeros except ``[0]`` = the
    pad's total normal force (N) and ``[1]`` = the number of taxels with normal force > ``contact_threshold``."""
    out = {}
    for link, f in dex_tactile.items():
        f = np.asarray(f, dtype=np.float64)
        h = np.zeros((*f.shape[:-2], HEADER_WIDTH))
        h[..., 0] = f[..., 2].sum(axis=-1)
        h[..., 1] = (f[..., 2] > contact_threshold).sum(axis=-1)
        out[link] = h
    return out


def dex_tactile_layout(dex_model: DexH13Model) -> TactileLayout:
    """The DF-2R tactile row layout of a DexH13 model: ``sensor_names`` = its ``pad_names``, lengths
    ``30 + 3 N`` (3750 wide for 1140 taxels)."""
    names = list(dex_model.pad_names)
    counts = dex_model.taxel_counts()
    lengths = [HEADER_WIDTH + VALUES_PER_TAXEL * counts[n] for n in names]
    return TactileLayout.from_attributes(names, lengths, sum(lengths))


def dex_tactile_pads(
    dex_tactile: Mapping[str, np.ndarray], *, contact_threshold: float = CONTACT_THRESHOLD
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{link: (header (n, 30), forces (n, N, 3))}``, the input of
    :func:`robopaint_studio.episode.tactile.encode_pads` (single frames get a leading axis of 1)."""
    headers = dex_tactile_headers(dex_tactile, contact_threshold=contact_threshold)
    out = {}
    for link, f in dex_tactile.items():
        f = np.asarray(f, dtype=np.float64)
        h = headers[link]
        if f.ndim == 2:
            f, h = f[None], h[None]
        out[link] = (h, f)
    return out
