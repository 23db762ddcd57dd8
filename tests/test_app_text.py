"""app/text.py: text from a file or a person, made inert for viser's markdown (rendered with raw HTML on)."""

from __future__ import annotations

import re

import pytest

from robopaint_studio.app.text import md_block, md_code, md_text, shorten

HOSTILE = (
    '<iframe srcdoc="<script>parent.__pwned=1</script>">',
    '<img src=x onerror="window.__pwned=1">',
    "**bold** [link](javascript:alert(1)) `code` | cell | # heading",
    "&lt;script&gt; is already an entity",
    "a`<b>`c",
)


def _unescape_inline(md: str) -> str:
    """What CommonMark shows for ``md`` made of text, backslash escapes and the four entities md_text writes."""
    text = re.sub(r"\\(.)", r"\1", md)
    return text.replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", '"').replace("&amp;", "&")


@pytest.mark.parametrize("text", HOSTILE)
def test_md_text_leaves_no_tag_and_no_markdown(text: str) -> None:
    out = md_text(text)
    assert "<" not in out and ">" not in out and '"' not in out
    # every markdown punctuation character is escaped, so nothing can start emphasis, a link, code or a table
    assert not re.search(r"(?<!\\)[`*_\[\]()|#]", out.replace("\\\\", "")), out
    assert _unescape_inline(out) == text


def test_md_text_keeps_one_line() -> None:
    assert md_text("first\nsecond\r\nthird") == "first second third"


@pytest.mark.parametrize("text", HOSTILE)
def test_md_code_is_a_code_element_around_escaped_text(text: str) -> None:
    out = md_code(text)
    assert out.startswith("<code>") and out.endswith("</code>")
    inner = out[len("<code>") : -len("</code>")]
    assert inner == md_text(text) and "<" not in inner and "`" not in inner.replace("\\`", "")


def test_md_code_of_a_path_shows_no_backslash() -> None:
    # in a backtick code span the escapes would show: robopaint\_export; in <code> they are read
    assert _unescape_inline(md_code("/data/robopaint_export")[6:-7]) == "/data/robopaint_export"


@pytest.mark.parametrize("text", HOSTILE)
def test_md_block_is_one_pre_with_entities(text: str) -> None:
    out = md_block(f"Traceback:\n{text}\n```\nend")
    assert out.startswith("<pre>") and out.endswith("</pre>") and out.count("<") == 2 and out.count(">") == 2
    assert "`" not in out


def test_shorten_cuts_before_escaping() -> None:
    assert shorten("abcdef", 4) == "abc…" and shorten("abc", 4) == "abc"
    assert "&" not in shorten("<<<<<<", 3)
