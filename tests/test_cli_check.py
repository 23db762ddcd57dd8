"""``robopaint-studio check`` as a user runs it (a real subprocess, real episodes, real worker processes): the
report (CSV, JSON, one self-contained HTML page that escapes hostile text), the review store's checks and
quality flags beside the reviewers' own, ``--status``, a broken file as a row with its whole error, bad usage."""

from __future__ import annotations

import base64
import csv
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

from robopaint_studio.review import ReviewStore, store_path

REPO = Path(__file__).resolve().parents[1]
OBS = "dataset/observation"
SCRIPT_TAG = "<script>alert('task')</script>"
IMG = "<img src=x onerror=alert('object')>"
HOSTILE_FILE = "ep_<b onmouseover=alert(1)>_glove.hdf5"

pytestmark = pytest.mark.slow


def _check(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-m", "robopaint_studio.cli", "check", *args], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=900)  # fmt: skip


@pytest.fixture(scope="module")
def folder(sample: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two copies of the sample (one approved, with a reviewer's flag; one with HTML in its file name, task and
    an object name) and a truncated file."""
    root = tmp_path_factory.mktemp("triage") / "episodes"
    (root / "sub").mkdir(parents=True)
    shutil.copy(sample, root / "a_glove.hdf5")
    hostile = root / "sub" / HOSTILE_FILE
    shutil.copy(sample, hostile)
    with h5py.File(hostile, "r+") as f:
        f[f"{OBS}/audio"].attrs["txt"] = f"{SCRIPT_TAG} pour"
        f[f"{OBS}/obj1/data"].attrs["obj_name"] = IMG
    (root / "broken_glove.hdf5").write_bytes(sample.read_bytes()[:50_000])
    with ReviewStore.open(root) as store:
        store.set_status("a_glove.hdf5", "approved", user="ana")
        store.set_flag("a_glove.hdf5", 3, label="reviewer's own", user="ana")
    return root


@pytest.fixture(scope="module")
def checked(folder: Path) -> subprocess.CompletedProcess[str]:
    return _check(str(folder), "--workers", "2", "--no-video", "--user", "triage")


def test_it_runs_and_says_what_it_found(checked: subprocess.CompletedProcess[str], folder: Path) -> None:
    assert checked.returncode == 0, checked.stderr
    assert "Traceback" not in checked.stderr
    finished = [line for line in checked.stderr.splitlines() if "_glove.hdf5" in line]  # one line per episode
    assert len(finished) == 3 and any(line.strip().startswith("FAILED  broken_glove.hdf5") for line in finished)
    assert "3 episode(s):" in checked.stdout and "1 could not be checked" in checked.stdout
    assert str(store_path(folder)) in checked.stdout
    report = folder / ".robopaint" / "check"
    assert sorted(p.name for p in report.iterdir()) == ["report.csv", "report.html", "report.json"]


def test_the_json_and_csv_have_one_row_per_episode(checked: subprocess.CompletedProcess[str], folder: Path) -> None:
    report = folder / ".robopaint" / "check"
    data = json.loads((report / "report.json").read_text())
    rows = {r["episode"]: r for r in data["episodes"]}
    assert set(rows) == {"a_glove.hdf5", "broken_glove.hdf5", f"sub/{HOSTILE_FILE}"}
    good = rows["a_glove.hdf5"]
    assert good["outcome"] == "checked" and good["status"] == "approved" and good["preset"] == "bottle"
    assert isinstance(good["summary"]["physics_success"], bool)
    assert good["summary"]["sim_contact_error_mean_mm"] > 0 and good["summary"]["object_pos_dev_max_mm"] >= 0
    assert good["summary"]["anomalies"] == 2 and good["summary"]["quality_flags"] == len(good["flags"])
    assert {"frame": 0, "end_frame": 149, "kind": "stuck_pad"}.items() <= good["flags"][0].items()
    assert good["open"] == f"robopaint-studio serve {folder / 'a_glove.hdf5'}"
    broken = rows["broken_glove.hdf5"]
    assert broken["outcome"] == "failed" and str(folder / "broken_glove.hdf5") in broken["error"]
    assert "truncated file" in broken["error"] and broken["summary"].get("physics_success") is None
    with (report / "report.csv").open(newline="") as f:
        table = {r["episode"]: r for r in csv.DictReader(f)}
    assert set(table) == set(rows)
    assert table["a_glove.hdf5"]["physics_success"] in ("True", "False")
    assert float(table["a_glove.hdf5"]["sim_contact_error_mean_mm"]) == pytest.approx(
        good["summary"]["sim_contact_error_mean_mm"], rel=1e-3)  # fmt: skip
    assert table["broken_glove.hdf5"]["outcome"] == "failed" and "truncated file" in table["broken_glove.hdf5"]["error"]


def test_the_html_page_is_self_contained_and_escapes_file_text(checked: subprocess.CompletedProcess[str],
                                                               folder: Path) -> None:  # fmt: skip
    page = (folder / ".robopaint" / "check" / "report.html").read_text()
    assert not re.search(r"https?://", page)  # no address at all: the workstation is opened by command line
    assert not re.search(r"<(link|img|iframe|object|embed)\b", page, re.I)
    scripts = re.findall(r"<script\b([^>]*)>(.*?)</script>", page, re.S)
    assert len(scripts) == 1 and scripts[0][0] == ""  # one inline script, no src
    digest = base64.b64encode(hashlib.sha256(scripts[0][1].encode()).digest()).decode()
    assert f"script-src 'sha256-{digest}'" in page and "default-src 'none'" in page
    for hostile in (SCRIPT_TAG, IMG, "<b onmouseover"):
        assert hostile not in page
    assert "&lt;script&gt;alert(&#x27;task&#x27;)&lt;/script&gt;" in page  # shown as text
    assert "ep_&lt;b onmouseover=alert(1)&gt;_glove.hdf5" in page
    assert "truncated file" in page and "<svg" in page and page.count('<tr class="ep') == 3


def test_the_store_holds_the_numbers_and_flags_apart(checked: subprocess.CompletedProcess[str],
                                                     folder: Path) -> None:  # fmt: skip
    report = json.loads((folder / ".robopaint" / "check" / "report.json").read_text())
    rows = {r["episode"]: r for r in report["episodes"]}
    with ReviewStore.open(folder) as store:
        checks = {c.episode: c for c in store.checks(order_by="contact_error_mm")}
        assert set(checks) == set(rows)
        good = checks["a_glove.hdf5"]
        assert good.checked_by == "triage" and good.preset == "bottle" and good.params_hash == rows["a_glove.hdf5"][
            "params_hash"]  # fmt: skip
        assert good.contact_error_mm == pytest.approx(rows["a_glove.hdf5"]["summary"]["sim_contact_error_mean_mm"])
        assert [(f.frame, f.kind) for f in store.check_flags("a_glove.hdf5")] == [
            (f["frame"], f["kind"]) for f in rows["a_glove.hdf5"]["flags"]]  # fmt: skip
        assert checks["broken_glove.hdf5"].outcome == "failed" and "truncated" in str(checks["broken_glove.hdf5"].error)
        review = store.get("a_glove.hdf5")
        assert review.status == "approved" and [(f.frame, f.label) for f in review.flags] == [(3, "reviewer's own")]
        assert [c.action for c in store.history("a_glove.hdf5")][-1] == "check"


def test_status_filters_the_episodes(checked: subprocess.CompletedProcess[str], folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "approved"
    run = _check(str(folder), "--status", "approved", "-o", str(out), "--no-video")
    assert run.returncode == 0, run.stderr
    rows = json.loads((out / "report.json").read_text())["episodes"]
    assert [r["episode"] for r in rows] == ["a_glove.hdf5"] and rows[0]["status"] == "approved"
    none = _check(str(folder), "--status", "rejected", "-o", str(tmp_path / "none"), "--no-video")
    assert none.returncode == 0 and "no episodes with review status rejected" in none.stdout
    assert json.loads((tmp_path / "none" / "report.json").read_text())["episodes"] == []


def test_skip_unchanged_reports_the_stored_checks(checked: subprocess.CompletedProcess[str], folder: Path,
                                                  tmp_path: Path) -> None:  # fmt: skip
    run = _check(str(folder), "--skip-unchanged", "--no-video", "-o", str(tmp_path / "again"))
    assert run.returncode == 0, run.stderr
    assert run.stderr.count("unchanged since the check of") == 2  # the broken file is listed again, as failed
    rows = {r["episode"]: r for r in json.loads((tmp_path / "again" / "report.json").read_text())["episodes"]}
    assert len(rows) == 3
    with ReviewStore.open(folder) as store:  # the last checks, as stored (another test may have made one)
        for stored in store.checks():
            again = rows[stored.episode]
            assert (again["reused_from"] == stored.checked_at) == (stored.outcome == "checked"), again
            if stored.outcome == "checked":
                assert again["summary"] == stored.summary
                assert [f["frame"] for f in again["flags"]] == [f.frame for f in store.check_flags(stored.episode)]


def test_bad_usage_is_one_line_and_writes_nothing(folder: Path, tmp_path: Path) -> None:
    missing = _check(str(tmp_path / "nowhere"))
    assert missing.returncode == 2 and missing.stderr.startswith("error:") and "nowhere" in missing.stderr
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "report.html").write_text("someone else's")
    refused = _check(str(folder / "a_glove.hdf5"), "-o", str(theirs))
    assert refused.returncode == 2 and "not written by robopaint-studio check" in refused.stderr
    assert (theirs / "report.html").read_text() == "someone else's" and len(list(theirs.iterdir())) == 1
    bad = _check(str(folder), "--status", "maybe")
    assert bad.returncode == 2 and "maybe" in bad.stderr and "Traceback" not in bad.stderr
