"""Test-session settings: a private cache (video indexes, proxies, bundled sample) and headless MuJoCo."""

from __future__ import annotations

import os
import tempfile

# Set before anything imports mujoco or asks for a cache folder: tests never touch the user's cache.
os.environ["ROBOPAINT_CACHE"] = tempfile.mkdtemp(prefix="robopaint_test_cache_")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ["ROBOPAINT_CONFIG"] = tempfile.mkdtemp(prefix="robopaint_test_config_")
