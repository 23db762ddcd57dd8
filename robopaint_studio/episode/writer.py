"""Writing the DF-2 / DF-2R tree: the one place that knows how each part is laid out on disk.

Used by the sample generator (DF-2) and the retargeting/export stages (DF-2R). Files are written under a
temporary name and renamed into place when complete (:func:`atomic_h5`), so a killed writer never leaves a
half-written episode under the final name.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, BinaryIO

import h5py
import numpy as np

from ..atomic import atomic_path
from .layout import HANDPOSE_ORDER

STR = h5py.string_dtype("utf-8")
PAYLOAD_CHUNK = 1 << 20


@contextmanager
def atomic_h5(path: str | Path) -> Iterator[h5py.File]:
    """An HDF5 file open for writing under a temporary name; renamed to ``path`` on success, deleted on failure."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        yield f


def names_attr(names: Sequence[str]) -> np.ndarray:
    """A names attribute as a UTF-8 string array (how DF-2 stores ``joint_names`` / ``sensor_names``)."""
    return np.array(list(names), dtype=STR)


def label_attr(text: str) -> np.ndarray:
    """A DF-2 meta label: a 1-element object array holding UTF-8 text."""
    return np.array([text], dtype=STR)


def write_hand(
    group: h5py.Group,
    *,
    joints: np.ndarray,
    joint_names: Sequence[str],
    handpose: np.ndarray,
    description: str,
    tactile: np.ndarray | None = None,
    sensor_names: Sequence[str] = (),
    sensor_lengths: Sequence[int] = (),
    source_camera: str = "RGBD_0",
    attrs: Mapping[str, Any] | None = None,
    handpose_detail: str = "wrist pose T_world_wrist in the RGBD_0 world frame, metres, quaternion scalar-first",
) -> None:
    """One hand: ``joints/data`` (n, J) radians, ``handpose/data`` (n, 7) ``[x,y,z,qw,qx,qy,qz]``, tactile.

    ``attrs``: further attributes of the hand group (DF-2R: ``base_tf_rel_wrist``, the source glove model).
    """
    group.attrs["description"] = description
    for key, value in (attrs or {}).items():
        group.attrs[key] = value
    ds = group.create_dataset("joints/data", data=np.asarray(joints, dtype=np.float32))
    ds.attrs["joint_names"] = names_attr(joint_names)
    ds = group.create_dataset("handpose/data", data=np.asarray(handpose, dtype=np.float32))
    ds.attrs["order"] = HANDPOSE_ORDER
    ds.attrs["detail"] = handpose_detail
    ds.attrs["source_camera"] = source_camera
    if tactile is not None:
        ds = group.create_dataset(
            "tactile/data",
            data=np.asarray(tactile, dtype=np.float32),
            chunks=True,
            compression="gzip",
            compression_opts=1,
        )
        ds.attrs["sensor_names"] = names_attr(sensor_names)
        ds.attrs["sensor_lengths"] = np.asarray(sensor_lengths, dtype=np.int64)


def write_object(
    group: h5py.Group, *, index: int, name: str, object_id: str, T_world_obj: np.ndarray, valid: np.ndarray
) -> None:
    """``obj{index}/data`` (n, 17): row-major 4x4 ``T_world_obj`` then a validity flag (1 valid, 0 not)."""
    n = T_world_obj.shape[0]
    rows = np.concatenate(
        [np.asarray(T_world_obj).reshape(n, 16), np.asarray(valid, dtype=np.float64)[:, None]], axis=1
    )
    ds = group.create_dataset(f"obj{index}/data", data=rows.astype(np.float32))
    ds.attrs["obj_name"] = name
    ds.attrs["obj_id"] = object_id
    ds.attrs["order"] = "T_world_obj row-major 4x4 (16 values), then valid flag"


def write_payload(group: h5py.Group, name: str, source: BinaryIO | bytes) -> h5py.Dataset:
    """A whole video stream as a 1-D uint8 dataset, copied in chunks (never all in memory)."""
    if isinstance(source, bytes | bytearray | memoryview):
        data = np.frombuffer(source, dtype=np.uint8)
        return group.create_dataset(name, data=data, chunks=(min(PAYLOAD_CHUNK, max(1, data.size)),))
    source.seek(0, os.SEEK_END)
    size = source.tell()
    source.seek(0)
    ds = group.create_dataset(name, shape=(size,), dtype=np.uint8, chunks=(min(PAYLOAD_CHUNK, max(1, size)),))
    offset = 0
    while offset < size:
        block = source.read(PAYLOAD_CHUNK)
        if not block:
            break
        ds[offset : offset + len(block)] = np.frombuffer(block, dtype=np.uint8)
        offset += len(block)
    return ds


def write_intrinsics(group: h5py.Group, *, K: np.ndarray, width: int, height: int, dist: np.ndarray) -> None:
    """``intrinsics`` 3x3 with ``width``, ``height`` and ``distortion`` (a string of OpenCV coefficients)."""
    ds = group.create_dataset("intrinsics", data=np.asarray(K, dtype=np.float64))
    ds.attrs["width"] = int(width)
    ds.attrs["height"] = int(height)
    ds.attrs["distortion"] = "[" + ", ".join(f"{x:.8g}" for x in np.asarray(dist).ravel()) + "]"


def write_extrinsics(group: h5py.Group, *, extrinsics: np.ndarray, relative_to: str, calib_date: str) -> None:
    """``extrinsics`` 4x4 as stored (its direction is the file's unstated convention)."""
    ds = group.create_dataset("extrinsics", data=np.asarray(extrinsics, dtype=np.float64))
    ds.attrs["calib_date"] = calib_date
    ds.attrs["relative_to_who"] = relative_to


def write_inner_extrinsic(
    group: h5py.Group, transforms: dict[str, np.ndarray], *, name: str = "inner_extrinsic"
) -> None:
    """RGB-D eye extrinsics as JSON bytes, e.g. ``{"left_to_color": 4x4}`` in metres."""
    text = json.dumps({k: np.asarray(v, dtype=float).tolist() for k, v in transforms.items()})
    group.create_dataset(name, data=np.array([text.encode("utf-8")], dtype=object), dtype=h5py.string_dtype("utf-8"))


# --------------------------------------------------------------------------------------------------------
# carrying parts of another file over (DF-2 -> DF-2R)


def copy_attrs(source: h5py.HLObject, dest: h5py.HLObject) -> None:
    """Every attribute of ``source`` onto ``dest`` with its stored HDF5 type (strings stay strings, 1-element
    object arrays stay arrays)."""
    for name in source.attrs:
        aid = source.attrs.get_id(name)
        dest.attrs.create(name, data=source.attrs[name], shape=aid.shape, dtype=aid.dtype)


def copy_item(source: h5py.Group | h5py.Dataset, dest: h5py.Group, name: str | None = None) -> None:
    """Copy a group (recursively) or a dataset, with its attributes, from any open file into ``dest``.

    This is HDF5's object copy (``H5Ocopy``): the library moves the raw data chunk by chunk (block by block for
    contiguous datasets) and keeps the storage layout and filters, so a multi-GB video payload never passes
    through Python memory.
    """
    dest.copy(source, dest, name=name or source.name.rsplit("/", 1)[-1])


def link_external(dest: h5py.Group, name: str, target: h5py.Group | h5py.Dataset) -> str:
    """``dest[name]`` as an HDF5 external link to ``target`` (an object of another open file).

    The target file name is stored relative to the directory of the file being written (HDF5 resolves a
    relative external link against the linking file's directory first), so the two files can move together;
    an absolute name is stored where no relative one exists (another drive). Returns the stored file name.
    """
    target_file = Path(target.file.filename).resolve()
    here = Path(dest.file.filename).resolve().parent
    try:
        stored = os.path.relpath(target_file, here)
    except ValueError:
        stored = str(target_file)
    dest[name] = h5py.ExternalLink(stored, target.name)
    return stored


def write_arrays(group: h5py.Group, arrays: Mapping[str, np.ndarray], attrs: Mapping[str, Any] | None = None) -> None:
    """Small per-frame arrays as datasets of ``group`` (float64/ints/bools as given) and scalar attributes
    (``None`` values are skipped)."""
    for key, value in arrays.items():
        group.create_dataset(key, data=np.asarray(value))
    for key, value in (attrs or {}).items():
        if value is not None:
            group.attrs[key] = value
