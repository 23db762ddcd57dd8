"""Before any work: the outputs of an export can be written (:func:`check_outputs`), so a read-only disk, a
file in the way or a dataset of another exporter is found before minutes of retargeting."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from ..retarget.pipeline import df2r_path_for
from .manifest import MANIFEST_NAME, Manifest
from .outputs import OutputError, check_file_target, check_folder
from .plan import ExportPlan

__all__ = ["Format", "check_outputs"]

#: what an export writes: a LeRobot dataset, DF-2R files, or both
Format = Literal["lerobot", "df2r", "both"]


def check_outputs(plan: ExportPlan, out: str | Path, *, format: Format, lerobot_version: str = "v3.0",
                  overwrite: bool = False) -> None:  # fmt: skip
    """Before any work: ``out`` and its ``lerobot`` / ``df2r`` folders are folders that can be written, an existing
    dataset there is one of ours (of ``lerobot_version``), and no planned DF-2R file is blocked by a folder or by a
    file this program did not write (``overwrite``: such a file is replaced). OutputError (one line) if not."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: not a folder (expected the export's output folder)")
    if format in ("lerobot", "both"):
        _check_dataset(check_folder(out / "lerobot", "LeRobot dataset"), lerobot_version)
    if format in ("df2r", "both"):
        folder = check_folder(out / "df2r", "DF-2R files")
        for e in plan.episodes:
            if e.refused is None:
                check_file_target(folder / df2r_path_for(plan.folder / e.path).name, "DF-2R file",
                                  overwrite=overwrite)  # fmt: skip


def _check_dataset(root: Path, version: str) -> None:
    """``root`` is empty or a LeRobot dataset this exporter wrote (its manifest, of ``version``)."""
    if not (root / MANIFEST_NAME).exists():
        names = {p.name for p in root.iterdir()}
        # a kill while the first episode was moved into place leaves its data/ and videos/, and our .export/
        ours = ".export" in names and names <= {".export", "data", "videos"}
        if names and not ours:
            raise OutputError(f"{root}: holds files not written by this exporter (no {MANIFEST_NAME}; e.g. "
                              f"{sorted(names - {'.export'})[0]}): not written into; choose another -o")  # fmt: skip
        return
    try:
        Manifest.load(root, version)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise OutputError(f"{root}: cannot resume this dataset: {exc}") from None
