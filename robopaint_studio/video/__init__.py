"""Video payloads of DF-2 episodes: bare HEVC/H.264 Annex-B, Matroska and MP4 streams read straight from HDF5.

* :class:`VideoStream` - frame-exact random/sequential access by display-order frame number.
* :class:`VideoEncoder` / :func:`encode_frames` - long, closed-GOP encoding (sample episodes, proxies, tests).
* :func:`build_index` / :func:`load_or_build_index` - one demux pass, cached as .npz.
* :class:`H5ByteReader` - a seekable file view over a 1-D uint8 dataset (:class:`ByteSource`).
* :func:`iter_nals` / :func:`nal_type` - Annex-B NAL units of an access unit (the Rerun remuxer reads HEVC
  slice headers with them).

Layers, bottom up: ``sniff``, ``h5io``, ``_nal`` -> ``index`` -> ``_decode`` (the decoder cursor) -> ``proxy``
-> ``stream``; ``encode`` stands alone.
"""

from ._nal import H264_PARAMS, HEVC_PARAMS, iter_nals, nal_type
from .encode import VideoEncoder, encode_frames
from .errors import VideoError
from .h5io import ByteSource, H5ByteReader
from .index import FrameIndex, build_index, load_or_build_index, payload_digest
from .sniff import Container, detect_container
from .stream import VideoStream

__all__ = [
    "H264_PARAMS",
    "HEVC_PARAMS",
    "ByteSource",
    "Container",
    "FrameIndex",
    "H5ByteReader",
    "VideoEncoder",
    "VideoError",
    "VideoStream",
    "build_index",
    "detect_container",
    "encode_frames",
    "iter_nals",
    "load_or_build_index",
    "nal_type",
    "payload_digest",
]
