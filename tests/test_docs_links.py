"""The docs stay a reference: every relative link resolves, and the user pages stay short and
cite few commits (the record of how a setting was found belongs in docs/notes/)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PAGES = sorted([ROOT / "README.md", *DOCS.rglob("*.md")])
MAX_LINES = 600
MAX_COMMITS = 20

FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)
INLINE_CODE = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"!?\[(?:[^\]\n]|\][^(\n])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$", re.M)
HTML_ANCHOR = re.compile(r"<a\s+(?:id|name)=\"([^\"]+)\"")
COMMIT_WORD = re.compile(r"(?<![\w/.\-])[0-9a-f]{7,40}(?![\w/\-])")


def user_pages() -> list[Path]:
    """README and the reference pages, docs/*.md and docs/algorithms/*.md (not the notes)."""
    return sorted([ROOT / "README.md", *DOCS.glob("*.md"), *(DOCS / "algorithms").glob("*.md")])


def rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else path.name


def prose(text: str) -> str:
    """The text with fenced blocks and inline code blanked, where a bracket is not a link."""
    text = FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), text)
    return INLINE_CODE.sub("``", text)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for heading in HEADING.findall(FENCE.sub("", path.read_text(encoding="utf-8"))):
        base = slug(heading)
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out | set(HTML_ANCHOR.findall(path.read_text(encoding="utf-8")))


def broken_links(page: Path) -> list[str]:
    broken = []
    for target in LINK.findall(prose(page.read_text(encoding="utf-8"))):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
            continue
        file_part, _, anchor = target.partition("#")
        dest = (page.parent / file_part).resolve() if file_part else page
        if not dest.exists():
            broken.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            broken.append(f"{target}: no heading #{anchor} in {rel(dest)}")
    return broken


@pytest.mark.parametrize("page", PAGES, ids=rel)
def test_relative_links_resolve(page):
    assert broken_links(page) == [], f"{rel(page)} links to what is not there"


def test_the_link_checker_sees_files_and_anchors(tmp_path):
    (tmp_path / "a.md").write_text("# Top\n\n## Time to 90 % validation — `bench.x`\n\n## Top\n")
    page = tmp_path / "b.md"
    page.write_text("[ok](a.md#time-to-90--validation--benchx) [top](a.md#top-1) `[code](nope.md)`\n"
                    "[gone](missing.md) [bad](a.md#nowhere) [web](https://example.org/x) ![img](a.md)\n"
                    "```\n[fenced](nope.md)\n```\n[self](#nowhere)\n")
    assert [b.split(":")[0] for b in broken_links(page)] == ["missing.md", "a.md#nowhere", "#nowhere"]


@pytest.mark.parametrize("page", [p for p in user_pages() if p.name != "README.md"], ids=rel)
def test_user_page_is_at_most_600_lines(page):
    lines = len(page.read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_LINES, (f"{rel(page)} has {lines} lines (at most {MAX_LINES}): split it, and "
                                "move the history of how a setting was found to docs/notes/")


def commits_cited(pages: list[Path]) -> dict[str, list[str]]:
    """Commit -> the pages that cite it: hex words of 7-40 characters, bare or in backticks, that
    git knows as a commit (so a hex number or a file digest does not count)."""
    words: dict[str, list[str]] = {}
    for page in pages:
        for word in sorted(set(COMMIT_WORD.findall(page.read_text(encoding="utf-8")))):
            words.setdefault(word, []).append(rel(page))
    check = subprocess.run(["git", "-C", str(ROOT), "cat-file", "--batch-check"], capture_output=True,
                           text=True, input="".join(f"{w}^{{commit}}\n" for w in words), check=True)
    answers = check.stdout.splitlines()
    return {w: p for (w, p), line in zip(words.items(), answers, strict=True)
            if line.split()[1:2] == ["commit"]}


@pytest.mark.skipif(not (ROOT / ".git").exists(), reason="needs the git history to tell commits from hex")
def test_user_pages_cite_at_most_20_commits():
    cited = commits_cited(user_pages())
    listing = "\n".join(f"  {c}: {', '.join(pages)}" for c, pages in sorted(cited.items()))
    assert len(cited) <= MAX_COMMITS, (f"the user pages cite {len(cited)} commits (at most "
                                       f"{MAX_COMMITS}): keep commits to provenance tables, the rest "
                                       f"in docs/notes/\n{listing}")
