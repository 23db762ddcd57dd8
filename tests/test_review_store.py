"""The review store: state + append-only history in ``<folder>/.robopaint/review.sqlite``, durable and concurrent."""

from __future__ import annotations

import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from datetime import datetime
from pathlib import Path

import pytest

import robopaint_studio.review.history as history_module
from robopaint_studio.review import (
    MAX_TAGS,
    SCHEMA_VERSION,
    STATUSES,
    TEXT_LIMITS,
    ReviewStore,
    ReviewStoreError,
    episode_key,
    store_path,
)

REPO = Path(__file__).resolve().parents[1]


def _child(code: str, *args: str) -> subprocess.Popen[str]:
    """A Python child process running ``code`` (with ``sys.argv[1:] = args``), stdout piped as text."""
    return subprocess.Popen(
        [sys.executable, "-c", code, *args],
        cwd=REPO,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _start_together(children: list[subprocess.Popen[str]]) -> list[str]:
    """Tell waiting children to go (a line on stdin), then their output once each has exited 0."""
    for child in children:
        assert child.stdin is not None
        child.stdin.write("go\n")
        child.stdin.flush()
    outs = []
    for child in children:
        out, err = child.communicate(timeout=120)
        assert child.returncode == 0, err
        outs.append(out)
    return outs


def test_state_history_and_revisions(tmp_path: Path) -> None:
    with ReviewStore.open(tmp_path) as store:
        assert store.path == store_path(tmp_path) and store.path.is_file()
        ep = "sub/episode_1_glove.hdf5"
        fresh = store.get(ep)
        assert fresh.status == "unreviewed" and fresh.revision == 0 and store.revision(ep) == 0
        assert store.store_revision() == 0 and store.all() == {}

        c1 = store.set_status(ep, "approved", user="ana", params_hash="abc123")
        assert c1 is not None and c1.before == "unreviewed" and c1.after == "approved" and c1.revision == 1
        assert store.add_tag(ep, " spill ", user="ana") is not None
        assert store.add_tag(ep, "spill", user="ana") is None  # already there: nothing recorded
        store.add_tag(ep, "dark", user="bo")
        store.remove_tag(ep, "dark", user="bo")
        assert store.remove_tag(ep, "dark", user="bo") is None
        store.set_notes(ep, "left glove slips at 3 s", user="bo", params_hash="abc123")
        assert store.set_notes(ep, "left glove slips at 3 s", user="bo") is None
        store.set_flag(ep, 12, label="occluded", note="wrist behind bottle", user="ana")
        store.set_flag(ep, 3, label="jump", user="ana")
        change = store.set_flag(ep, 12, label="occluded", note="both wrists", user="bo")
        assert change is not None and change.before == {"label": "occluded", "note": "wrist behind bottle"}
        assert store.clear_flag(ep, 3, user="bo") is not None
        assert store.clear_flag(ep, 3, user="bo") is None

        state = store.get(Path("sub") / "episode_1_glove.hdf5")
        assert state.status == "approved" and state.status_params_hash == "abc123"
        assert state.tags == {"spill"} and state.notes == "left glove slips at 3 s"
        assert [(f.frame, f.label, f.note) for f in state.flags] == [(12, "occluded", "both wrists")]
        assert state.flag(12) is not None and state.flag(3) is None
        assert state.updated_by == "bo" and state.params_hash is None  # the last change (clear_flag) had no hash
        history = store.history(ep)
        assert [c.revision for c in history] == list(range(1, 10)) == list(range(1, state.revision + 1))
        assert [c.action for c in history] == [
            "status", "tag_add", "tag_add", "tag_remove", "notes", "flag_set", "flag_set", "flag_set", "flag_clear"
        ]  # fmt: skip
        assert history[0].user == "ana" and history[0].params_hash == "abc123"
        for c in history:
            when = datetime.fromisoformat(c.at)
            assert when.utcoffset() is not None and when.utcoffset().total_seconds() == 0
            assert abs(when.timestamp() - c.epoch) < 1e-3
        assert store.store_revision() == history[-1].id

        # re-approving under new parameters is recorded, the same decision twice is not
        assert store.set_status(ep, "approved", user="ana", params_hash="abc123") is None
        assert store.set_status(ep, "approved", user="ana", params_hash="def456") is not None
        before = store.store_revision()
        store.set_status("other.hdf5", "needs_work", user="cy")
        assert [c.episode for c in store.changes_since(before)] == ["other.hdf5"]
        assert set(store.all()) == {ep, "other.hdf5"} and store.all()[ep] == store.get(ep)


def test_reopen_schema_and_wal(tmp_path: Path) -> None:
    with ReviewStore.open(tmp_path) as store:
        store.set_status("a.hdf5", "rejected", user="ana")
    with ReviewStore.open(tmp_path) as store:
        assert store.get("a.hdf5").status == "rejected" and store.revision("a.hdf5") == 1
    db = sqlite3.connect(store_path(tmp_path))
    try:
        assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        with pytest.raises(sqlite3.DatabaseError, match="append-only"):
            db.execute("UPDATE history SET user = 'mallory'")
        with pytest.raises(sqlite3.DatabaseError, match="append-only"):
            db.execute("DELETE FROM history")
    finally:
        db.close()


def test_bad_arguments(tmp_path: Path) -> None:
    with ReviewStore.open(tmp_path) as store:
        with pytest.raises(ValueError, match="unreviewed, approved, rejected, needs_work") as info:
            store.set_status("a.hdf5", "ok", user="ana")  # type: ignore[arg-type]
        assert all(s in str(info.value) for s in STATUSES)
        for bad in ("", "/abs/a.hdf5", "../a.hdf5", "x/../../a.hdf5", "."):
            with pytest.raises(ValueError, match="relative"):
                store.get(bad)
        with pytest.raises(ValueError, match="user"):
            store.set_status("a.hdf5", "approved", user=" ")
        with pytest.raises(ValueError, match="frame"):
            store.set_flag("a.hdf5", -1, label="x", user="ana")
        with pytest.raises(ValueError, match="label"):
            store.set_flag("a.hdf5", 1, label="", user="ana")
        assert store.store_revision() == 0 and store.all() == {}
    assert episode_key("./a/b.hdf5") == "a/b.hdf5" == episode_key(Path("a/b.hdf5"))
    with pytest.raises(ReviewStoreError, match="closed"):
        store.get("a.hdf5")


def test_text_sizes_are_limited_in_the_store(tmp_path: Path) -> None:
    """A page (or a crafted client) can send a 5 MB note: the store refuses it, and writes nothing."""
    with ReviewStore.open(tmp_path) as store:
        store.set_notes("a.hdf5", "n" * TEXT_LIMITS["notes"], user="ana")  # the limit itself is kept
        revision = store.store_revision()
        big = "x" * (5 * 1024 * 1024)
        for call in (
            lambda: store.set_notes("a.hdf5", big, user="ana"),
            lambda: store.set_flag("a.hdf5", 3, label=big, user="ana"),
            lambda: store.set_flag("a.hdf5", 3, label="ok", note=big, user="ana"),
            lambda: store.add_tag("a.hdf5", big, user="ana"),
            lambda: store.set_status("a.hdf5", "approved", user=big),
            lambda: store.set_status("a.hdf5", "approved", user="ana", preset=big),
        ):
            with pytest.raises(ValueError, match="at most"):
                call()
        for k in range(MAX_TAGS):
            store.add_tag("a.hdf5", f"t{k}", user="ana")
        with pytest.raises(ValueError, match=f"at most {MAX_TAGS}"):
            store.add_tag("a.hdf5", "one-more", user="ana")
        assert store.store_revision() == revision + MAX_TAGS
        assert store.get("a.hdf5").flags == () and len(store.get("a.hdf5").tags) == MAX_TAGS
    assert store_path(tmp_path).stat().st_size < 2 * 1024 * 1024


def test_an_episode_history_is_bounded(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """History is append-only, so its growth is bounded per episode: past the limit a change is refused
    (and nothing of it written), other episodes are unaffected."""
    monkeypatch.setattr(history_module, "HISTORY_LIMIT_ROWS", 5)
    with ReviewStore.open(tmp_path) as store:
        for k in range(5):
            store.set_notes("a.hdf5", f"v{k}", user="ana")
        with pytest.raises(ReviewStoreError, match="history of 'a.hdf5' is full.*not saved"):
            store.set_flag("a.hdf5", 1, label="late", user="ana")
        assert store.get("a.hdf5").notes == "v4" and store.get("a.hdf5").flags == ()
        assert len(store.history("a.hdf5")) == 5
        store.set_notes("b.hdf5", "fine", user="ana")
    monkeypatch.setattr(history_module, "HISTORY_LIMIT_ROWS", 1000)
    monkeypatch.setattr(history_module, "HISTORY_LIMIT_BYTES", 50_000)
    with ReviewStore.open(tmp_path) as store:
        store.set_notes("c.hdf5", "y" * 20_000, user="ana")
        with pytest.raises(ReviewStoreError, match="full"):
            store.set_notes("c.hdf5", "z" * 20_000, user="ana")  # before + after: 60 kB
        assert store.get("c.hdf5").notes == "y" * 20_000


@pytest.mark.parametrize("content", [os.urandom(4096), b"not a database, just text\n" * 10])
def test_foreign_file_is_refused_and_untouched(tmp_path: Path, content: bytes) -> None:
    path = store_path(tmp_path)
    path.parent.mkdir()
    path.write_bytes(content)
    with pytest.raises(ReviewStoreError, match=str(path)):
        ReviewStore.open(tmp_path)
    assert path.read_bytes() == content
    assert not path.with_name(path.name + "-wal").exists()


def test_damaged_store_is_refused_and_untouched(tmp_path: Path) -> None:
    with ReviewStore.open(tmp_path) as store:
        for i in range(200):
            store.set_flag("e.hdf5", i, label="x" * 40, user="ana")
    path = store_path(tmp_path)
    data = bytearray(path.read_bytes())
    data[2 * 4096 : 2 * 4096 + 1500] = b"\xff" * 1500  # a b-tree page (not the header): invalid page type
    path.write_bytes(bytes(data))
    with pytest.raises(ReviewStoreError, match="damaged") as info:
        ReviewStore.open(tmp_path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    assert path.read_bytes() == bytes(data)
    (tmp_path / "blocked").mkdir()
    (tmp_path / "blocked" / ".robopaint").write_text("a file where the store folder goes")
    with pytest.raises(ReviewStoreError, match="found a file"):
        ReviewStore.open(tmp_path / "blocked")


def test_other_sqlite_database_and_newer_schema_refused(tmp_path: Path) -> None:
    path = store_path(tmp_path)
    path.parent.mkdir()
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE shopping (item TEXT)")
    db.commit()
    db.close()
    content = path.read_bytes()
    with pytest.raises(ReviewStoreError, match="not a review store"):
        ReviewStore.open(tmp_path)
    assert path.read_bytes() == content  # not even switched to WAL
    other = tmp_path / "newer"
    other.mkdir()
    ReviewStore.open(other).close()
    db = sqlite3.connect(store_path(other))
    db.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    db.commit()
    db.close()
    with pytest.raises(ReviewStoreError, match="newer"):
        ReviewStore.open(other)


def test_threads_share_one_store(tmp_path: Path) -> None:
    store = ReviewStore.open(tmp_path)
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            for i in range(15):
                store.set_flag("shared.hdf5", k * 100 + i, label=f"t{k}", user=f"thread{k}")
                store.get("shared.hdf5")
        except BaseException as exc:  # surfaced below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    state = store.get("shared.hdf5")
    assert state.revision == 90 and len(state.flags) == 90
    assert sorted(c.revision for c in store.history("shared.hdf5")) == list(range(1, 91))
    store.close()


WRITER = """
import sys
import time
from robopaint_studio.review.store import ReviewStore
folder, who, count = sys.argv[1], sys.argv[2], int(sys.argv[3])
with ReviewStore.open(folder) as store:
    print("ready", flush=True)
    sys.stdin.readline()  # both start writing together
    for i in range(count):
        if who == "a":
            store.set_flag("shared.hdf5", i, label=who, note=str(i), user=who)
        else:
            store.add_tag("shared.hdf5", f"{who}{i}", user=who)
        store.set_status(f"{who}.hdf5", ("approved", "rejected")[i % 2], user=who)
        time.sleep(0.005)  # paced like a person: a back-to-back writer would starve the other of the lock
print("done", flush=True)
"""


def test_two_processes_write_at_once(tmp_path: Path) -> None:
    ReviewStore.open(tmp_path).close()  # created once, then both processes race on it
    n = 30
    children = [_child(WRITER, str(tmp_path), who, str(n)) for who in ("a", "b")]
    for child in children:
        assert child.stdout is not None and child.stdout.readline().strip() == "ready"
    for out in _start_together(children):
        assert out.strip() == "done"
    with ReviewStore.open(tmp_path) as store:
        shared = store.get("shared.hdf5")
        assert len(shared.flags) == n and len(shared.tags) == n and shared.revision == 2 * n
        assert sorted(c.revision for c in store.history("shared.hdf5")) == list(range(1, 2 * n + 1))
        assert store.revision("a.hdf5") == store.revision("b.hdf5") == n
        assert store.store_revision() == 4 * n
        users = [c.user for c in store.changes_since(0)]
        assert sum(a != b for a, b in zip(users, users[1:], strict=False)) >= 2  # the writes did interleave


KILLED = """
import sys
from robopaint_studio.review.store import ReviewStore
store = ReviewStore.open(sys.argv[1])
i = 0
while True:
    store.set_flag("e.hdf5", i, label="ack", user="killed")
    print(i, flush=True)  # acknowledged: the call returned, so the change is committed
    i += 1
"""


def test_sigkill_loses_nothing_acknowledged(tmp_path: Path) -> None:
    child = _child(KILLED, str(tmp_path))
    acked: list[int] = []
    assert child.stdout is not None
    for line in child.stdout:
        acked.append(int(line))
        if len(acked) == 25:
            break
    os.kill(child.pid, signal.SIGKILL)
    child.wait(timeout=30)
    child.stdout.close()
    assert child.stderr is not None
    child.stderr.close()
    assert child.returncode == -signal.SIGKILL
    with ReviewStore.open(tmp_path) as store:
        frames = {f.frame for f in store.get("e.hdf5").flags}
        assert set(acked) <= frames
        assert store.revision("e.hdf5") == len(frames) >= 25
        assert [c.frame for c in store.history("e.hdf5")] == sorted(frames)


SERVER_LIKE = """
import sys
from robopaint_studio.review.store import ReviewStore
store = ReviewStore.open(sys.argv[1])  # the server's store, open for the life of the process
store.set_status("e.hdf5", "approved", user="server")
print("approved", flush=True)
ReviewStore.open(sys.argv[1]).close()  # a second open in the same process (the GUI's export does one)
print("reopened", flush=True)
sys.stdin.readline()  # meanwhile a program outside reads the database
i = 0
while True:
    store.set_flag("e.hdf5", i, label="ack", user="server")
    print(i, flush=True)  # acknowledged: committed and on disk
    i += 1
"""


def _outside_reader(path: Path) -> None:
    """A read of the database by another program (the sqlite3 shell where installed), as the bug report did."""
    if shutil.which("sqlite3"):
        out = subprocess.run(["sqlite3", str(path), "SELECT status FROM episodes"], capture_output=True, text=True,
                             timeout=30, check=True)  # fmt: skip
        assert "approved" in out.stdout
    else:
        code = "import sqlite3, sys; c = sqlite3.connect(sys.argv[1]); c.execute('SELECT 1'); c.close()"
        subprocess.run([sys.executable, "-c", code, str(path)], check=True, timeout=30)


def test_second_open_outside_reader_and_kill_lose_nothing(tmp_path: Path) -> None:
    """The lost-decisions bug as it happened: the server process keeps the store open, opens it a second time
    (export), an outside program reads the database and closes, the server goes on deciding, and is killed."""
    child = _child(SERVER_LIKE, str(tmp_path))
    assert child.stdout is not None and child.stdin is not None
    assert child.stdout.readline().strip() == "approved"
    assert child.stdout.readline().strip() == "reopened"
    path = store_path(tmp_path)
    _outside_reader(path)
    assert path.with_name(path.name + "-wal").exists(), "the outside reader removed the live write-ahead log"
    child.stdin.write("go\n")
    child.stdin.flush()
    acked = [int(child.stdout.readline()) for _ in range(20)]
    os.kill(child.pid, signal.SIGKILL)
    child.wait(timeout=30)
    for stream in (child.stdout, child.stdin, child.stderr):
        assert stream is not None
        stream.close()
    with ReviewStore.open(tmp_path) as store:
        review = store.get("e.hdf5")
    assert review.status == "approved"
    assert set(acked) <= {f.frame for f in review.flags}


def test_one_connection_per_process(tmp_path: Path) -> None:
    first = ReviewStore.open(tmp_path)
    second = ReviewStore.open(tmp_path / ".")  # the same file by another spelling
    first.set_status("a.hdf5", "rejected", user="ana")
    first.close()
    assert second.get("a.hdf5").status == "rejected"  # the shared connection outlives the first handle
    second.set_notes("a.hdf5", "still writable", user="ana")
    first.close()  # idempotent: does not close the connection under ``second``
    assert second.get("a.hdf5").notes == "still writable"
    second.close()
    with pytest.raises(ReviewStoreError, match="closed"):
        second.get("a.hdf5")


def test_a_deleted_log_is_never_reported_saved(tmp_path: Path) -> None:
    """Should another program remove the live write-ahead log, the change is reported as not saved."""
    with ReviewStore.open(tmp_path) as store:
        store.set_status("a.hdf5", "approved", user="ana")
        wal = store_path(tmp_path).with_name(store_path(tmp_path).name + "-wal")
        wal.unlink()
        with pytest.raises(ReviewStoreError, match="write-ahead log .* deleted"):
            store.set_status("a.hdf5", "needs_work", user="ana")


def test_the_decision_keeps_its_parameters_and_time(tmp_path: Path) -> None:
    params = {"tactile_weight": 0.5, "tip_weight": 2.0}
    with ReviewStore.open(tmp_path) as store:
        store.set_status("a.hdf5", "approved", user="ana", params_hash="abc", params=params, preset="bottle")
        time.sleep(0.005)  # the store keeps times to the millisecond: on a quiet machine both writes share one
        store.set_notes("a.hdf5", "edited later", user="bob")
        review = store.get("a.hdf5")
    assert review.status_params == params and review.status_preset == "bottle"
    assert review.status_params_hash == "abc" and review.status_by == "ana" and review.updated_by == "bob"
    assert review.status_at is not None and review.updated_at is not None and review.status_at < review.updated_at
    assert review.status_epoch is not None and review.updated_epoch is not None
    assert review.status_epoch < review.updated_epoch


SCHEMA_1 = [
    "CREATE TABLE episodes (episode TEXT PRIMARY KEY, status TEXT NOT NULL DEFAULT 'unreviewed', notes TEXT NOT "
    "NULL DEFAULT '', revision INTEGER NOT NULL DEFAULT 0, updated_by TEXT, updated_at TEXT, updated_epoch REAL, "
    "params_hash TEXT, status_params_hash TEXT)",
    "CREATE TABLE tags (episode TEXT NOT NULL, tag TEXT NOT NULL, PRIMARY KEY (episode, tag))",
    "CREATE TABLE flags (episode TEXT NOT NULL, frame INTEGER NOT NULL, label TEXT NOT NULL, note TEXT NOT NULL "
    "DEFAULT '', PRIMARY KEY (episode, frame))",
    "CREATE TABLE history (id INTEGER PRIMARY KEY AUTOINCREMENT, episode TEXT NOT NULL, revision INTEGER NOT NULL,"
    " action TEXT NOT NULL, frame INTEGER, before TEXT, after TEXT, user TEXT NOT NULL, at TEXT NOT NULL, "
    "epoch REAL NOT NULL, params_hash TEXT)",
    "INSERT INTO episodes VALUES ('a.hdf5', 'approved', 'n', 2, 'bob', '2026-01-02T00:00:00.000+00:00', 2.0, 'h', 'h')",
    "INSERT INTO history (episode, revision, action, before, after, user, at, epoch, params_hash) VALUES "
    "('a.hdf5', 1, 'status', '\"unreviewed\"', '\"approved\"', 'ana', '2026-01-01T00:00:00.000+00:00', 1.0, 'h')",
    "PRAGMA user_version = 1",
]


def test_a_schema_1_store_is_migrated(tmp_path: Path) -> None:
    path = store_path(tmp_path)
    path.parent.mkdir()
    db = sqlite3.connect(path)
    for statement in SCHEMA_1:
        db.execute(statement)
    db.commit()
    db.close()
    with ReviewStore.open(tmp_path) as store:
        review = store.get("a.hdf5")
        assert review.status == "approved" and review.status_by == "ana" and review.status_epoch == 1.0
        assert review.updated_by == "bob" and review.status_params is None
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 3
    db.close()


OPENER = """
import sys
from robopaint_studio.review.store import ReviewStore
sys.stdin.readline()
for i in range(int(sys.argv[2])):
    ReviewStore.open(f"{sys.argv[1]}/{i}").close()
print("ok", flush=True)
"""


def test_two_processes_create_new_stores_at_once(tmp_path: Path) -> None:
    n = 20
    for i in range(n):
        (tmp_path / str(i)).mkdir()
    children = [_child(OPENER, str(tmp_path), str(n)) for _ in range(2)]
    assert [out.strip() for out in _start_together(children)] == ["ok", "ok"]
