"""The sample room's splat: a few hundred thousand SH-1 Gaussians under 32 MB, in a seeded splat frame; moved
to the world by its true similarity it renders what the cameras' clean plates show (PSNR floor)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robopaint_studio.sample.room_splat import room_splat_similarity
from robopaint_studio.splat import load_ply, render_splat, transform_splat


def test_the_splat_is_small_sh1_and_not_in_the_world(room_splat: Path) -> None:
    splat = load_ply(path=room_splat)
    size_mb = room_splat.stat().st_size / 1e6
    print(f"room splat: {len(splat)} Gaussians, {size_mb:.1f} MB")
    assert 100_000 <= len(splat) <= 300_000 and size_mb <= 32.0 and splat.sh_degree == 1
    S = room_splat_similarity(seed=0)
    assert 0.6 <= S.scale <= 1.7 and abs(S.scale - 1.0) > 1e-3
    assert np.isclose(np.linalg.det(S.rotation), 1.0) and not np.allclose(S.rotation, np.eye(3), atol=0.05)
    assert room_splat_similarity(seed=0).scale == S.scale and room_splat_similarity(seed=1).scale != S.scale


@pytest.mark.parametrize("camera", ["RGB_Camera2", "RGBD_0/color"])
def test_the_aligned_splat_renders_the_clean_plate(room_splat: Path, sample_plates: dict, camera: str) -> None:
    world = transform_splat(load_ply(path=room_splat), S_world_splat=room_splat_similarity(seed=0))
    cam, plate = sample_plates[camera]
    image = render_splat(world, camera=cam)
    mse = np.mean((image.rgb_uint8().astype(np.float64) - plate.astype(np.float64)) ** 2)
    psnr = 10 * np.log10(255.0**2 / mse)
    print(f"{camera}: PSNR {psnr:.2f} dB against its clean plate, coverage {image.alpha.mean():.3f}")
    # measured with SH degree 1: 25.9 (RGB_Camera2) and 25.0 dB (RGBD_0; 25.4 / 24.7 with degree 0). What is
    # left: the plates keep the bottle (it stands still most of the episode) and ghosts of the hands, the splat
    # neither (62 % of RGBD_0's squared error is in the 1.8 % of pixels more than 40 levels off); the markers'
    # high-contrast edges are a pixel soft in the splat or the HEVC plate. The floor catches a regression
    assert psnr >= 24.8 and image.alpha.mean() > 0.95
