"""The batch manifest ``OUT/.batch/manifest.json``: outcomes kept across a re-open, only finished ones count as
done, written atomically (at the first episode, then at most once a second, and when saved); a batch with other
settings, or a file that is not a manifest, is refused."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robopaint_studio.batch import BatchManifest, BatchManifestError, EpisodeOutcome

SETTINGS = {"steps": ["export"], "size": 32}


def test_outcomes_survive_a_reopen_and_only_done_ones_count(tmp_path: Path) -> None:
    manifest = BatchManifest.open(tmp_path, SETTINGS)
    assert manifest.episodes == {} and not manifest.path.exists()
    manifest.record(EpisodeOutcome(episode="a.hdf5", status="done", seconds=1.5, frames=45, shard="a-0123"))
    manifest.record(EpisodeOutcome(episode="b.hdf5", status="failed", error="b.hdf5: broken"))
    # written at the first episode, then at most once a second: b is not in the file yet
    assert list(BatchManifest.open(tmp_path, SETTINGS).episodes) == ["a.hdf5"]
    manifest.save()
    assert [p.name for p in manifest.path.parent.iterdir()] == ["manifest.json"]  # no temporary left
    again = BatchManifest.open(tmp_path, dict(SETTINGS))
    done = again.done("a.hdf5")
    assert done is not None and done.frames == 45 and done.shard == "a-0123" and done.seconds == 1.5
    assert again.done("b.hdf5") is None and again.episodes["b.hdf5"].error == "b.hdf5: broken"
    assert again.done("c.hdf5") is None


def test_another_batch_or_a_broken_file_is_refused(tmp_path: Path) -> None:
    BatchManifest.open(tmp_path, SETTINGS).record(EpisodeOutcome(episode="a.hdf5", status="done"))
    with pytest.raises(BatchManifestError, match="other settings.*use another -o OUT"):
        BatchManifest.open(tmp_path, {**SETTINGS, "size": 64})
    path = tmp_path / ".batch" / "manifest.json"
    path.write_text(json.dumps({"episodes": {}}))
    with pytest.raises(BatchManifestError, match=f"{path}: not a batch manifest"):
        BatchManifest.open(tmp_path, SETTINGS)
