"""The documentation: a README a newcomer reads in one sitting, links that lead somewhere, a
section for every ``ptos`` subcommand, and no issue references in what users read.

Pure: reads README.md, doc/*.md and the package's sources, and builds the ``ptos`` argparse
parser (its subcommand modules import their heavy dependencies inside their handlers).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from ptos_servo.cli.main import build_parser

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOC = ROOT / "doc"
#: The page that may hold the reasoning and history behind the design.
DESIGN_NOTES = DOC / "design-notes.md"
#: Longest README [lines]: what it is, the two commands, quick starts, results, where to read on.
README_MAX_LINES = 350

FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
LINK = re.compile(r"(?<!!)\[([^\]]*)\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
IMAGE = re.compile(r"!\[([^\]]*)\]\(([^)\s]+)\)")
INLINE_CODE = re.compile(r"`[^`]*`")
#: "issue 13", "issue #13.4", "Issue 7" ...
ISSUE_WORD = re.compile(r"\bissues?\s*#?\s*\d{1,2}\b", re.IGNORECASE)
#: "#13", "#13.4", "(#7)": a hash and one or two digits, not part of a word, a path
#: (owner/repo#842 is an upstream reference) or an HTML entity, and not followed by a word
#: character (colours such as #2ca02c are not references).
HASH_NUMBER = re.compile(r"(?<![\w/&#])#\d{1,2}(?:\.\d+)?(?![\w])")
REFERENCE = re.compile(f"{ISSUE_WORD.pattern}(?:\\.\\d+)?|{HASH_NUMBER.pattern}", re.IGNORECASE)


def pages() -> list[Path]:
    return [README, *sorted(DOC.glob("*.md"))]


def prose_lines(path: Path) -> list[tuple[int, str]]:
    """(line number, text) of the lines outside fenced code blocks."""
    out, fenced = [], False
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append((number, line))
    return out


def anchor(heading: str) -> str:
    """GitHub's anchor of a heading: the rendered text (code, links and emphasis reduced to
    their words), lower case, without punctuation but hyphens and underscores, spaces as
    hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)
    text = text.replace("`", "").replace("*", "")
    text = re.sub(r"[^\w\- ]", "", text.lower())
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading anchor of a page (repeated headings get -1, -2, ... as on GitHub)."""
    seen: dict[str, int] = {}
    out = set()
    for _, line in prose_lines(path):
        match = HEADING.match(line)
        if not match:
            continue
        base = anchor(match.group(2))
        count = seen.get(base, 0)
        seen[base] = count + 1
        out.add(base if count == 0 else f"{base}-{count}")
    return out


def links(path: Path) -> list[tuple[int, str]]:
    """(line number, target) of every link and image outside code."""
    out = []
    for number, line in prose_lines(path):
        text = INLINE_CODE.sub("", line)
        out += [(number, m.group(2)) for m in LINK.finditer(text)]
        out += [(number, m.group(2)) for m in IMAGE.finditer(text)]
    return out


def test_anchor_follows_github() -> None:
    assert anchor("Fault injection: `ptos demo --only faults`") == "fault-injection-ptos-demo---only-faults"
    assert anchor("The drive model: `tau_i`, `kappa_i`") == "the-drive-model-tau_i-kappa_i"
    assert anchor("Table 1's current-loop gains") == "table-1s-current-loop-gains"
    assert anchor("`ptos offline table2`") == "ptos-offline-table2"


def test_readme_is_short() -> None:
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines (at most {README_MAX_LINES})"


def test_readme_names_the_two_commands_and_links_every_page() -> None:
    text = README.read_text(encoding="utf-8")
    assert "make demo" in text and "make test" in text
    linked = {(README.parent / target.split("#")[0]).resolve() for _, target in links(README)}
    for page in DOC.glob("*.md"):
        assert page.resolve() in linked, f"README.md does not link {page.relative_to(ROOT)}"


@pytest.mark.parametrize("page", pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_lead_to_a_file_and_anchor(page: Path) -> None:
    broken = []
    for number, target in links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
            continue
        path_part, _, fragment = target.partition("#")
        destination = page if not path_part else (page.parent / path_part).resolve()
        if not destination.exists():
            broken.append(f"{page.name}:{number}: {target}: no such file")
            continue
        if fragment and destination.suffix == ".md" and fragment not in anchors(destination):
            broken.append(f"{page.name}:{number}: {target}: no heading #{fragment}")
    assert not broken, "\n".join(broken)


def subcommands(parser: argparse.ArgumentParser, prefix: str = "ptos") -> list[str]:
    """Every subcommand path of the parser, nested ones too: ``ptos offline``,
    ``ptos offline step``, ..."""
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.append(f"{prefix} {name}")
                out += subcommands(sub, f"{prefix} {name}")
    return out


def test_every_subcommand_has_a_section_in_doc() -> None:
    names = subcommands(build_parser())
    assert "ptos design" in names and "ptos identify" in names and "ptos offline step" in names
    headings = set()
    for page in DOC.glob("*.md"):
        for _, line in prose_lines(page):
            match = HEADING.match(line)
            if match:
                headings.add(match.group(2).replace("`", "").strip())
    missing = [name for name in names if name not in headings]
    assert not missing, f"no doc/ section headed by these subcommands: {missing}"


def issue_references(path: Path) -> list[str]:
    """``file:line: 'match'`` of every issue reference in a file."""
    name = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
    out = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        out += [f"{name}:{number}: {m.group(0)!r}" for m in REFERENCE.finditer(line)]
    return out


def test_the_patterns_find_issue_references_and_nothing_else(tmp_path: Path) -> None:
    sample = tmp_path / "sample.md"
    sample.write_text("issue 13\nthe goal of #13.4\n(issue #7)\nIssues 12 and 13\nsee #5.\n",
                      encoding="utf-8")
    assert len(issue_references(sample)) == 5
    clean = tmp_path / "clean.md"
    clean.write_text("colour #2ca02c, [x](#ptos-demo), ros2/rmw_fastrtps#842, &#39;\n# 2 heading\n"
                     "#: a comment\nthe issue is\nissue 100 of a journal\n", encoding="utf-8")
    assert issue_references(clean) == []


def test_no_issue_references_outside_the_design_notes() -> None:
    files = [README, *(p for p in sorted(DOC.glob("*.md")) if p != DESIGN_NOTES)]
    for package in ("ptos_servo", "ptos_sim"):
        files += sorted((ROOT / package).rglob("*.py"))
    found = [ref for path in files for ref in issue_references(path)]
    assert not found, "issue references (move the reasoning to doc/design-notes.md):\n" + "\n".join(found)
