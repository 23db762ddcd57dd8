"""The CPU splat path (issue 15) on a synthetic room of 500k Gaussians: load, render at 640x480 and 224x224.

    .venv/bin/python benchmarks/bench_splat.py                 # 500k Gaussians, SH degree 3
    .venv/bin/python benchmarks/bench_splat.py --gaussians 1000000 --repeats 5
    .venv/bin/python benchmarks/bench_splat.py --sample         # also: the sample room's splat, aligned by markers

The room is made like a capture: flat Gaussians (a few mm to a few cm across, ~1 mm thick) on the floor, walls,
ceiling, a table and boxes, oriented with their surfaces, opacities mostly high, SH degree 3 with small
higher-band coefficients. It is written as an INRIA .ply, loaded (timed), and rendered on one core from a camera
in the room looking at the table. The first render's time (numba compile, or loading its cache) is printed apart.
Then the painter's splat background of a 224x224 export view (render.splat_plate: rendered once, cached in memory
and on disk; the splat file's content hash taken once per process) and what the workstation sends a browser
(splat.display at its default cap). Budgets (issue 15): 640x480 <= 3 s per view, 224x224 <= 1 s. Figures only,
no asserts.
``--sample``: the sample episode (seed 0) and its room's splat (:mod:`robopaint_studio.sample.room_splat`,
time to make and size), aligned by its ArUco markers from the episode's clean plates: the residual (budget
<= 2 mm), the error of the recovered scale, rotation and translation against the true ``S_world_splat``, and the
PSNR of the aligned splat rendered from every camera against that camera's clean plate (budget >= 25 dB).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from robopaint_studio.camera import Camera
from robopaint_studio.geometry import look_at
from robopaint_studio.splat import (
    MIN_ALPHA,
    TILE,
    GaussianSplat,
    bin_to_tiles,
    composite_tiles,
    load_ply,
    project_gaussians,
    render_splat,
    save_ply,
)

#: (centre, half extents) of the room's boxes, metres: the room itself (seen from inside), a table, boxes on it
_BOXES = [
    ((0.0, 0.0, 1.35), (2.0, 2.5, 1.35)),
    ((0.0, 0.3, 0.72), (0.8, 0.5, 0.03)),
    ((-0.3, 0.2, 0.82), (0.08, 0.06, 0.07)),
    ((0.35, 0.45, 0.85), (0.12, 0.1, 0.1)),
    ((1.6, 2.0, 0.45), (0.35, 0.4, 0.45)),
]


def synthetic_room(count: int, *, seed: int = 0) -> GaussianSplat:
    """``count`` surface Gaussians over the faces of :data:`_BOXES`, spread by area."""
    rng = np.random.default_rng(seed)
    faces = []  # (centre, normal, u axis, v axis, half u, half v)
    for centre, half in _BOXES:
        c, h = np.asarray(centre), np.asarray(half)
        for axis in range(3):
            u, v = [a for a in range(3) if a != axis]
            for sign in (-1.0, 1.0):
                n = np.zeros(3)
                n[axis] = sign
                faces.append((c + n * h[axis], n, np.eye(3)[u], np.eye(3)[v], h[u], h[v]))
    areas = np.array([4 * hu * hv for *_, hu, hv in faces])
    which = rng.choice(len(faces), size=count, p=areas / areas.sum())
    positions = np.empty((count, 3))
    rot_axes = np.empty((count, 3, 3))
    for f, (c, n, u, v, hu, hv) in enumerate(faces):
        sel = which == f
        k = int(sel.sum())
        positions[sel] = c + np.outer(rng.uniform(-hu, hu, k), u) + np.outer(rng.uniform(-hv, hv, k), v)
        axes = np.stack([u, v, n], axis=1)  # the Gaussian's thin axis (z) along the face normal
        if np.linalg.det(axes) < 0:  # keep it a rotation
            axes[:, 0] *= -1.0
        rot_axes[sel] = axes
    spin = Rotation.from_euler("z", rng.uniform(0, 2 * np.pi, (count, 1)))
    rotations = Rotation.from_matrix(rot_axes) * spin
    tangential = np.exp(rng.uniform(np.log(0.003), np.log(0.03), (count, 2)))
    scales = np.concatenate([tangential, np.full((count, 1), 0.001)], axis=1)
    # a texture: smooth colour fields per face plus per-Gaussian noise, in SH degree-0 units
    base = np.sin(positions[:, :, None] * np.array([3.0, 7.0, 13.0]) + which[:, None, None]).sum(axis=2) / 3
    sh = rng.normal(0.0, 0.05, (count, 16, 3))
    sh[:, 0, :] = base * 1.2 + rng.normal(0.0, 0.15, (count, 3))
    opacities = np.where(rng.random(count) < 0.85, rng.uniform(0.6, 1.0, count), rng.uniform(0.02, 0.6, count))
    return GaussianSplat(
        positions=positions.astype(np.float32),
        scales=scales.astype(np.float32),
        rotations_wxyz=rotations.as_quat()[:, [3, 0, 1, 2]].astype(np.float32),
        opacities=opacities.astype(np.float32),
        sh=sh.astype(np.float32),
    )


def _camera(width: int, height: int, f: float) -> Camera:
    K = np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])
    return Camera(name=f"{width}x{height}", kind="virtual", K=K, dist=np.zeros(5), width=width, height=height,
                  T_world_cam=look_at((0.9, -1.6, 1.45), (0.0, 0.3, 0.75)))  # fmt: skip


def _stages(splat: GaussianSplat, camera: Camera) -> str:
    """Where one render's time goes (the steps of render_splat, timed one by one)."""
    t0 = time.perf_counter()
    screen = project_gaussians(splat, camera=camera)
    t1 = time.perf_counter()
    tiles_x, tiles_y = -(-camera.width // TILE), -(-camera.height // TILE)
    starts, members = bin_to_tiles(screen.boxes, tiles_x, tiles_y, TILE)
    t2 = time.perf_counter()
    rgb = np.zeros((camera.height, camera.width, 3))
    transmittance = np.ones((camera.height, camera.width))
    depth_sum = np.zeros((camera.height, camera.width))
    composite_tiles(
        starts, members, screen.means, screen.conics, screen.opacities, screen.colors, screen.depths,
        screen.boxes, camera.width, camera.height, TILE, MIN_ALPHA, rgb, transmittance, depth_sum,
    )  # fmt: skip
    t3 = time.perf_counter()
    return (
        f"project+SH {t1 - t0:.3f} s ({len(screen.ids)} visible), bin {t2 - t1:.3f} s ({len(members)} tile entries), "
        f"composite {t3 - t2:.3f} s; coverage {float((1 - transmittance).mean()):.3f}"
    )


def _plate_figures(path: Path, folder: Path) -> None:
    """The 224x224 export view's splat background through :class:`SplatPlates`, and the browser's Gaussians."""
    os.environ["ROBOPAINT_CACHE"] = str(folder / "cache")  # its own cache: the user's is never touched
    from robopaint_studio.app.panels.splat import DEFAULT_SPLAT_CAP
    from robopaint_studio.render.splat_plate import SplatPlates, splat_file_hash
    from robopaint_studio.splat import Similarity, SplatScene, display_gaussians

    scene = SplatScene(splat=path, S_world_splat=Similarity(scale=1.0, rotation=np.eye(3), translation=np.zeros(3)))
    camera = _camera(224, 224, 190.0)
    t = time.perf_counter()
    splat_file_hash(path)
    hashed = time.perf_counter() - t
    plates = SplatPlates(scene)
    t = time.perf_counter()
    plates.world_splat()
    loaded = time.perf_counter() - t
    t = time.perf_counter()
    plates.plate(camera)
    first = time.perf_counter() - t
    t = time.perf_counter()
    SplatPlates(scene).plate(camera)
    disk = time.perf_counter() - t
    t = time.perf_counter()
    plates.plate(camera)
    memory = time.perf_counter() - t
    print(f"export view 224x224 splat background: {first:.3f} s rendered and cached (budget 1 s, once per view), "
          f"{disk * 1e3:.1f} ms from the disk cache, {memory * 1e6:.0f} us from memory; once per scene: content "
          f"hash {hashed:.3f} s, load + align {loaded:.3f} s")  # fmt: skip
    world = plates.world_splat()
    t = time.perf_counter()
    shown = display_gaussians(world, max_gaussians=DEFAULT_SPLAT_CAP)
    print(f"workstation: {len(shown)} of {shown.total} Gaussians for the browser in {time.perf_counter() - t:.3f} s "
          f"({(shown.centers.nbytes + shown.covariances.nbytes + shown.rgbs.nbytes) / 1e6:.0f} MB before viser packs "
          f"them)")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--gaussians", type=int, default=500_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--sample", action="store_true", help="also the sample room's splat, aligned (minutes)")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs (another user shares this machine)")
    t = time.perf_counter()
    room = synthetic_room(args.gaussians)
    print(f"synthetic room: {len(room)} Gaussians, SH degree {room.sh_degree} ({time.perf_counter() - t:.1f} s)")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "room.ply"
        save_ply(room, path=path)
        size_mb = path.stat().st_size / 1e6
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            splat = load_ply(path=path)
            times.append(time.perf_counter() - t)
        print(f"load_ply {size_mb:.0f} MB: median {statistics.median(times):.3f} s, best {min(times):.3f} s")
        _plate_figures(path, Path(folder))
    for width, height, f, budget in ((640, 480, 525.0, 3.0), (224, 224, 190.0, 1.0)):
        camera = _camera(width, height, f)
        t = time.perf_counter()
        render_splat(splat, camera=camera)
        first = time.perf_counter() - t
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            image = render_splat(splat, camera=camera)
            times.append(time.perf_counter() - t)
        print(f"render {width}x{height}: median {statistics.median(times):.3f} s, best {min(times):.3f} s "
              f"(budget {budget:.0f} s); first call {first:.3f} s (numba compile or cache load included); "
              f"covered {float((image.alpha > 0.5).mean()):.1%} of pixels")  # fmt: skip
        print(f"    {_stages(splat, camera)}")
    distorted = Camera(name="distorted", kind="virtual", K=_camera(640, 480, 525.0).K,
                       dist=np.array([-0.25, 0.08, 0.0, 0.0, 0.0]), width=640, height=480,
                       T_world_cam=_camera(640, 480, 525.0).T_world_cam)  # fmt: skip
    render_splat(splat, camera=distorted)
    t = time.perf_counter()
    render_splat(splat, camera=distorted)
    print(f"render 640x480 with distortion (k1 -0.25, maps cached): {time.perf_counter() - t:.3f} s")
    if args.sample:
        with tempfile.TemporaryDirectory() as folder:
            sample_figures(Path(folder))


def sample_figures(folder: Path) -> None:
    """The figures of ``--sample`` (see the module), made in ``folder``."""
    from robopaint_studio.episode import open_episode
    from robopaint_studio.render.background import clean_plate
    from robopaint_studio.sample.aruco import aruco_corners_world
    from robopaint_studio.sample.generate import SampleOptions, generate_sample
    from robopaint_studio.sample.room_splat import room_splat_similarity, write_room_splat
    from robopaint_studio.splat import align_splat_by_markers, transform_splat

    t = time.perf_counter()
    episode_path = generate_sample(folder / "episode_000000_000000_R3_S01_glove.hdf5", SampleOptions(seed=0))
    print(f"sample episode: {time.perf_counter() - t:.1f} s")
    t = time.perf_counter()
    splat_path = write_room_splat(folder / "room.ply", seed=0)
    splat = load_ply(path=splat_path)
    print(f"room splat: {len(splat)} Gaussians, SH degree {splat.sh_degree}, {splat_path.stat().st_size / 1e6:.1f} MB, "
          f"made in {time.perf_counter() - t:.1f} s")  # fmt: skip
    with open_episode(episode_path) as episode:
        cameras = {c.name: c.camera() for c in episode.cameras}
        t = time.perf_counter()
        plates = {name: clean_plate(episode, name, max_width=None) for name in cameras}
        print(f"clean plates of {len(plates)} cameras: {time.perf_counter() - t:.1f} s")
    t = time.perf_counter()
    result = align_splat_by_markers(splat=splat, splat_path=splat_path, images=plates, cameras=cameras,
                                    marker_side=0.1, label="the sample")  # fmt: skip
    S, truth = result.S_world_splat, room_splat_similarity(seed=0)
    corners = np.concatenate(list(aruco_corners_world(seed=0).values()))
    moved_mm = np.linalg.norm(S.apply(truth.inverse().apply(corners)) - corners, axis=1) * 1000
    angle = np.degrees(Rotation.from_matrix(S.rotation @ truth.rotation.T).magnitude())
    print(f"alignment ({time.perf_counter() - t:.1f} s, markers {result.fitted_ids}): residual "
          f"{S.residual_rms_mm:.2f} mm RMS, {S.residual_max_mm:.2f} mm max (budget 2 mm); against the truth: scale "
          f"{(S.scale / truth.scale - 1) * 100:+.3f} %, rotation {angle:.3f} deg, translation (over the markers) "
          f"{moved_mm.max():.2f} mm max")  # fmt: skip
    world = transform_splat(splat, S_world_splat=S)
    for name, cam in cameras.items():
        image = render_splat(world, camera=cam).rgb_uint8().astype(np.float64)
        psnr = 10 * np.log10(255.0**2 / np.mean((image - plates[name].astype(np.float64)) ** 2))
        print(f"    {name:14s} {cam.width}x{cam.height}: PSNR {psnr:.2f} dB against its clean plate (budget 25 dB)")


if __name__ == "__main__":
    main()
