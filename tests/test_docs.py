"""The user documentation holds together: every relative link in README.md,
agents/README.md and docs/*.md names a file of the repository, every
``#anchor`` a heading of its target (GitHub's slugs), every "§N" a numbered
section of the page it names, and the two READMEs stay guides (at most 300
and 250 lines)."""

from __future__ import annotations

import re
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted([ROOT / "README.md", ROOT / "agents" / "README.md", *(ROOT / "docs").glob("*.md")])

_FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", re.M | re.S)
_CODE_SPAN = re.compile(r"(`+)(?!`).+?(?<!`)\1", re.S)
# [text](target) and ![alt](target); the target ends at whitespace or ')'.
_LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$", re.M)
# "page.md §4", "[page.md](page.md) §4-§6", "§5.1", "§4, §5 and §6".
_SECTION_REF = re.compile(
    r"(?:\[[^\]]*\]\((?P<linked>[^)\s#]+\.md)\)|(?P<named>[\w./-]+\.md))?"
    r"[ \t]*(?P<refs>§\d+(?:\.\d+)?(?:\s*(?:-|–|,|and|or)\s*§\d+(?:\.\d+)?)*)")


def _prose(text: str) -> str:
    """``text`` without fenced blocks (their lines kept blank, so line
    numbers stay) and without inline code spans."""
    text = _FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), text)
    return _CODE_SPAN.sub(lambda m: " " * len(m.group(0)), text)


def github_slug(heading: str) -> str:
    """The anchor GitHub gives a heading: inline markup dropped, lower case,
    every character but letters, digits, '_', '-' and spaces dropped, spaces
    turned into hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # links keep their text
    text = re.sub(r"<[^>]+>", "", text)
    text = text.replace("`", "").replace("*", "")
    text = text.strip().lower()
    kept = "".join(c for c in text
                   if c in "_- " or unicodedata.category(c)[0] in "LN" or unicodedata.category(c) == "Mn")
    return kept.replace(" ", "-")


def anchors(path: Path) -> set:
    """Every heading anchor of ``path``; a repeated slug gets GitHub's
    ``-1``, ``-2``, ... suffixes."""
    seen: dict = {}
    out = set()
    for match in _HEADING.finditer(_FENCE.sub("", path.read_text(encoding="utf-8"))):
        slug = github_slug(match.group(2))
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def numbered_sections(path: Path) -> set:
    """The section numbers of ``path``: headings "N." / "N.M", and the
    numbered list items "M." inside section N (cited as "§N.M")."""
    out = set()
    current = None
    for line in _FENCE.sub(lambda m: "\n" * m.group(0).count("\n"),
                           path.read_text(encoding="utf-8")).splitlines():
        heading = _HEADING.match(line)
        if heading:
            number = re.match(r"(\d+(?:\.\d+)*)\.?\s", heading.group(2) + " ")
            if number:
                out.add(number.group(1))
                current = number.group(1).split(".")[0]
            continue
        item = re.match(r"(\d+)\.\s", line)
        if item and current is not None:
            out.add(f"{current}.{item.group(1)}")
    return out


def links(path: Path):
    """``(line, target)`` of every link in ``path``'s prose."""
    text = _prose(path.read_text(encoding="utf-8"))
    for match in _LINK.finditer(text):
        yield text.count("\n", 0, match.start()) + 1, match.group(1)


def section_refs(path: Path):
    """``(line, page or None, [numbers])`` of every "§" reference in ``path``'s prose."""
    text = _prose(path.read_text(encoding="utf-8"))
    for match in _SECTION_REF.finditer(text):
        page = match.group("linked") or match.group("named")
        numbers = re.findall(r"§(\d+(?:\.\d+)?)", match.group("refs"))
        yield text.count("\n", 0, match.start()) + 1, page, numbers


def _rel(path: Path, root: Path = ROOT) -> str:
    return path.relative_to(root).as_posix()


def link_problems(page: Path, root: Path = ROOT) -> list:
    """Every link of ``page`` that leaves ``root``, names no file, or names
    an anchor its target lacks."""
    problems = []
    for line, target in links(page):
        where = f"{_rel(page, root)}:{line}: {target}"
        if re.match(r"[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith("//"):
            problems.append(f"{where}: links outside the repository are not allowed")
            continue
        file_part, _, anchor = target.partition("#")
        resolved = (page.parent / file_part).resolve() if file_part else page
        if root != resolved and root not in resolved.parents:
            problems.append(f"{where}: outside the repository")
        elif not resolved.exists():
            problems.append(f"{where}: no such file")
        elif anchor and resolved.suffix != ".md":
            problems.append(f"{where}: an anchor into a file that is not Markdown")
        elif anchor and anchor not in anchors(resolved):
            problems.append(f"{where}: no heading '#{anchor}' in {_rel(resolved, root)}")
    return problems


def section_problems(page: Path, root: Path = ROOT) -> list:
    """Every "§N" of ``page`` that its page (named before it, or ``page``
    itself when it has numbered sections) does not have."""
    problems = []
    for line, name, numbers in section_refs(page):
        where = f"{_rel(page, root)}:{line}"
        if name is None:
            target = page
            if not numbered_sections(page):
                problems.append(f"{where}: '§{numbers[0]}' names no page, and this page has no "
                                f"numbered sections: write e.g. 'physics.md §{numbers[0]}'")
                continue
        else:
            candidates = [page.parent / name, root / name, root / "docs" / Path(name).name]
            target = next((c.resolve() for c in candidates if c.exists()), None)
            if target is None:
                problems.append(f"{where}: {name}: no such page")
                continue
        sections = numbered_sections(target)
        problems += [f"{where}: §{n}: {_rel(target, root)} has no section {n}"
                     for n in numbers if n not in sections]
    return problems


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_relative_links_resolve(page):
    problems = link_problems(page)
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_section_references_resolve(page):
    problems = section_problems(page)
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("path, limit", [("README.md", 300), ("agents/README.md", 250)])
def test_readmes_are_short(path, limit):
    lines = (ROOT / path).read_text(encoding="utf-8").count("\n")
    assert lines <= limit, f"{path} has {lines} lines; at most {limit}"


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_no_absolute_machine_paths(page):
    text = page.read_text(encoding="utf-8")
    found = re.findall(r"(?<![\w.])/(?:work|home|tmp|root|Users)/[\w./+-]+", text)
    assert not found, f"{_rel(page)}: absolute paths {found}"


def test_every_docs_page_is_reachable_from_the_readme():
    """Every page under docs/ can be reached by following relative links from
    README.md."""
    seen, todo = set(), [ROOT / "README.md"]
    while todo:
        page = todo.pop()
        if page in seen or not page.exists() or page.suffix != ".md":
            continue
        seen.add(page)
        for _, target in links(page):
            file_part = target.partition("#")[0]
            if file_part and not re.match(r"[a-z][a-z0-9+.-]*:", file_part, re.I):
                todo.append((page.parent / file_part).resolve())
    missing = [_rel(p) for p in (ROOT / "docs").glob("*.md") if p.resolve() not in seen]
    assert not missing, f"not reachable from README.md: {missing}"


def test_the_checks_catch_what_they_should(tmp_path):
    """The link, anchor and section checks fail on a page that breaks them."""
    assert github_slug("Scenario `paper`: the paper's satellite; one day") == \
        "scenario-paper-the-papers-satellite-one-day"
    assert github_slug("8. What a controller without a yaw sensor can achieve") == \
        "8-what-a-controller-without-a-yaw-sensor-can-achieve"
    assert github_slug("Large-angle maneuvers: `Maneuver-v0`") == "large-angle-maneuvers-maneuver-v0"
    (tmp_path / "docs").mkdir()
    target = tmp_path / "docs" / "target.md"
    target.write_text("# Title\n\n## 1. One\n\n1. item\n\n## Same\n\n## Same\n", encoding="utf-8")
    assert anchors(target) == {"title", "1-one", "same", "same-1"}
    assert numbered_sections(target) == {"1", "1.1"}
    page = tmp_path / "docs" / "page.md"
    page.write_text("[a](target.md#same-1) [b](missing.md) `[c](not-a-link.md)` [d](target.md#nope)\n"
                    "See target.md §1, §2 and [t](target.md) §1.1.  [e](https://example.org)\n"
                    "```\n[f](inside-a-fence.md) §9\n```\nA bare §3.\n", encoding="utf-8")
    assert list(links(page)) == [(1, "target.md#same-1"), (1, "missing.md"), (1, "target.md#nope"),
                                 (2, "target.md"), (2, "https://example.org")]
    assert list(section_refs(page)) == [(2, "target.md", ["1", "2"]), (2, "target.md", ["1.1"]),
                                        (6, None, ["3"])]
    assert link_problems(page, tmp_path) == [
        "docs/page.md:1: missing.md: no such file",
        "docs/page.md:1: target.md#nope: no heading '#nope' in docs/target.md",
        "docs/page.md:2: https://example.org: links outside the repository are not allowed"]
    problems = section_problems(page, tmp_path)
    assert problems[0] == "docs/page.md:2: §2: docs/target.md has no section 2"
    assert problems[1].startswith("docs/page.md:6: '§3' names no page") and len(problems) == 2
