"""Test-session settings: a private cache (video indexes, proxies, bundled sample) and headless MuJoCo."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

# Set before anything imports mujoco or asks for a cache folder: tests never touch the user's cache.
os.environ["ROBOPAINT_CACHE"] = tempfile.mkdtemp(prefix="robopaint_test_cache_")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ["ROBOPAINT_CONFIG"] = tempfile.mkdtemp(prefix="robopaint_test_config_")


@pytest.fixture(scope="session")
def sample(tmp_path_factory) -> Path:
    """The default sample episode (seed 0, as bundled), generated once per test session."""
    from robopaint_studio.sample.generate import SampleOptions, generate_sample

    return generate_sample(tmp_path_factory.mktemp("sample") / "episode_000000_000000_R3_S01_glove.hdf5",
                           SampleOptions(seed=0))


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
def short_sample(tmp_path_factory) -> Path:
    """A 1.5 s sample episode (seed 0), generated once per test session: for tests that run many episodes."""
    from robopaint_studio.sample.generate import SampleOptions, generate_sample

    return generate_sample(tmp_path_factory.mktemp("short_sample") / "episode_000000_000000_R3_S01_glove.hdf5",
                           SampleOptions(seed=0, duration_s=1.5))


@pytest.fixture(scope="session")
def room_splat(tmp_path_factory) -> Path:
    """The sample's room (seed 0) as a splat in its own frame (``.ply``), made once per test session (~1-2 min)."""
    from robopaint_studio.sample.room_splat import write_room_splat

    return write_room_splat(tmp_path_factory.mktemp("room_splat") / "room.ply", seed=0)


@pytest.fixture(scope="session")
def sample_plates(sample) -> dict:
    """Each camera of the sample: (its calibrated Camera, its clean plate at the calibration size), by name."""
    from robopaint_studio.episode import open_episode
    from robopaint_studio.render.background import clean_plate

    with open_episode(sample) as ep:
        return {c.name: (c.camera(), clean_plate(ep, c.name, max_width=None)) for c in ep.cameras}
