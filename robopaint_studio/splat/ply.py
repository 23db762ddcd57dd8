"""The INRIA 3D Gaussian Splatting ``.ply`` layout (written by the INRIA code, nerfstudio, gsplat, Postshot,
Polycam): read into a :class:`~.gaussians.GaussianSplat` and written back.

The layout: ``format binary_little_endian 1.0``, a first element ``vertex`` (one per Gaussian) whose scalar
properties include ``x y z`` (position), ``f_dc_0..2`` (SH degree-0 coefficient per RGB channel), ``f_rest_0..M-1``
with M = 0, 9, 24 or 45 (higher SH bands, **channel-major**: all of red's coefficients, then green's, then blue's),
``opacity`` (a logit), ``scale_0..2`` (natural logs of the standard deviations) and ``rot_0..3`` (a quaternion,
**wxyz**, not normalised). Other properties (``nx ny nz``, extras) are skipped; elements after ``vertex`` (faces)
are ignored.

The header is parsed here and the body memory-mapped with a structured dtype: the only copies made are the
arrays returned (millions of Gaussians load in seconds).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.lib import recfunctions

from robopaint_studio.atomic import atomic_open

from .errors import SplatError
from .gaussians import GaussianSplat

__all__ = ["load_ply", "save_ply"]

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "<i2", "int16": "<i2", "ushort": "<u2", "uint16": "<u2",
    "int": "<i4", "int32": "<i4", "uint": "<u4", "uint32": "<u4",
    "float": "<f4", "float32": "<f4", "double": "<f8", "float64": "<f8",
}  # fmt: skip
_MAX_HEADER_BYTES = 1 << 20
_REST_COUNTS = (0, 9, 24, 45)  # f_rest_* per SH degree 0..3 (3 channels x ((degree + 1) ** 2 - 1))
_WRITE_CHUNK = 1 << 18  # Gaussians per write: the writer's memory stays bounded for any size


def _read_header(path: Path) -> tuple[int, int, list[tuple[str, str]]]:
    """(body offset in bytes, Gaussian count, the vertex element's (name, numpy dtype) properties)."""
    try:
        with open(path, "rb") as f:
            head = f.read(_MAX_HEADER_BYTES)
    except OSError as e:
        raise SplatError(f"{path}: cannot read the splat ({e.strerror or e})") from e
    if not head.startswith(b"ply"):
        raise SplatError(f"{path}: not a PLY file (expected the INRIA 3DGS .ply layout, starting 'ply')")
    end = head.find(b"end_header")
    if end < 0:
        raise SplatError(f"{path}: the PLY header has no 'end_header' in its first {_MAX_HEADER_BYTES} bytes")
    offset = head.index(b"\n", end) + 1 if b"\n" in head[end:] else len(head)
    lines = [line.strip() for line in head[:end].decode("ascii", "replace").splitlines()]
    elements: list[tuple[str, int, list[tuple[str, str]]]] = []
    file_format = ""
    for line in lines[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            file_format = words[1] if len(words) > 1 else ""
        elif words[0] == "element" and len(words) == 3:
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property" and elements:
            if words[1] == "list":
                elements[-1][2].append((words[-1], "list"))
            elif len(words) == 3 and words[1] in _PLY_TYPES:
                elements[-1][2].append((words[2], _PLY_TYPES[words[1]]))
            else:
                raise SplatError(f"{path}: PLY header line {line!r} is not a scalar property of a known type")
        else:
            raise SplatError(f"{path}: PLY header line {line!r} is not understood")
    if file_format != "binary_little_endian":
        raise SplatError(
            f"{path}: PLY format is {file_format or 'missing'!r}; expected binary_little_endian (the INRIA 3DGS layout)"
        )
    if not elements or elements[0][0] != "vertex":
        found = ", ".join(name for name, _, _ in elements) or "none"
        raise SplatError(f"{path}: expected a first PLY element 'vertex' (one per Gaussian), found elements: {found}")
    _, count, properties = elements[0]
    lists = [name for name, kind in properties if kind == "list"]
    if lists:
        raise SplatError(f"{path}: the vertex element has list properties ({', '.join(lists)}); expected scalars")
    return offset, count, properties


def _rest_count(path: Path, names: set[str]) -> int:
    present = {n for n in names if n.startswith("f_rest_")}
    count = len(present)
    if count not in _REST_COUNTS or present != {f"f_rest_{i}" for i in range(count)}:
        raise SplatError(
            f"{path}: found {count} f_rest_* properties; expected f_rest_0..M-1 with M = 0, 9, 24 or 45 (SH degree 0-3)"
        )
    return count


def _fields(body: np.ndarray, names: list[str]) -> np.ndarray:
    """(N, len(names)) of the mapped body: a strided view when the fields share a type (the INRIA layout), a
    copy of just these fields otherwise."""
    return recfunctions.structured_to_unstructured(body[names])


def _columns(body: np.ndarray, names: list[str]) -> np.ndarray:
    """(N, len(names)) float32, a fresh array (one pass over the mapped body)."""
    return np.array(_fields(body, names), dtype=np.float32, order="C")


def _refuse_non_finite(path: Path, what: str, values: np.ndarray) -> None:
    finite = np.isfinite(values).reshape(values.shape[0], -1).all(axis=1)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise SplatError(
            f"{path}: {bad.size} Gaussians have NaN or infinite {what} (first: Gaussian {bad[0]}); expected finite"
        )


def load_ply(*, path: str | Path) -> GaussianSplat:
    """The INRIA-layout splat at ``path`` (see the module docstring), activated: scales ``exp``'d, opacity
    ``sigmoid``'d, quaternions normalised (wxyz), SH as (N, K, 3). Raises :class:`SplatError` naming the file and
    what was expected for another layout, missing properties, a truncated body or non-finite values."""
    path = Path(path)
    offset, count, properties = _read_header(path)
    names = {name for name, _ in properties}
    required = ["x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", *(f"scale_{i}" for i in range(3))]
    required += [f"rot_{i}" for i in range(4)]
    missing = [n for n in required if n not in names]
    if missing:
        raise SplatError(f"{path}: the vertex element lacks {', '.join(missing)}; expected the INRIA 3DGS properties")
    n_rest = _rest_count(path, names)
    dtype = np.dtype([(name, kind) for name, kind in properties])
    size = os.path.getsize(path)
    if size < offset + count * dtype.itemsize:
        raise SplatError(
            f"{path}: truncated: {count} Gaussians of {dtype.itemsize} bytes need {offset + count * dtype.itemsize} "
            f"bytes, the file has {size}"
        )
    if count == 0:
        body = np.zeros(0, dtype=dtype)
    else:  # mapped, not read: only the arrays below are ever in memory
        body = np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=(count,)).view(np.ndarray)
    positions = _columns(body, ["x", "y", "z"])
    scales = _columns(body, [f"scale_{i}" for i in range(3)])
    rotations = _columns(body, [f"rot_{i}" for i in range(4)])
    opacities = _columns(body, ["opacity"])[:, 0]
    k = 1 + n_rest // 3
    sh = np.empty((count, k, 3), dtype=np.float32)
    sh[:, 0, :] = _fields(body, ["f_dc_0", "f_dc_1", "f_dc_2"])
    for channel in range(3 if n_rest else 0):  # channel-major in the file: all of red's, then green's, then blue's
        names_c = [f"f_rest_{channel * (k - 1) + j}" for j in range(k - 1)]
        sh[:, 1:, channel] = _fields(body, names_c)  # straight from the map: no (N, 45) intermediate
    for what, values in (("positions", positions), ("scales", scales), ("rotations", rotations),
                         ("opacities", opacities), ("SH coefficients", sh)):  # fmt: skip
        _refuse_non_finite(path, what, values)
    np.exp(scales, out=scales)
    np.negative(opacities, out=opacities)
    np.exp(opacities, out=opacities)
    opacities += 1.0
    np.reciprocal(opacities, out=opacities)  # sigmoid, in place
    norms = np.linalg.norm(rotations, axis=1, keepdims=True)
    if count and not (norms > 0).all():
        zero = int((norms == 0).sum())
        raise SplatError(f"{path}: {zero} Gaussians have an all-zero rot_0..3; expected a quaternion")
    rotations /= norms
    return GaussianSplat(positions=positions, scales=scales, rotations_wxyz=rotations, opacities=opacities, sh=sh)


def _header(count: int, n_rest: int) -> bytes:
    names = ["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2", *(f"f_rest_{i}" for i in range(n_rest))]
    names += ["opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]
    lines = ["ply", "format binary_little_endian 1.0", f"element vertex {count}"]
    lines += [f"property float {name}" for name in names] + ["end_header"]
    return ("\n".join(lines) + "\n").encode("ascii")


def save_ply(splat: GaussianSplat, *, path: str | Path) -> None:
    """Write ``splat`` at ``path`` in the INRIA layout (normals zero), atomically. Opacities of exactly 0 or 1 and
    zero scales are written as the nearest finite logit / log, so that the file reads back."""
    n, k = len(splat), splat.sh.shape[1]
    n_rest = 3 * (k - 1)
    row = 3 + 3 + 3 + n_rest + 1 + 3 + 4
    with atomic_open(path, "wb") as f:
        f.write(_header(n, n_rest))
        for start in range(0, n, _WRITE_CHUNK):
            part = slice(start, min(n, start + _WRITE_CHUNK))
            block = np.zeros((part.stop - part.start, row), dtype="<f4")
            block[:, 0:3] = splat.positions[part]
            block[:, 6:9] = splat.sh[part, 0, :]
            if n_rest:  # channel-major, as the INRIA code writes it
                block[:, 9 : 9 + n_rest] = splat.sh[part, 1:, :].transpose(0, 2, 1).reshape(-1, n_rest)
            opacity = np.clip(splat.opacities[part].astype(np.float64), 1e-7, 1.0 - 1e-7)
            block[:, 9 + n_rest] = np.log(opacity) - np.log1p(-opacity)
            block[:, 10 + n_rest : 13 + n_rest] = np.log(np.maximum(splat.scales[part].astype(np.float64), 1e-30))
            block[:, 13 + n_rest : 17 + n_rest] = splat.rotations_wxyz[part]
            f.write(block.data)
