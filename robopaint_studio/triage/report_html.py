"""The triage report as one self-contained HTML page (``report.html``): a summary, plots (inline SVG) and one row
per episode, sortable by any column.

Self-contained: inline CSS, inline SVG, one small inline script (column sorting), no external address of any
kind, and a Content-Security-Policy that lets the page load nothing and run no script but that one (by its
hash). Every text from an episode file or its path (names, tasks, objects, errors, anomalies, flag details:
hostile text, see ``tests/test_hostile_inputs.py``) is HTML-escaped; the script only reads each cell's
``data-sort`` value to compare, never inserts anything into the page.
"""

from __future__ import annotations

import base64
import hashlib
import time
from collections.abc import Sequence
from html import escape
from pathlib import Path

from ..atomic import atomic_write_text
from .folder import FolderCheck
from .plots import BAD, GOOD, bar_chart, histogram, share_bar
from .records import EpisodeCheck
from .report import open_command

__all__ = ["TABLE_COLUMNS", "render_html", "write_html"]

#: the table's number columns: (summary key, heading, unit, digits)
TABLE_COLUMNS: tuple[tuple[str, str, str, int], ...] = (
    ("sim_contact_error_mean_mm", "contact err.", "mm", 1),
    ("object_pos_dev_mean_mm", "dev. mean", "mm", 1),
    ("object_pos_dev_max_mm", "dev. max", "mm", 1),
    ("object_rot_dev_max_deg", "rot. max", "deg", 0),
    ("object_final_pos_dev_mm", "final dev.", "mm", 1),
    ("sim_penetration_max_mm", "penetr. max", "mm", 1),
    ("pad_contact_agreement", "pad agree", "", 2),
    ("retarget_contact_error_mean_mm", "retarget contact", "mm", 1),
    ("arm_unreachable_frames", "unreach. frames", "", 0),
    ("anomalies", "anomalies", "", 0),
)

STYLE = """
body{font:14px/1.4 system-ui,sans-serif;margin:1.5em;color:#223}
h1{font-size:1.4em;margin:0 0 .3em} .meta{color:#556;margin:.2em 0}
.plots{display:flex;flex-wrap:wrap;gap:1em;margin:1em 0} .plots svg{border:1px solid #dde;background:#fff}
table{border-collapse:collapse;width:100%} th,td{border-bottom:1px solid #e3e3ea;padding:3px 6px;vertical-align:top}
th{background:#f2f3f7;position:sticky;top:0;text-align:left}
th button{all:unset;cursor:pointer} th button::after{content:" \\21C5";color:#99a}
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
.ok{color:#2d7a3f;font-weight:bold} .bad{color:#b23a2e;font-weight:bold} .none{color:#99a}
tr.failed td{background:#fff4f2} tr.ep td{border-bottom:none;padding-top:6px}
tr.more td{font-size:12px;color:#445;padding:0 6px 6px 18px} tr.more details{display:inline-block;
margin-right:1.2em;vertical-align:top} pre{white-space:pre-wrap;margin:.2em 0;font-size:12px}
code{font-size:12px;user-select:all;word-break:break-all} details summary{cursor:pointer;color:#345}
ul.flags{margin:.2em 0;padding-left:1.2em;font-size:12px}
"""

# Sorts the table by a clicked heading: numbers numerically (empty cells last), text by locale; each episode's
# row moves with the details row below it. It reads the cells' data-sort attributes only and moves rows; it
# never writes text or markup into the page.
SCRIPT = """
document.querySelectorAll("th[data-col] button").forEach(function (b) {
  b.addEventListener("click", function () {
    var th = b.parentNode, col = +th.dataset.col, num = th.dataset.type === "num";
    var up = th.dataset.dir !== "up"; th.dataset.dir = up ? "up" : "down";
    var body = document.querySelector("#episodes tbody");
    var rows = Array.prototype.slice.call(body.querySelectorAll("tr.ep"));
    rows.sort(function (r, s) {
      var a = r.cells[col].dataset.sort, c = s.cells[col].dataset.sort;
      if (num) {
        if (a === "") return c === "" ? 0 : 1; if (c === "") return -1;
        return up ? a - c : c - a;
      }
      return up ? a.localeCompare(c) : c.localeCompare(a);
    });
    rows.forEach(function (r) { var more = r.nextElementSibling; body.appendChild(r); body.appendChild(more); });
  });
});
"""


def _csp() -> str:
    digest = base64.b64encode(hashlib.sha256(SCRIPT.encode("utf-8")).digest()).decode("ascii")
    return f"default-src 'none'; style-src 'unsafe-inline'; img-src data:; script-src 'sha256-{digest}'"


def _num_cell(value: float | None, digits: int) -> str:
    if value is None:
        return '<td class="num none" data-sort="">&mdash;</td>'
    return f'<td class="num" data-sort="{value:.6g}">{value:.{digits}f}</td>'


def _success_cell(check: EpisodeCheck) -> str:
    if check.error is not None:
        return '<td data-sort="" class="bad">not checked</td>'
    if check.success is None:
        return '<td data-sort="" class="none">no physics</td>'
    if check.success:
        return '<td data-sort="1" class="ok">&#10003; holds</td>'
    return '<td data-sort="0" class="bad">&#10007; fails</td>'


def _details(check: EpisodeCheck) -> str:
    parts = []
    if check.error is not None:
        parts.append(f"<pre>{escape(check.error)}</pre>")
        if check.traceback:
            parts.append(f"<details><summary>traceback</summary><pre>{escape(check.traceback)}</pre></details>")
    if check.task or check.objects:
        parts.append(f"<div>task: {escape(check.task) or '&mdash;'}; objects: "
                     f"{escape(', '.join(check.objects)) or '&mdash;'}</div>")  # fmt: skip
    reason = check.summary.get("physics_reason")
    if isinstance(reason, str) and reason:
        parts.append(f"<div>physics: {escape(reason)}</div>")
    if check.flags:
        items = "".join(
            f"<li>frame {f.frame}" + (f"&ndash;{f.end_frame}" if f.end_frame != f.frame else "")
            + f" <b>{escape(f.kind)}</b>: {escape(f.detail)}</li>" for f in check.flags
        )  # fmt: skip
        parts.append(f'<details><summary>{len(check.flags)} quality flags</summary><ul class="flags">{items}</ul>'
                     "</details>")  # fmt: skip
    for title, lines in (("anomalies", check.anomalies), ("notes", check.notes)):
        if lines:
            items = "".join(f"<li>{escape(line)}</li>" for line in lines)
            parts.append(f'<details><summary>{len(lines)} {title}</summary><ul class="flags">{items}</ul></details>')
    if check.reused_from is not None:
        parts.append(f"<div>unchanged: the check of {escape(check.reused_from)}</div>")
    parts.append(f"<div>open: <code>{escape(open_command(check))}</code></div>")
    return "".join(parts)


def _row(check: EpisodeCheck) -> str:
    cells = [
        f'<td data-sort="{escape(check.episode)}">{escape(check.episode)}</td>',
        f'<td data-sort="{escape(check.status)}">{escape(check.status)}</td>',
        _success_cell(check),
        *(_num_cell(check.number(key), digits) for key, _, _, digits in TABLE_COLUMNS),
        _num_cell(float(len(check.flags)) if check.error is None else None, 0),
        f'<td data-sort="{escape(check.preset or "")}">{escape(check.preset or "")}</td>',
        _num_cell(check.seconds, 1),
    ]
    failed = " failed" if check.error is not None else ""
    return (f'<tr class="ep{failed}">' + "".join(cells) + "</tr>"
            f'<tr class="more{failed}"><td colspan="{len(cells)}">{_details(check)}</td></tr>')  # fmt: skip


def _head() -> str:
    names: list[tuple[str, str]] = [("episode", "text"), ("status", "text"), ("success", "num")]
    names += [(f"{title} ({unit})" if unit else title, "num") for _, title, unit, _ in TABLE_COLUMNS]
    names += [("flags", "num"), ("preset", "text"), ("s", "num")]
    cells = [f'<th data-col="{k}" data-type="{kind}"><button type="button">{escape(name)}</button></th>'
             for k, (name, kind) in enumerate(names)]  # fmt: skip
    return "<thead><tr>" + "".join(cells) + "</tr></thead>"


def _plots(checks: Sequence[EpisodeCheck]) -> str:
    held = sum(1 for c in checks if c.success is True)
    failed = sum(1 for c in checks if c.success is False)
    broken = sum(1 for c in checks if c.error is not None)
    unknown = len(checks) - held - failed - broken
    labels = [c.episode for c in checks]
    return "".join((
        share_bar([("holds", held, GOOD), ("fails", failed, BAD), ("no physics", unknown, "#aab"),
                   ("not checked", broken, "#556")],
                  title="Physics success"),
        histogram([c.number("sim_contact_error_mean_mm") for c in checks], title="Contact error (simulation)",
                  x_label="mean contact error per episode (mm)"),
        bar_chart(labels, [c.number("object_pos_dev_max_mm") for c in checks], title="Object deviation per episode",
                  y_label="max deviation (mm)", bad=[c.success is False for c in checks]),
        bar_chart(labels, [c.number("sim_contact_error_mean_mm") for c in checks], title="Contact error per episode",
                  y_label="mean contact error (mm)", bad=[c.success is False for c in checks]),
    ))  # fmt: skip


def render_html(run: FolderCheck) -> str:
    """The report page of ``run``."""
    checks = run.checks
    simulated = [c for c in checks if c.success is not None]
    rate = f"{sum(1 for c in simulated if c.success) / len(simulated):.0%}" if simulated else "&mdash;"
    finite = [e for c in checks if (e := c.number("sim_contact_error_mean_mm")) is not None]
    mean_error = f"{sum(finite) / len(finite):.2f} mm" if finite else "&mdash;"
    failed = sum(1 for c in checks if c.error is not None)
    statuses = ", ".join(run.statuses) or "any"
    store = "" if run.store_note is None else f'<p class="meta">Not in the review store: {escape(run.store_note)}</p>'
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        f'<meta http-equiv="Content-Security-Policy" content="{_csp()}">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>Check report: {escape(str(run.folder))}</title><style>{STYLE}</style></head><body>"
        f"<h1>Check report</h1><p class=\"meta\">{escape(str(run.folder))} &middot; review status {escape(statuses)}"
        f" &middot; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}</p>"
        f'<p class="meta">{len(checks)} episodes: {len(checks) - failed} checked, {failed} could not be checked; '
        f"physics success {rate} of {len(simulated)} simulated; mean contact error {mean_error}. Simulated on "
        "this machine (MuJoCo) from the recorded data; the numbers are ours, not the paper's.</p>" + store
        + f'<div class="plots">{_plots(checks)}</div>'
        '<p class="meta">Click a heading to sort. To open an episode in the workstation, run its '
        "<code>robopaint-studio serve</code> line (the workstation takes no episode in its address).</p>"
        f'<table id="episodes">{_head()}<tbody>{"".join(_row(c) for c in checks)}</tbody></table>'
        f"<script>{SCRIPT}</script></body></html>\n"
    )  # fmt: skip


def write_html(run: FolderCheck, out: Path) -> Path:
    """``out/report.html`` (atomic)."""
    path = out / "report.html"
    atomic_write_text(path, render_html(run))
    return path
