"""Rerun logging: log the sample to an .rrd, read it back with Rerun's own reader and check its content."""

from __future__ import annotations

from collections import Counter, defaultdict
from pathlib import Path

import av
import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from robopaint_studio.episode import open_episode
from robopaint_studio.logging import LAYOUT_RBL, log_episode, log_image_frames, mp4_for_rerun
from robopaint_studio.logging import cameras as logging_cameras
from robopaint_studio.logging.hevc_poc import hevc_display_order
from robopaint_studio.logging.remux import RemuxError
from robopaint_studio.retarget import EpisodeSolution
from robopaint_studio.video.h5io import H5ByteReader


class Readback:
    """Non-static row counts, component names and timelines per entity of an .rrd's recording."""

    def __init__(self, path: Path) -> None:
        reader = RrdReader(path)
        self.recordings = reader.recordings()
        self.blueprints = reader.blueprints()
        self.rows: Counter[str] = Counter()
        self.components: dict[str, set[str]] = defaultdict(set)
        self.static: dict[str, set[str]] = defaultdict(set)
        self.timelines: set[str] = set()
        for ch in reader.stream():
            names = set(ch.to_record_batch().schema.names)
            if ch.is_static:
                self.static[ch.entity_path] |= names
                continue
            self.rows[ch.entity_path] += ch.num_rows
            self.components[ch.entity_path] |= names
            self.timelines |= set(ch.timeline_names)
        self.entities = set(self.rows) | set(self.static)


def _fake_solution(ep) -> dict[str, EpisodeSolution]:
    """A cheap stand-in for a solve: DexH13 at q = 0 on the glove wrists, two loss terms."""
    n = ep.n_frames
    out = {}
    for side, hand in ep.hands.items():
        T = hand.T_world_wrist()
        T = np.where(np.isfinite(T), T, np.eye(4))
        out[side] = EpisodeSolution(
            key=side, params_hash="test", q=np.zeros((n, 16)), T_world_wrist=T,
            losses={"keypoints": np.linspace(0, 1, n), "tactile": np.zeros(n)},
            iterations=np.full(n, 3), converged=np.ones(n, bool), n_solved=n,
        )  # fmt: skip
    return out


@pytest.fixture(scope="module")
def logged(sample, tmp_path_factory):
    out = tmp_path_factory.mktemp("rrd") / "sample.rrd"
    calls: list[tuple[int, int]] = []
    info: dict = {}
    with open_episode(sample) as ep:
        sol = _fake_solution(ep)
        result = log_episode(ep, out, solution=sol, progress=lambda d, t: calls.append((d, t)), stats=info)
        meta = {
            "n": ep.n_frames,
            "cams": [c.name for c in ep.cameras if c.has_video],
            "stream_frames": {c.name: c.video().num_frames for c in ep.cameras if c.has_video},
            "joints": {s: len(h.joint_names) for s, h in ep.hands.items()},
            "objects": [o.name for o in ep.objects],
            "links": {s: None for s in ep.hands},
        }
    return result, out, Readback(out), meta, calls, info["stats"]


def test_writes_rrd_atomically(logged):
    result, out, rb, meta, calls, _ = logged
    assert result == out and out.stat().st_size > 0
    assert not [p for p in out.parent.iterdir() if p.name != out.name], "temporary file left behind"
    assert rb.recordings and rb.recordings[0].application_id == "robopaint_studio"
    assert rb.blueprints, "the blueprint is stored in the .rrd"
    assert calls and calls[-1] == (meta["n"], meta["n"])


def test_timelines_and_series(logged):
    _, _, rb, meta, _, _ = logged
    assert {"frame", "time"} <= rb.timelines
    for side in meta["joints"]:
        joints = f"/series/glove/{side}/joints"
        assert rb.rows[joints] == meta["n"]
        assert "Scalars:scalars" in rb.components[joints]
        assert "SeriesLines:names" in rb.static[joints]
        assert rb.rows[f"/series/tactile/{side}"] == meta["n"]
        assert rb.rows[f"/series/retarget/{side}/losses"] == meta["n"]
        assert rb.rows[f"/series/retarget/{side}/metrics"] == meta["n"]


def test_cameras_have_pinhole_and_video(logged):
    _, _, rb, meta, _, stats = logged
    assert set(stats.video_assets) == set(meta["cams"]) and not stats.image_cameras
    for cam in meta["cams"]:
        ent = f"/world/cameras/{cam}"
        assert {"Pinhole:image_from_camera", "Pinhole:resolution", "Transform3D:mat3x3"} <= rb.static[ent]
        assert "AssetVideo:blob" in rb.static[ent + "/video"]
        assert "VideoFrameReference:timestamp" in rb.components[ent + "/video"]
        assert rb.rows[ent + "/video"] == meta["stream_frames"][cam]


def test_scene_entities(logged):
    _, _, rb, meta, _, _ = logged
    for side in meta["joints"]:
        links = [e for e in rb.entities if e.startswith(f"/world/glove/{side}/links/")]
        assert links and all(rb.rows[e] == meta["n"] for e in links)
        assert rb.rows[f"/world/glove/{side}/skeleton"] == meta["n"]
        pads = [e for e in rb.entities if e.startswith(f"/world/glove/{side}/pads/")]
        assert pads and all("Points3D:positions" in rb.static[e] for e in pads)
        assert all("Points3D:colors" in rb.components[e] for e in pads)
        assert [e for e in rb.entities if e.startswith(f"/world/dexh13/{side}/links/")]
    for name in meta["objects"]:
        assert "Asset3D:blob" in rb.static[f"/world/objects/{name}"]
        assert 0 < rb.rows[f"/world/objects/{name}"] <= meta["n"]
    cam = meta["cams"][0]
    assert rb.rows[f"/world/cameras/{cam}/overlay/glove_right/skeleton"] == meta["n"]


def test_remux_annexb_and_matroska(episode):
    kinds = {}
    for cam in episode.cameras:
        ds = cam.payload()
        mp4 = mp4_for_rerun(ds, fps=30)
        kinds[mp4.container] = cam
        assert mp4.remuxed and mp4.data[4:8] == b"ftyp"
        ts = rr.AssetVideo(contents=mp4.data, media_type="video/mp4").read_frame_timestamps_nanos()
        assert len(ts) == cam.video().num_frames and np.all(np.diff(ts) > 0)
    assert {"hevc", "matroska"} <= set(kinds), "the sample has Annex-B HEVC and Matroska payloads"
    for container in ("hevc", "matroska"):  # stream copy: the MP4 decodes to the very same pictures
        cam = kinds[container]
        mp4 = mp4_for_rerun(cam.payload(), fps=30)
        with av.open(H5ByteReader(mp4.data), format="mp4") as c:
            frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
        assert len(frames) == cam.video().num_frames
        for k in (0, 3, len(frames) - 1):
            np.testing.assert_array_equal(frames[k], cam.video().frame(k))


def test_hevc_display_order_matches_decoder(episode):
    cam = next(c for c in episode.cameras if c.video().container == "hevc")
    ds = cam.payload()
    with av.open(H5ByteReader(ds), format="hevc") as c:
        aus = [bytes(p) for p in c.demux(video=0) if p.size]
    ctx = av.CodecContext.create("hevc", "r")
    shown = []
    for i, au in enumerate([*aus, None]):
        pkt = None if au is None else av.Packet(au)
        if pkt is not None:
            pkt.pts = i
        shown += [f.pts for f in ctx.decode(pkt)]
    rank = hevc_display_order(aus)
    assert list(np.argsort(rank)) == shown
    assert np.any(rank != np.arange(len(rank))), "the sample's HEVC has B-frames (reordering)"


def test_jpeg_fallback_and_image_hook(sample, tmp_path, monkeypatch):
    def refuse(*_a, **_k):
        raise RemuxError("test: no remux")

    monkeypatch.setattr(logging_cameras, "mp4_for_rerun", refuse)
    out = tmp_path / "fallback.rrd"
    with open_episode(sample) as ep:
        cam = ep.cameras[0].name
        info: dict = {}
        log_episode(ep, out, cameras=[cam], overlays=False, taxels=False, image_max_width=160, stats=info)
        n = ep.n_frames
    assert info["stats"].image_cameras == [cam]
    rb = Readback(out)
    assert rb.rows[f"/world/cameras/{cam}/video"] == n
    assert "EncodedImage:blob" in rb.components[f"/world/cameras/{cam}/video"]

    out2 = tmp_path / "hook.rrd"
    rec = rr.RecordingStream("robopaint_studio", recording_id="hook")
    rec.save(out2)
    imgs = (np.full((8, 12, 3), i * 40, np.uint8) for i in range(5))
    assert log_image_frames(rec, "images/painted", imgs, frames=range(5), times_us=range(0, 5000, 1000)) == 5
    rec.flush()
    rec.disconnect()
    assert Readback(out2).rows["/images/painted"] == 5


def test_layout_blueprint_kept_in_repo():
    assert LAYOUT_RBL.is_file() and LAYOUT_RBL.parent.name == "layouts"
    assert LAYOUT_RBL.stat().st_size > 0


def test_solve_logs_dexh13_and_losses(sample, tmp_path):
    out = tmp_path / "solved.rrd"
    with open_episode(sample) as ep:
        log_episode(ep, out, solution="solve", cameras=[ep.cameras[0].name], overlays=False, taxels=False)
        n, sides = ep.n_frames, list(ep.hands)
    rb = Readback(out)
    for side in sides:
        assert rb.rows[f"/series/retarget/{side}/losses"] == n
        assert "SeriesLines:names" in rb.static[f"/series/retarget/{side}/losses"]
        links = [e for e in rb.entities if e.startswith(f"/world/dexh13/{side}/links/")]
        assert links and all(rb.rows[e] == n for e in links)


def test_log_command_writes_the_recording(sample, tmp_path):
    from robopaint_studio.cli import main

    out = tmp_path / "cli.rrd"
    assert main(["log", str(sample), "-o", str(out), "--no-overlays"]) == 0
    assert out.stat().st_size > 100_000
    assert main(["log", str(sample), "-o", str(tmp_path / "x.mp4")]) == 2
    assert main(["log", str(sample)]) == 2
    assert not (tmp_path / "x.mp4").exists()


def test_robot_and_painted_renders_are_logged(sample, tmp_path):
    """With the episode replayed on the robot, the .rrd holds every robot geom posed per frame, the arm IK
    series and a painted render per frame of one camera."""
    from robopaint_studio.episode import estimate_table_pose, open_episode
    from robopaint_studio.logging import log_episode
    from robopaint_studio.overlay.overlay_models import OverlayModels
    from robopaint_studio.render.placement import default_T_world_robotbase
    from robopaint_studio.render.playback import RobotPlayback, build_robot_scene
    from robopaint_studio.render.preview import Painter
    from robopaint_studio.retarget.jobs import RetargetSession
    from robopaint_studio.retarget.params import RetargetParams

    out = tmp_path / "robot.rrd"
    with open_episode(sample) as ep:
        sol = RetargetSession(ep, sides=["right"]).solve_episode(RetargetParams())
        models = OverlayModels.for_episode(ep)
        T_table = estimate_table_pose(ep)
        T_base = default_T_world_robotbase(T_table, sol["right"].T_world_wrist[:, :3, 3])
        scene = build_robot_scene(models, T_world_robotbase=T_base, T_world_table=T_table)
        playback = RobotPlayback.solve(scene, ep, sol["right"])
        painter = Painter(ep, playback, max_width=320)
        try:
            log_episode(ep, out, solution=sol, robot=playback, painted=[("RGB_Camera0", painter)], overlays=False)
        finally:
            painter.close()
        n = ep.n_frames
    rb = Readback(out)
    robot = [e for e in rb.entities if e.startswith("/world/robot/geom_")]
    assert len(robot) >= 20 and all("Mesh3D:vertex_positions" in rb.static[e] for e in robot)
    assert all(rb.rows[e] == n for e in robot)
    assert rb.rows["/series/robot/ik"] == n
    assert rb.rows["/world/cameras/RGB_Camera0_painted/image"] == n
    assert "EncodedImage:blob" in rb.components["/world/cameras/RGB_Camera0_painted/image"]
