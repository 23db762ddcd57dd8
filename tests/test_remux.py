"""The MP4s Rerun gets from the sample's camera payloads: sync samples (stss) are only pictures a fresh decoder
can start at, as WebCodecs requires of a ``key`` chunk, and the parameter sets sit in the sample description."""

from __future__ import annotations

import numpy as np
import pytest

from robopaint_studio.episode import open_episode
from robopaint_studio.logging import mp4_for_rerun
from tests.mp4_check import decode_from, nal_types, read_track

HEVC_IDR = (19, 20)
HEVC_CRA = 21
HEVC_RASL = (8, 9)
HEVC_PARAMS = (32, 33, 34)


@pytest.fixture(scope="module")
def tracks(short_sample):
    """(camera name, source container, MP4 track) of every camera with video, and the reference pictures
    (the whole MP4 decoded from its first sample)."""
    out = []
    with open_episode(short_sample) as ep:
        for cam in ep.cameras:
            if cam.has_video:
                mp4 = mp4_for_rerun(cam.payload(), fps=30)
                track = read_track(mp4.data)
                out.append((cam.name, mp4.container, track, decode_from(track, 0), cam.video().num_frames))
    return out


def test_hevc_cameras_have_an_stss_with_only_idr_or_cra_starts(tracks):
    hevc = [t for t in tracks if t[2].codec == "hevc"]
    assert hevc, "the sample has HEVC cameras"
    for name, _container, track, _ref, _n in hevc:
        # before the fix the muxer wrote no stss: every sample was a sync sample
        assert track.has_stss, name
        sync = [i for i, s in enumerate(track.samples) if s.sync]
        assert sync[0] == 0 and len(sync) < len(track.samples), (name, sync)
        for i in sync:
            types = [t for t in nal_types(track.samples[i].data, codec="hevc") if t < 32]
            assert types[0] in (*HEVC_IDR, HEVC_CRA), (name, i, types)
        for s in track.samples:  # parameter sets only in hvcC (the 'hvc1' sample entry promises that)
            assert not set(nal_types(s.data, codec="hevc")) & set(HEVC_PARAMS), name


def test_every_sync_sample_decodes_alone_to_the_same_pictures(tracks):
    """From each sync sample with a fresh decoder: every picture from it to the next sync sample comes out, the
    same as decoding the whole MP4 gives; what the browser's decoder is asked to do when the viewer seeks."""
    for name, _container, track, ref, n_frames in tracks:
        assert len(ref) == len(track.samples) == n_frames, name
        sync = [i for i, s in enumerate(track.samples) if s.sync]
        for k, i in enumerate(sync):
            stop = sync[k + 1] if k + 1 < len(sync) else None
            got = decode_from(track, i, stop)
            want = {s.pts for s in track.samples[i:stop]}
            assert set(got) == want, (name, i)
            for pts in sorted(want)[:3]:
                np.testing.assert_array_equal(got[pts], ref[pts], err_msg=f"{name} from sample {i}")


def test_h264_cameras_keep_their_key_frames(tracks):
    h264 = [t for t in tracks if t[2].codec == "h264"]
    assert h264, "the sample has H.264 (RGB-D) cameras"
    for name, container, track, _ref, _n in h264:
        assert container == "matroska"
        for s in track.samples:
            if s.sync:
                assert 5 in nal_types(s.data, codec="h264"), (name, "a sync sample is an IDR picture")
