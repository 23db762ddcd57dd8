"""Text from a file or a person, made safe to show in viser's markdown: it is shown as text, never run.

viser renders markdown with raw HTML enabled, so a task name such as ``<iframe srcdoc=...>`` in an episode
file would become a live element in every reviewer's browser. Everything that did not come from this program
goes through :func:`md_text` (inline), :func:`md_code` (inline, in a code font) or :func:`md_block` (a
preformatted block) before it meets markdown. Text-only surfaces (labels, dropdown options, notifications, 3D
labels, tab names) are rendered by React or onto a canvas as text: they take it as it is.
"""

from __future__ import annotations

import re

__all__ = ["md_block", "md_code", "md_text", "shorten"]

# markdown punctuation that can start emphasis, links, code, headings, lists, tables or HTML
_MARKDOWN = re.compile(r"([\\`*_{}\[\]()#+\-.!|~>])")


def md_text(text: object) -> str:
    """``text`` for inline markdown and table cells: HTML special characters as entities, markdown
    punctuation (``|`` included) escaped, line breaks as spaces."""
    s = str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")
    s = _MARKDOWN.sub(r"\\\1", s)
    return " ".join(s.splitlines())


def md_code(text: object) -> str:
    """``text`` inline in a code font. Not a backtick code span: markdown shows a span's content verbatim, so
    escaped text would show its backslashes and entities (``robopaint\\_export``), and a backtick in it would end
    the span; an HTML ``<code>`` element keeps parsing its content, which :func:`md_text` makes plain text."""
    return f"<code>{md_text(text)}</code>"


def md_block(text: object) -> str:
    """``text`` as a preformatted block: an HTML ``<pre>`` with every special character an entity (inside a
    fenced code block, a line with three backticks would end the fence)."""
    s = str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return "<pre>" + s.replace("`", "&#96;") + "</pre>"


def shorten(text: str, limit: int) -> str:
    """``text`` cut to ``limit`` characters with an ellipsis (before escaping: entities are never cut)."""
    return text if len(text) <= limit else text[: max(1, limit - 1)] + "…"
