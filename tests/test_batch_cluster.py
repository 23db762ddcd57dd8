"""Ray for a batch on two simulated nodes (``ray.cluster_utils.Cluster``, one CPU each, on this machine): the
batch sees both, its episodes run on both, the check step's results land in the review store (written by the
driver only) and the DF-2R files in ``OUT/df2r``; what a task asks for grows with its episode."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import h5py
import pytest
import ray
from ray.cluster_utils import Cluster

from robopaint_studio.batch import run_batch, task_resources
from robopaint_studio.batch.cluster import connect
from robopaint_studio.review.store import ReviewStore
from tests.batch_folder import episode_name, make_folder

NAMES = [episode_name(i) for i in range(2)]


@pytest.fixture(scope="module")
def two_nodes() -> Iterator[Cluster]:
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    ray.init(address=cluster.address, log_to_driver=False)
    yield cluster
    ray.shutdown()
    cluster.shutdown()


def test_the_batch_sees_both_nodes(two_nodes: Cluster) -> None:
    with connect(address=None, workers=None, dashboard=False) as found:  # the Ray of this process, as it is
        assert (found.cpus, found.nodes, found.local) == (2, 2, False)
    assert ray.is_initialized()  # not stopped: this batch did not start it


def test_episodes_run_on_both_nodes_checked_and_retargeted(two_nodes: Cluster, short_sample: Path,
                                                           tmp_path: Path) -> None:  # fmt: skip
    folder = make_folder(short_sample, tmp_path / "episodes", NAMES)
    out = tmp_path / "out"
    report = run_batch(path=folder, out=out, steps=("check", "retarget"), size=32)
    assert report.failed == [] and report.cluster["nodes"] == 2 and report.lerobot is None
    assert len({o.node for o in report.episodes.values()}) == 2  # one task per node (one CPU each)
    with ReviewStore.open(folder) as store:
        for name in NAMES:
            record = store.check(name)
            assert record is not None and record.error is None and record.params_hash
            assert report.episodes[name].check is not None
            assert report.episodes[name].check.params_hash == record.params_hash
    for name in NAMES:
        df2r = out / "df2r" / name.replace("_glove.hdf5", "_dh13.hdf5")
        assert report.episodes[name].df2r == f"df2r/{df2r.name}"
        with h5py.File(df2r) as f:
            assert f["dataset"].attrs["retarget_params_hash"]


def test_task_resources_grow_with_the_episode() -> None:
    small = task_resources(frames=45, views=1, size=32)
    assert small["num_cpus"] == 1 and small["memory"] > 0
    assert task_resources(frames=900, views=1, size=32)["memory"] > small["memory"]
    assert task_resources(frames=45, views=3, size=224)["memory"] > small["memory"]
