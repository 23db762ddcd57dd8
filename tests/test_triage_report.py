"""The report's tables: JSON (everything, strict: no NaN) and CSV (one row per episode, spreadsheet formulas
defused), written atomically into a folder that never holds someone else's report."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from robopaint_studio.review import CheckFlag
from robopaint_studio.triage import (
    REPORT_FILES,
    EpisodeCheck,
    FolderCheck,
    TriageInputError,
    open_command,
    prepare_report_dir,
    write_csv,
    write_json,
)


def _run(folder: Path) -> FolderCheck:
    good = EpisodeCheck(episode="a b/x_glove.hdf5", path=str(folder / "a b/x_glove.hdf5"), status="approved",
                        preset="bottle", params_hash="p1", summary={"physics_success": False,
                        "sim_contact_error_mean_mm": 4.5, "object_rot_dev_max_deg": float("nan"), "anomalies": 1},
                        flags=[CheckFlag(10, "drop", "fell", 10)], seconds=3.21)  # fmt: skip
    bad = EpisodeCheck(episode="b_glove.hdf5", path=str(folder / "b_glove.hdf5"),
                       error="=HYPERLINK(\"x\") b_glove.hdf5: /: expected HDF5")  # fmt: skip
    return FolderCheck(folder=folder, checks=[good, bad], workers=2, statuses=("approved",))


def test_json_has_everything_and_no_nan(tmp_path: Path) -> None:
    path = write_json(_run(tmp_path), tmp_path)
    data = json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"{c} in strict JSON"))
    assert data["tool"] == "robopaint_studio check" and data["statuses"] == ["approved"] and data["workers"] == 2
    assert data["thresholds"]["penetration_spike_mm"] > 0
    good, bad = data["episodes"]
    assert good["summary"]["object_rot_dev_max_deg"] is None and good["summary"]["sim_contact_error_mean_mm"] == 4.5
    assert good["flags"] == [{"frame": 10, "end_frame": 10, "kind": "drop", "detail": "fell"}]
    assert good["open"] == f"robopaint-studio serve '{tmp_path / 'a b/x_glove.hdf5'}'"  # quoted for the shell
    assert bad["outcome"] == "failed" and bad["error"].startswith("=HYPERLINK")


def test_csv_rows_with_formulas_defused(tmp_path: Path) -> None:
    with write_csv(_run(tmp_path), tmp_path).open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["episode"] for r in rows] == ["a b/x_glove.hdf5", "b_glove.hdf5"]
    assert rows[0]["physics_success"] == "False" and rows[0]["sim_contact_error_mean_mm"] == "4.5"
    assert rows[0]["object_rot_dev_max_deg"] == "" and rows[0]["quality_flags"] == "1"
    assert rows[1]["error"].startswith("'=HYPERLINK") and rows[1]["outcome"] == "failed"
    assert not [p for p in tmp_path.iterdir() if ".tmp" in p.name]


def test_the_report_folder_is_never_someone_elses(tmp_path: Path) -> None:
    out = prepare_report_dir(tmp_path / "new" / "report")
    assert out.is_dir()
    write_json(_run(tmp_path), out)
    assert prepare_report_dir(out) == out  # ours: written again
    for name in REPORT_FILES:
        theirs = tmp_path / f"theirs_{name}"
        theirs.mkdir()
        (theirs / name).write_text("{}" if name.endswith(".json") else "x")
        with pytest.raises(TriageInputError, match="not written by robopaint-studio check"):
            prepare_report_dir(theirs)
    (tmp_path / "file").write_text("x")
    with pytest.raises(TriageInputError, match="a file is in the way"):
        prepare_report_dir(tmp_path / "file")


def test_open_command_names_the_episode() -> None:
    c = EpisodeCheck(episode="e.hdf5", path="/data/it's/e.hdf5")
    assert open_command(c) == "robopaint-studio serve '/data/it'\"'\"'s/e.hdf5'"
