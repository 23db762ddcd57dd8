"""The project's DexH13 robot-hand model: structure, taxels, tips, coupling, Jacobians, and agreement with the
vendor's URDF and MuJoCo."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robopaint_studio.models.dexh13 import (
    COUPLING_Q2,
    COUPLING_Q3,
    DEXH13_JOINT_NAMES,
    DEXH13_PAD_NAMES,
    DEXH13_TIP_NAMES,
    T_WRIST_PALM,
    DexH13Model,
    apply_coupling,
    coupled_joint3,
    coupled_joint3_derivative,
    coupling_jacobian,
)
from robopaint_studio.models.frames import T_WRIST_BASE
from robopaint_studio.paths import ASSETS_DIR

from .vendor_data import rot_angle_deg, vendor_path

SIDES = ("right", "left")
COUNTS = {"index_tactile_link_0": 120, "index_tactile_link_1": 60, "index_tactile_link_2": 120,
          "thumb_tactile_link_0": 120, "thumb_tactile_link_1": 120}  # fmt: skip


def expected_count(pad: str) -> int:
    key = pad.split("_", 1)[1].replace("middle", "index").replace("ring", "index")
    return COUNTS[key]


def vendor_desc(side: str) -> Path:
    return vendor_path("urdfs", f"dexh13_hand_{side}_description")


def vendor_urdf(side: str) -> Path:
    return vendor_desc(side) / "urdf" / f"dexh13_hand_{side}_description.urdf"


@pytest.fixture(scope="module", params=SIDES)
def hand(request: pytest.FixtureRequest) -> DexH13Model:
    return DexH13Model.load(side=request.param)


# (a) our model ------------------------------------------------------------------------------------------------
def test_names() -> None:
    names = DEXH13_JOINT_NAMES("right")
    assert len(names) == 16 and names[0] == "right_index_joint_0" and names[-1] == "right_thumb_joint_3"
    assert names[4:8] == tuple(f"right_middle_joint_{i}" for i in range(4))
    assert len(DEXH13_PAD_NAMES("left")) == 11 and DEXH13_PAD_NAMES("left")[-1] == "left_thumb_tactile_link_1"
    assert DEXH13_TIP_NAMES("left") == ("left_index_tip", "left_middle_tip", "left_ring_tip", "left_thumb_tip")
    with pytest.raises(ValueError):
        DEXH13_JOINT_NAMES("up")
    assert T_WRIST_PALM is T_WRIST_BASE


def test_model_structure(hand: DexH13Model) -> None:
    s = hand.side
    assert hand.joint_names == DEXH13_JOINT_NAMES(s) and hand.pad_names == DEXH13_PAD_NAMES(s)
    assert hand.tip_names == DEXH13_TIP_NAMES(s) and hand.palm_link == f"{s}_palm_link"
    for i, n in enumerate(hand.joint_names):
        lim = (-0.35, 0.35) if n.endswith("_0") else (0.0, 1.57)
        assert (hand.lower[i], hand.upper[i]) == pytest.approx(lim), n
    counts = hand.taxel_counts()
    assert counts == {p: expected_count(p) for p in hand.pad_names}
    assert sum(counts.values()) == 1140
    assert len(hand.link_names) == 28 + 4  # the vendor's 28 links and our 4 tip sites
    assert all(g.kind in ("box", "cylinder", "sphere") for g in hand.geometry())
    assert {g.link for g in hand.geometry()} >= set(hand.pad_names)
    q = np.zeros(16)
    assert np.allclose(hand.link_poses(q)[hand.palm_link], np.eye(4))
    assert hand.taxel_positions(q).shape == (1140, 3)
    assert hand.tip_poses(q).shape == (4, 4, 4)


def test_taxel_layouts(hand: DexH13Model) -> None:
    for pad in hand.pad_names:
        T = hand.taxel_poses(pad)
        R = T[:, :3, :3]
        assert np.allclose(np.einsum("nji,njk->nik", R, R), np.eye(3), atol=1e-9)
        assert np.allclose(np.linalg.det(R), 1.0)
        assert np.mean(T[:, 2, 2]) > 0.4, pad  # normals point out along the pad z on average
        uv = hand.taxel_uv(pad)
        assert uv is not None and uv.shape == (len(T), 2)
        assert uv.min() >= -1e-9 and uv.max() <= 1 + 1e-9 and np.isclose(uv.min(0), 0).all()
        assert len(np.unique(np.round(uv, 6), axis=0)) == len(T)
        # u across (along pad +x), v base -> tip (along pad +y on the straight part)
        assert np.corrcoef(uv[:, 0], T[:, 0, 3])[0, 1] > 0.95
        assert np.corrcoef(uv[:, 1], T[:, 1, 3])[0, 1] > 0.9


def test_taxels_match_vendor_anchors(hand: DexH13Model) -> None:
    anchors = vendor_desc(hand.side) / "anchor_points"
    for pad in hand.pad_names:
        A = np.load(anchors / f"{pad}.npy")
        T = hand.taxel_poses(pad)
        assert A.shape == T.shape, pad
        d = np.linalg.norm(A[:, :3, 3] - T[:, :3, 3], axis=1)  # same order: our taxel i ~ the vendor's taxel i
        assert d.mean() < 1.5e-3 and d.max() < 3e-3, (pad, d.mean(), d.max())
        ang = np.degrees(np.arccos(np.clip((A[:, :3, 2] * T[:, :3, 2]).sum(1), -1, 1)))
        assert ang.mean() < 12 and ang.max() < 25, (pad, ang.mean(), ang.max())


def test_tip_sites(hand: DexH13Model) -> None:
    q = np.zeros(16)
    tips = hand.tip_poses(q)
    distal = [p for p in hand.pad_names if p.endswith(("index_tactile_link_2", "middle_tactile_link_2",
                                                       "ring_tactile_link_2", "thumb_tactile_link_1"))]  # fmt: skip
    links3 = hand.frame_poses(q, [f"{hand.side}_{f}_link_3" for f in ("index", "middle", "ring", "thumb")])
    for T_tip, T_l3, pad in zip(tips, links3, distal, strict=True):
        assert np.allclose(T_tip[:3, 0], T_l3[:3, 0], atol=1e-6)  # x along the finger (distal link +x)
        assert np.allclose(T_tip[:3, 2], T_l3[:3, 1], atol=1e-6)  # z palmar (distal link +y)
        pts = hand.taxel_positions(q, pad)
        assert np.linalg.norm(pts - T_tip[:3, 3], axis=1).min() < 3e-3  # on the distal pad
        ahead = (pts - T_tip[:3, 3]) @ T_tip[:3, 0]
        assert ahead.max() < 1e-4  # no taxel further along the finger
    assert np.allclose(tips[:3, 0, 3], 0.2338, atol=1e-3)  # finger tips ~234 mm from the palm's wrist end


def test_urdf_loaders() -> None:
    pin = pytest.importorskip("pinocchio")
    yourdfpy = pytest.importorskip("yourdfpy")
    for side in SIDES:
        path = ASSETS_DIR / "dexh13" / f"dexh13_{side}.urdf"
        text = path.read_text()
        assert "<mesh" not in text and "<mimic" not in text and 'fusestatic="false"' in text
        assert pin.buildModelFromUrdf(str(path)).nq == 16
        u = yourdfpy.URDF.load(str(path), load_meshes=False)
        assert len(u.actuated_joint_names) == 16
        assert set(DEXH13_PAD_NAMES(side)) | set(DEXH13_TIP_NAMES(side)) <= set(u.link_map)


# (b) vs the vendor's URDF --------------------------------------------------------------------------------------
@pytest.mark.parametrize("side", SIDES)
def test_matches_vendor_urdf(side: str) -> None:
    ours = DexH13Model.load(side=side)
    vendor = DexH13Model.load(side=side, urdf_path=vendor_urdf(side))
    assert np.allclose(ours.lower, vendor.lower) and np.allclose(ours.upper, vendor.upper)
    frames = list(vendor.link_names)  # every vendor link, tactile links included
    assert len(frames) == 28 and set(frames) <= set(ours.link_names)
    rng = np.random.default_rng(20240612)
    Q = rng.uniform(ours.lower, ours.upper, size=(200, 16))
    A = np.stack([ours.frame_poses(q, frames) for q in Q])
    B = np.stack([vendor.frame_poses(q, frames) for q in Q])
    pos_err = np.linalg.norm(A[..., :3, 3] - B[..., :3, 3], axis=-1)
    ang_err = rot_angle_deg(A[..., :3, :3].reshape(-1, 3, 3), B[..., :3, :3].reshape(-1, 3, 3))
    assert pos_err.max() < 0.5e-3, f"max frame position error {pos_err.max() * 1e3:.4f} mm"
    assert ang_err.max() < 0.5, f"max frame orientation error {ang_err.max():.4f} deg"
    # the tip sites added to the vendor model sit where ours do
    assert np.allclose(ours.tip_poses(Q[0]), vendor.tip_poses(Q[0]), atol=0.5e-3)


# (c) MuJoCo ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("side", SIDES)
def test_mujoco_matches_pinocchio(side: str) -> None:
    mujoco = pytest.importorskip("mujoco")
    h = DexH13Model.load(side=side)
    m = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "dexh13" / f"dexh13_{side}.urdf"))
    d = mujoco.MjData(m)
    assert set(h.link_names) <= {m.body(i).name for i in range(m.nbody)}  # fusestatic=false keeps every link
    assert m.njnt == 16
    rng = np.random.default_rng(11)
    palm = d.body(h.palm_link)
    for _ in range(4):
        q = rng.uniform(h.lower, h.upper)
        for name, v in zip(h.joint_names, q, strict=True):
            d.qpos[m.joint(name).qposadr[0]] = v
        mujoco.mj_kinematics(m, d)
        R0, p0 = palm.xmat.reshape(3, 3), palm.xpos
        for name, T in h.link_poses(q).items():
            b = d.body(name)
            assert np.allclose(R0.T @ (b.xpos - p0), T[:3, 3], atol=1e-6), name
            assert np.allclose(R0.T @ b.xmat.reshape(3, 3), T[:3, :3], atol=1e-6), name


# (d) vendor URDF + anchors ------------------------------------------------------------------------------------
@pytest.mark.parametrize("side", SIDES)
def test_vendor_urdf_with_anchors(side: str) -> None:
    desc = vendor_desc(side)
    h = DexH13Model.load(side=side, urdf_path=vendor_urdf(side), anchors_dir=desc / "anchor_points")
    assert h.urdf_path == vendor_urdf(side)
    for pad in h.pad_names:
        assert np.array_equal(h.taxel_poses(pad), np.load(desc / "anchor_points" / f"{pad}.npy"))
        assert h.taxel_uv(pad) is None
    q = np.random.default_rng(5).uniform(h.lower, h.upper)
    assert h.taxel_positions(q).shape == (1140, 3)
    assert h.tip_poses(q).shape == (4, 4, 4)
    assert any(g.kind == "mesh" for g in h.geometry())


def test_left_mirrors_right() -> None:
    """Unlike the glove, the vendor's left hand is the right one mirrored in the palm's x-z plane (to ~0.02 mm),
    with the same joint signs: equal q gives mirrored frame positions."""
    r, left = DexH13Model.load(side="right"), DexH13Model.load(side="left")
    rng = np.random.default_rng(4)
    for q in rng.uniform(r.lower, r.upper, size=(5, 16)):
        frames_r = [*r.pad_names, *r.tip_names]
        frames_l = [*left.pad_names, *left.tip_names]
        a = r.frame_poses(q, frames_r)[:, :3, 3] * [1.0, -1.0, 1.0]
        b = left.frame_poses(q, frames_l)[:, :3, 3]
        assert np.abs(a - b).max() < 0.1e-3


# (e) coupling --------------------------------------------------------------------------------------------------
def test_coupling_table() -> None:
    table_q2 = [0.2, 0.6, 1.0, 1.4, 1.57]
    assert np.allclose(coupled_joint3(table_q2), [0.265, 0.726, 1.104, 1.430, 1.565], atol=1e-12)
    assert coupled_joint3(0.0) == pytest.approx(0.0)
    assert COUPLING_Q2[0] == 0.0 and COUPLING_Q3[0] == 0.0
    x = np.linspace(0.0, 1.57, 2001)
    y = coupled_joint3(x)
    assert np.all(np.diff(y) > 0)  # strictly increasing
    assert np.all(coupled_joint3_derivative(x) > 0)
    h = 1e-6
    xi = x[1:-1]
    fd = (coupled_joint3(xi + h) - coupled_joint3(xi - h)) / (2 * h)
    assert np.allclose(coupled_joint3_derivative(xi), fd, atol=1e-5)
    assert coupled_joint3(2.0) == pytest.approx(1.565) and coupled_joint3_derivative(2.0) == 0.0


def test_apply_coupling() -> None:
    rng = np.random.default_rng(2)
    hand = DexH13Model.load(side="right")
    Q = rng.uniform(hand.lower, hand.upper, size=(3, 16))
    C = apply_coupling(Q)
    for k in range(4):
        j2, j3 = 4 * k + 2, 4 * k + 3
        assert hand.joint_names[j3].endswith("_joint_3")
        assert np.allclose(C[:, j3], coupled_joint3(Q[:, j2]))
    others = [i for i in range(16) if i % 4 != 3]
    assert np.array_equal(C[:, others], Q[:, others]) and not np.shares_memory(C, Q)
    q, h = Q[0], 1e-6
    fd = np.stack([(apply_coupling(q + h * e) - apply_coupling(q - h * e)) / (2 * h) for e in np.eye(16)], axis=1)
    assert np.allclose(coupling_jacobian(q), fd, atol=1e-5)


# (f) Jacobians -------------------------------------------------------------------------------------------------
def test_frame_jacobians(hand: DexH13Model) -> None:
    frames = [*hand.tip_names, hand.pad_names[2], hand.pad_names[9], hand.palm_link]
    rng = np.random.default_rng(9)
    h = 1e-6
    for _ in range(3):
        q = rng.uniform(hand.lower + 0.01, hand.upper - 0.01)
        J = hand.frame_jacobians(q, frames)
        assert J.shape == (len(frames), 6, 16)
        T0 = hand.frame_poses(q, frames)
        Jfd = np.zeros_like(J)
        for i in range(16):
            e = np.zeros(16)
            e[i] = h
            Tp, Tm = hand.frame_poses(q + e, frames), hand.frame_poses(q - e, frames)
            Jfd[:, :3, i] = (Tp[:, :3, 3] - Tm[:, :3, 3]) / (2 * h)
            W = np.einsum("fij,fkj->fik", (Tp[:, :3, :3] - Tm[:, :3, :3]) / (2 * h), T0[:, :3, :3])  # dR R^T
            Jfd[:, 3:, i] = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
        assert np.abs(J - Jfd).max() < 1e-5, np.abs(J - Jfd).max()
    assert np.allclose(J[-1], 0.0)  # the palm does not move
