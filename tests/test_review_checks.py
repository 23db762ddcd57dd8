"""The review store's automatic checks (schema 3): stored, replaced, sorted, apart from the reviewers' flags, and
a schema-2 store migrated (read-write) or read as one without checks (read-only)."""

from __future__ import annotations

import math
import os
import sqlite3
from pathlib import Path

import pytest

from robopaint_studio.review import (
    SCHEMA_VERSION,
    SORTABLE_CHECK_COLUMNS,
    CheckFlag,
    ReviewStore,
    store_path,
)

#: a schema-2 store as the previous release wrote it (its SQL, verbatim), with one reviewed episode
SCHEMA_2 = [
    "CREATE TABLE episodes (episode TEXT PRIMARY KEY, status TEXT NOT NULL DEFAULT 'unreviewed' CHECK (status IN "
    "('unreviewed', 'approved', 'rejected', 'needs_work')), notes TEXT NOT NULL DEFAULT '', revision INTEGER NOT "
    "NULL DEFAULT 0, updated_by TEXT, updated_at TEXT, updated_epoch REAL, params_hash TEXT, status_params_hash "
    "TEXT, status_params TEXT, status_preset TEXT, status_by TEXT, status_at TEXT, status_epoch REAL)",
    "CREATE TABLE tags (episode TEXT NOT NULL REFERENCES episodes(episode), tag TEXT NOT NULL, "
    "PRIMARY KEY (episode, tag))",
    "CREATE TABLE flags (episode TEXT NOT NULL REFERENCES episodes(episode), frame INTEGER NOT NULL CHECK (frame >= "
    "0), label TEXT NOT NULL, note TEXT NOT NULL DEFAULT '', PRIMARY KEY (episode, frame))",
    "CREATE TABLE history (id INTEGER PRIMARY KEY AUTOINCREMENT, episode TEXT NOT NULL, revision INTEGER NOT NULL, "
    "action TEXT NOT NULL, frame INTEGER, before TEXT, after TEXT, user TEXT NOT NULL, at TEXT NOT NULL, "
    "epoch REAL NOT NULL, params_hash TEXT)",
    "CREATE INDEX history_by_episode ON history (episode, id)",
    "CREATE TRIGGER history_no_update BEFORE UPDATE ON history BEGIN SELECT RAISE(ABORT, 'history is append-only'); "
    "END",
    "CREATE TRIGGER history_no_delete BEFORE DELETE ON history BEGIN SELECT RAISE(ABORT, 'history is append-only'); "
    "END",
    "INSERT INTO episodes (episode, status, revision, updated_by, updated_at, updated_epoch, status_by, status_at, "
    "status_epoch) VALUES ('a.hdf5', 'approved', 2, 'bob', '2026-01-02T00:00:00.000+00:00', 2.0, 'ana', "
    "'2026-01-01T00:00:00.000+00:00', 1.0)",
    "INSERT INTO flags VALUES ('a.hdf5', 12, 'grip slips', '')",
    "INSERT INTO history (episode, revision, action, before, after, user, at, epoch) VALUES ('a.hdf5', 1, 'status', "
    "'\"unreviewed\"', '\"approved\"', 'ana', '2026-01-01T00:00:00.000+00:00', 1.0)",
    "INSERT INTO history (episode, revision, action, frame, before, after, user, at, epoch) VALUES ('a.hdf5', 2, "
    "'flag_set', 12, 'null', '{\"label\": \"grip slips\", \"note\": \"\"}', 'bob', '2026-01-02T00:00:00.000+00:00', "
    "2.0)",
    "PRAGMA user_version = 2",
]


def _schema_2_store(folder: Path) -> Path:
    path = store_path(folder)
    path.parent.mkdir(parents=True)
    db = sqlite3.connect(path)
    for statement in SCHEMA_2:
        db.execute(statement)
    db.commit()
    db.close()
    return path


def _summary(contact: float, success: bool, **more: object) -> dict[str, object]:
    return {"physics_success": success, "sim_contact_error_mean_mm": contact, "object_pos_dev_max_mm": 2.0 * contact,
            "physics_drop_frame": -1, "anomalies": 2, "physics_reason": "held", **more}  # fmt: skip


def test_a_schema_2_store_is_migrated_and_keeps_everything(tmp_path: Path) -> None:
    path = _schema_2_store(tmp_path)
    with ReviewStore.open(tmp_path) as store:
        review = store.get("a.hdf5")
        assert review.status == "approved" and review.status_by == "ana" and [f.frame for f in review.flags] == [12]
        assert store.checks() == [] and store.check("a.hdf5") is None
        store.put_check("a.hdf5", _summary(3.5, True), [CheckFlag(40, "wrist_jump", "0.2 m", 40)], user="triage",
                        params_hash="p1", preset="bottle")  # fmt: skip
        assert [c.action for c in store.history("a.hdf5")] == ["status", "flag_set", "check"]
        assert store.get("a.hdf5").status == "approved"  # a check is no decision
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 3
    db.close()
    with ReviewStore.open(tmp_path) as store:
        record = store.check("a.hdf5")
        assert record is not None and record.contact_error_mm == 3.5 and record.preset == "bottle"


def test_a_schema_2_store_reads_read_only_without_being_written(tmp_path: Path) -> None:
    path = _schema_2_store(tmp_path)
    before = path.read_bytes()
    with ReviewStore.open(tmp_path, read_only=True, reason="test") as store:
        assert store.get("a.hdf5").status == "approved"
        assert store.checks() == [] and store.check_flags("a.hdf5") == []
    assert path.read_bytes() == before
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA user_version").fetchone()[0] == 2
    db.close()


def test_a_check_is_stored_with_its_flags_apart_from_the_reviewers(tmp_path: Path) -> None:
    with ReviewStore.open(tmp_path) as store:
        store.set_flag("e.hdf5", 7, label="look here", user="ana")
        flags = [CheckFlag(30, "stuck_pad", "right X22L", 59), CheckFlag(7, "wrist_jump", "0.3 m in one frame", 7)]
        change = store.put_check("e.hdf5", _summary(4.25, False, object_rot_dev_max_deg=float("nan")), flags,
                                 user="triage", params_hash="p1", preset="bottle", physics_hash="ph",
                                 file_size=123, file_mtime_ns=456,
                                 details={"anomalies": ["[stuck_pad] X22L"], "arm": "ur5"})  # fmt: skip
        assert change.action == "check" and change.before is None
        assert isinstance(change.after, dict) and change.after["success"] == "False"
        record = store.check("e.hdf5")
        assert record is not None and record.outcome == "checked" and record.error is None
        assert record.success is False and record.contact_error_mm == 4.25 and record.pos_dev_max_mm == 8.5
        assert record.rot_dev_max_deg is None and record.drop_frame is None and record.quality_flags == 2
        assert record.summary["physics_reason"] == "held" and record.summary["object_rot_dev_max_deg"] is None
        assert (record.file_size, record.file_mtime_ns, record.physics_hash) == (123, 456, "ph")
        assert record.details == {"anomalies": ["[stuck_pad] X22L"], "arm": "ur5"}
        assert store.check_flags("e.hdf5") == sorted(flags)
        review = store.get("e.hdf5")
        assert [(f.frame, f.label) for f in review.flags] == [(7, "look here")]  # the human flag, alone
        store.clear_flag("e.hdf5", 7, user="ana")
        assert len(store.check_flags("e.hdf5")) == 2  # and the reverse: a reviewer's edit leaves the check alone


def test_a_new_check_replaces_the_old_one_whole(tmp_path: Path) -> None:
    with ReviewStore.open(tmp_path) as store:
        store.put_check("e.hdf5", _summary(9.0, False), [CheckFlag(1, "drop", "fell", 1)] * 3, user="triage",
                        params_hash="p1", preset="default")  # fmt: skip
        store.put_check("e.hdf5", _summary(2.0, True), [CheckFlag(5, "clock_gap", "80 ms", 5)], user="triage",
                        params_hash="p2", preset="bottle")  # fmt: skip
        record = store.check("e.hdf5")
        assert record is not None and record.contact_error_mm == 2.0 and record.params_hash == "p2"
        assert store.check_flags("e.hdf5") == [CheckFlag(5, "clock_gap", "80 ms", 5)]
        changes = [c for c in store.history("e.hdf5") if c.action == "check"]
        assert len(changes) == 2 and isinstance(changes[1].before, dict) and changes[1].before["preset"] == "default"
        # a bad flag refuses the whole check: the previous one stays as it was
        with pytest.raises(ValueError, match="end_frame"):
            store.put_check("e.hdf5", _summary(1.0, True), [CheckFlag(9, "drop", "x", 3)], user="triage",
                            params_hash="p3", preset="bottle")  # fmt: skip
        record = store.check("e.hdf5")
        assert record is not None and record.params_hash == "p2" and len(store.check_flags("e.hdf5")) == 1
        assert len([c for c in store.history("e.hdf5") if c.action == "check"]) == 2


def test_a_failed_check_keeps_its_full_error(tmp_path: Path) -> None:
    error = "broken_glove.hdf5: /dataset/observation: expected a group, found nothing\n" + "detail " * 200
    with ReviewStore.open(tmp_path) as store:
        store.put_check("sub/broken_glove.hdf5", {"check_seconds": 0.1}, [], user="triage", params_hash=None,
                        preset=None, error=error)  # fmt: skip
        record = store.check("sub/broken_glove.hdf5")
        assert record is not None and record.outcome == "failed" and record.error == error
        assert record.success is None and record.contact_error_mm is None and record.seconds == 0.1


def test_checks_sort_on_their_numbers_unmeasured_last(tmp_path: Path) -> None:
    with ReviewStore.open(tmp_path) as store:
        for name, contact, success in (("a", 3.0, True), ("b", 1.0, False), ("c", math.nan, True), ("d", 7.5, False)):
            store.put_check(f"{name}.hdf5", _summary(contact, success), [], user="triage", params_hash="p",
                            preset="bottle")  # fmt: skip
        store.put_check("e.hdf5", {}, [], user="triage", params_hash=None, preset=None, error="unreadable")
        up = [c.episode for c in store.checks(order_by="contact_error_mm")]
        down = [c.episode for c in store.checks(order_by="contact_error_mm", descending=True)]
        assert up == ["b.hdf5", "a.hdf5", "d.hdf5", "c.hdf5", "e.hdf5"]
        assert down == ["d.hdf5", "a.hdf5", "b.hdf5", "c.hdf5", "e.hdf5"]
        assert [c.episode for c in store.checks(order_by="success")][:2] == ["b.hdf5", "d.hdf5"]
        assert [c.episode for c in store.checks()] == ["a.hdf5", "b.hdf5", "c.hdf5", "d.hdf5", "e.hdf5"]
        assert "contact_error_mm" in SORTABLE_CHECK_COLUMNS
        with pytest.raises(ValueError, match="order_by"):
            store.checks(order_by="episode; DROP TABLE checks")


def test_a_read_only_handle_refuses_a_check(tmp_path: Path) -> None:
    with ReviewStore.open(tmp_path) as store:
        store.put_check("a.hdf5", _summary(1.0, True), [], user="triage", params_hash="p", preset="bottle")
    os.chmod(tmp_path / ".robopaint", 0o555)
    try:
        with ReviewStore.open(tmp_path, read_only=True, reason="read-only here") as store:
            assert [c.episode for c in store.checks()] == ["a.hdf5"]
            with pytest.raises(Exception, match="read-only here"):
                store.put_check("a.hdf5", _summary(2.0, True), [], user="triage", params_hash="p", preset="bottle")
    finally:
        os.chmod(tmp_path / ".robopaint", 0o755)
