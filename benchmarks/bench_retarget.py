"""Retargeting budgets (issue 3), on one core.

    python benchmarks/bench_retarget.py [--episode PATH] [--frames 900] [--pin CPU]

Synthetic reachable targets: a smooth random DexH13 trajectory with a moving wrist; its fingertip keypoints
and taxels (DexH13 FK) are the "glove" targets, bypassing the glove model, with a third of every third taxel's
pairs in contact. All terms on (tip positions and directions, tactile, wrist prior, smoothness, soft
coupling). Prints: median / p95 ms per frame (budget <= 0.5 ms median), the warm re-solve of the whole episode
(budget <= 0.5 s for 900 frames), and the mean fingertip error on the reachable targets (budget <= 1 mm).
With ``--episode`` (a DF-2 file), also the right hand of that recording: precompute time, ms/frame, mean
fingertip error and the tactile contact error (mm) between in-contact glove taxels and their DexH13
counterparts. dex-retargeting (never a dependency) runs side by side when it is importable: its position
optimiser on the vendor's DexH13 URDF, on the same fingertip targets in the palm frame of the true wrist.
"""

from __future__ import annotations

import os

# one core: before numpy is imported (OPENBLAS_CORETYPE, if the environment sets it, is left alone)
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import xml.etree.ElementTree as ET  # noqa: E402
from pathlib import Path  # noqa: E402
from types import SimpleNamespace  # noqa: E402
from typing import TYPE_CHECKING  # noqa: E402

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

if TYPE_CHECKING:
    from robopaint_studio.retarget import RetargetProblem

#: The vendor's reference data (never part of the repository), beside the repository like the tests' VENDOR.
VENDOR_URDFS = Path(__file__).resolve().parents[2] / "shared" / "vendor" / "px_omnisharing" / "urdfs"


def smooth_trajectory(lower: np.ndarray, upper: np.ndarray, n: int, fps: float, seed: int = 0):
    """(n, 16) joints inside the limits and (n, 4, 4) wrists, smooth (about 0.5-1.5 Hz) at ``fps``."""
    rng = np.random.default_rng(seed)
    t = (np.arange(n) / fps)[:, None]
    ph, fr = rng.uniform(0, 2 * np.pi, 16), rng.uniform(0.2, 0.6, 16)
    Q = lower + (upper - lower) * (0.5 + 0.4 * np.sin(2 * np.pi * fr * t + ph))
    T = np.tile(np.eye(4), (n, 1, 1))
    w = 2 * np.pi * 0.2 * t
    T[:, :3, 3] = np.concatenate([0.3 + 0.05 * np.sin(w), 0.1 * np.cos(w), 0.2 + 0.02 * np.sin(2 * w)], 1)
    T[:, :3, :3] = Rotation.from_rotvec(np.concatenate([0.3 * np.sin(w), 0.2 * np.cos(w), 0.1 + 0 * t], 1)).as_matrix()
    return Q, T


def synthetic_inputs(n: int, fps: float, params, *, key: str):
    """Reachable targets for the right DexH13: ``(problem, inputs, fk, Q, T)``. Every third taxel is a tactile
    pair, the first third of those in full contact; targets are DexH13 FK of a smooth trajectory ``(Q, T)``,
    and the glove (measured) wrist is the robot wrist less ``params``' glove-wrist -> robot-wrist offset, so
    the wrist prior agrees with the targets."""
    from robopaint_studio.models.dexh13 import DexH13Model
    from robopaint_studio.retarget import EpisodeInputs, RetargetProblem

    dex = DexH13Model.load(side="right")
    sel = np.arange(0, dex.taxel_positions(np.zeros(16)).shape[0], 3)
    problem = RetargetProblem(dex, SimpleNamespace(glove_flat=sel, dex_flat=sel, weight=np.ones(len(sel))))
    Q, T = smooth_trajectory(dex.lower, dex.upper, n, fps)
    fk = problem.kin.batch_forward(Q, T)
    force = np.zeros((n, len(sel)))
    force[:, : len(sel) // 3] = 1.0
    T_meas = T @ np.linalg.inv(params.T_wrist_offset("right"))
    inputs = EpisodeInputs(problem, key, fk["tip_pos"], fk["tip_dir"], fk["taxels"][:, sel], force, T_meas)
    return problem, inputs, fk, Q, T


def timed_solve(inputs, params):
    """Solve every frame in order (warm started) timing each: (per-frame seconds, solutions)."""
    from robopaint_studio.retarget import FrameSolver, pair_weights

    W = pair_weights(inputs.pair_force, inputs.problem, params)
    solver = FrameSolver(inputs.problem)
    times, sols, prev = [], [], None
    for i in range(len(inputs)):
        fi = inputs.frame(i, W[i])
        t0 = time.perf_counter()
        prev = solver.solve(fi, params, warm_start=prev)
        times.append(time.perf_counter() - t0)
        sols.append(prev)
    return np.array(times), sols


def urdf_with_tip_sites(vendor_urdf: Path, ours: Path, tips: tuple[str, ...], out: Path) -> Path:
    """Write to ``out`` the vendor's URDF for kinematics only (visuals and collisions dropped, so no mesh path
    matters) plus our fingertip-site links ``tips`` and their fixed joints, taken from our URDF (each on the
    distal link of the same name in both)."""
    root, our_root = ET.parse(vendor_urdf).getroot(), ET.parse(ours).getroot()
    for link in root.findall("link"):
        for geom in link.findall("visual") + link.findall("collision"):
            link.remove(geom)
    for tip in tips:
        root.append(next(e for e in our_root.findall("link") if e.get("name") == tip))
        root.append(next(j for j in our_root.findall("joint") if j.find("child").get("link") == tip))
    ET.ElementTree(root).write(out)
    return out


def dex_retargeting_side_by_side(
    problem: RetargetProblem, tip_pos: np.ndarray, T_world_wrist: np.ndarray, *, ours_ms: float, ours_mm: float
) -> None:
    """dex-retargeting's position optimiser on the vendor's right DexH13 URDF, on the same fingertip targets
    ``tip_pos`` (n, 4, 3, world): fixed root, so the targets are given in the palm frame of the TRUE wrist
    ``T_world_wrist`` (n, 4, 4). Prints its median ms/frame and mean fingertip error beside ours and the ratios."""
    from importlib.metadata import version

    import dex_retargeting
    import torch
    from dex_retargeting.retargeting_config import RetargetingConfig

    from robopaint_studio.models.dexh13 import DEXH13_ASSETS, DEXH13_JOINT_NAMES, DEXH13_TIP_NAMES, T_WRIST_PALM

    torch.set_num_threads(1)
    vendor = VENDOR_URDFS / "dexh13_hand_right_description" / "urdf" / "dexh13_hand_right_description.urdf"
    print(f"\ndex_retargeting {version('dex_retargeting')} ({Path(dex_retargeting.__file__).parent}), side by side")
    if not vendor.exists():
        print(f"  skipped: the vendor DexH13 URDF is not at {vendor}")
        return
    tips = DEXH13_TIP_NAMES("right")
    with tempfile.TemporaryDirectory(prefix="bench-dexretarget-") as tmp:
        urdf = urdf_with_tip_sites(vendor, DEXH13_ASSETS / "dexh13_right.urdf", tips, Path(tmp) / vendor.name)
        # position optimiser, its defaults (huber 2 cm, norm_delta 4e-3, SLSQP ftol 1e-5, joint limits on), fixed
        # root (no dummy free joint); low_pass_alpha 1 (no output filter) as in its shipped position configs
        config = RetargetingConfig(
            type="position",
            urdf_path=str(urdf),
            target_link_names=list(tips),
            target_link_human_indices=np.arange(len(tips)),
            add_dummy_free_joint=False,
            low_pass_alpha=1.0,
        )
        retargeting = config.build()
    # explicit joint mapping: its output is in pinocchio's dof order of the vendor URDF; ours by name
    to_ours = np.array([retargeting.joint_names.index(name) for name in DEXH13_JOINT_NAMES("right")])
    T_palm_world = np.linalg.inv(T_world_wrist @ T_WRIST_PALM)
    targets = np.einsum("nij,nkj->nki", T_palm_world[:, :3, :3], tip_pos) + T_palm_world[:, None, :3, 3]
    for ref in targets[:30]:  # warm-up (torch, nlopt), then back to its initial guess (mid joint limits)
        retargeting.retarget(ref)
    retargeting.reset()
    times, Q = np.empty(len(targets)), np.empty((len(targets), 16))
    for i, ref in enumerate(targets):  # warm started from its previous solution (SeqRetargeting's default)
        t0 = time.perf_counter()
        qpos = retargeting.retarget(ref)
        times[i] = time.perf_counter() - t0
        Q[i] = qpos[to_ours]
    ms = times[1:] * 1e3  # frame 0 is a cold start
    err = np.linalg.norm(problem.kin.batch_forward(Q, T_world_wrist)["tip_pos"] - tip_pos, axis=-1) * 1000
    print(
        "  targets: the same fingertip positions, in the palm frame of the TRUE robot wrist (its position"
        " optimiser solves the 16 joints for a fixed root; ours solves the wrist too, from the glove wrist)"
    )
    print(
        f"  per frame: median {np.median(ms):.3f} ms, p95 {np.percentile(ms, 95):.3f} ms, mean {ms.mean():.3f} ms;"
        f" fingertip error: mean {err.mean():.4f} mm, max {err.max():.4f} mm"
        f" (index/middle/ring/thumb {' / '.join(f'{v:.2f}' for v in err.mean(axis=0))} mm)"
    )
    print(f"  ours:            median {ours_ms:.3f} ms/frame, mean fingertip error {ours_mm:.4f} mm")
    print(f"  dex_retargeting: median {np.median(ms):.3f} ms/frame, mean fingertip error {err.mean():.4f} mm")
    print(
        f"  ratio dex_retargeting / ours: time {np.median(ms) / ours_ms:.1f}x, error {err.mean() / ours_mm:.1f}x"
        " (reference: 0.5 on the vendor URDF measures 7.5 ms/frame, 6.7 mm)"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episode", type=Path, help="a DF-2 episode: also retarget its right hand")
    ap.add_argument("--frames", type=int, default=900)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--pin", type=int, default=None, help="pin the process to this CPU")
    args = ap.parse_args()
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})

    from robopaint_studio.retarget import solve_episode
    from robopaint_studio.retarget.params import RetargetParams

    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs (timings are wall clock, one thread)")
    n = args.frames
    params = RetargetParams(coupling_mode="soft", coupling=0.01)
    problem, inputs, fk, Q, T = synthetic_inputs(n, args.fps, params, key="bench-synthetic")
    force = inputs.pair_force
    sel = problem.correspondence.dex_flat
    active = int((force[0] > 0).sum())
    print(f"\nsynthetic reachable targets: {n} frames at {args.fps:g} fps, {active} tactile pairs active, all terms on")

    solve_episode(inputs, params)  # warm-up (imports, allocator)
    per_frame, sols = timed_solve(inputs, params)
    ms = per_frame[1:] * 1e3  # frame 0 is a cold start
    print(
        f"  per frame: median {np.median(ms):.3f} ms, p95 {np.percentile(ms, 95):.3f} ms (budget median <= 0.5 ms);"
        f" cold first frame {per_frame[0] * 1e3:.1f} ms"
    )
    its = np.array([s.iterations for s in sols])
    print(f"  iterations: mean {its.mean():.2f}, max {its.max()}; converged {np.mean([s.converged for s in sols]):.1%}")
    t0 = time.perf_counter()
    sol = solve_episode(inputs, params)
    resolve = time.perf_counter() - t0
    print(f"  {n}-frame episode re-solve: {resolve:.3f} s (budget <= 0.5 s for 900 frames)")
    out = problem.kin.batch_forward(sol.q, sol.T_world_wrist)
    tip_mm = np.linalg.norm(out["tip_pos"] - fk["tip_pos"], axis=-1) * 1000
    tax_mm = np.linalg.norm(out["taxels"][:, sel[force[0] > 0]] - fk["taxels"][:, sel[force[0] > 0]], axis=-1) * 1000
    print(
        f"  fingertip error: mean {tip_mm.mean():.4f} mm, max {tip_mm.max():.4f} mm (budget mean <= 1 mm);"
        f" in-contact taxels mean {tax_mm.mean():.4f} mm; joints mean |dq| {np.abs(sol.q - Q).mean():.4f} rad"
    )

    t0 = time.perf_counter()
    problem.kin.batch_forward(Q[:100], T[:100])
    print(f"  (DexH13 FK of all 1140 taxels: {(time.perf_counter() - t0) * 10:.3f} ms/frame)")

    try:
        import dex_retargeting  # noqa: F401
    except ImportError:
        print(
            "\ndex_retargeting: not installed (optional; reference: 0.5 position optimiser on the vendor URDF"
            " measures 7.5 ms/frame, 6.7 mm on such targets)"
        )
    else:  # pragma: no cover - never a dependency
        dex_retargeting_side_by_side(problem, fk["tip_pos"], T, ours_ms=float(np.median(ms)), ours_mm=tip_mm.mean())

    if args.episode is not None:
        episode_report(args.episode, params=RetargetParams())
    return 0


def episode_report(path: Path, *, params) -> None:
    from robopaint_studio.episode import open_episode
    from robopaint_studio.retarget import EpisodeInputs, RetargetProblem, solve_episode
    from robopaint_studio.retarget.metrics import fingertip_errors, tactile_contact_error
    from robopaint_studio.retarget.tactile import CONTACT_THRESHOLD

    print(f"\nepisode {path} (right hand, default parameters {params.hash()})")
    problem = RetargetProblem.load("right")
    with open_episode(path) as ep:
        t0 = time.perf_counter()
        inputs = EpisodeInputs.from_episode(ep, problem)
        pre = time.perf_counter() - t0
    n = len(inputs)
    print(
        f"  precompute (glove FK, keypoints, {problem.keypoints.n_taxels} taxels, forces): {pre * 1e3:.1f} ms"
        f" for {n} frames ({pre / n * 1e3:.3f} ms/frame)"
    )
    solve_episode(inputs, params)
    t0 = time.perf_counter()
    sol = solve_episode(inputs, params)
    dt = time.perf_counter() - t0
    print(f"  solve: {dt:.3f} s, {dt / n * 1e3:.3f} ms/frame, iterations mean {sol.iterations.mean():.2f}")
    out = problem.kin.batch_forward(sol.q, sol.T_world_wrist)
    c = inputs.T_world_wrist[:, None, :3, 3]
    s = params.hand_scale
    pos_mm, dir_deg = fingertip_errors(c + s * (inputs.tip_pos - c), out["tip_pos"], inputs.tip_dir, out["tip_dir"])
    contact = inputs.pair_force > CONTACT_THRESHOLD
    ce = tactile_contact_error(c + s * (inputs.pair_pos - c), out["taxels"][:, problem.dex_flat], contact)
    wrist_mm = np.linalg.norm(sol.T_world_wrist[:, :3, 3] - inputs.T_world_wrist[:, :3, 3], axis=-1) * 1000
    T_prior = inputs.T_world_wrist @ params.T_wrist_offset("right")
    prior_mm = np.linalg.norm(sol.T_world_wrist[:, :3, 3] - T_prior[:, :3, 3], axis=-1) * 1000
    R_rel = np.einsum("nji,njk->nik", sol.T_world_wrist[:, :3, :3], T_prior[:, :3, :3])
    prior_deg = np.degrees(np.arccos(np.clip((np.trace(R_rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    per_tip = np.linalg.norm(out["tip_pos"] - (c + s * (inputs.tip_pos - c)), axis=-1).mean(axis=0) * 1000
    print(f"  fingertip error: mean {pos_mm.mean():.2f} mm, direction {np.nanmean(dir_deg):.1f} deg")
    print(
        f"  tactile contact error: mean {np.nanmean(ce):.2f} mm over {int(np.isfinite(ce).sum())} contact frames"
        f" (glove taxels above {CONTACT_THRESHOLD} N)"
    )
    print("  fingertip error per tip (index/middle/ring/thumb): " + " / ".join(f"{v:.1f}" for v in per_tip) + " mm")
    print(f"  robot wrist vs measured wrist: mean {wrist_mm.mean():.1f} mm")
    print(
        f"  robot wrist vs prior target (measured @ wrist offset): mean {prior_mm.mean():.1f} mm,"
        f" {prior_deg.mean():.1f} deg"
    )


if __name__ == "__main__":
    raise SystemExit(main())
