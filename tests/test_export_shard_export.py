"""The one LeRobot export path, on real sample episodes: ``export_episodes`` (the ``export`` command, the GUI's)
and ``run_batch`` (Ray; its views as sub-tasks) on the same folder and options give byte-identical ``data/`` and
``meta/``; each episode is a shard committed under ``OUT/.batch/shards`` that a re-run skips and another export
hash does not; the pack sorts the shards by source whatever order they are given in."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
import ray

from robopaint_studio.batch import run_batch
from robopaint_studio.export import export_episodes, plan_export
from robopaint_studio.export.episode_shards import shards_dir
from robopaint_studio.export.episode_task import EpisodeExportOptions
from robopaint_studio.export.shard_export import ShardExportResult, export_episode_shard, pack_episode_shards
from tests.batch_folder import dataset_files, episode_name, make_folder

NAMES = [episode_name(i) for i in range(2)]
#: not the defaults, to see both commands pass them on; room for every episode in one file
PACKING = {"data_files_size_in_mb": 50.0, "video_files_size_in_mb": 100.0}


@pytest.fixture(scope="module")
def folder(short_sample: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_folder(short_sample, tmp_path_factory.mktemp("shard_export") / "episodes", NAMES)


@pytest.fixture(scope="module")
def exported(folder: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("exported") / "out"
    report = export_episodes(folder, out, size=32, **PACKING)
    assert report.episodes == dict.fromkeys(NAMES, "exported") and report.stopped is None
    return out


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_export_and_batch_give_the_same_dataset(exported: Path, folder: Path, local_ray: None,
                                                tmp_path: Path) -> None:  # fmt: skip
    # the batch with its views as Ray sub-tasks (--view-tasks): the same dataset still
    batch = run_batch(path=folder, out=tmp_path / "out", steps=("export",), size=32, workers=2, view_tasks=True,
                      **PACKING)  # fmt: skip
    assert all(o.ok for o in batch.episodes.values()), batch.episodes
    ours, theirs = dataset_files(exported / "lerobot"), dataset_files(tmp_path / "out" / "lerobot")
    assert ours == theirs
    assert "meta/info.json" in ours and any(k.startswith("data/") for k in ours)
    # the same shards under both outputs (names carry the export hash)
    assert sorted(p.name for p in shards_dir(exported).iterdir()) == sorted(
        p.name for p in shards_dir(tmp_path / "out").iterdir()
    )


def test_the_batch_paints_over_the_background_asked_for(exported: Path, folder: Path, local_ray: None,
                                                        tmp_path: Path) -> None:  # fmt: skip
    """``batch --background`` reaches each episode's export: its shards carry the export hash of that choice
    (the one ``export --background`` gives), not the default's."""
    from robopaint_studio.export.lerobot import LeRobotWriter
    from robopaint_studio.export.shard_export import shard_content

    out = tmp_path / "out"
    batch = run_batch(path=folder, out=out, steps=("export",), size=32, workers=2, background="clean_plate",
                      **PACKING)  # fmt: skip
    assert all(o.ok for o in batch.episodes.values()), batch.episodes
    expected = set()
    for planned in plan_export(folder).episodes:
        assert planned.params is not None
        content = shard_content(planned, EpisodeExportOptions(size=32, background="clean_plate"),
                                file=folder / planned.path)  # fmt: skip
        digest = LeRobotWriter(tmp_path / f"probe_{planned.path}", fps=30.0, content=content).export_hash(
            planned.params.hash())
        expected.add(f"{planned.path.removesuffix('.hdf5')}-{digest}")
    assert sorted(p.name for p in shards_dir(out).iterdir()) == sorted(expected)
    assert not expected & {p.name for p in shards_dir(exported).iterdir()}  # the default's are others


def test_each_episode_is_one_committed_shard_and_the_dataset_is_packed(exported: Path) -> None:
    shards = sorted(p.name for p in shards_dir(exported).iterdir())
    assert len(shards) == len(NAMES) and not [s for s in shards if s.startswith(".")]
    assert [s.split("-")[0] for s in shards] == [n.removesuffix(".hdf5") for n in NAMES]
    root = exported / "lerobot"
    # one file holds every episode (one per view), not a file per episode
    assert [p.relative_to(root).as_posix() for p in sorted((root / "data").rglob("*.parquet"))] == [
        "data/chunk-000/file-000.parquet"
    ]
    assert len(list((root / "videos").rglob("*.mp4"))) == len(list((root / "videos").iterdir())) >= 1
    assert (root / ".export" / "pack.json").is_file()


def test_a_re_run_skips_every_episode_and_packs_the_same_dataset(exported: Path, folder: Path) -> None:
    before = dataset_files(exported / "lerobot", tops=("data", "meta", "videos"))
    stamps = {p: p.stat().st_mtime_ns for p in shards_dir(exported).rglob("*") if p.is_file()}
    report = export_episodes(folder, exported, size=32, **PACKING)
    assert report.episodes == dict.fromkeys(NAMES, "skipped")
    assert dataset_files(exported / "lerobot", tops=("data", "meta", "videos")) == before
    assert {p: p.stat().st_mtime_ns for p in shards_dir(exported).rglob("*") if p.is_file()} == stamps


def test_another_export_hash_is_another_shard(folder: Path, tmp_path: Path) -> None:
    planned = next(e for e in plan_export(folder).episodes if e.path == NAMES[0])
    out = tmp_path / "out"

    def export(size: int) -> ShardExportResult:
        return export_episode_shard(file=folder / NAMES[0], planned=planned, state=None, out=out,
                                    options=EpisodeExportOptions(size=size), lerobot=True, df2r=None,
                                    plate_pool=None, warnings=[])  # fmt: skip

    first, again, other = export(32), export(32), export(48)
    assert (first.state, again.state, other.state) == ("exported", "skipped", "exported")
    assert first.shard == again.shard != other.shard
    assert sorted(p.name for p in shards_dir(out).iterdir()) == sorted([str(first.shard), str(other.shard)])


def test_the_pack_is_in_source_order_whatever_the_order_given(exported: Path, tmp_path: Path) -> None:
    names = {p.name.rsplit("-", 1)[0] + ".hdf5": p.name for p in shards_dir(exported).iterdir()}
    backwards = dict(reversed(list(names.items())))
    pack_episode_shards(out=exported, shards=backwards, **PACKING)
    forwards = dataset_files(exported / "lerobot")
    pack_episode_shards(out=exported, shards=names, **PACKING)
    assert dataset_files(exported / "lerobot") == forwards


def test_the_splat_scene_enters_the_shard_hash(short_sample: Path, tmp_path: Path) -> None:
    """A room re-aligned (or first given a splat scene) is another export hash, so its episodes re-export; a
    background that does not use the splat keeps its hash whatever the scene."""
    import numpy as np

    from robopaint_studio.export.lerobot import LeRobotWriter
    from robopaint_studio.export.shard_export import shard_content
    from robopaint_studio.render.background_choice import BackgroundChoice
    from robopaint_studio.splat import Similarity, SplatScene
    from tests.splat_rooms import S_WORLD_SPLAT, save_room, wall

    folder = make_folder(short_sample, tmp_path / "episodes", NAMES[:1])
    planned = plan_export(folder).episodes[0]
    assert planned.params is not None
    file = folder / planned.path
    probes = iter(range(100))

    def export_hash(background: BackgroundChoice = "auto") -> str:
        options = EpisodeExportOptions(size=32, background=background)
        writer = LeRobotWriter(tmp_path / f"probe{next(probes)}", fps=30.0,
                               content=shard_content(planned, options, file=file))  # fmt: skip
        assert planned.params is not None
        return writer.export_hash(planned.params.hash())

    none, rgbd_none = export_hash(), export_hash("rgbd")
    scene = save_room(folder, wall(y=1.0, x=(-0.5, 0.5), z=(0.0, 0.5), spacing=0.1))
    first = export_hash()
    assert first != none and export_hash() == first and export_hash("splat") not in (first, none)
    moved = Similarity(scale=S_WORLD_SPLAT.scale, rotation=S_WORLD_SPLAT.rotation,
                       translation=S_WORLD_SPLAT.translation + np.array([0.0, 0.0, 0.01]))  # fmt: skip
    SplatScene(splat=scene.splat, S_world_splat=moved).save(folder)
    assert export_hash() not in (first, none)
    assert export_hash("rgbd") == rgbd_none  # the RGB-D background does not depend on the splat
