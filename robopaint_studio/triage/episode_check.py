"""Check one episode: its anomalies, its retargeting with the preset of its objects, the arm's reach and the
physics replay, with the quality flags they give (:func:`check_episode`).

The episode is opened here (a worker process opens its own). Whatever goes wrong becomes the record's
``error`` (the whole message; a traceback for a failure that is no input error): one broken file never stops a
folder. An episode that cannot be simulated (no object with a mesh, no hand) is checked without physics, and
its ``notes`` say why.
"""

from __future__ import annotations

import resource
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..episode import open_episode
from ..episode.inspect import episode_anomalies
from ..errors import RobopaintError
from ..overlay.overlay_models import OverlayModels
from ..physics import PhysicsInputError, check_physics
from ..render.episode_video import replay_hand
from ..retarget import RetargetResult, resolve_params, retarget_episode
from ..retarget.pipeline import make_session
from ..review import EpisodeSidecar, StateDir
from .quality import quality_flags
from .records import EpisodeCheck, Number

__all__ = ["CheckOptions", "check_episode", "peak_rss_mb"]


@dataclass(frozen=True)
class CheckOptions:
    """How episodes are checked: ``check_video`` (also index every video payload for the anomalies, which reads
    all of them), ``arm`` (the arm the hand is replayed on for its reach: a name of
    :data:`~robopaint_studio.render.arms.ARMS` or a URDF path)."""

    check_video: bool = False
    arm: str = "ur5"


def peak_rss_mb() -> float:
    """This process's peak resident memory so far (MB)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 1024  # bytes on macOS, KiB on Linux


def _retarget_numbers(result: RetargetResult, side: str) -> dict[str, Number]:
    metrics = result.hands[side].metrics
    return {
        "retarget_side": side,
        "retarget_contact_error_mean_mm": metrics.contact_error_mean_mm,
        "retarget_tip_pos_mean_mm": metrics.tip_pos_mean_mm,
        "retarget_penetration_max_mm": metrics.penetration_max_mm,
        "retarget_contact_frames": metrics.contact_frames,
    }


def check_episode(path: str | Path, *, key: str, state: StateDir, options: CheckOptions = CheckOptions(),
                  status: str = "unreviewed") -> EpisodeCheck:  # fmt: skip
    """Check the episode at ``path`` (its store key ``key``, its review state in ``state``: the sidecar's robot
    base and camera convention are used) and return what was found; never raises for a bad episode."""
    t0, cpu0 = time.perf_counter(), time.process_time()
    path = Path(path)
    check = EpisodeCheck(episode=key, path=str(path), status=status)
    try:
        st = path.stat()
        check.file_size, check.file_mtime_ns = st.st_size, st.st_mtime_ns
        _check_open(path, state, options, check)
    except Exception as exc:  # a broken file is a row with its error, never the end of the folder
        message = str(exc) or type(exc).__name__
        if not isinstance(exc, RobopaintError | OSError):
            message = f"{type(exc).__name__}: {message}"
            check.traceback = traceback.format_exc()
        check.error = message if str(path.name) in message else f"{path}: {message}"
    check.seconds = time.perf_counter() - t0
    check.summary["check_seconds"] = check.seconds
    check.summary["check_cpu_seconds"] = time.process_time() - cpu0  # this process's CPU: the cost without waits
    check.summary["quality_flags"] = len(check.flags)
    check.worker_peak_rss_mb = peak_rss_mb()
    return check


def _check_open(path: Path, state: StateDir, options: CheckOptions, check: EpisodeCheck) -> None:
    sidecar = EpisodeSidecar.load(path, state=state)
    with open_episode(path) as episode:
        if sidecar.extrinsics_convention is not None:
            episode.set_extrinsics_convention(sidecar.extrinsics_convention)
        check.frames = episode.n_frames
        check.task = episode.instruction or episode.meta.get("task_name", "")
        check.objects = tuple(dict.fromkeys(o.name for o in episode.objects))
        anomalies = episode_anomalies(episode, check_video=options.check_video)
        check.anomalies = [str(a) for a in anomalies]
        summary: dict[str, Number] = {"frames": episode.n_frames, "duration_s": episode.duration_s,
                                      "anomalies": len(anomalies)}  # fmt: skip
        params, preset = resolve_params(list(check.objects))
        session = make_session(episode, None, None)  # its models serve the arm's scene too (loaded once)
        result = retarget_episode(episode, params=params, preset=preset, session=session)
        check.preset, check.params_hash = result.preset, result.params_hash
        check.notes += result.notes
        playback = replay_hand(episode, sidecar, result.hands, models=OverlayModels.for_session(episode, session),
                               arm=options.arm, colour_objects=False)  # reach only: nothing is painted  # fmt: skip
        arm = playback.arm
        summary.update({"arm_side": playback.scene.hand_side, "arm_unreachable_frames": int((~arm.reachable).sum()),
                        "arm_pos_err_max_mm": float(np.nanmax(arm.pos_err_m)) * 1000.0 if len(arm.pos_err_m)
                        else float("nan")})  # fmt: skip
        physics = None
        try:
            physics = check_physics(episode, result)
        except PhysicsInputError as exc:
            check.notes.append(f"physics not run: {exc}")
        side = physics.side if physics is not None else playback.scene.hand_side
        summary.update(_retarget_numbers(result, side))
        if physics is not None:
            summary.update(physics.summary())
            summary["physics_seconds"] = physics.seconds
            check.physics_hash = physics.params_hash
            check.notes += [f"physics: {n}" for n in physics.notes]
        check.summary = summary
        check.flags = quality_flags(
            episode, anomalies=anomalies, arm_reachable=arm.reachable, arm_pos_err_m=arm.pos_err_m,
            penetration_mm=None if physics is None else physics.penetration_mm,
            drop_frame=None if physics is None else physics.drop_frame,
            drop_reason="" if physics is None else f"the simulated object fell away: {physics.reason}",
        )  # fmt: skip
