"""Re-encoding the sample's camera payloads for viewers without HEVC: read back, every picture there, in order,
close to the source, startable at each sync sample; and ``log_episode(video=...)`` puts them in the recording."""

from __future__ import annotations

import numpy as np
import pytest
from rerun.chunk import RrdReader

from robopaint_studio.episode import open_episode
from robopaint_studio.logging import DEFAULT_VIDEO_MODE, RemuxError, log_episode, transcode_for_rerun
from robopaint_studio.logging.cameras import camera_fps
from tests.mp4_check import decode_from, read_track


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return 10 * np.log10(255.0**2 / max(mse, 1e-9))


@pytest.mark.parametrize("codec", ["h264", "av1"])
def test_hevc_camera_re_encoded_frame_for_frame(short_sample, codec):
    with open_episode(short_sample) as ep:
        cam = next(c for c in ep.cameras if c.has_video and c.video().codec == "hevc")
        stream = cam.video()
        calls: list[tuple[int, int]] = []
        mp4 = transcode_for_rerun(cam.payload(), codec=codec, fps=camera_fps(cam), n_frames=stream.num_frames,
                                  progress=lambda d, n: calls.append((d, n)))  # fmt: skip
        track = read_track(mp4.data)
        assert mp4.codec == codec and mp4.n_frames == stream.num_frames == len(track.samples)
        assert track.codec in ({"h264"} if codec == "h264" else {"av1", "libdav1d"})
        assert calls[-1] == (stream.num_frames, stream.num_frames)
        assert all(b[0] >= a[0] for a, b in zip(calls, calls[1:], strict=False))
        ref = decode_from(track, 0)
        pts = sorted(ref)
        assert len(pts) == stream.num_frames
        for k in (0, len(pts) // 2, len(pts) - 1):  # frame k of the MP4 (display order) is frame k of the camera
            assert _psnr(ref[pts[k]], stream.frame(k)) > 30.0, (codec, k)
        sync = [i for i, s in enumerate(track.samples) if s.sync]
        assert sync[0] == 0
        for i in sync:
            assert decode_from(track, i, i + 1), (codec, "a sync sample decodes alone", i)


def test_undecodable_payload_is_refused():
    with pytest.raises(RemuxError, match="hevc payload"):
        transcode_for_rerun(b"\x00\x00\x00\x01\x40\x01" + bytes(200), codec="h264", fps=30)


def test_log_episode_re_encodes_every_camera(short_sample, tmp_path):
    out = tmp_path / "av1.rrd"
    seen: dict[str, int] = {}
    with open_episode(short_sample) as ep:
        cams = [next(c for c in ep.cameras if c.has_video and c.video().codec == k).name for k in ("hevc", "h264")]
        info: dict = {}
        log_episode(ep, out, cameras=cams, overlays=False, taxels=False, video="av1", stats=info,
                    video_progress=lambda cam, d, n: seen.__setitem__(cam, d))  # fmt: skip
        frames = {c.name: c.video().num_frames for c in ep.cameras if c.name in cams}
    assert info["stats"].video_assets == cams and seen == frames
    media = {}
    for ch in RrdReader(out).stream():
        if ch.is_static and ch.entity_path.endswith("/video"):
            table = ch.to_record_batch()
            if "AssetVideo:blob" in table.schema.names:
                blob = table.column("AssetVideo:blob")[0].values.values.to_numpy().tobytes()
                media[ch.entity_path] = read_track(blob).codec
    assert len(media) == 2 and set(media.values()) <= {"av1", "libdav1d"}, media


def test_the_log_command_default_is_the_library_default():
    from robopaint_studio.cli import build_parser

    args = build_parser().parse_args(["log", "episode.hdf5", "-o", "out.rrd"])
    assert args.video == DEFAULT_VIDEO_MODE
