"""NN_Dex: the glove-pad -> DexH13-link map, the nearest-(u, v) taxel map, and the vendor JSON import."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robopaint_studio.models.dexh13 import DexH13Model
from robopaint_studio.models.glove import GloveModel
from robopaint_studio.retarget.correspondence import (
    GLOVE_TO_DEX_PADS,
    UNMAPPED_GLOVE_PADS,
    Correspondence,
    build_default_correspondence,
    default_pad_map,
    normalised_pad_uv,
)
from robopaint_studio.retarget.params import RetargetParams
from robopaint_studio.retarget.vendor_correspondence import load_vendor_correspondence

from .vendor_data import vendor_path

SIDES = ("right", "left")
VENDOR_JSON = {"right": "exrh_to_dh13rh_pre.json", "left": "exlh_to_dh13lh_pre.json"}


@pytest.fixture(scope="module", params=SIDES)
def models(request):
    side = request.param
    return GloveModel.load(side=side), DexH13Model.load(side=side)


def test_pad_map_names():
    m = default_pad_map("right")
    assert m["M6L"] == "right_thumb_tactile_link_1"
    assert m["M42L"] == "right_thumb_tactile_link_0"
    for f, finger in zip("SZW", ("index", "middle", "ring"), strict=True):
        assert m[f"{f}6L"] == f"right_{finger}_tactile_link_2"
        assert m[f"{f}32L"] == f"right_{finger}_tactile_link_1"
        assert m[f"{f}22L"] == f"right_{finger}_tactile_link_0"
    assert default_pad_map("left")["S6L"] == "left_index_tactile_link_2"
    assert not set(UNMAPPED_GLOVE_PADS) & set(GLOVE_TO_DEX_PADS)
    with pytest.raises(ValueError):
        default_pad_map("up")


def test_default_every_mapped_taxel_goes_to_its_link(models):
    glove, dex = models
    corr = build_default_correspondence(glove, dex)
    pad_map = default_pad_map(glove.side)
    counts = glove.taxel_counts()
    assert len(corr) == sum(counts[p] for p in pad_map)
    for pad, link in pad_map.items():
        sel = corr.pairs_of(pad)
        assert sorted(corr.glove_taxel[sel].tolist()) == list(range(counts[pad]))
        assert set(corr.dex_link[sel].tolist()) == {link}
        assert corr.dex_taxel[sel].min() >= 0 and corr.dex_taxel[sel].max() < dex.taxel_counts()[link]
    for pad in UNMAPPED_GLOVE_PADS:
        assert len(corr.pairs_of(pad)) == 0
    assert np.all(corr.weight == 1.0)


def test_flat_indices_match_taxel_positions(models):
    glove, dex = models
    corr = build_default_correspondence(glove, dex)
    qg = 0.5 * (glove.lower + glove.upper)
    qd = 0.5 * (dex.lower + dex.upper)
    pg, pd = glove.taxel_positions(qg), dex.taxel_positions(qd)
    assert pg.shape[0] == corr.n_glove_taxels and pd.shape[0] == corr.n_dex_taxels
    k = len(corr) // 2
    pad, link = corr.glove_pad[k], corr.dex_link[k]
    np.testing.assert_allclose(corr.gather_glove(pg)[k], glove.taxel_positions(qg, pad)[corr.glove_taxel[k]])
    np.testing.assert_allclose(corr.gather_dex(pd)[k], dex.taxel_positions(qd, link)[corr.dex_taxel[k]])
    # batched (n, T, 3) and per-taxel scalars (n, T)
    assert corr.gather_glove(np.stack([pg, pg])).shape == (2, len(corr), 3)
    assert corr.gather_dex(np.zeros((3, corr.n_dex_taxels))).shape == (3, len(corr))


def test_uv_nearest_on_a_hand_made_case():
    class Fake:
        def __init__(self, side, pads):
            self.side, self._pads = side, pads
            self.pad_names = tuple(pads)

        def taxel_uv(self, pad):
            return self._pads[pad]

        def taxel_poses(self, pad):
            T = np.tile(np.eye(4), (len(self._pads[pad]), 1, 1))
            T[:, :2, 3] = self._pads[pad]
            return T

        def taxel_counts(self):
            return {p: len(v) for p, v in self._pads.items()}

    # glove pad: a 3x3 grid on [0, 2] x [0, 4] (normalised per pad to [0, 1]); robot pad: 2x2 grid on [0,1]^2
    gu, gv = np.meshgrid([0.0, 1.0, 2.0], [0.0, 2.0, 4.0], indexing="ij")
    g_uv = np.stack([gu.ravel(), gv.ravel()], axis=1)
    d_uv = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])
    glove = Fake("right", {"S6L": g_uv, "X6L": g_uv})
    dex = Fake("right", {"right_index_tactile_link_2": d_uv})
    np.testing.assert_allclose(normalised_pad_uv(glove, "S6L").max(axis=0), [1.0, 1.0])
    corr = build_default_correspondence(glove, dex)
    assert set(corr.glove_pad.tolist()) == {"S6L"}
    # corners go to corners; (1, 2) -> normalised (0.5, 0.5): equidistant, the lowest index wins
    by_taxel = dict(zip(corr.glove_taxel.tolist(), corr.dex_taxel.tolist(), strict=True))
    assert by_taxel[0] == 0 and by_taxel[2] == 1 and by_taxel[6] == 2 and by_taxel[8] == 3
    assert by_taxel[4] == 0
    assert by_taxel[7] == 2  # (2, 2) -> (1, 0.5): (1, 0) and (1, 1) tie -> index 2
    # a pad without stored uv falls back to its pad-frame (x, y)
    glove.taxel_uv = lambda pad: None
    corr2 = build_default_correspondence(glove, dex)
    np.testing.assert_array_equal(corr2.dex_taxel, corr.dex_taxel)


def test_correspondence_validates():
    with pytest.raises(ValueError, match="out of range"):
        Correspondence(["A"], [5], ["B"], [0], None, ("A",), ("B",), {"A": 3}, {"B": 2})
    with pytest.raises(ValueError, match="not in the model"):
        Correspondence(["Q"], [0], ["B"], [0], None, ("A",), ("B",), {"A": 3}, {"B": 2})
    c = Correspondence(["A", "A"], [0, 2], ["B", "B"], [1, 1], None, ("A",), ("B",), {"A": 3}, {"B": 2})
    assert len(c.subset(np.array([False, True]))) == 1


@pytest.mark.parametrize("side", SIDES)
def test_vendor_json_loads(side):
    path = vendor_path("retarget_config", "retarget", VENDOR_JSON[side])
    glove, dex = GloveModel.load(side=side), DexH13Model.load(side=side)
    corr, params = load_vendor_correspondence(path, glove, dex)
    cfg = json.loads(path.read_text())
    # the vendor maps taxels of the four distal pads only
    taxel_pads = [k for k, v in cfg["mapping_dict"].items() if "map_index" in v]
    assert sorted(taxel_pads) == ["M6L", "S6L", "W6L", "Z6L"]
    assert set(corr.glove_pad.tolist()) == set(taxel_pads)
    for pad in taxel_pads:
        sel = corr.pairs_of(pad)
        assert len(sel) == glove.taxel_counts()[pad]
        assert set(corr.dex_link[sel].tolist()) == {cfg["mapping_dict"][pad]["target_link"]}
        assert cfg["mapping_dict"][pad]["target_link"] == default_pad_map(side)[pad]  # same pad map as ours
    # link-level anchors without taxels are reported, not mapped
    assert corr.meta["link_anchors"]["M4L"]["target_link"] == f"{side}_thumb_tactile_link_0"
    assert "cost_weights.joint_limit_cost" in corr.meta["ignored_vendor_settings"]
    p = RetargetParams().replace(**params)
    assert p.lambda_pos == 1.0 and p.lambda_dir == 0.01 and p.iterations == 50
    assert p.smoothness == 0.01 and p.wrist_prior_pos == 0.01
    # our translation of the vendor's map lands near our default (u, v) map (taxel pitch ~2 mm)
    default = build_default_correspondence(glove, dex)
    for pad in taxel_pads:
        a, b = default.dex_taxel[default.pairs_of(pad)], corr.dex_taxel[corr.pairs_of(pad)]
        P = dex.taxel_poses(default_pad_map(side)[pad])[:, :3, 3]
        assert np.linalg.norm(P[a] - P[b], axis=1).mean() < 0.005
    filled, _ = load_vendor_correspondence(path, glove, dex, fill_defaults=True)
    assert set(filled.glove_pad.tolist()) == set(default_pad_map(side))


def test_vendor_map_index_is_identity_on_vendor_anchors():
    path = vendor_path("retarget_config", "retarget", VENDOR_JSON["right"])
    gdir = vendor_path("urdfs", "exoskeleton_hand_right_description", "anchor_points")
    ddir = vendor_path("urdfs", "dexh13_hand_right_description", "anchor_points")
    glove = GloveModel.load(side="right", anchors_dir=gdir)
    dex = DexH13Model.load(side="right", anchors_dir=ddir)
    corr, _ = load_vendor_correspondence(path, glove, dex)
    cfg = json.loads(path.read_text())
    for pad in ("M6L", "S6L"):
        sel = corr.pairs_of(pad)
        np.testing.assert_array_equal(corr.glove_taxel[sel], np.arange(len(sel)))
        np.testing.assert_array_equal(corr.dex_taxel[sel], cfg["mapping_dict"][pad]["map_index"])


def test_vendor_json_errors(tmp_path, models):
    glove, dex = models
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="bad.json"):
        load_vendor_correspondence(bad, glove, dex)
    nomap = tmp_path / "nomap.json"
    nomap.write_text(json.dumps({"mapping_dict": {"S6L": {"target_link": "x", "map_index": [0]}}}))
    with pytest.raises(ValueError, match="target_link"):
        load_vendor_correspondence(nomap, glove, dex)
