"""Real shards for the pack tests: small LeRobot datasets written by LeRobotWriter (real H.264 MP4s), each
episode deterministic from its seed (frames, state, task), so a test can tell every episode from every other."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np

from robopaint_studio.export import EpisodeData, HandArrays, LeRobotWriter

FPS = 30.0
H, W = 32, 48
VIEWS = ("front", "wrist")
TASKS = ("pour the cup", "open the drawer", "wipe the table")


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of a shard: ``seed`` decides its content, ``n`` its frames."""

    seed: int
    n: int


def frames(seed: int, n: int, view: int) -> Iterator[np.ndarray]:
    yy, xx = np.mgrid[0:H, 0:W]
    for i in range(n):
        f = np.zeros((H, W, 3), np.uint8)
        f[..., 0] = (xx * 5 + i * 7 + seed * 40) % 256
        f[..., 1] = (yy * 7 + view * 90 + seed * 3) % 256
        f[..., 2] = (i * 11 + seed * 13) % 256
        yield f


def episode(spec: EpisodeSpec) -> EpisodeData:
    rng = np.random.default_rng(spec.seed)
    T = np.tile(np.eye(4), (spec.n, 1, 1))
    T[:, :3, 3] = rng.normal(0, 0.3, (spec.n, 3))
    hands = {"right": HandArrays(T_world_wrist=T, q=rng.uniform(-1, 1, (spec.n, 16)))}
    return EpisodeData(task=TASKS[spec.seed % len(TASKS)], fps=FPS, hands=hands,
                       images={v: frames(spec.seed, spec.n, i) for i, v in enumerate(VIEWS)})


def source(seed: int) -> str:
    return f"/recordings/ep{seed:03d}.hdf5"


def write_shard(root: Path, specs: Sequence[EpisodeSpec], version: str = "v3.0", **writer_kw: object) -> Path:
    """A shard at ``root`` holding ``specs`` in order."""
    w = LeRobotWriter(root, fps=FPS, codebase_version=version, **writer_kw)  # type: ignore[arg-type]
    for spec in specs:
        w.add_episode(episode(spec), source=source(spec.seed), params_hash="p1")
    return root


def decode(path: Path) -> list[tuple[float, np.ndarray]]:
    """Every frame of an MP4: (presentation time s, RGB pixels)."""
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        assert s.time_base is not None
        return [(float(f.pts * s.time_base), f.to_ndarray(format="rgb24")) for f in c.decode(s)]


def tree(root: Path, tops: Sequence[str]) -> dict[str, bytes]:
    """The bytes of every file under ``root/top`` for each of ``tops``, by relative path."""
    return {p.relative_to(root).as_posix(): p.read_bytes()
            for top in tops for p in sorted((root / top).rglob("*")) if p.is_file()}
