"""The INRIA 3DGS .ply reader and writer (robopaint_studio.splat.ply): round trips, the file layout itself (read
here without the reader), a >1M-Gaussian file, and a clear error for every kind of bad file."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robopaint_studio.errors import RobopaintError
from robopaint_studio.splat import GaussianSplat, SplatError, load_ply, save_ply

INRIA = ["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"]
TAIL = ["opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]


def _random_splat(n: int, degree: int, seed: int = 0) -> GaussianSplat:
    rng = np.random.default_rng(seed)
    return GaussianSplat(
        positions=rng.normal(0.0, 2.0, (n, 3)).astype(np.float32),
        scales=rng.uniform(0.001, 0.1, (n, 3)).astype(np.float32),
        rotations_wxyz=Rotation.random(n, random_state=seed).as_quat()[:, [3, 0, 1, 2]].astype(np.float32),
        opacities=rng.uniform(0.01, 0.99, n).astype(np.float32),
        sh=rng.normal(0.0, 0.5, (n, (degree + 1) ** 2, 3)).astype(np.float32),
    )


def _write(
    path: Path, names: list[str], body: np.ndarray, *, fmt: str = "binary_little_endian", extra: str = ""
) -> Path:
    header = ["ply", f"format {fmt} 1.0", f"element vertex {len(body)}", *(f"property float {n}" for n in names)]
    text = "\n".join(header) + "\n" + extra + "end_header\n"
    path.write_bytes(text.encode() + np.ascontiguousarray(body, dtype="<f4").tobytes())
    return path


@pytest.mark.parametrize("degree", [0, 3])
def test_round_trip(tmp_path: Path, degree: int) -> None:
    splat = _random_splat(500, degree)
    path = tmp_path / "scene.ply"
    save_ply(splat, path=path)
    back = load_ply(path=path)
    assert len(back) == 500 and back.sh_degree == degree and back.sh.shape == (500, (degree + 1) ** 2, 3)
    np.testing.assert_array_equal(back.positions, splat.positions)
    np.testing.assert_array_equal(back.sh, splat.sh)
    np.testing.assert_allclose(back.scales, splat.scales, rtol=1e-5)
    np.testing.assert_allclose(back.opacities, splat.opacities, atol=1e-6)
    np.testing.assert_allclose(back.rotations_wxyz, splat.rotations_wxyz, atol=1e-6)
    assert not back.positions.flags.writeable
    assert [p.name for p in tmp_path.iterdir()] == ["scene.ply"]  # no temporary left beside it


def test_written_file_is_the_inria_layout(tmp_path: Path) -> None:
    """Read back without the reader: properties in INRIA order, f_rest channel-major, logit opacity, log scale."""
    splat = _random_splat(40, 3, seed=1)
    path = tmp_path / "scene.ply"
    save_ply(splat, path=path)
    raw = path.read_bytes()
    end = raw.index(b"end_header\n") + len(b"end_header\n")
    header = raw[:end].decode()
    assert header.startswith("ply\nformat binary_little_endian 1.0\nelement vertex 40\n")
    names = re.findall(r"property float (\w+)", header)
    assert names == INRIA + [f"f_rest_{i}" for i in range(45)] + TAIL
    body = np.frombuffer(raw[end:], dtype="<f4").reshape(40, len(names))
    col = {name: i for i, name in enumerate(names)}
    for j in range(15):
        np.testing.assert_array_equal(body[:, col[f"f_rest_{j}"]], splat.sh[:, 1 + j, 0])  # red's 15 first
        np.testing.assert_array_equal(body[:, col[f"f_rest_{15 + j}"]], splat.sh[:, 1 + j, 1])
        np.testing.assert_array_equal(body[:, col[f"f_rest_{30 + j}"]], splat.sh[:, 1 + j, 2])
    np.testing.assert_allclose(1 / (1 + np.exp(-body[:, col["opacity"]])), splat.opacities, atol=1e-6)
    np.testing.assert_allclose(np.exp(body[:, col["scale_1"]]), splat.scales[:, 1], rtol=1e-5)


def test_reads_a_hand_made_file_with_extras(tmp_path: Path) -> None:
    """A capture's file: unnormalised quaternions, an extra property, a face element after the vertices."""
    names = INRIA + [f"f_rest_{i}" for i in range(9)] + TAIL + ["extra_feature"]
    row = np.zeros(len(names), dtype=np.float32)
    col = {name: i for i, name in enumerate(names)}
    row[[col["x"], col["y"], col["z"]]] = [1.0, -2.0, 0.5]
    row[col["f_rest_0"]], row[col["f_rest_3"]], row[col["f_rest_6"]] = 0.1, 0.2, 0.3  # coefficient 1 of R, G, B
    row[col["f_rest_2"]] = -0.7  # coefficient 3 of R
    row[col["opacity"]] = 0.0  # logit 0: opacity 0.5
    row[[col["scale_0"], col["scale_1"], col["scale_2"]]] = np.log([0.01, 0.02, 0.03])
    row[[col["rot_0"], col["rot_1"], col["rot_2"], col["rot_3"]]] = [2.0, 0.0, 0.0, 2.0]
    faces = "element face 0\nproperty list uchar int vertex_indices\n"
    path = _write(tmp_path / "capture.ply", names, np.stack([row, row]), extra=faces)
    splat = load_ply(path=path)
    assert len(splat) == 2 and splat.sh_degree == 1
    np.testing.assert_allclose(splat.positions[0], [1.0, -2.0, 0.5])
    np.testing.assert_allclose(splat.sh[0, 1], [0.1, 0.2, 0.3], rtol=1e-6)
    assert splat.sh[0, 3, 0] == pytest.approx(-0.7)
    assert splat.opacities[0] == pytest.approx(0.5)
    np.testing.assert_allclose(splat.scales[0], [0.01, 0.02, 0.03], rtol=1e-6)
    np.testing.assert_allclose(splat.rotations_wxyz[0], [2**-0.5, 0.0, 0.0, 2**-0.5], rtol=1e-6)


def test_over_a_million_gaussians_memory_mapped(tmp_path: Path) -> None:
    n = 1_100_000
    rng = np.random.default_rng(5)
    names = INRIA + TAIL
    body = np.zeros((n, len(names)), dtype=np.float32)
    body[:, 0:3] = rng.normal(0.0, 3.0, (n, 3))
    body[:, 6:9] = rng.normal(0.0, 1.0, (n, 3))
    body[:, 9] = rng.normal(0.0, 2.0, n)
    body[:, 10:13] = rng.uniform(-7.0, -2.0, (n, 3))
    body[:, 13] = 1.0
    path = _write(tmp_path / "big.ply", names, body)
    splat = load_ply(path=path)
    assert len(splat) == n
    np.testing.assert_array_equal(splat.positions, body[:, 0:3])
    np.testing.assert_array_equal(splat.sh[:, 0, :], body[:, 6:9])
    np.testing.assert_allclose(splat.scales[-1000:], np.exp(body[-1000:, 10:13]), rtol=1e-6)
    np.testing.assert_allclose(splat.opacities[::1000], 1 / (1 + np.exp(-body[::1000, 9])), rtol=1e-6)
    assert isinstance(splat.positions, np.ndarray) and not isinstance(splat.positions, np.memmap)  # owns no map


def _good_body(n: int = 3) -> np.ndarray:
    body = np.zeros((n, len(INRIA) + len(TAIL)), dtype=np.float32)
    body[:, len(INRIA) + 4] = 1.0  # rot_0: a valid quaternion
    return body


@pytest.mark.parametrize(
    ("case", "expected"),
    [
        ("ascii", r"format is 'ascii'; expected binary_little_endian"),
        ("big_endian", r"format is 'binary_big_endian'; expected binary_little_endian"),
        ("missing", r"lacks opacity, scale_2; expected the INRIA 3DGS properties"),
        ("no_vertex", r"expected a first PLY element 'vertex'.*found elements: face"),
        ("truncated", r"truncated: 3 Gaussians of 68 bytes need"),
        ("nan", r"1 Gaussians have NaN or infinite positions \(first: Gaussian 1\); expected finite"),
        ("rest_count", r"found 10 f_rest_\* properties; expected f_rest_0..M-1 with M = 0, 9, 24 or 45"),
        ("not_ply", r"not a PLY file \(expected the INRIA 3DGS .ply layout"),
        ("zero_quaternion", r"all-zero rot_0..3; expected a quaternion"),
    ],
)
def test_bad_files_are_refused_naming_file_and_expectation(tmp_path: Path, case: str, expected: str) -> None:
    path = tmp_path / f"{case}.ply"
    names = INRIA + TAIL
    if case == "ascii":
        _write(path, names, _good_body(), fmt="ascii")
    elif case == "big_endian":
        _write(path, names, _good_body(), fmt="binary_big_endian")
    elif case == "missing":
        _write(path, [n for n in names if n not in ("opacity", "scale_2")], _good_body()[:, :-2])
    elif case == "no_vertex":
        header = b"ply\nformat binary_little_endian 1.0\nelement face 1\nproperty list uchar int vertex_indices\n"
        path.write_bytes(header + b"end_header\n" + b"\x03" + np.arange(3, dtype="<i4").tobytes())
    elif case == "truncated":
        _write(path, names, _good_body())
        path.write_bytes(path.read_bytes()[:-5])
    elif case == "nan":
        body = _good_body()
        body[1, 2] = np.nan
        _write(path, names, body)
    elif case == "rest_count":
        rest = [f"f_rest_{i}" for i in range(10)]
        _write(path, INRIA + rest + TAIL, np.zeros((3, len(INRIA) + 10 + len(TAIL))))
    elif case == "not_ply":
        path.write_bytes(b"\x89PNG\r\n\x1a\n not a splat")
    elif case == "zero_quaternion":
        body = _good_body()
        body[2, len(INRIA) + 4] = 0.0
        _write(path, names, body)
    with pytest.raises(SplatError, match=expected) as caught:
        load_ply(path=path)
    assert str(path) in str(caught.value)
    assert isinstance(caught.value, RobopaintError) and isinstance(caught.value, ValueError)


def test_missing_file_is_a_splat_error(tmp_path: Path) -> None:
    with pytest.raises(SplatError, match=r"absent\.ply: cannot read the splat"):
        load_ply(path=tmp_path / "absent.ply")
