"""The episode browser's folder listing: summaries, bad files reported per file, the cache, and path safety."""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import h5py
import pytest

from robopaint_studio.episode import catalog, open_episode
from robopaint_studio.episode.catalog import catalog_cache_path, describe_file, resolve_inside, scan_folder
from robopaint_studio.episode.inspect import episode_anomalies
from tests.df2_factory import write_tiny_episode


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_tiny_episode(tmp_path_factory.mktemp("catalog_src") / "tiny_glove.hdf5")


def _copy(src: Path, dest: Path) -> Path:
    dest.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dest)
    return dest


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory, tiny: Path) -> Path:
    """A folder of DF-2 and DF-2R files, broken files, links and things that are not episodes."""
    root = tmp_path_factory.mktemp("catalog")
    _copy(tiny, root / "a_glove.hdf5")
    _copy(tiny, root / "sub" / "b_glove.hdf5")
    with h5py.File(_copy(tiny, root / "sub" / "deeper" / "c_dh13.hdf5"), "r+") as f:  # as write_df2r marks it
        f["dataset"].attrs["format"] = "DF-2R"
        f["dataset"].attrs["retarget_params_hash"] = "0123abcd"
    with h5py.File(_copy(tiny, root / "vendor_dh13.h5"), "r+") as f:  # a vendor DF-2R: robot hands, no marker
        for side in ("right", "left"):
            f[f"dataset/observation/{side}hand"].attrs["description"] = f"dexh13_hand_{side}_description"
        del f["dataset/observation/obj0"]
        del f["dataset/observation/lefthand"]
    (root / "corrupt.hdf5").write_bytes(os.urandom(3000))
    with h5py.File(root / "not_an_episode.hdf5", "w") as f:
        f.create_dataset("x", data=[1, 2, 3])
    (root / "notes.txt").write_text("not listed")
    _copy(tiny, root / ".robopaint" / "hidden_glove.hdf5")
    _copy(tiny, root / ".half_written.hdf5.tmp-1.hdf5")
    outside = _copy(tiny, root.parent / f"{root.name}_outside" / "x_glove.hdf5")
    (root / "link_out.hdf5").symlink_to(outside)
    (root / "link_in.hdf5").symlink_to("a_glove.hdf5")
    (root / "dangling.hdf5").symlink_to("gone.hdf5")
    return root


def test_listing(folder: Path, tiny: Path) -> None:
    entries = scan_folder(folder, use_cache=False)
    by_path = {e.path: e for e in entries}
    assert [e.path for e in entries] == sorted(by_path) == [
        "a_glove.hdf5", "corrupt.hdf5", "dangling.hdf5", "link_in.hdf5", "link_out.hdf5", "not_an_episode.hdf5",
        "sub/b_glove.hdf5", "sub/deeper/c_dh13.hdf5", "vendor_dh13.h5",
    ]  # fmt: skip
    a = by_path["a_glove.hdf5"]
    with open_episode(tiny) as ep:
        expected_anomalies = len(episode_anomalies(ep))  # what inspect lists, less the video checks
        assert a.frames == ep.n_frames == 20 and a.duration_s == pytest.approx(ep.duration_s)
    assert a.ok and a.kind == "DF-2" and a.size == tiny.stat().st_size
    assert a.task == "把水倒进杯子里" and a.task_name == "倒水" and a.objects == ("bottle",)
    assert a.hands == ("left", "right") and a.cameras == 2 and a.streams == 4
    assert a.anomalies == expected_anomalies and a.params_hash is None
    assert by_path["sub/b_glove.hdf5"].ok and by_path["link_in.hdf5"].ok
    c = by_path["sub/deeper/c_dh13.hdf5"]
    assert c.kind == "DF-2R" and c.params_hash == "0123abcd"
    vendor = by_path["vendor_dh13.h5"]
    assert vendor.ok and vendor.kind == "DF-2R" and vendor.hands == ("right",) and vendor.objects == ()
    with open_episode(folder / "vendor_dh13.h5", extrinsics="T_world_cam") as ep:
        found = episode_anomalies(ep)
    assert vendor.anomalies == len(found) and any("left" in str(x) for x in found)  # the missing left hand
    for bad, words in (
        ("corrupt.hdf5", "readable HDF5"),
        ("not_an_episode.hdf5", "/dataset/observation"),
        ("link_out.hdf5", "outside"),
        ("dangling.hdf5", "dangling.hdf5"),
    ):
        entry = by_path[bad]
        assert not entry.ok and entry.error is not None and words in entry.error, entry.error
        assert bad in entry.error  # names the file
    flat = scan_folder(folder, recursive=False, use_cache=False)
    assert {e.path for e in flat} == {p for p in by_path if "/" not in p}


def _count_opens(monkeypatch: pytest.MonkeyPatch) -> list[Path]:
    """The real ``open_episode``, recording each path the catalog opens."""
    opened: list[Path] = []
    real_open = catalog.open_episode

    def counting_open(path: Path, **kwargs: object) -> object:
        opened.append(Path(path))
        return real_open(path, **kwargs)

    monkeypatch.setattr(catalog, "open_episode", counting_open)
    return opened


def test_cache_skips_unchanged_files(tmp_path: Path, tiny: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root = tmp_path / "many"
    (root / "day1").mkdir(parents=True)
    for i in range(100):  # hard links: 100 separate entries without 100 copies
        os.link(tiny, root / "day1" / f"ep_{i:03d}_glove.hdf5")
    opened = _count_opens(monkeypatch)
    t0 = time.perf_counter()
    first = scan_folder(root)
    t_first = time.perf_counter() - t0
    assert len(first) == len(opened) == 100 and all(e.ok for e in first)
    assert catalog_cache_path(root).is_file()

    opened.clear()
    t0 = time.perf_counter()
    second = scan_folder(root)
    t_second = time.perf_counter() - t0
    assert second == first and opened == []
    assert t_second < 0.5 and t_second < t_first / 5, (t_first, t_second)

    (root / "day1" / "ep_050_glove.hdf5").unlink()
    third = scan_folder(root)
    assert len(third) == 99 and opened == [] and "day1/ep_050_glove.hdf5" not in {e.path for e in third}
    cached = json.loads(catalog_cache_path(root).read_text())
    assert len(cached["entries"]) == 99 and cached["folder"] == str(root.resolve())


def test_cache_per_file_and_damaged_cache(tmp_path: Path, tiny: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root = tmp_path / "few"
    for name in ("a_glove.hdf5", "b_glove.hdf5"):
        _copy(tiny, root / name)
    first = scan_folder(root)
    opened = _count_opens(monkeypatch)
    with h5py.File(root / "b_glove.hdf5", "r+") as f:
        f["dataset/observation/audio"].attrs["txt"] = "pour the water"
    second = scan_folder(root)
    assert [p.name for p in opened] == ["b_glove.hdf5"]
    assert second[0] == first[0] and second[1].task == "pour the water"
    catalog_cache_path(root).write_text("{ damaged")
    assert scan_folder(root) == second  # a damaged cache only costs a re-read
    with pytest.raises(NotADirectoryError):
        scan_folder(root / "a_glove.hdf5")


def test_resolve_inside(folder: Path) -> None:
    real = folder.resolve()
    assert resolve_inside(folder, "sub/b_glove.hdf5") == real / "sub" / "b_glove.hdf5"
    assert resolve_inside(folder, Path("sub") / "deeper") == real / "sub" / "deeper"
    assert resolve_inside(folder, "link_in.hdf5") == real / "a_glove.hdf5"
    assert resolve_inside(folder, "not/yet/there.hdf5") == real / "not" / "yet" / "there.hdf5"
    for escape, words in (
        ("../x_glove.hdf5", "'..'"),
        ("sub/../../x_glove.hdf5", "'..'"),
        ("sub/..", "'..'"),
        (str(real / "a_glove.hdf5"), "absolute"),
        ("/etc/passwd", "absolute"),
        ("link_out.hdf5", "outside"),
        ("a\x00b", "NUL"),
    ):
        with pytest.raises(PermissionError, match=words):
            resolve_inside(folder, escape)
    (folder / "sub" / "up").symlink_to("../..", target_is_directory=True)
    try:
        for escape in ("sub/up", "sub/up/etc", f"sub/up/{folder.name}_outside/x_glove.hdf5"):
            with pytest.raises(PermissionError, match="outside"):
                resolve_inside(folder, escape)
        assert resolve_inside(folder, f"sub/up/{folder.name}/a_glove.hdf5") == real / "a_glove.hdf5"  # back in
    finally:
        (folder / "sub" / "up").unlink()


def test_sample_entry_and_open_cost(sample: Path) -> None:
    """The bundled sample: what the browser shows, and what opening costs (no video decoded)."""
    root = sample.parent
    st = sample.stat()
    describe_file(root, sample.name, size=st.st_size, mtime_ns=st.st_mtime_ns)  # warm the page cache
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        entry = describe_file(root, sample.name, size=st.st_size, mtime_ns=st.st_mtime_ns)
        times.append(time.perf_counter() - t0)
    print(f"\ncatalog: describing the sample ({st.st_size / 1e6:.1f} MB) takes {min(times) * 1e3:.0f} ms")
    with open_episode(sample) as ep:
        assert entry.ok and entry.kind == "DF-2" and entry.frames == ep.n_frames
        assert entry.task == ep.instruction != "" and entry.task_name == "倒水"
        assert entry.objects == tuple(o.name for o in ep.objects) and len(entry.objects) >= 1
        assert entry.hands == ("left", "right") and entry.cameras == len(ep.layout.cameras) >= 2
        assert entry.streams == len(ep.cameras) and entry.anomalies == len(episode_anomalies(ep)) >= 2
    assert min(times) < 1.0
