"""Force weighting of the tactile term and the attenuated DexH13 tactile synthesis."""

from __future__ import annotations

import numpy as np
import pytest

from robopaint_studio.episode.tactile import decode_pad, encode_pads
from robopaint_studio.models.dexh13 import DexH13Model
from robopaint_studio.models.glove import GloveModel
from robopaint_studio.retarget.correspondence import Correspondence, build_default_correspondence
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.tactile import (
    CONTACT_THRESHOLD,
    attenuation,
    dex_tactile_headers,
    dex_tactile_layout,
    dex_tactile_pads,
    force_weight,
    gather_glove_forces,
    normalised_force,
    pair_force_weights,
    synthesize_dex_tactile,
)


@pytest.fixture(scope="module")
def models():
    return GloveModel.load(side="right"), DexH13Model.load(side="right")


@pytest.fixture(scope="module")
def corr(models):
    return build_default_correspondence(*models)


def test_force_weight():
    assert force_weight(0.5, k=20, f0=0.5) == pytest.approx(0.5)
    F = np.linspace(0, 1, 101)
    w = force_weight(F, k=20, f0=0.5)
    assert np.all(np.diff(w) > 0)
    assert w[0] < 1e-4 and w[-1] > 1 - 1e-4
    assert force_weight(np.array([[0.3]]), k=20, f0=0.3).shape == (1, 1)
    assert np.isfinite(force_weight(np.array([-1e6, 1e6]), k=20, f0=0.5)).all()


def test_normalised_force():
    f = np.array([[0.0, 0.0, 0.5], [3.0, 3.0, -0.25], [0.0, 0.0, 5.0], [0.0, 0.0, np.nan]])
    np.testing.assert_allclose(normalised_force(f, full_scale=1.0), [0.5, 0.25, 1.0, 0.0])
    np.testing.assert_allclose(normalised_force(f[None], full_scale=2.0), [[0.25, 0.125, 1.0, 0.0]])
    np.testing.assert_allclose(normalised_force(np.array([10.0, 40.0]), full_scale=20.0, totals=True), [0.5, 1.0])
    with pytest.raises(ValueError):
        normalised_force(np.zeros((3, 2)), full_scale=1.0)
    with pytest.raises(ValueError):
        normalised_force(f, full_scale=0.0)


def test_attenuation_units_and_shape():
    # delta in metres, alpha per mm, beta in mm
    assert attenuation(0.005, alpha=2.0, beta=5.0) == pytest.approx(0.5)
    assert attenuation(0.0, alpha=2.0, beta=5.0) > 0.9999
    assert attenuation(0.010, alpha=2.0, beta=5.0) < 1e-4
    # one alpha-unit (1 mm) above beta: 1 / (1 + e^alpha)
    assert attenuation(0.006, alpha=2.0, beta=5.0) == pytest.approx(1 / (1 + np.e**2))
    d = np.linspace(0, 0.02, 201)
    g = attenuation(d, alpha=1.0, beta=7.0)
    assert np.all(np.diff(g) < 0)
    assert attenuation(np.nan, alpha=2.0, beta=5.0) == 0.0


def test_gather_and_weights(models, corr):
    glove, _ = models
    forces = {p: np.zeros((2, n, 3)) for p, n in glove.taxel_counts().items()}
    forces["S6L"][1, 7] = [0.1, 0.0, 0.5]
    g = gather_glove_forces(forces, corr)
    assert g.shape == (2, len(corr), 3)
    k = np.flatnonzero((corr.glove_pad == "S6L") & (corr.glove_taxel == 7))[0]
    np.testing.assert_allclose(g[1, k], [0.1, 0.0, 0.5])
    assert np.count_nonzero(g) == 2
    w = pair_force_weights(forces, corr, RetargetParams())
    assert w[1, k] == pytest.approx(0.5) and w[0, k] < 1e-4
    # a pad without decoded forces (None) or missing contributes zeros
    forces["S6L"] = None
    assert np.count_nonzero(gather_glove_forces(forces, corr)) == 0


def _uniform(glove, n_frames=2, seed=0):
    rng = np.random.default_rng(seed)
    return {p: rng.uniform(0.0, 1.0, (n_frames, n, 3)) for p, n in glove.taxel_counts().items()}


def test_synthesis_aligned_and_misaligned(models, corr):
    glove, dex = models
    params = RetargetParams()
    forces = _uniform(glove)
    aligned = synthesize_dex_tactile(forces, corr, np.zeros((2, len(corr))), dex, params)
    assert set(aligned) == set(dex.pad_names)
    g = gather_glove_forces(forces, corr)
    # every mapped robot taxel carries (approximately, g(0) ~ 1) the vector of one of its glove taxels
    for link in dex.pad_names:
        sel = np.flatnonzero(corr.dex_link == link)
        for t in np.unique(corr.dex_taxel[sel])[:10]:
            pairs = sel[corr.dex_taxel[sel] == t]
            best = pairs[np.argmax(np.abs(g[0, pairs, 2]))]
            np.testing.assert_allclose(aligned[link][0, t], g[0, best], rtol=1e-4)
    far = synthesize_dex_tactile(forces, corr, np.full(len(corr), 0.05), dex, params)
    assert max(np.abs(v).max() for v in far.values()) < 1e-6
    # the gain scales the signal
    half = synthesize_dex_tactile(forces, corr, np.zeros(len(corr)), dex, params.replace(tactile_gain=0.5))
    link = dex.pad_names[0]
    np.testing.assert_allclose(half[link], 0.5 * aligned[link], rtol=1e-4)


def test_synthesis_single_frame_and_unmapped_taxels_zero(models):
    glove, dex = models
    # one pad, two glove taxels onto the same robot taxel: the larger attenuated normal wins (max rule)
    link = "right_index_tactile_link_2"
    corr = Correspondence.from_models(glove, dex, ["S6L", "S6L"], [0, 1], [link, link], [5, 5])
    forces = {"S6L": np.zeros((96, 3))}
    forces["S6L"][0] = [0.0, 0.1, 0.4]
    forces["S6L"][1] = [0.2, 0.0, 0.9]
    out = synthesize_dex_tactile(forces, corr, np.array([0.0, 0.0]), dex, RetargetParams())
    assert out[link].shape == (120, 3)
    np.testing.assert_allclose(out[link][5], [0.2, 0.0, 0.9], rtol=1e-4)
    mask = np.ones(120, bool)
    mask[5] = False
    assert np.all(out[link][mask] == 0)
    assert all(np.all(v == 0) for k, v in out.items() if k != link)
    # the better-aligned but weaker taxel wins when the stronger one is far off
    out = synthesize_dex_tactile(forces, corr, np.array([0.0, 0.02]), dex, RetargetParams())
    np.testing.assert_allclose(out[link][5], [0.0, 0.1, 0.4], rtol=1e-4)


def test_headers_and_rows(models, corr):
    glove, dex = models
    out = synthesize_dex_tactile(_uniform(glove, 3), corr, np.zeros(len(corr)), dex, RetargetParams())
    headers = dex_tactile_headers(out)
    link = dex.pad_names[2]
    assert headers[link].shape == (3, 30)
    np.testing.assert_allclose(headers[link][:, 0], out[link][..., 2].sum(axis=1))
    np.testing.assert_array_equal(headers[link][:, 1], (out[link][..., 2] > CONTACT_THRESHOLD).sum(axis=1))
    assert np.all(headers[link][:, 2:] == 0)
    layout = dex_tactile_layout(dex)
    assert layout.width == 3750 and layout.names == dex.pad_names
    rows = encode_pads(layout, dex_tactile_pads(out), 3)
    for pad in layout.pads:
        back = decode_pad(rows, pad)
        np.testing.assert_allclose(back.forces, out[pad.name], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(back.header, headers[pad.name], rtol=1e-6, atol=1e-5)


def test_contact_threshold_matches_the_sample():
    from robopaint_studio.sample import tactile as sample_tactile

    assert sample_tactile.CONTACT_THRESHOLD == CONTACT_THRESHOLD
