"""The report's SVG plots: drawn from the numbers, labels escaped, a note where nothing was measured."""

from __future__ import annotations

import math
import re

from robopaint_studio.triage.plots import bar_chart, histogram, share_bar


def test_histogram_counts_the_finite_values() -> None:
    svg = histogram([1.0, 1.1, 5.0, math.nan, None], title="t", x_label="mm", bins=4)
    heights = [float(h) for h in re.findall(r'<rect [^>]*height="([\d.]+)"', svg)]
    assert len(heights) == 4 and heights[0] == max(heights) and heights[1] == heights[2] == 0.0
    assert ": 2</title>" in svg and ": 1</title>" in svg
    assert "nothing measured" in histogram([math.nan], title="t", x_label="mm")


def test_bars_escape_their_labels_and_mark_the_bad() -> None:
    svg = bar_chart(["<b>x</b>", "y", "z"], [2.0, None, 4.0], title="<t>", y_label="mm", bad=[True, False, False])
    assert "<b>" not in svg and "&lt;b&gt;x&lt;/b&gt;: 2</title>" in svg and "&lt;t&gt;" in svg
    assert svg.count("<rect") == 2 and svg.count('fill="#c4473a"') == 1


def test_share_bar_shows_counts_and_shares() -> None:
    svg = share_bar([("holds", 3, "#0a0"), ("fails", 1, "#a00"), ("none", 0, "#999")], title="s")
    assert "holds 3 (75%)" in svg and "fails 1 (25%)" in svg and "none 0" not in svg
    assert "no episodes" in share_bar([("a", 0, "#000")], title="s")
