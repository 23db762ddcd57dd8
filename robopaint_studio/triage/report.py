"""The triage report as tables: ``report.json`` (everything, one object per episode) and ``report.csv`` (one row
per episode, the numbers a spreadsheet sorts on), and the folder they go to (:func:`prepare_report_dir`).

Files are written atomically (temporary name, then rename). A report folder holds nothing but a report: an
existing ``report.*`` that this program did not write (no ``report.json`` naming it) is never overwritten.
Text from episode files (errors quote them) may start a spreadsheet formula: such CSV cells get a leading
``'`` so that a spreadsheet shows them as text.
"""

from __future__ import annotations

import csv
import io
import json
import math
import shlex
import time
from pathlib import Path
from typing import Any

from .. import __version__
from ..atomic import atomic_write_text
from . import quality
from .folder import FolderCheck, TriageInputError
from .records import REPORT_NUMBERS, EpisodeCheck

__all__ = [
    "REPORT_FILES",
    "REPORT_TOOL",
    "open_command",
    "prepare_report_dir",
    "report_rows",
    "write_csv",
    "write_json",
]

REPORT_TOOL = "robopaint_studio check"
REPORT_FILES = ("report.json", "report.csv", "report.html")
#: leading characters a spreadsheet reads as the start of a formula
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def prepare_report_dir(out: Path) -> Path:
    """Create ``out`` and check it can take a report: TriageInputError (one line) when it is a file, or holds a
    ``report.*`` this program did not write."""
    if out.exists() and not out.is_dir():
        raise TriageInputError(f"-o {out}: a file is in the way (expected the report's folder)")
    ours = False
    marker = out / "report.json"
    if marker.exists():
        try:
            ours = json.loads(marker.read_text(encoding="utf-8")).get("tool") == REPORT_TOOL
        except (OSError, ValueError, AttributeError):
            ours = False
    present = [name for name in REPORT_FILES if (out / name).exists()]
    if present and not ours:
        raise TriageInputError(f"-o {out}: holds {present[0]}, not written by robopaint-studio check; choose "
                               "another -o (it is never overwritten)")  # fmt: skip
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TriageInputError(f"-o {out}: cannot be created ({exc.strerror or exc})") from None
    return out


def open_command(check: EpisodeCheck) -> str:
    """The command that opens the episode in the workstation (the studio takes no episode in its address)."""
    return f"robopaint-studio serve {shlex.quote(check.path)}"


def _plain(value: Any) -> Any:
    """JSON-safe: NaN / infinity as None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def report_rows(run: FolderCheck) -> list[dict[str, Any]]:
    """One JSON-able object per episode: everything the check found."""
    rows = []
    for c in run.checks:
        rows.append({
            "episode": c.episode, "path": c.path, "status": c.status, "outcome": c.outcome, "error": c.error,
            "traceback": c.traceback, "preset": c.preset, "params_hash": c.params_hash,
            "physics_hash": c.physics_hash, "seconds": round(c.seconds, 3), "frames": c.frames, "task": c.task,
            "objects": list(c.objects), "summary": {k: _plain(v) for k, v in c.summary.items()},
            "anomalies": c.anomalies, "notes": c.notes,
            "flags": [{"frame": f.frame, "end_frame": f.end_frame, "kind": f.kind, "detail": f.detail}
                      for f in c.flags],
            "open": open_command(c), "worker_peak_rss_mb": c.worker_peak_rss_mb, "reused_from": c.reused_from,
        })  # fmt: skip
    return rows


def _thresholds() -> dict[str, float]:
    names = ("WRIST_JUMP_SPEED_M_S", "WRIST_JUMP_DEG_S", "OBJECT_JUMP_SPEED_M_S", "OBJECT_JUMP_DEG_S",
             "CLOCK_GAP_FACTOR", "PENETRATION_SPIKE_MM")  # fmt: skip
    return {name.lower(): float(getattr(quality, name)) for name in names}


def write_json(run: FolderCheck, out: Path) -> Path:
    """``out/report.json``: the run (folder, when, statuses, workers, thresholds) and every episode's row."""
    payload = {
        "tool": REPORT_TOOL, "version": __version__,
        "created_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "folder": str(run.folder),
        "statuses": list(run.statuses), "workers": run.workers, "store_note": run.store_note,
        "thresholds": _thresholds(), "episodes": report_rows(run),
    }  # fmt: skip
    path = out / "report.json"
    atomic_write_text(path, json.dumps(payload, indent=1, ensure_ascii=False, allow_nan=False) + "\n")
    return path


def _cell(value: Any) -> Any:
    if isinstance(value, str) and value.startswith(_FORMULA_START):
        return "'" + value
    if isinstance(value, float):
        return "" if not math.isfinite(value) else f"{value:.4g}"
    return "" if value is None else value


def write_csv(run: FolderCheck, out: Path) -> Path:
    """``out/report.csv``: one row per episode (empty cells where not measured)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    keys = [key for key, _, _ in REPORT_NUMBERS if key != "quality_flags"]
    writer.writerow(["episode", "status", "outcome", *keys, "quality_flags", "preset", "params_hash", "seconds",
                     "error", "open"])  # fmt: skip
    for c in run.checks:
        row = (c.episode, c.status, c.outcome, *(c.summary.get(k) for k in keys), len(c.flags), c.preset,
               c.params_hash, round(c.seconds, 2), c.error, open_command(c))  # fmt: skip
        writer.writerow([_cell(v) for v in row])
    path = out / "report.csv"
    atomic_write_text(path, buffer.getvalue())
    return path
