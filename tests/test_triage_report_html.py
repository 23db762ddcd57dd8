"""The HTML report: one self-contained page (no address, one inline script allowed by its hash), every text
from a file escaped, one row per episode with its details, plots."""

from __future__ import annotations

import base64
import hashlib
import re
from pathlib import Path

from robopaint_studio.review import CheckFlag
from robopaint_studio.triage import EpisodeCheck, FolderCheck, render_html, write_html

HOSTILE = "<img src=x onerror=alert(1)>"


def _run(folder: Path) -> FolderCheck:
    checks = [
        EpisodeCheck(episode=f"{HOSTILE}_glove.hdf5", path=str(folder / f"{HOSTILE}_glove.hdf5"),
                     task="<script>alert(2)</script> pour", objects=(HOSTILE, "bottle"), preset="bottle",
                     summary={"physics_success": True, "sim_contact_error_mean_mm": 2.5,
                              "object_pos_dev_max_mm": 11.0, "physics_reason": f"held {HOSTILE}"},
                     flags=[CheckFlag(4, "stuck_pad", f"pad {HOSTILE}", 9)], anomalies=[f"[x] {HOSTILE}"],
                     notes=[f"note {HOSTILE}"]),
        EpisodeCheck(episode="b.hdf5", path=str(folder / "b.hdf5"), summary={"physics_success": False,
                     "sim_contact_error_mean_mm": 9.0, "object_pos_dev_max_mm": 80.0}),
        EpisodeCheck(episode="c.hdf5", path=str(folder / "c.hdf5"), error=f"c.hdf5: {HOSTILE}",
                     traceback=f"Traceback {HOSTILE}"),
    ]  # fmt: skip
    return FolderCheck(folder=folder, checks=checks, workers=1)


def test_the_page_is_self_contained(tmp_path: Path) -> None:
    page = write_html(_run(tmp_path), tmp_path).read_text()
    assert not re.search(r"https?://|//[a-z]", page, re.I) and "url(" not in page
    assert not re.search(r"<(link|img|iframe|object|embed|base|form)\b", page, re.I)
    (attrs, script), = re.findall(r"<script\b([^>]*)>(.*?)</script>", page, re.S)
    assert attrs == "" and "innerHTML" not in script and "eval" not in script
    digest = base64.b64encode(hashlib.sha256(script.encode()).digest()).decode()
    assert f"default-src 'none'; style-src 'unsafe-inline'; img-src data:; script-src 'sha256-{digest}'" in page


def test_every_file_text_is_escaped(tmp_path: Path) -> None:
    page = render_html(_run(tmp_path))
    assert HOSTILE not in page and "<script>alert" not in page
    assert page.count("&lt;img src=x onerror=alert(1)&gt;") >= 8  # name, task objects, reason, flag, notes, error
    assert "&lt;script&gt;alert(2)&lt;/script&gt; pour" in page


def test_rows_details_and_plots(tmp_path: Path) -> None:
    page = render_html(_run(tmp_path))
    assert page.count('<tr class="ep') == 3 and page.count('<tr class="more') == 3
    assert 'class="ok">&#10003; holds' in page and 'class="bad">&#10007; fails' in page and "not checked" in page
    assert "frame 4&ndash;9 <b>stuck_pad</b>" in page and "1 quality flags" in page
    assert f"robopaint-studio serve {tmp_path}/b.hdf5" in page
    assert page.count("<svg") == 4 and "holds 1 (33%)" in page and "fails 1 (33%)" in page
    assert 'data-sort="2.5"' in page and 'data-sort="9"' in page  # numbers sort numerically
