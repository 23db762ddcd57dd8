"""``robopaint-studio render``: the sample painted into two views (a camera and a virtual view of the
sidecar), written as an MP4 that decodes to the expected frames; bad views and outputs are usage errors."""

from __future__ import annotations

import shutil
from pathlib import Path

import av
import numpy as np


def test_render_writes_an_mp4_of_the_episode(sample: Path, tmp_path: Path) -> None:
    from robopaint_studio.cli import main
    from robopaint_studio.episode import open_episode
    from robopaint_studio.review.sidecar import EpisodeSidecar

    episode = tmp_path / sample.name
    shutil.copy(sample, episode)
    with open_episode(episode) as ep:
        view = ep.camera("RGB_Camera0").camera()
    T = view.T_world_cam.copy()
    T[:3, 3] += T[:3, :3] @ np.array([0.1, 0.0, 0.0])
    sidecar = EpisodeSidecar.load(episode)
    sidecar.add_view("side", T_world_cam=T, K=view.K, width=view.width, height=view.height, created_by="test")
    sidecar.save()
    out = tmp_path / "painted.mp4"
    args = ["render", str(episode), "--view", "RGB_Camera0", "--view", "side", "-o", str(out), "--frames", "20:50"]
    assert main(args) == 0
    with av.open(str(out)) as container:
        stream = container.streams.video[0]
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
    assert len(frames) == 30 and stream.codec_context.name == "h264"
    assert frames[0].shape[1] == 2 * view.width  # the two tiles side by side
    assert frames[0].std() > 5.0
    # usage errors: unknown view, not an .mp4; nothing written
    assert main(["render", str(episode), "--view", "nope", "-o", str(tmp_path / "x.mp4")]) == 2
    assert main(["render", str(episode), "--view", "RGB_Camera0", "-o", str(tmp_path / "x.avi")]) == 2
    assert not (tmp_path / "x.mp4").exists() and not (tmp_path / "x.avi").exists()


def test_background_swap_and_object_colour(sample: Path, tmp_path: Path) -> None:
    import cv2

    from robopaint_studio.cli import main

    plate = np.zeros((120, 160, 3), np.uint8)
    plate[:] = (0, 200, 0)  # BGR green: "another scene"
    cv2.imwrite(str(tmp_path / "plate.png"), plate)
    out = tmp_path / "swapped.mp4"
    args = ["render", str(sample), "--view", "RGB_Camera0", "-o", str(out), "--frames", "60:64",
            "--background", str(tmp_path / "plate.png"), "--object-color", "bottle=0,0,1"]  # fmt: skip
    assert main(args) == 0
    with av.open(str(out)) as container:
        frame = next(container.decode(video=0)).to_ndarray(format="rgb24").astype(int)
    green = (frame[..., 1] > 150) & (frame[..., 0] < 60) & (frame[..., 2] < 60)
    assert green.mean() > 0.4  # the swapped background fills what the robot and objects leave
    blue = (frame[..., 2] > 120) & (frame[..., 0] < 80) & (frame[..., 1] < 80)
    assert blue.sum() > 20  # the recoloured bottle
    assert main(["render", str(sample), "--view", "RGB_Camera0", "-o", str(tmp_path / "y.mp4"),
                 "--object-color", "bottle=2,0,0"]) == 2  # fmt: skip


def test_bad_requests_are_refused_before_the_work(sample: Path, tmp_path: Path, capsys) -> None:
    """Frames outside the episode, an output that is a folder, a corrupt video: one line each, before the
    retargeting starts (no progress printed), nothing written."""
    import h5py

    from robopaint_studio.cli import main

    broken = tmp_path / sample.name
    shutil.copy(sample, broken)
    with h5py.File(broken, "r+") as f:
        data = f["dataset/observation/image/RGB_Camera0/data"]
        payload = data[...]
        payload[:] = 7  # no keyframe left
        data[...] = payload
    out = tmp_path / "x.mp4"
    cases = [
        ([str(sample), "--frames", "500:600"], "selects no frame"),
        ([str(sample), "--frames", "10:5"], "START < STOP"),
        ([str(broken)], "RGB_Camera0/data: unrecognised video payload"),
    ]
    for args, why in cases:
        assert main(["render", *args, "--view", "RGB_Camera0", "-o", str(out)]) == 2, args
        err = capsys.readouterr().err
        assert why in err and "Traceback" not in err and "retargeting" not in err, err
    (tmp_path / "folder.mp4").mkdir()
    assert main(["render", str(sample), "--view", "RGB_Camera0", "-o", str(tmp_path / "folder.mp4")]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert not out.exists()


def test_render_over_the_room_splat(short_sample: Path, tmp_path: Path) -> None:
    """``--background splat``: a virtual view painted over the room's splat scene found beside the episode (a
    wall behind everything, filling the view), frame by frame; without a scene it is refused before any work."""
    import cv2

    from robopaint_studio.cli import main
    from robopaint_studio.episode import open_episode
    from robopaint_studio.render.splat_plate import SplatPlates
    from robopaint_studio.review.sidecar import EpisodeSidecar
    from tests.splat_rooms import facing_wall, save_room

    episode = tmp_path / "room" / short_sample.name
    episode.parent.mkdir()
    shutil.copy(short_sample, episode)
    with open_episode(episode) as ep:
        camera = ep.camera("RGB_Camera0").camera().scaled(160)
    sidecar = EpisodeSidecar.load(episode)
    view = sidecar.add_view("room", T_world_cam=camera.T_world_cam, K=camera.K, width=camera.width,
                            height=camera.height, created_by="test").camera  # fmt: skip
    sidecar.save()
    out = tmp_path / "splat.mp4"
    args = ["render", str(episode), "--view", "room", "-o", str(out), "--frames", "0:3", "--background", "splat"]
    assert main(args) == 2 and not out.exists()  # no splat scene yet: a usage error, nothing written
    scene = save_room(episode.parent, facing_wall(view, distance=4.0))
    assert main(args) == 0
    with av.open(str(out)) as container:
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(frames) == 3
    plate = SplatPlates(scene).plate(view.scaled(640))
    height, width = frames[0].shape[:2]
    expected = cv2.resize(plate.rgb, (width, height), interpolation=cv2.INTER_AREA).astype(int)
    # the wall everywhere the robot and the objects are not (H.264 changes a few levels)
    close = np.abs(frames[0].astype(int) - expected).max(axis=2) < 24
    assert close.mean() > 0.6, close.mean()
