"""The project's exoskeleton-glove model: structure, taxels, and agreement with the vendor's URDF and MuJoCo."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robopaint_studio.models.frames import T_WRIST_BASE
from robopaint_studio.models.glove import GLOVE_JOINT_NAMES, GLOVE_PAD_NAMES, GloveModel
from robopaint_studio.paths import ASSETS_DIR

from .vendor_data import rot_angle_deg, vendor_path

SIDES = ("right", "left")

EXPECTED_COUNTS = {
    "M6L": 116, "M42L": 25, "S6L": 96, "Z6L": 96, "W6L": 96, "X6L": 96,
    "S22L": 55, "Z22L": 55, "W22L": 55, "X22L": 55, "S32L": 25, "Z32L": 25, "W32L": 25,
    "J32L": 63, "J42L": 84, "palm_sensor1": 63,
}  # fmt: skip


def vendor_desc(side: str) -> Path:
    return vendor_path("urdfs", f"exoskeleton_hand_{side}_description")


def vendor_urdf(side: str) -> Path:
    return vendor_desc(side) / "urdf" / f"exoskeleton_hand_{side}_description.urdf"




@pytest.fixture(scope="module", params=SIDES)
def glove(request: pytest.FixtureRequest) -> GloveModel:
    return GloveModel.load(side=request.param)


def test_joint_names_order() -> None:
    assert len(GLOVE_JOINT_NAMES) == 29
    assert GLOVE_JOINT_NAMES[:9] == ("J1J", "J2J", "J3J", "J4J", "M1J", "M2J", "M3J", "M4J", "M5J")
    assert GLOVE_JOINT_NAMES[9:14] == tuple(f"S{i}J" for i in range(1, 6))
    assert GLOVE_JOINT_NAMES[-5:] == tuple(f"X{i}J" for i in range(1, 6))
    assert len(GLOVE_PAD_NAMES) == 16 and GLOVE_PAD_NAMES[-1] == "palm_sensor1"


def test_model_structure(glove: GloveModel) -> None:
    assert glove.joint_names == GLOVE_JOINT_NAMES
    assert glove.pad_names == GLOVE_PAD_NAMES
    assert glove.lower.shape == glove.upper.shape == (29,)
    assert np.all(glove.lower < glove.upper)
    i = glove.joint_names.index("J1J")
    assert (glove.lower[i], glove.upper[i]) == pytest.approx((-2.19, 0.88))
    i = glove.joint_names.index("M3J")
    assert (glove.lower[i], glove.upper[i]) == pytest.approx((-3.14, 3.14))
    assert glove.taxel_counts() == {p: EXPECTED_COUNTS[p] for p in GLOVE_PAD_NAMES}
    assert all(g.kind in ("box", "cylinder", "sphere") for g in glove.geometry())
    assert {g.link for g in glove.geometry()} >= set(GLOVE_PAD_NAMES)
    assert len(glove.link_names) == 46


def test_taxel_layouts(glove: GloveModel) -> None:
    for pad in GLOVE_PAD_NAMES:
        T = glove.taxel_poses(pad)
        R = T[:, :3, :3]
        assert np.allclose(np.einsum("nji,njk->nik", R, R), np.eye(3), atol=1e-9)
        assert np.allclose(np.linalg.det(R), 1.0)
        assert np.mean(T[:, 2, 2]) > 0.5, pad  # taxel normals point out along the pad z on average
        uv = glove.taxel_uv(pad)
        assert uv is not None and uv.shape == (len(T), 2)
        assert uv.min() >= -1e-9 and uv.max() <= 1 + 1e-9
        assert len(np.unique(np.round(uv, 6), axis=0)) == len(T)  # distinct coordinates
    q = np.zeros(29)
    assert glove.taxel_positions(q).shape == (sum(EXPECTED_COUNTS.values()), 3)


def test_taxels_cover_vendor_anchors(glove: GloveModel) -> None:
    anchors = vendor_desc(glove.side) / "anchor_points"
    for pad in GLOVE_PAD_NAMES:
        f = anchors / f"{pad}.npy"
        if not f.exists():
            continue
        A = np.load(f)
        assert A.shape == (EXPECTED_COUNTS[pad], 4, 4), pad
        ours = glove.taxel_poses(pad)[:, :3, 3]
        d = np.linalg.norm(A[:, None, :3, 3] - ours[None], axis=2)
        assert d.min(axis=1).mean() < 0.0025, pad  # every vendor anchor has one of ours nearby
        assert d.min(axis=0).mean() < 0.0025, pad


def test_q_from_named(glove: GloveModel) -> None:
    q = glove.q_from_named({"S3J": 0.5, "X1J": -0.2, "nope": 9.0})
    assert q.shape == (29,)
    assert q[glove.joint_names.index("S3J")] == 0.5 and q[glove.joint_names.index("X1J")] == -0.2
    assert np.count_nonzero(q) == 2
    names = ["X2J", "J1J", "bogus"]
    Q = glove.q_from_named(np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]), names)
    assert Q.shape == (2, 29)
    assert Q[1, glove.joint_names.index("J1J")] == 5.0 and Q[0, glove.joint_names.index("X2J")] == 1.0
    assert np.count_nonzero(Q) == 4


def test_fk_shapes(glove: GloveModel) -> None:
    rng = np.random.default_rng(1)
    Q = rng.uniform(glove.lower, glove.upper, size=(3, 29))
    P = glove.batch_pad_poses(Q)
    assert P.shape == (3, 16, 4, 4)
    assert np.allclose(P[1], glove.pad_poses(Q[1]))
    links = glove.link_poses(Q[0])
    assert np.allclose(links["base_link"], np.eye(4))
    assert np.allclose(glove.frame_poses(Q[0], ["S6L"])[0], P[0, GLOVE_PAD_NAMES.index("S6L")])
    pos = glove.taxel_positions(Q[0], "S6L")
    T = P[0, GLOVE_PAD_NAMES.index("S6L")]
    assert np.allclose(pos, glove.taxel_poses("S6L")[:, :3, 3] @ T[:3, :3].T + T[:3, 3])


@pytest.mark.parametrize("side", SIDES)
def test_matches_vendor_urdf(side: str) -> None:
    ours = GloveModel.load(side=side)
    vendor = GloveModel.load(side=side, urdf_path=vendor_urdf(side))
    assert np.allclose(ours.lower, vendor.lower) and np.allclose(ours.upper, vendor.upper)
    rng = np.random.default_rng(20240611)
    Q = rng.uniform(ours.lower, ours.upper, size=(200, 29))
    A, B = ours.batch_pad_poses(Q), vendor.batch_pad_poses(Q)
    pos_err = np.linalg.norm(A[..., :3, 3] - B[..., :3, 3], axis=-1)
    ang_err = rot_angle_deg(A[..., :3, :3].reshape(-1, 3, 3), B[..., :3, :3].reshape(-1, 3, 3))
    assert pos_err.max() < 0.5e-3, f"max pad position error {pos_err.max() * 1e3:.4f} mm"
    assert ang_err.max() < 0.5, f"max pad orientation error {ang_err.max():.4f} deg"
    # every link body, too
    la, lb = ours.link_poses(Q[0]), vendor.link_poses(Q[0])
    for name, T in lb.items():
        assert np.allclose(la[name][:3, 3], T[:3, 3], atol=0.5e-3), name


@pytest.mark.parametrize("side", SIDES)
def test_vendor_urdf_with_anchors(side: str) -> None:
    desc = vendor_desc(side)
    g = GloveModel.load(side=side, urdf_path=vendor_urdf(side), anchors_dir=desc / "anchor_points")
    assert g.urdf_path == vendor_urdf(side)
    for pad in GLOVE_PAD_NAMES:
        f = desc / "anchor_points" / f"{pad}.npy"
        if f.exists():
            assert np.array_equal(g.taxel_poses(pad), np.load(f))
            assert g.taxel_uv(pad) is None
    ours = GloveModel.load(side=side)
    for pad in ("J32L", "J42L", "palm_sensor1"):  # no vendor anchors: our layout stays
        assert np.array_equal(g.taxel_poses(pad), ours.taxel_poses(pad))
    # the vendor URDF has no palm_sensor1 link; our pose relative to base_link is used
    q = np.random.default_rng(3).uniform(g.lower, g.upper)
    assert np.allclose(g.frame_poses(q, ["palm_sensor1"]), ours.frame_poses(q, ["palm_sensor1"]))
    assert g.taxel_positions(q).shape == (sum(EXPECTED_COUNTS.values()), 3)
    assert any(p.kind == "mesh" for p in g.geometry())


@pytest.mark.parametrize("side", SIDES)
def test_mujoco_matches_pinocchio(side: str) -> None:
    mujoco = pytest.importorskip("mujoco")
    g = GloveModel.load(side=side)
    m = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "glove" / f"exoskeleton_glove_{side}.urdf"))
    d = mujoco.MjData(m)
    bodies = {m.body(i).name for i in range(m.nbody)}
    assert set(g.link_names) <= bodies  # fusestatic=false keeps every pad link as a body
    assert m.njnt == 29
    rng = np.random.default_rng(7)
    base = d.body("base_link")
    for _ in range(4):
        q = rng.uniform(g.lower, g.upper)
        for name, v in zip(g.joint_names, q, strict=True):
            d.qpos[m.joint(name).qposadr[0]] = v
        mujoco.mj_kinematics(m, d)
        R0, p0 = base.xmat.reshape(3, 3), base.xpos
        poses = g.link_poses(q)
        for name, T in poses.items():
            b = d.body(name)
            p_base = R0.T @ (b.xpos - p0)
            R_base = R0.T @ b.xmat.reshape(3, 3)
            assert np.allclose(p_base, T[:3, 3], atol=1e-6), name
            assert np.allclose(R_base, T[:3, :3], atol=1e-6), name


def test_urdf_loaders() -> None:
    pin = pytest.importorskip("pinocchio")
    yourdfpy = pytest.importorskip("yourdfpy")
    for side in SIDES:
        path = ASSETS_DIR / "glove" / f"exoskeleton_glove_{side}.urdf"
        assert "<mesh" not in path.read_text()
        assert pin.buildModelFromUrdf(str(path)).nq == 29
        u = yourdfpy.URDF.load(str(path), load_meshes=False)
        assert len(u.actuated_joint_names) == 29
        assert set(GLOVE_PAD_NAMES) <= set(u.link_map)


def test_left_is_not_a_mirror() -> None:
    r, left = GloveModel.load(side="right"), GloveModel.load(side="left")
    q = np.zeros(29)
    Pr, Pl = r.pad_poses(q), left.pad_poses(q)
    mirrored = Pr[:, :3, 3] * np.array([1.0, -1.0, 1.0])
    assert np.abs(mirrored - Pl[:, :3, 3]).max() > 1e-3  # the left glove has its own numbers


def test_wrist_base() -> None:
    R = T_WRIST_BASE[:3, :3]
    assert np.allclose(R, [[0, 0, 1], [0, -1, 0], [1, 0, 0]])
    assert np.allclose(T_WRIST_BASE[:3, 3], 0) and np.isclose(np.linalg.det(R), 1.0)
