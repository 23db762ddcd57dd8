"""Test-session settings: a private cache (video indexes, proxies, bundled sample) and headless MuJoCo."""

from __future__ import annotations

import fcntl
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

# Set before anything imports mujoco or asks for a cache folder: tests never touch the user's cache.
os.environ["ROBOPAINT_CACHE"] = tempfile.mkdtemp(prefix="robopaint_test_cache_")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ["ROBOPAINT_CONFIG"] = tempfile.mkdtemp(prefix="robopaint_test_config_")

SAMPLE_NAME = "episode_000000_000000_R3_S01_glove.hdf5"
#: processes rendering a sample's streams: the generating worker has the machine to itself while the other xdist
#: workers wait for the same sample (CI: 2 cores, 2 workers); the content does not depend on it
RENDER_PROCESSES = 2


def made_once(tmp_path_factory: pytest.TempPathFactory, name: str, filename: str,
              make: Callable[[Path], Path]) -> Path:  # fmt: skip
    """The file ``make(path)`` writes at ``path``, as a file of this process's own folder ``name``. Under xdist it
    is made once per run, not once per worker: the first worker to ask makes it in the run's shared temporary
    folder (under a lock, the others wait for it), and each worker takes its own copy of those bytes, so a test
    writing beside it (a sidecar, a review state) touches its worker's folder only."""
    mine = tmp_path_factory.mktemp(name) / filename
    if os.environ.get("PYTEST_XDIST_WORKER") is None:
        return make(mine)
    # every worker's basetemp is in that folder; the run's id keeps a --basetemp reused across runs from handing
    # this run a file an older one made
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID", "run")
    shared = tmp_path_factory.getbasetemp().parent / f"shared_{name}_{run}"
    shared.mkdir(exist_ok=True)
    with open(shared / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes, also if the worker dies
        if not (shared / filename).exists():  # the makers rename a finished file into place
            make(shared / filename)
    shutil.copyfile(shared / filename, mine)
    return mine


def generated_once(tmp_path_factory: pytest.TempPathFactory, name: str, **options: Any) -> Path:
    """The sample episode ``options`` describe (:class:`SampleOptions` fields), made once per run
    (:func:`made_once`)."""
    from robopaint_studio.sample.generate import SampleOptions, generate_sample

    def make(path: Path) -> Path:
        return generate_sample(path, SampleOptions(**options, workers=RENDER_PROCESSES))

    return made_once(tmp_path_factory, name, SAMPLE_NAME, make)


@pytest.fixture(scope="session")
def sample(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The default sample episode (seed 0, as bundled), generated once per test run."""
    return generated_once(tmp_path_factory, "sample", seed=0)


@pytest.fixture(scope="module")
def episode(sample):
    """The sample, open (one per test module: a test may change its extrinsics convention)."""
    from robopaint_studio.episode import open_episode

    with open_episode(sample) as ep:
        yield ep


@pytest.fixture(scope="module")
def models(episode):
    """The overlay models (glove, DexH13, correspondences, object meshes) of :func:`episode`."""
    from robopaint_studio.overlay.overlay_models import OverlayModels

    return OverlayModels.for_episode(episode)


@pytest.fixture(scope="session")
def short_sample(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 1.5 s sample episode (seed 0, 45 frames), generated once per test run: for tests that run many
    episodes."""
    return generated_once(tmp_path_factory, "short_sample", seed=0, duration_s=1.5)


@pytest.fixture(scope="session")
def room_splat(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The sample's room (seed 0) as a splat in its own frame (``.ply``), made once per test run (~1-2 min)."""
    from robopaint_studio.sample.room_splat import write_room_splat

    return made_once(tmp_path_factory, "room_splat", "room.ply", lambda path: write_room_splat(path, seed=0))


@pytest.fixture(scope="session")
def sample_plates(sample) -> dict:
    """Each camera of the sample: (its calibrated Camera, its clean plate at the calibration size), by name."""
    from robopaint_studio.episode import open_episode
    from robopaint_studio.render.background import clean_plate

    with open_episode(sample) as ep:
        return {c.name: (c.camera(), clean_plate(ep, c.name, max_width=None)) for c in ep.cameras}
