"""Folders of real sample episodes for the batch tests: copies of one short sample under episode names, each
approved with its object's preset and its robot base placed in its sidecar (the base the export would otherwise
rank views for: seconds per episode that these tests do not measure), and the bytes of a dataset's files."""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path

import h5py
import numpy as np

#: the tactile stream of the sample's right hand (NaN in some frames makes the export refuse the episode)
TACTILE = "/dataset/observation/righthand/tactile/data"


def episode_name(i: int) -> str:
    return f"episode_{i:06d}_000000_R3_S01_glove.hdf5"


def make_folder(sample: Path, folder: Path, names: Sequence[str], *, corrupt: Sequence[str] = ()) -> Path:
    """``folder`` with a copy of ``sample`` per name, approved and based; those in ``corrupt`` get NaN tactile in
    frames 5-7 (read fine, refused by the export)."""
    from robopaint_studio.episode import estimate_table_pose, open_episode
    from robopaint_studio.render.placement import episode_robot_base
    from robopaint_studio.retarget.presets import load_preset, preset_for_object
    from robopaint_studio.review.sidecar import EpisodeSidecar
    from robopaint_studio.review.store import ReviewStore

    folder.mkdir(parents=True, exist_ok=True)
    with open_episode(sample) as episode:
        T_world_robotbase = episode_robot_base(episode, "right", estimate_table_pose(episode))
    preset = load_preset(preset_for_object("bottle"))
    with ReviewStore.open(folder) as store:
        for name in names:
            file = folder / name
            shutil.copy(sample, file)
            if name in corrupt:
                with h5py.File(file, "r+") as f:
                    rows = f[TACTILE][...]
                    rows[5:8] = np.nan
                    f[TACTILE][...] = rows
            sidecar = EpisodeSidecar.load(file)
            sidecar.set_robot_base(T_world_robotbase)
            sidecar.save()
            store.set_status(name, "approved", user="alice", params_hash=preset.hash(), params=preset.to_dict())
    return folder


def dataset_files(root: Path, tops: Sequence[str] = ("data", "meta")) -> dict[str, bytes]:
    """The bytes of every file under ``root``'s ``tops`` folders, by relative path."""
    return {p.relative_to(root).as_posix(): p.read_bytes()
            for top in tops for p in sorted((root / top).rglob("*")) if p.is_file()}  # fmt: skip
