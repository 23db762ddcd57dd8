"""HEVC sync samples from NAL unit types: real x265 streams (the sample's pictures re-encoded with open and
closed GOPs) remuxed for Rerun, read back and decoded from each sync sample with a fresh decoder."""

from __future__ import annotations

import io

import av
import cv2
import numpy as np
import pytest

from robopaint_studio.episode import open_episode
from robopaint_studio.logging import hevc_sync_plan, hevc_vcl_types, mp4_for_rerun
from robopaint_studio.video import VideoEncoder
from tests.mp4_check import decode_from, read_track

N_FRAMES = 30
GOP = 8


@pytest.fixture(scope="module")
def pictures(short_sample) -> list[np.ndarray]:
    """The first pictures of the sample's first camera, small (the encodes stay fast)."""
    with open_episode(short_sample) as ep:
        video = ep.cameras[0].video()
        return [cv2.resize(video.frame(k), (192, 120)) for k in range(N_FRAMES)]


def _x265(pictures: list[np.ndarray], *, fmt: str, params: str) -> bytes:
    buf = io.BytesIO()
    with av.open(buf, mode="w", format=fmt) as oc:
        st = oc.add_stream("libx265", rate=30)
        st.width, st.height, st.pix_fmt = 192, 120, "yuv420p"
        st.options = {"preset": "ultrafast", "x265-params": params + ":log-level=error"}
        for k, a in enumerate(pictures):
            frame = av.VideoFrame.from_ndarray(a, format="rgb24")
            frame.pts = k
            for p in st.encode(frame):
                oc.mux(p)
        for p in st.encode():
            oc.mux(p)
    return buf.getvalue()


OPEN_GOP = f"keyint={GOP}:min-keyint={GOP}:open-gop=1:scenecut=0:bframes=3:b-adapt=0"


def test_open_gop_cra_with_rasl_is_not_a_sync_sample(pictures):
    data = _x265(pictures, fmt="hevc", params=OPEN_GOP)
    with av.open(io.BytesIO(data), format="hevc") as c:
        aus = [bytes(p) for p in c.demux(video=0) if p.size]
    types = [hevc_vcl_types(au) for au in aus]
    cras = [i for i, t in enumerate(types) if t[0] == 21]
    assert cras and any(t[0] in (8, 9) for t in types), "x265 open GOP: CRA pictures with RASL ones"
    plan = hevc_sync_plan(types)
    assert list(np.flatnonzero(plan.sync)) == [0]  # the IDR; every later CRA has RASL pictures
    assert plan.keep.all()


@pytest.mark.parametrize("fmt", ["hevc", "matroska"])
def test_remuxed_open_gop_plays_from_each_sync_sample(pictures, fmt):
    """Annex-B (no key flags) and Matroska (the muxer flags every CRA key) give the same stss: the IDR only."""
    mp4 = mp4_for_rerun(_x265(pictures, fmt=fmt, params=OPEN_GOP), fps=30)
    track = read_track(mp4.data)
    assert [i for i, s in enumerate(track.samples) if s.sync] == [0]
    assert len(decode_from(track, 0)) == N_FRAMES


def test_closed_gop_idr_pictures_are_sync_samples(pictures):
    buf = io.BytesIO()
    with VideoEncoder(buf, codec="hevc", container="annexb", width=192, height=120, fps=30, gop=GOP) as enc:
        for a in pictures:
            enc.add(a)
    track = read_track(mp4_for_rerun(buf.getvalue(), fps=30).data)
    sync = [i for i, s in enumerate(track.samples) if s.sync]
    assert sync == list(range(0, N_FRAMES, GOP))
    ref = decode_from(track, 0)
    for k, i in enumerate(sync):
        stop = sync[k + 1] if k + 1 < len(sync) else None
        got = decode_from(track, i, stop)
        assert set(got) == {s.pts for s in track.samples[i:stop]}
        for pts, img in got.items():
            np.testing.assert_array_equal(img, ref[pts])


def test_leading_rasl_of_the_first_cra_and_pictures_before_it_are_dropped():
    # a stream cut mid-GOP: a trailing picture (1), a CRA (21) with two RASL pictures (8), a trailing one, an
    # IDR (19) and a trailing one; no decoder outputs the first trailing or the RASL pictures
    plan = hevc_sync_plan([[1], [21], [8], [8], [1], [19], [1]])
    assert plan.keep.tolist() == [False, True, False, False, True, True, True]
    assert plan.sync.tolist() == [False, True, False, False, False, True, False]
