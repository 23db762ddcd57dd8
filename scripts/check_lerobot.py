#!/usr/bin/env python3
"""Load a local LeRobot dataset with the real ``lerobot`` package and check it.

Usage::

    python scripts/check_lerobot.py DATASET [--episodes N] [--samples K]
                                            [--video-backend pyav] [--repo-id NAME]

This script runs in its own environment that has the ``lerobot`` package
installed (see README, "Checking an export with LeRobot"), NOT in the
robopaint_studio environment: it never imports robopaint_studio.

It loads DATASET (a folder holding ``meta/info.json``) offline
(``HF_HUB_OFFLINE=1``, nothing is fetched from the Hub), prints the dataset's
metadata (codebase version, fps, features, totals), then reads K samples
spread over N episodes (first and last frame of each chosen episode
included), decoding video frames with the given backend, and checks each
sample against ``meta.features`` (keys, shapes, dtypes), plus the
episode/frame/index/timestamp bookkeeping.  Exit status: 0 when every check
passes, 1 when a check fails, 2 when the dataset cannot be loaded at all.

Which codebase versions can be read depends on the installed lerobot:
lerobot 0.4.x reads v3.0 only, lerobot 0.3.x reads v2.1 (and v2.0) only.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import traceback
from pathlib import Path
from typing import NoReturn

# Must be set before huggingface_hub / datasets / lerobot are imported.
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("HF_HUB_DISABLE_TELEMETRY", "1")

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_LOAD_FAILED = 2


class CheckFailed(Exception):
    pass


def _die(code: int, msg: str) -> NoReturn:
    print(f"FAIL: {msg}", file=sys.stderr)
    sys.exit(code)


def _import_lerobot():
    """Import LeRobotDataset from whichever layout the installed lerobot uses."""
    try:
        from lerobot.datasets import lerobot_dataset as mod  # lerobot >= 0.3
    except ImportError:
        try:
            from lerobot.common.datasets import lerobot_dataset as mod  # lerobot < 0.3
        except ImportError as exc:
            _die(EXIT_LOAD_FAILED, f"cannot import lerobot ({exc}); run this in the lerobot environment")
    return mod


def _lerobot_version() -> str:
    try:
        from importlib.metadata import version

        return version("lerobot")
    except Exception:  # pragma: no cover
        return "unknown"


def _major_minor(v: str) -> tuple[int, int]:
    v = v.lstrip("v")
    parts = v.split(".")
    return int(parts[0]), int(parts[1]) if len(parts) > 1 else 0


def _episode_ranges(ds, total_episodes: int) -> list[tuple[int, int, int]]:
    """(episode_index, from, to) for every episode, from whichever API the version has."""
    ranges = []
    eps = getattr(ds.meta, "episodes", None)
    # lerobot 0.4 (v3.0): meta.episodes is a datasets.Dataset with dataset_from/to_index
    if eps is not None and hasattr(eps, "column_names") and "dataset_from_index" in eps.column_names:
        for row in eps:
            ranges.append((int(row["episode_index"]), int(row["dataset_from_index"]), int(row["dataset_to_index"])))
        return ranges
    # lerobot 0.3 (v2.1): episode_data_index {"from": tensor, "to": tensor}, in episode order
    edi = getattr(ds, "episode_data_index", None)
    if edi is not None:
        ep_ids = sorted(eps.keys()) if isinstance(eps, dict) else list(range(len(edi["from"])))
        for i, ep in enumerate(ep_ids):
            ranges.append((int(ep), int(edi["from"][i]), int(edi["to"][i])))
        return ranges
    # fallback: scan the episode_index column
    col = [int(x) for x in ds.hf_dataset["episode_index"]]
    start = 0
    for i in range(1, len(col) + 1):
        if i == len(col) or col[i] != col[start]:
            ranges.append((col[start], start, i))
            start = i
    return ranges


def _pick_indices(ranges, n_episodes: int, n_samples: int) -> list[tuple[int, int, int]]:
    """(episode, global_index, from) triples: K samples spread over N episodes spread over the dataset."""
    if not ranges:
        return []
    n_episodes = max(1, min(n_episodes, len(ranges)))
    if n_episodes == 1:
        chosen = [ranges[0]]
    else:
        step = (len(ranges) - 1) / (n_episodes - 1)
        chosen = [ranges[round(i * step)] for i in range(n_episodes)]
        chosen = list(dict.fromkeys(chosen))
    per_ep = max(2, -(-n_samples // len(chosen)))  # ceil, at least first+last
    picks: list[tuple[int, int, int]] = []
    for ep, lo, hi in chosen:
        length = hi - lo
        if length <= 0:
            continue
        k = min(per_ep, length)
        offs = [0] if k == 1 else sorted({round(j * (length - 1) / (k - 1)) for j in range(k)})
        picks.extend((ep, lo + o, lo) for o in offs)
    return picks


def _torch_dtype_name(t) -> str:
    return str(t.dtype).replace("torch.", "")


def _check_sample(item: dict, idx: int, ep: int, ep_from: int, features: dict, fps: float, tol_s: float) -> list[str]:
    import torch

    errs: list[str] = []
    for key, ft in features.items():
        if key not in item:
            errs.append(f"[{idx}] feature {key!r} missing from sample (sample keys: {sorted(item)})")
            continue
        val = item[key]
        dtype = ft["dtype"]
        shape = tuple(ft["shape"])
        if dtype in ("video", "image"):
            if not isinstance(val, torch.Tensor):
                errs.append(f"[{idx}] {key}: expected a tensor, got {type(val).__name__}")
                continue
            names = ft.get("names") or ["height", "width", "channels"]
            if len(shape) != 3:
                errs.append(f"[{idx}] {key}: features shape {shape} is not 3-D")
                continue
            dims = dict(zip(names, shape, strict=False))
            try:
                want = (dims["channels"], dims["height"], dims["width"])
            except KeyError:
                errs.append(f"[{idx}] {key}: names {names} must be height/width/channels")
                continue
            if tuple(val.shape) != want:
                errs.append(f"[{idx}] {key}: decoded shape {tuple(val.shape)} != (C,H,W) {want} from features {shape}")
            if val.dtype != torch.float32:
                errs.append(f"[{idx}] {key}: decoded dtype {val.dtype}, expected float32")
            elif val.numel() and (float(val.min()) < 0.0 or float(val.max()) > 1.0 or torch.isnan(val).any()):
                errs.append(f"[{idx}] {key}: values outside [0,1] or NaN")
        elif dtype == "string":
            if not isinstance(val, str):
                errs.append(f"[{idx}] {key}: expected str, got {type(val).__name__}")
        else:
            if not isinstance(val, torch.Tensor):
                errs.append(f"[{idx}] {key}: expected a tensor, got {type(val).__name__}")
                continue
            got = tuple(val.shape)
            ok_shape = got == shape or (shape == (1,) and got in ((), (1,)))
            if not ok_shape:
                errs.append(f"[{idx}] {key}: shape {got} != features shape {shape}")
            if _torch_dtype_name(val) != dtype:
                errs.append(f"[{idx}] {key}: dtype {_torch_dtype_name(val)} != features dtype {dtype!r}")
            if val.is_floating_point() and torch.isnan(val).any():
                errs.append(f"[{idx}] {key}: contains NaN")

    # bookkeeping columns
    def scalar(k):
        v = item.get(k)
        return None if v is None else (v.item() if hasattr(v, "item") else v)

    if scalar("index") != idx:
        errs.append(f"[{idx}] index column is {scalar('index')}, expected {idx}")
    if scalar("episode_index") != ep:
        errs.append(f"[{idx}] episode_index is {scalar('episode_index')}, expected {ep}")
    fi = scalar("frame_index")
    if fi != idx - ep_from:
        errs.append(f"[{idx}] frame_index is {fi}, expected {idx - ep_from} (index - episode start)")
    ts = scalar("timestamp")
    if ts is not None and fi is not None and abs(ts - fi / fps) > tol_s:
        errs.append(f"[{idx}] timestamp {ts} != frame_index/fps = {fi / fps} (tolerance {tol_s})")
    if "task" in item and not isinstance(item["task"], str):
        errs.append(f"[{idx}] task is {type(item['task']).__name__}, expected str")
    return errs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset", type=Path, help="local LeRobot dataset folder (holds meta/info.json)")
    ap.add_argument("--episodes", type=int, default=3, help="number of episodes to sample from (default 3)")
    ap.add_argument("--samples", type=int, default=6, help="total number of samples to read (default 6)")
    ap.add_argument("--video-backend", default="pyav", help="lerobot video backend: pyav (default) or torchcodec")
    ap.add_argument("--repo-id", default="local/robopaint_check", help="repo_id passed to lerobot (any name)")
    ap.add_argument(
        "--tolerance-s", type=float, default=1e-4, help="timestamp tolerance, as lerobot's default (1e-4 s)"
    )
    ap.add_argument("-v", "--verbose", action="store_true", help="show lerobot's logging")
    args = ap.parse_args(argv)

    logging.basicConfig(level=logging.INFO if args.verbose else logging.ERROR)
    root = args.dataset.resolve()
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        _die(EXIT_LOAD_FAILED, f"{info_path} not found: DATASET must be a LeRobot dataset folder")
    try:
        raw_info = json.loads(info_path.read_text())
    except Exception as exc:
        _die(EXIT_LOAD_FAILED, f"{info_path} is not valid JSON: {exc}")
    ds_version = str(raw_info.get("codebase_version", "?"))

    mod = _import_lerobot()
    lr_codebase = str(getattr(mod, "CODEBASE_VERSION", "?"))
    print(f"lerobot {_lerobot_version()} (reads codebase {lr_codebase}); dataset codebase_version {ds_version}")
    try:
        if _major_minor(ds_version)[0] != _major_minor(lr_codebase)[0] or (
            _major_minor(lr_codebase) >= (3, 0) > _major_minor(ds_version)
        ):
            _die(
                EXIT_LOAD_FAILED,
                f"dataset is {ds_version} but this lerobot reads {lr_codebase}; "
                f"use the environment with the matching lerobot (0.4.x for v3.0, 0.3.x for v2.1)",
            )
    except ValueError:
        _die(EXIT_LOAD_FAILED, f"bad codebase_version {ds_version!r} in info.json")

    import torch

    # Files lerobot needs, checked up front: a missing one would make lerobot try the Hub (and fail offline).
    if _major_minor(ds_version) >= (3, 0):
        need = ["meta/tasks.parquet"]
        if not sorted((root / "meta" / "episodes").glob("chunk-*/file-*.parquet")):
            need.append("meta/episodes/chunk-*/file-*.parquet")
    else:
        need = ["meta/tasks.jsonl", "meta/episodes.jsonl"]
        need.append("meta/episodes_stats.jsonl" if _major_minor(ds_version) >= (2, 1) else "meta/stats.json")
    missing = [f for f in need if "*" in f or not (root / f).is_file()]
    if missing:
        _die(EXIT_LOAD_FAILED, f"{ds_version} dataset lacks {missing}")
    try:
        meta0 = mod.LeRobotDatasetMetadata(args.repo_id, root=root)
    except Exception as exc:
        traceback.print_exc()
        _die(EXIT_LOAD_FAILED, f"LeRobotDatasetMetadata(root={str(root)!r}) failed: {type(exc).__name__}: {exc}")
    eps = meta0.episodes
    ep_ids = sorted(eps.keys()) if isinstance(eps, dict) else [int(e) for e in eps["episode_index"]]
    missing = set()
    for ep in ep_ids:
        try:
            missing.update(str(p) for p in [meta0.get_data_file_path(ep)] if not (root / p).is_file())
            for vk in meta0.video_keys:
                p = meta0.get_video_file_path(ep, vk)
                if not (root / p).is_file():
                    missing.add(str(p))
        except Exception as exc:
            _die(EXIT_LOAD_FAILED, f"episode {ep}: cannot resolve its files: {type(exc).__name__}: {exc}")
    if missing:
        _die(
            EXIT_LOAD_FAILED,
            f"files referenced by the metadata are missing: {sorted(missing)[:10]}"
            f"{' ...' if len(missing) > 10 else ''}",
        )
    if len(ep_ids) != meta0.total_episodes or ep_ids != list(range(len(ep_ids))):
        print(f"WARNING: episode indices {ep_ids[:10]}... are not 0..{meta0.total_episodes - 1}")

    try:
        ds = mod.LeRobotDataset(
            repo_id=args.repo_id, root=root, video_backend=args.video_backend, tolerance_s=args.tolerance_s
        )
    except Exception as exc:
        traceback.print_exc()
        _die(EXIT_LOAD_FAILED, f"LeRobotDataset(root={str(root)!r}) failed: {type(exc).__name__}: {exc}")

    meta = ds.meta
    features = meta.features
    fps = meta.fps
    print(f"root: {root}")
    print(f"fps: {fps}  robot_type: {meta.robot_type}")
    print(f"total_episodes: {meta.total_episodes}  total_frames: {meta.total_frames}  total_tasks: {meta.total_tasks}")
    print(f"len(dataset): {len(ds)}  num_episodes: {ds.num_episodes}")
    print(f"video_keys: {meta.video_keys}  image_keys: {meta.image_keys}  backend: {ds.video_backend}")
    print("features:")
    for k, ft in features.items():
        extra = ""
        if ft.get("info"):
            vi = ft["info"]
            extra = "  " + " ".join(f"{a}={vi[a]}" for a in ("video.codec", "video.pix_fmt", "video.fps") if a in vi)
        print(f"  {k}: dtype={ft['dtype']} shape={tuple(ft['shape'])} names={ft.get('names')}{extra}")
    try:
        tasks = (
            list(meta.tasks.index)
            if hasattr(meta.tasks, "index") and not isinstance(meta.tasks, dict)
            else list(meta.tasks.values())
        )
    except Exception:
        tasks = meta.tasks
    print(f"tasks: {tasks[:5]}{' ...' if len(tasks) > 5 else ''}")

    errors: list[str] = []
    warnings_: list[str] = []

    if len(ds) != meta.total_frames:
        errors.append(f"len(dataset) {len(ds)} != info.total_frames {meta.total_frames}")
    if ds.num_episodes != meta.total_episodes:
        errors.append(f"num_episodes {ds.num_episodes} != info.total_episodes {meta.total_episodes}")

    # stats
    stats = meta.stats
    if not stats:
        errors.append("meta/stats.json missing or empty (policies normalise with it)")
    else:
        print(f"stats keys: {sorted(stats)}")
        for k, ft in features.items():
            if ft["dtype"] == "string":
                continue
            s = stats.get(k)
            if s is None:
                msg = f"stats.json has no entry for feature {k!r}"
                (errors if (k == "action" or k.startswith("observation.")) else warnings_).append(msg)
                continue
            missing = [m for m in ("min", "max", "mean", "std") if m not in s]
            if missing:
                errors.append(f"stats[{k!r}] lacks {missing}")

    ranges = _episode_ranges(ds, meta.total_episodes)
    covered = sum(hi - lo for _, lo, hi in ranges)
    if covered != len(ds):
        errors.append(f"episode ranges cover {covered} frames, dataset has {len(ds)}")
    picks = _pick_indices(ranges, args.episodes, args.samples)
    if not picks:
        errors.append("no samples to read (empty dataset?)")
    print(f"reading {len(picks)} samples from episodes {sorted({p[0] for p in picks})}")

    for ep, idx, ep_from in picks:
        try:
            item = ds[idx]
        except Exception as exc:
            traceback.print_exc()
            errors.append(f"[{idx}] ds[{idx}] (episode {ep}) raised {type(exc).__name__}: {exc}")
            continue
        errs = _check_sample(item, idx, ep, ep_from, features, fps, args.tolerance_s)
        errors.extend(errs)
        shapes = {k: tuple(v.shape) for k, v in item.items() if isinstance(v, torch.Tensor) and v.ndim > 0}
        ts = item.get("timestamp")
        ts = float(ts) if ts is not None else None
        print(
            f"  sample {idx}: episode {ep} frame {idx - ep_from} t={ts} task={item.get('task')!r} "
            f"{'ok' if not errs else 'BAD'} shapes={shapes}"
        )

    # one batch through a DataLoader (what training does)
    if picks:
        try:
            sub = torch.utils.data.Subset(ds, [p[1] for p in picks[:2]])
            batch = next(iter(torch.utils.data.DataLoader(sub, batch_size=len(sub), num_workers=0)))
            print(f"DataLoader batch: { {k: tuple(v.shape) for k, v in batch.items() if hasattr(v, 'shape')} }")
        except Exception as exc:
            traceback.print_exc()
            errors.append(f"DataLoader collation failed: {type(exc).__name__}: {exc}")

    for w in warnings_:
        print(f"WARNING: {w}")
    if errors:
        for e in errors:
            print(f"ERROR: {e}", file=sys.stderr)
        print(f"FAIL: {len(errors)} check(s) failed", file=sys.stderr)
        return EXIT_CHECK_FAILED
    print(f"OK: {len(picks)} samples read and checked against meta.features")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
