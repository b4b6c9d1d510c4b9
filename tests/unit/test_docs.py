"""The documentation's links resolve: every relative markdown link `[text](path)` or
`[text](path#anchor)` in README.md and docs/**/*.md names a file that exists, and an anchor
into a markdown file names one of its headings (GitHub's heading slugs). Links inside code
blocks and code spans are not links; links with a scheme (https:, mailto:) are not checked.
"""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"

_FENCE = re.compile(r"^\s{0,3}(`{3,}|~{3,})")
_HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
_CODE_SPAN = re.compile(r"(`+)(.+?)\1")
# [text](target) and ![alt](target), the text may hold one level of brackets; an optional
# "title" after the target
_LINK = re.compile(r"(?<!\\)!?\[((?:[^\[\]]|\[[^\[\]]*\])*)\]\(\s*<?([^)\s>]*)>?(?:\s+\"[^\"]*\")?\s*\)")
_REF_DEF = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+\"[^\"]*\")?\s*$")
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
_HTML_ANCHOR = re.compile(r"<a\s+[^>]*(?:name|id)=\"([^\"]+)\"", re.I)


def markdown_files() -> list[Path]:
    return [ROOT / "README.md"] + sorted(DOCS.rglob("*.md"))


def _prose_lines(text: str):
    """(line number, line) outside fenced code blocks."""
    fence = None
    for no, line in enumerate(text.splitlines(), 1):
        m = _FENCE.match(line)
        if m:
            mark = m.group(1)
            if fence is None:
                fence = mark[0] * len(mark)
            elif mark[0] == fence[0] and len(mark) >= len(fence):
                fence = None
            continue
        if fence is None:
            yield no, line


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: the rendered text lower-cased, punctuation other than
    '-' and '_' removed, each space replaced by '-'."""
    text = _LINK.sub(lambda m: m.group(1), heading)  # a link renders as its text
    text = re.sub(r"<[^>]+>", "", text)  # inline HTML
    text = text.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every anchor a markdown file defines: heading slugs (a repeated slug gets -1, -2, ...)
    and explicit <a name/id> anchors."""
    seen: dict[str, int] = {}
    out = set()
    for _, line in _prose_lines(path.read_text(encoding="utf-8")):
        m = _HEADING.match(line)
        if m:
            s = slug(m.group(2))
            n = seen.get(s, 0)
            seen[s] = n + 1
            out.add(s if n == 0 else f"{s}-{n}")
        out.update(_HTML_ANCHOR.findall(line))
    return out


def links(path: Path):
    """(line number, target) of every link of a markdown file, outside code."""
    for no, line in _prose_lines(path.read_text(encoding="utf-8")):
        prose = _CODE_SPAN.sub("code", line)
        for m in _LINK.finditer(prose):
            yield no, m.group(2)
        m = _REF_DEF.match(prose)
        if m:
            yield no, m.group(1)


def broken_links(path: Path, root: Path = ROOT) -> list[str]:
    """One line per link of `path` that does not resolve."""
    problems = []
    for no, target in links(path):
        if not target or _SCHEME.match(target):
            continue
        file_part, _, anchor = target.partition("#")
        file_part = unquote(file_part)
        if not file_part:
            dest = path
        elif file_part.startswith("/"):
            dest = root / file_part.lstrip("/")
        else:
            dest = path.parent / file_part
        where = f"{path.relative_to(root)}:{no}: ({target})"
        if not dest.exists():
            problems.append(f"{where} {file_part} does not exist")
            continue
        if anchor and dest.is_file() and dest.suffix == ".md" and \
                unquote(anchor).lower() not in anchors(dest):
            problems.append(f"{where} no heading of {dest.relative_to(root)} has the anchor "
                            f"#{anchor}")
    return problems


@pytest.mark.parametrize("path", markdown_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_links_resolve(path):
    problems = broken_links(path)
    assert not problems, "broken links:\n" + "\n".join(problems)


def test_the_checker_finds_broken_links_and_anchors(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "b.md").write_text("# The page (`b`)\n\n## Same\n\n## Same\n")
    page = tmp_path / "docs" / "a.md"
    page.write_text(
        "# A\n\n"
        "[ok](b.md) [ok](b.md#the-page-b) [ok](b.md#same-1) [ok](#a) [ok](https://x.org/y)\n"
        "`[not a link](nowhere.md)`\n"
        "```\n[not a link](nowhere.md)\n```\n"
        "[missing](c.md)\n"
        "[bad anchor](b.md#nope)\n"
        "![missing image](fig.png)\n")
    problems = broken_links(page, tmp_path)
    assert [p.split(":")[1] for p in problems] == ["8", "9", "10"], problems
    assert "c.md does not exist" in problems[0]
    assert "anchor #nope" in problems[1]
    assert "fig.png does not exist" in problems[2]


def test_github_slugs():
    assert slug("`[simulation]`") == "simulation"
    assert slug('`[[obstacles]] shape = "rectangle"`') == "obstacles-shape--rectangle"
    assert slug("Checkpoints, resume, `--from`") == "checkpoints-resume---from"
    assert slug("The thesis figures (`scenarios/sweeps/thesis_figures.toml`)") == \
        "the-thesis-figures-scenariossweepsthesis_figurestoml"


def _linked_pages(page: Path) -> set[Path]:
    out = set()
    for _, target in links(page):
        file_part = unquote(target.partition("#")[0])
        if file_part and not _SCHEME.match(target):
            out.add((page.parent / file_part).resolve())
    return out


def test_the_index_and_the_readme_link_every_docs_page():
    pages = {p.resolve() for p in DOCS.rglob("*.md")}
    index = DOCS / "README.md"
    assert not pages - {index.resolve()} - _linked_pages(index), "pages missing from docs/README.md"
    assert not pages - _linked_pages(ROOT / "README.md"), "docs pages missing from README.md"


def test_the_readme_is_an_entrance():
    readme = ROOT / "README.md"
    assert readme.stat().st_size <= 25_000
    head = "\n".join(readme.read_text(encoding="utf-8").splitlines()[:40])
    assert "make run" in head and "make test" in head
