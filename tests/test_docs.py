"""The documentation holds together: every relative link and `#anchor` in README.md and docs/*.md
resolves, every page in docs/ is reachable from the front page, and the README stays a front page
(at most `FRONT_PAGE_LINES` lines). Anchors are GitHub's: a heading's text, lower-cased, its
punctuation dropped, spaces made hyphens, repeats numbered."""

import re
from pathlib import Path

ROOT = Path(__file__).parents[1]
FRONT_PAGE_LINES = 250

LINK = re.compile(r"\[[^\]]*\]\(([^()\s]+)\)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
CODE_SPAN = re.compile(r"`+[^`]*`+")


def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def prose(text: str) -> list[tuple[int, str]]:
    """(line number, line) outside fenced code blocks."""
    lines, fenced = [], False
    for n, line in enumerate(text.splitlines(), 1):
        if line.lstrip().startswith(("```", "~~~")):
            fenced = not fenced
        elif not fenced:
            lines.append((n, line))
    return lines


def slug(heading: str) -> str:
    """GitHub's anchor for a heading's text."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link: its text
    text = text.replace("`", "").replace("*", "").strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(text: str) -> set[str]:
    found: set[str] = set()
    seen: dict[str, int] = {}
    for _, line in prose(text):
        if m := HEADING.match(line):
            base = slug(m.group(2))
            n = seen.get(base, 0)
            seen[base] = n + 1
            found.add(base if n == 0 else f"{base}-{n}")
    return found


def links(text: str) -> list[tuple[int, str]]:
    """(line number, target) of every markdown link in prose, code spans left out."""
    return [(n, m.group(1)) for n, line in prose(text) for m in LINK.finditer(CODE_SPAN.sub("", line))]


def broken_links(files: list[Path]) -> list[str]:
    """`file:line: target (why)` for each relative link whose file or anchor does not exist."""
    broken = []
    for page in files:
        for n, target in links(page.read_text()):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:: not ours to check
                continue
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            where = f"{page.name}:{n}: {target}"
            if not dest.exists():
                broken.append(f"{where} (no such file)")
            elif anchor and (dest.suffix != ".md" or anchor not in anchors(dest.read_text())):
                broken.append(f"{where} (no such anchor)")
    return broken


def test_every_link_and_anchor_resolves():
    assert broken_links(pages()) == []


def test_every_docs_page_is_linked_from_the_front_page():
    linked = {(ROOT / t.partition("#")[0]).resolve() for _, t in links((ROOT / "README.md").read_text())}
    assert [p.name for p in pages()[1:] if p.resolve() not in linked] == []


def test_the_readme_is_a_front_page():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= FRONT_PAGE_LINES, f"README.md has {len(lines)} lines: move a section to docs/"


def test_the_checker_finds_what_is_broken(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").write_text(
        "# Page A\n## Start everything with `--secure`\n## Twice\n## Twice\n```\n## not a heading\n```\n")
    (tmp_path / "README.md").write_text(
        "[ok](docs/a.md) [ok](docs/a.md#start-everything-with---secure) [ok](docs/a.md#twice-1)\n"
        "[ok](#own) [ok](https://example.org/nowhere) `[in code](docs/none.md)`\n"
        "## Own\n"
        "[no file](docs/b.md) [no anchor](docs/a.md#not-a-heading) [no anchor](#nowhere)\n"
        "```\n[in a block](docs/none.md)\n```\n")
    assert broken_links([tmp_path / "README.md", tmp_path / "docs" / "a.md"]) == [
        "README.md:4: docs/b.md (no such file)",
        "README.md:4: docs/a.md#not-a-heading (no such anchor)",
        "README.md:4: #nowhere (no such anchor)",
    ]


def test_anchors_follow_github():
    assert slug("Recognition (central perception)") == "recognition-central-perception"
    assert slug("3. Start everything with `--secure`") == "3-start-everything-with---secure"
    assert slug("Adapting to your hand (`hsi adapt`)") == "adapting-to-your-hand-hsi-adapt"
    assert anchors("# A\n# A\n# A\n") == {"a", "a-1", "a-2"}
