"""The compact antimatter15 .splat layout (robopaint_studio.splat.splat_file): a hand-packed file read back,
a round trip within the layout's quantisation, and bad files refused."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robopaint_studio.splat import SH_C0, GaussianSplat, SplatError, load_splat_file, save_splat_file


def test_reads_a_hand_packed_record(tmp_path: Path) -> None:
    record = struct.pack("<6f8B", 1.0, -2.0, 0.25, 0.01, 0.02, 0.03, 255, 128, 0, 64, 219, 128, 128, 218)
    path = tmp_path / "one.splat"
    path.write_bytes(record * 2)
    splat = load_splat_file(path=path)
    assert len(splat) == 2 and splat.sh_degree == 0
    np.testing.assert_allclose(splat.positions[1], [1.0, -2.0, 0.25])
    np.testing.assert_allclose(splat.scales[0], [0.01, 0.02, 0.03], rtol=1e-6)
    np.testing.assert_allclose(0.5 + SH_C0 * splat.sh[0, 0], [1.0, 128 / 255, 0.0], atol=1e-6)
    assert splat.opacities[0] == pytest.approx(64 / 255)
    np.testing.assert_allclose(splat.rotations_wxyz[0], np.array([91, 0, 0, 90]) / np.hypot(91, 90), rtol=1e-6)


def test_round_trip_within_quantisation(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    n = 300
    splat = GaussianSplat(
        positions=rng.normal(size=(n, 3)).astype(np.float32),
        scales=rng.uniform(0.001, 0.05, (n, 3)).astype(np.float32),
        rotations_wxyz=Rotation.random(n, random_state=1).as_quat()[:, [3, 0, 1, 2]].astype(np.float32),
        opacities=rng.uniform(0, 1, n).astype(np.float32),
        sh=rng.uniform(-1.5, 1.5, (n, 4, 3)).astype(np.float32),  # degree 1: the bands above 0 are dropped
    )
    path = tmp_path / "scene.splat"
    save_splat_file(splat, path=path)
    assert path.stat().st_size == 32 * n
    back = load_splat_file(path=path)
    np.testing.assert_array_equal(back.positions, splat.positions)
    np.testing.assert_array_equal(back.scales, splat.scales)
    np.testing.assert_allclose(back.opacities, splat.opacities, atol=0.5 / 255 + 1e-6)
    rgb = np.clip(0.5 + SH_C0 * splat.sh[:, 0], 0, 1)
    np.testing.assert_allclose(0.5 + SH_C0 * back.sh[:, 0], rgb, atol=0.5 / 255 + 1e-6)
    # quaternions to within the 1/128 quantisation (q and -q are one rotation)
    angle = Rotation.from_quat(back.rotations_wxyz[:, [1, 2, 3, 0]]).inv() * Rotation.from_quat(
        splat.rotations_wxyz[:, [1, 2, 3, 0]]
    )
    assert np.degrees(angle.magnitude()).max() < 2.0


def test_bad_files_are_refused(tmp_path: Path) -> None:
    ragged = tmp_path / "ragged.splat"
    ragged.write_bytes(b"\x00" * 40)
    with pytest.raises(SplatError, match=r"ragged\.splat: 40 bytes is not a whole number of 32-byte \.splat records"):
        load_splat_file(path=ragged)
    zero_rotation = tmp_path / "zero.splat"
    zero_rotation.write_bytes(struct.pack("<6f8B", 0, 0, 0, 0.1, 0.1, 0.1, 1, 2, 3, 4, 128, 128, 128, 128))
    with pytest.raises(SplatError, match=r"zero\.splat: 1 Gaussians have a zero rotation"):
        load_splat_file(path=zero_rotation)
    nan = tmp_path / "nan.splat"
    nan.write_bytes(struct.pack("<6f8B", 0, float("nan"), 0, 0.1, 0.1, 0.1, 1, 2, 3, 4, 255, 128, 128, 128))
    with pytest.raises(SplatError, match=r"nan\.splat: 1 Gaussians have NaN or infinite positions"):
        load_splat_file(path=nan)
