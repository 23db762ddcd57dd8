"""Video payloads of DF-2 episodes: bare HEVC/H.264 Annex-B, Matroska and MP4 streams read straight from HDF5.

* :class:`VideoStream` - frame-exact random/sequential access by display-order frame number.
* :class:`VideoEncoder` / :func:`encode_frames` - long, closed-GOP encoding (sample episodes, proxies, tests).
* :func:`build_index` / :func:`load_or_build_index` - one demux pass, cached as .npz.
* :class:`H5ByteReader` - a seekable file view over a 1-D uint8 dataset.
"""

from .encode import VideoEncoder, encode_frames
from .errors import VideoError
from .h5io import H5ByteReader
from .index import FrameIndex, build_index, load_or_build_index
from .sniff import detect_container
from .stream import VideoStream

__all__ = [
    "FrameIndex",
    "H5ByteReader",
    "VideoEncoder",
    "VideoError",
    "VideoStream",
    "build_index",
    "detect_container",
    "encode_frames",
    "load_or_build_index",
]
