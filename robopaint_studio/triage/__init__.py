"""Triage across a folder: every episode's anomalies, retargeting, arm reach and physics replay, its per-frame
quality flags, the results in the review store and a report people can read (``robopaint-studio check``).

    run = check_folder("/data/episodes", state=StateDir(Path("/data/episodes")), store=store, user="ana")
    write_json(run, out); write_csv(run, out); write_html(run, out)

Modules: :mod:`.records` (:class:`EpisodeCheck`), :mod:`.quality` (the flags and their thresholds),
:mod:`.episode_check` (one episode), :mod:`.folder` (a folder, in worker processes), :mod:`.report` (JSON and
CSV, the report folder), :mod:`.report_html` (the HTML page) with :mod:`.plots` (its SVG plots), :mod:`.reuse`
(a stored check reused when nothing it depends on changed).
"""

from __future__ import annotations

from .episode_check import CheckOptions, check_episode, peak_rss_mb
from .folder import EPISODES_PER_WORKER, FolderCheck, TriageInputError, check_folder, store_check
from .quality import quality_flags
from .records import REPORT_NUMBERS, EpisodeCheck
from .report import REPORT_FILES, open_command, prepare_report_dir, write_csv, write_json
from .report_html import render_html, write_html
from .reuse import check_details, reusable_check

__all__ = [
    "EPISODES_PER_WORKER",
    "REPORT_FILES",
    "REPORT_NUMBERS",
    "CheckOptions",
    "EpisodeCheck",
    "FolderCheck",
    "TriageInputError",
    "check_details",
    "check_episode",
    "check_folder",
    "open_command",
    "peak_rss_mb",
    "prepare_report_dir",
    "quality_flags",
    "render_html",
    "reusable_check",
    "store_check",
    "write_csv",
    "write_html",
    "write_json",
]
