"""Small inline SVG plots for the HTML report: a histogram, one bar per episode, a share bar.

Each returns an ``<svg>`` element as text, drawn from numbers; every label (episode names come from files) is
HTML-escaped here, so the text cannot become markup.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from html import escape

import numpy as np

__all__ = ["bar_chart", "histogram", "share_bar"]

WIDTH = 560
HEIGHT = 200
MARGIN = (34, 10, 30, 44)  # top, right, bottom, left (px)
INK = "#334"
BAR = "#4a78b5"
BAD = "#c4473a"
GOOD = "#3a8f4f"


def _frame(title: str, body: list[str], x_label: str, y_label: str, y_max: float) -> str:
    top, right, bottom, left = MARGIN
    h = HEIGHT - top - bottom
    ticks = []
    for k in range(5):
        value = y_max * k / 4
        y = top + h - h * k / 4
        ticks.append(f'<line x1="{left - 4}" y1="{y:.1f}" x2="{WIDTH - right}" y2="{y:.1f}" stroke="#ddd"/>'
                     f'<text x="{left - 6}" y="{y + 4:.1f}" text-anchor="end">{value:.3g}</text>')  # fmt: skip
    return (
        f'<svg viewBox="0 0 {WIDTH} {HEIGHT}" width="{WIDTH}" height="{HEIGHT}" '
        f'role="img" font-size="11" font-family="sans-serif" fill="{INK}"><title>{escape(title)}</title>'
        f'<text x="{left}" y="16" font-size="13" font-weight="bold">{escape(title)}</text>'
        + "".join(ticks) + "".join(body)
        + f'<text x="{(left + WIDTH - right) / 2:.0f}" y="{HEIGHT - 4}" text-anchor="middle">{escape(x_label)}</text>'
        f'<text x="12" y="{top + h / 2:.0f}" text-anchor="middle" transform="rotate(-90 12 {top + h / 2:.0f})">'
        f"{escape(y_label)}</text></svg>"
    )  # fmt: skip


def _empty(title: str, why: str) -> str:
    return (f'<svg viewBox="0 0 {WIDTH} 50" width="{WIDTH}" height="50" '
            f'font-family="sans-serif" font-size="12" fill="{INK}"><text x="10" y="20" font-weight="bold">'
            f'{escape(title)}</text><text x="10" y="40">{escape(why)}</text></svg>')  # fmt: skip


def histogram(values: Sequence[float | None], *, title: str, x_label: str, bins: int = 12) -> str:
    """A histogram of the finite ``values`` (an empty note where there are none)."""
    data = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if not data.size:
        return _empty(title, "nothing measured")
    lo, hi = float(data.min()), float(data.max())
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    counts, edges = np.histogram(data, bins=bins, range=(lo, hi))
    top, right, bottom, left = MARGIN
    w, h = WIDTH - left - right, HEIGHT - top - bottom
    peak = max(int(counts.max()), 1)
    body = []
    for k, count in enumerate(counts):
        x = left + w * k / bins
        bh = h * count / peak
        body.append(f'<rect x="{x + 1:.1f}" y="{top + h - bh:.1f}" width="{w / bins - 2:.1f}" height="{bh:.1f}" '
                    f'fill="{BAR}"><title>{edges[k]:.3g} to {edges[k + 1]:.3g}: {count}</title></rect>')  # fmt: skip
    for k in (0, bins // 2, bins):
        x = left + w * k / bins
        body.append(f'<text x="{x:.1f}" y="{top + h + 14}" text-anchor="middle">{edges[k]:.3g}</text>')
    return _frame(title, body, x_label, "episodes", peak)


def bar_chart(labels: Sequence[str], values: Sequence[float | None], *, title: str, y_label: str,
              bad: Sequence[bool] | None = None) -> str:  # fmt: skip
    """One bar per label (unmeasured: no bar), red where ``bad``; each bar's tooltip names its label."""
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return _empty(title, "nothing measured")
    top, right, bottom, left = MARGIN
    w, h = WIDTH - left - right, HEIGHT - top - bottom
    peak = max(max(finite), 1e-9)
    n = len(labels)
    body = []
    for k, (label, value) in enumerate(zip(labels, values, strict=True)):
        if value is None or not math.isfinite(value):
            continue
        x = left + w * k / n
        bh = h * max(value, 0.0) / peak
        colour = BAD if bad is not None and bad[k] else BAR
        bw = max(w / n - 1, 0.5)
        body.append(f'<rect x="{x + 0.5:.1f}" y="{top + h - bh:.1f}" width="{bw:.1f}" height="{bh:.1f}" '
                    f'fill="{colour}"><title>{escape(label)}: {value:.3g}</title></rect>')  # fmt: skip
    return _frame(title, body, f"{n} episodes (hover a bar for its name)", y_label, peak)


def share_bar(parts: Sequence[tuple[str, int, str]], *, title: str) -> str:
    """A horizontal bar split into ``(label, count, colour)`` parts, each labelled with its count and share."""
    total = sum(count for _, count, _ in parts)
    if total == 0:
        return _empty(title, "no episodes")
    left, width, y = 10, WIDTH - 20, 28
    body, x = [], float(left)
    for label, count, colour in parts:
        if count == 0:
            continue
        w = width * count / total
        body.append(f'<rect x="{x:.1f}" y="{y}" width="{w:.1f}" height="26" fill="{colour}"><title>{escape(label)}: '
                    f'{count}</title></rect>')  # fmt: skip
        body.append(f'<text x="{x + 4:.1f}" y="{y + 44}">{escape(label)} {count} ({count / total:.0%})</text>')
        x += w
    return (f'<svg viewBox="0 0 {WIDTH} 80" width="{WIDTH}" height="80" '
            f'font-family="sans-serif" font-size="11" fill="{INK}"><title>{escape(title)}</title>'
            f'<text x="{left}" y="16" font-size="13" font-weight="bold">{escape(title)}</text>'
            + "".join(body) + "</svg>")  # fmt: skip
