"""The physics scene: the DexH13 with its real limits and coupling, objects from their convex pieces, gravity
along the table normal, and a hand that holds a target through a finite weld."""

from __future__ import annotations

import numpy as np

from robopaint_studio.geometry import make_transform
from robopaint_studio.models.dexh13 import T_WRIST_PALM, DexH13Model, coupled_joint3
from robopaint_studio.paths import ASSETS_DIR
from robopaint_studio.physics import PhysicsParams, PhysicsScene, coupling_polynomial, replay

BOTTLE = ASSETS_DIR / "objects" / "bottle.obj"
CUP = ASSETS_DIR / "objects" / "cup.obj"


def _scene(params: PhysicsParams | None = None, *, T_table: np.ndarray | None = None) -> PhysicsScene:
    T_table = np.eye(4) if T_table is None else T_table
    start = T_table @ make_transform(np.eye(3), [0.3, 0.0, 0.0])
    objects = {"bottle": (BOTTLE, start), "cup": (CUP, T_table)}
    return PhysicsScene.build(
        side="right", objects=objects, T_world_table=T_table, params=params or PhysicsParams(), frame_period_s=1 / 30
    )


def test_the_coupling_polynomial_follows_the_linkage_table():
    x = np.linspace(0.0, 1.57, 200)
    assert np.abs(np.polynomial.polynomial.polyval(x, coupling_polynomial()) - coupled_joint3(x)).max() < 3e-3


def test_joint_limits_actuators_and_coupling_equalities():
    scene = _scene()
    m = scene.model
    dex = DexH13Model.load(side="right")
    for k, adr in enumerate(scene.hand_joint_qadr):
        j = int(np.flatnonzero(m.jnt_qposadr == adr)[0])
        np.testing.assert_allclose(m.jnt_range[j], [dex.lower[k], dex.upper[k]], atol=1e-9)
    assert m.nu == 12 and len(scene.actuated) == 12  # joint_3 of each finger follows joint_2
    assert m.neq == 5  # the wrist weld and four couplings
    assert abs(scene.steps_per_frame * m.opt.timestep - 1 / 30) < 1e-12  # whole steps per observation frame
    assert m.opt.timestep <= PhysicsParams().timestep_s


def test_objects_have_the_preset_mass_and_gravity_points_down_the_table_normal():
    R = make_transform(np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0.0]]), [0, 0, 1.0])  # table z = world +y
    scene = _scene(PhysicsParams(object_mass_kg=0.42), T_table=R)
    m = scene.model
    assert abs(m.body_mass[m.body("object/bottle").id] - 0.42) < 1e-9
    np.testing.assert_allclose(m.opt.gravity, [0, -9.81, 0], atol=1e-9)
    assert len(scene.object_geoms["cup"]) > 1 and len(scene.object_geoms["bottle"]) == 1


def test_hand_geoms_touch_objects_and_table_but_not_each_other():
    m = _scene().model
    hand = [g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name.startswith("hand/")]
    obj = [g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name.startswith("object/")]

    def collide(a: int, b: int) -> bool:
        return bool(m.geom_contype[a] & m.geom_conaffinity[b]) or bool(m.geom_contype[b] & m.geom_conaffinity[a])

    assert not collide(hand[0], hand[5])
    assert collide(hand[0], obj[0]) and collide(obj[0], m.geom("table").id) and collide(hand[0], m.geom("table").id)


def test_a_resting_object_stays_and_the_wrist_follows_its_target():
    scene = _scene()
    n = 30
    T_wrist = np.stack([make_transform(np.eye(3), [0.0, 0.0, 0.3 + 0.003 * i]) for i in range(n)])  # 9 cm/s up
    sim = replay(scene, q=np.zeros((n, 16)), T_world_wrist=T_wrist, start=0, object_name="bottle")
    drift = np.linalg.norm(sim.T_world_obj["bottle"][:, :3, 3] - [0.3, 0.0, 0.0], axis=1)
    assert drift.max() < 1e-3
    lag = np.linalg.norm(sim.T_world_palm[:, :3, 3] - (T_wrist @ T_WRIST_PALM)[:, :3, 3], axis=1)
    assert lag[5:].max() < 3e-3  # stiff: under 3 mm behind a 9 cm/s target
    assert lag[5:].max() > 1e-6  # but finite: a weld, not a kinematic attachment
    assert all(len(c.depth) == 0 for c in sim.contacts)
    assert sim.steps == n * scene.steps_per_frame


def test_a_fast_hand_is_where_the_retargeting_puts_it_not_behind_it():
    """At 1 m/s (a pour's wrist speed) with the fingers closing at 1.5 rad/s, the simulated palm and pads stay
    within a few millimetres of the targets: the weld and the finger servos are fed their steady lag ahead
    (without that, the weld alone trailed 2 timeconst v = 20 mm)."""
    scene = _scene()
    n = 24
    T_wrist = np.stack([make_transform(np.eye(3), [-0.4 + 0.0333 * i, 0.0, 0.4]) for i in range(n)])
    dex = DexH13Model.load(side="right")
    q = np.zeros((n, 16))
    j2 = [i for i, name in enumerate(dex.joint_names) if name.endswith("joint_2")]
    q[:, j2] = np.minimum(np.arange(n)[:, None] * 0.05, 1.0)  # 1.5 rad/s, then held
    q[:, [j + 1 for j in j2]] = coupled_joint3(q[:, j2])
    sim = replay(scene, q=q, T_world_wrist=T_wrist, start=0, object_name="bottle")
    lag = np.linalg.norm(sim.T_world_palm[:, :3, 3] - (T_wrist @ T_WRIST_PALM)[:, :3, 3], axis=1)
    assert lag[4:-1].max() < 3e-3, lag
    pads = np.stack([T_wrist[i] @ T_WRIST_PALM @ dex.pad_poses(q[i]) for i in range(n)])[:, :, :3, 3]
    pad_err = np.linalg.norm(sim.pad_pos - pads, axis=2)
    # ~4 mm of it is there at rest too (the pads' bodies sag under the soft coupling equality): 20 mm before
    assert pad_err[4:-1].max() < 8e-3, pad_err.max()
