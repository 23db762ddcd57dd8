"""``align-splat``: a room's 3D Gaussian Splatting capture aligned to an episode's world by ArUco markers."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import AddCommand, UsageError

__all__ = ["cmd_align_splat", "register"]


def cmd_align_splat(args: argparse.Namespace) -> int:
    from ..episode import open_episode
    from ..render.background import clean_plate
    from ..splat.marker_align import align_splat_by_markers
    from ..splat.reader import load_gaussians

    if args.marker_size_mm <= 0:
        raise UsageError(f"--marker-size-mm must be positive, got {args.marker_size_mm}")
    if not args.splat.is_file():
        raise UsageError(f"{args.splat}: no such splat file")
    if not args.episode.is_file():
        raise UsageError(f"{args.episode}: no such episode file")
    out = args.out if args.out is not None else args.episode.parent
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out}: -o must be a folder (the scene file {out.name} is written in it)")
    splat = load_gaussians(path=args.splat)
    with open_episode(args.episode) as episode:
        cameras = {c.name: c.camera() for c in episode.cameras}
        # a room is static: each camera's clean plate shows the markers without the hands over them
        images = {name: clean_plate(episode, name, max_width=None) for name in cameras}
        alignment = align_splat_by_markers(
            splat=splat, splat_path=args.splat, images=images, cameras=cameras,
            marker_side=args.marker_size_mm / 1000.0, dictionary=args.dictionary, label=str(args.episode),
        )  # fmt: skip
    for name, ids in alignment.markers_per_camera.items():
        print(f"{name}: markers {', '.join(map(str, ids)) if ids else 'none'}")
    for marker_id, marker in alignment.world_markers.items():
        print(f"marker {marker_id}: triangulated from {len(marker.cameras)} cameras, reprojection "
              f"{marker.reprojection_rms_px:.2f} px RMS")  # fmt: skip
    print(f"in the splat: markers {', '.join(map(str, sorted(alignment.splat_markers)))}")
    S = alignment.S_world_splat
    print(f"fitted on markers {', '.join(map(str, alignment.fitted_ids))}: scale {S.scale:.5f}, residual "
          f"{S.residual_rms_mm:.2f} mm RMS, {S.residual_max_mm:.2f} mm max")  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    saved = alignment.scene.save(out)
    print(f"wrote {saved.path}")
    return 0


def register(add_command: AddCommand) -> None:
    """The ``align-splat`` subcommand."""
    p = add_command("align-splat", help="align a room's splat (.ply/.splat) to an episode's world by ArUco markers")
    p.add_argument("splat", type=Path, help="the splat file (INRIA .ply or .splat)")
    p.add_argument("--episode", type=Path, required=True, help="an episode whose cameras see the markers")
    p.add_argument("--marker-size-mm", type=float, default=100.0, help="side of the markers' black square (mm)")
    p.add_argument("--dictionary", default="4X4_50", help="OpenCV ArUco dictionary (default 4X4_50)")
    p.add_argument("-o", "--out", type=Path, default=None,
                   help="folder for splat_scene.json (default: the episode's folder; it applies to every "
                        "episode in the folder and below)")  # fmt: skip
    p.set_defaults(func=cmd_align_splat)
