"""VideoStream over HDF5 payloads: frame-exact random/sequential access, caches, errors."""

from __future__ import annotations

import io
import random

import h5py
import numpy as np
import pytest

from robopaint_studio.video import (
    HEVC_PARAMS,
    H5ByteReader,
    VideoError,
    VideoStream,
    detect_container,
    encode_frames,
    iter_nals,
    nal_type,
)
from robopaint_studio.video import index as index_mod

W, H, N, GOP = 160, 96, 90, 30
CONFIGS = [("hevc", "annexb"), ("h264", "matroska"), ("h264", "mp4"), ("hevc", "mp4")]


def make_frame(i: int, w: int = W, h: int = H) -> np.ndarray:
    """Smooth moving gradients plus a strip of 16-px blocks spelling the frame number in binary."""
    x = np.arange(w)[None, :]
    y = np.arange(h)[:, None]
    a = np.empty((h, w, 3), np.uint8)
    a[..., 0] = 128 + 80 * np.sin(2 * np.pi * x / w + i * 0.35)
    a[..., 1] = 128 + 80 * np.cos(2 * np.pi * y / h + i * 0.25)
    a[..., 2] = 128 + 60 * np.sin(2 * np.pi * (x + y) / (w + h) - i * 0.3)
    for b in range(w // 16):
        a[h - 16 :, b * 16 : (b + 1) * 16] = 230 if (i >> b) & 1 else 30
    return a


FRAMES = [make_frame(i) for i in range(N)]


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    m = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return 99.0 if m == 0 else 10 * np.log10(255.0**2 / m)


def assert_is_frame(img: np.ndarray, k: int) -> None:
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    p = psnr(img, FRAMES[k])
    assert p > 30, f"frame {k}: PSNR {p:.1f} dB"
    for j in (k - 1, k + 1):
        if 0 <= j < N:
            assert psnr(img, FRAMES[j]) < p - 6, f"frame {k} looks like frame {j}"


@pytest.fixture(scope="module")
def payloads() -> dict[tuple[str, str], bytes]:
    return {cfg: encode_frames(FRAMES, codec=cfg[0], container=cfg[1], gop=GOP, bframes=3, crf=18) for cfg in CONFIGS}


@pytest.fixture
def h5ds(tmp_path):
    files = []

    def store(data: bytes, name: str = "data") -> h5py.Dataset:
        f = h5py.File(tmp_path / f"ep{len(files)}.hdf5", "w")
        files.append(f)
        return f.create_dataset(name, data=np.frombuffer(data, np.uint8))

    yield store
    for f in files:
        f.close()


def open_stream(ds, tmp_path, **kw) -> VideoStream:
    return VideoStream(ds, cache_dir=tmp_path / "cache", **kw)


@pytest.mark.parametrize("cfg", CONFIGS, ids=lambda c: "-".join(c))
def test_random_and_sequential_access(cfg, payloads, h5ds, tmp_path):
    ds = h5ds(payloads[cfg])
    with open_stream(ds, tmp_path) as vs:
        assert vs.num_frames == N and (vs.width, vs.height) == (W, H)
        assert vs.codec == cfg[0]
        assert vs.container == (cfg[0] if cfg[1] == "annexb" else cfg[1])
        assert list(np.flatnonzero(vs.index.keyframe)) == list(range(0, N, GOP))
        ks = list(range(N))
        random.Random(0).shuffle(ks)
        for k in ks:
            assert_is_frame(vs.frame(k), k)
    with open_stream(ds, tmp_path, lru_frames=0) as vs:
        for k in range(N):
            assert_is_frame(vs.frame(k), k)
        assert vs.decoder_restarts == 1, "sequential access must keep one decoder going"


def test_b_frames_are_reordered(payloads):
    """The encoded streams really contain B-frames (decode order != display order)."""
    for cfg in [("h264", "matroska"), ("hevc", "mp4")]:
        vs = VideoStream(payloads[cfg], index_cache=False)
        assert not np.array_equal(vs.index.decode_index, np.arange(N))


def test_downscaled_decode_and_lru(payloads, h5ds, tmp_path):
    with open_stream(h5ds(payloads[("hevc", "annexb")]), tmp_path) as vs:
        th = vs.frame(40, max_width=80)
        assert th.shape == (48, 80, 3)
        small = FRAMES[40].reshape(48, 2, 80, 2, 3).mean(axis=(1, 3))
        assert psnr(th, small) > 28
        hits = vs.lru_hits
        again = vs.frame(40, max_width=80)
        assert again is th and vs.lru_hits == hits + 1
        assert vs.frame(40).shape == (H, W, 3)  # a different LRU key: full size
        assert not th.flags.writeable


def test_index_cache_reused_and_corrupt_cache_rebuilt(payloads, h5ds, tmp_path):
    ds = h5ds(payloads[("h264", "matroska")])
    n0 = index_mod.build_count
    with open_stream(ds, tmp_path, key="ep0/cam") as vs:
        assert not vs.index_from_cache
    assert index_mod.build_count == n0 + 1
    with open_stream(ds, tmp_path, key="ep0/cam") as vs:
        assert vs.index_from_cache and vs.num_frames == N
    assert index_mod.build_count == n0 + 1
    cached = list((tmp_path / "cache").glob("*.npz"))
    assert len(cached) == 1
    cached[0].write_bytes(b"not an npz at all")
    with open_stream(ds, tmp_path, key="ep0/cam") as vs:
        assert not vs.index_from_cache
        assert_is_frame(vs.frame(N - 1), N - 1)
    assert index_mod.build_count == n0 + 2
    with open_stream(ds, tmp_path, key="ep0/cam") as vs:  # rewritten by the rebuild
        assert vs.index_from_cache


def test_errors(payloads, h5ds, tmp_path):
    with pytest.raises(VideoError, match=r"cam0: unrecognised video payload: expected an H\.265/H\.264"):
        open_stream(h5ds(bytes(range(256)) * 8), tmp_path, label="cam0")
    with pytest.raises(VideoError, match="expected a video payload"):
        VideoStream(b"\x00\x00", index_cache=False)
    bad_mkv = b"\x1a\x45\xdf\xa3" + bytes(random.Random(1).randbytes(4000))
    with pytest.raises(VideoError, match="matroska"):
        VideoStream(bad_mkv, index_cache=False).ensure_index()
    with open_stream(h5ds(payloads[("hevc", "annexb")]), tmp_path, label="ep.hdf5:/cam") as vs:
        for k in (N, -1, 10**6):
            with pytest.raises(VideoError, match=rf"ep\.hdf5:/cam: expected a frame number in 0\.\.{N - 1}"):
                vs.frame(k)


@pytest.mark.parametrize("cfg", [("hevc", "annexb"), ("h264", "matroska")], ids=lambda c: "-".join(c))
def test_truncated_payload(cfg, payloads, h5ds, tmp_path):
    """Cut in half: num_frames counts what is there; frames before the cut decode exactly.

    Matroska: pts gaps after the cut are trimmed, every counted frame is exact.  Annex-B (no timestamps): the
    last access unit is partial and B-frames whose references were cut are missing, so the final
    ``bframes + 2`` frames may be damaged or misnumbered (or raise VideoError)."""
    data = payloads[cfg]
    tail = 5 if cfg[1] == "annexb" else 0
    with open_stream(h5ds(data[: len(data) // 2]), tmp_path) as vs:
        n = vs.num_frames
        assert N // 4 < n < N
        for k in range(n - tail):
            assert_is_frame(vs.frame(k), k)
        for k in range(n - tail, n):
            try:
                assert vs.frame(k).shape == (H, W, 3)
            except VideoError as e:
                assert "could not be decoded" in str(e)


def test_truncated_mp4_is_a_clear_error(payloads):
    data = payloads[("h264", "mp4")]
    with pytest.raises(VideoError, match=r"cannot open the payload as mp4 \(truncated or damaged\?\)"):
        VideoStream(data[: len(data) // 2], index_cache=False).ensure_index()


def test_annexb_without_repeated_headers(payloads, tmp_path):
    """Keyframes that lack VPS/SPS/PPS are decoded with the stream's header bytes prefixed."""
    data = payloads[("hevc", "annexb")]
    idx = VideoStream(data, index_cache=False).index
    out = bytearray()
    for i, a in enumerate(idx.decode_pos):
        b = idx.decode_pos[i + 1] if i + 1 < len(idx.decode_pos) else len(data)
        au = data[a:b]
        if i == 0:
            out += au
            continue
        for s, e in iter_nals(au):
            if nal_type("hevc", au[s]) not in HEVC_PARAMS:
                out += b"\x00\x00\x00\x01" + au[s:e]
    vs = VideoStream(bytes(out), index_cache=False)
    assert vs.num_frames == N
    assert not vs.index.seek_has_params[1:].any() and vs.index.header
    for k in (75, 31, 60, 89, 2):
        assert_is_frame(vs.frame(k), k)


def test_h5_byte_reader(h5ds):
    raw = bytes(range(256)) * 40
    ds = h5ds(raw)
    r = H5ByteReader(ds, block_size=1000)
    assert r.seekable() and r.readable() and r.size == len(raw)
    assert r.read(10) == raw[:10] and r.tell() == 10
    r.seek(-5, io.SEEK_END)
    assert r.read() == raw[-5:] and r.read(3) == b""
    r.seek(995)
    assert r.read(10) == raw[995:1005]  # across a block boundary
    v = H5ByteReader(ds, 100, 50, prefix=b"HDR")
    assert v.size == 53 and v.read() == b"HDR" + raw[100:150]
    v.seek(2)
    buf = bytearray(4)
    assert v.readinto(buf) == 4 and bytes(buf) == b"R" + raw[100:103]


def test_detect_container(payloads):
    assert detect_container(payloads[("hevc", "annexb")][:64]) == "hevc"
    assert detect_container(encode_frames(FRAMES[:2], codec="h264", container="annexb")[:64]) == "h264"
    assert detect_container(payloads[("h264", "matroska")][:64]) == "matroska"
    assert detect_container(payloads[("h264", "mp4")][:64]) == "mp4"
    with pytest.raises(VideoError, match="expected"):
        detect_container(b"\x00\x00\x01\xff\xff garbage")


def test_proxy_serves_random_access(payloads, h5ds, tmp_path):
    ds = h5ds(payloads[("h264", "matroska")])
    with open_stream(ds, tmp_path, proxy=True) as vs:
        assert vs.wait_proxy(30) and vs.proxy_ready
        restarts = vs.decoder_restarts
        for k in (77, 3, 45, 89, 0):
            assert_is_frame(vs.frame(k), k)
        assert vs.frame(20, max_width=40).shape == (24, 40, 3)
        assert vs.decoder_restarts == restarts  # no video decoding: all from the proxy
    with open_stream(ds, tmp_path, proxy=True) as vs:  # found in the cache
        assert vs.wait_proxy(5)
        assert_is_frame(vs.frame(50), 50)
