"""One exception base for the package (robopaint_studio.errors): every error it raises on purpose is one."""

from __future__ import annotations

from robopaint_studio.cli import UsageError, main
from robopaint_studio.episode import EpisodeError
from robopaint_studio.errors import RobopaintError
from robopaint_studio.export.finite import BadFramesError
from robopaint_studio.export.outputs import OutputError
from robopaint_studio.logging.remux import RemuxError
from robopaint_studio.render.arm_ik import ArmIKCancelled
from robopaint_studio.render.gl_context import RenderBackendError
from robopaint_studio.retarget import RetargetCancelled, RetargetInputError
from robopaint_studio.review.sidecar import SidecarError
from robopaint_studio.review.state import ReadOnlyError, StateDirError
from robopaint_studio.review.store import ReadOnlyStoreError, ReviewStoreError
from robopaint_studio.video.errors import VideoError


def test_every_error_is_a_robopaint_error_and_keeps_its_builtin_kind() -> None:
    errors = [UsageError, EpisodeError, SidecarError, VideoError, ReviewStoreError, ReadOnlyStoreError, ReadOnlyError,
              StateDirError, OutputError, BadFramesError, RemuxError, RenderBackendError, RetargetInputError,
              RetargetCancelled, ArmIKCancelled]  # fmt: skip
    assert all(issubclass(e, RobopaintError) for e in errors)
    for e in (SidecarError, StateDirError, BadFramesError, RetargetInputError):
        assert issubclass(e, ValueError), e  # callers that caught ValueError still do
    for e in (RemuxError, RenderBackendError):
        assert issubclass(e, RuntimeError), e
    assert issubclass(ReadOnlyStoreError, ReviewStoreError) and issubclass(SidecarError, EpisodeError)


def test_the_command_line_says_any_of_them_in_one_line(tmp_path, capsys) -> None:
    junk = tmp_path / "junk_glove.hdf5"
    junk.write_bytes(b"not an HDF5 file")
    assert main(["inspect", str(junk)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and str(junk) in err
