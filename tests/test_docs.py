"""The docs hold together: every relative link resolves inside the repository (file and
heading), and every "SPEC §N" the code cites is a section of docs/SPEC.md.

Why: the README once linked a SPEC outside the repository while the code cited it
dozens of times; a reader who follows a link or a citation must land somewhere.
"""

from __future__ import annotations

import re
from pathlib import Path

from tests.conftest import REPO_ROOT

# Written on another branch of issue 12 and merged with this one; drop the entry once
# the file is in the repository (the test then checks its links too).
WRITTEN_ELSEWHERE = {"docs/FORMATS.md"}

LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)")
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$", re.M)
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
SECTION = re.compile(r"^## (\d+[a-z]?)\. ", re.M)
REF = r"§[0-9][0-9a-z.]*"
CITATION = re.compile(rf"SPEC ({REF}(?:\s*-\s*{REF})?(?:,\s*{REF})*)")


def markdown_files(root: Path = REPO_ROOT) -> list[Path]:
    skip = {"node_modules", "build", "out"}
    return sorted(p for p in root.rglob("*.md")
                  if not skip.intersection(p.relative_to(root).parts[:-1])
                  and not any(part.startswith(".") for part in p.relative_to(root).parts))


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]", "", heading).strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    text = FENCE.sub("", path.read_text(encoding="utf-8"))
    return {slug(h) for h in HEADING.findall(text)}


def links(path: Path) -> list[str]:
    text = FENCE.sub("", path.read_text(encoding="utf-8"))
    text = re.sub(r"`[^`\n]*`", "", text)  # code spans are not links
    return LINK.findall(text)


def broken_links(root: Path = REPO_ROOT) -> list[str]:
    bad = []
    for md in markdown_files(root):
        where = md.relative_to(root)
        for target in links(md):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
                continue
            file_part, _, anchor = target.partition("#")
            dest = (md.parent / file_part).resolve() if file_part else md.resolve()
            try:
                rel = dest.relative_to(root.resolve())
            except ValueError:
                bad.append(f"{where}: {target} leaves the repository")
                continue
            if rel.as_posix() in WRITTEN_ELSEWHERE:
                continue
            if not dest.exists():
                bad.append(f"{where}: {target}: no such file")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                bad.append(f"{where}: {target}: no heading #{anchor} in {rel}")
    return bad


def test_every_relative_link_resolves_inside_the_repository():
    assert markdown_files(), "no markdown files found"
    assert broken_links() == []


def test_the_link_check_finds_what_is_broken(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "A.md").write_text("# A\n\n## Two words\n")
    (tmp_path / "README.md").write_text(
        "[ok](docs/A.md#two-words) [gone](docs/B.md) [out](../shared/SPEC.md) "
        "[anchor](docs/A.md#three) [web](https://example.org/x) `[code](nowhere.md)`\n"
        "```\n[fenced](nowhere.md)\n```\n")
    bad = broken_links(tmp_path)
    assert len(bad) == 3, bad
    assert "docs/B.md: no such file" in bad[0]
    assert "leaves the repository" in bad[1]
    assert "no heading #three" in bad[2]


def test_nothing_links_outside_the_repository():
    for md in markdown_files():
        assert "../shared" not in md.read_text(encoding="utf-8"), md


def test_every_spec_citation_names_a_section_of_docs_spec():
    sections = set(SECTION.findall((REPO_ROOT / "docs" / "SPEC.md").read_text(encoding="utf-8")))
    assert {"1", "2", "3", "4", "5", "6", "6b", "7", "8"} <= sections
    cited: dict[str, list[str]] = {}
    for folder in ("firmware_tools", "hil", "benchmarks"):
        for f in sorted((REPO_ROOT / folder).rglob("*")):
            if f.suffix not in (".py", ".yaml") or "__pycache__" in f.parts:
                continue
            for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
                for group in CITATION.findall(line):
                    for ref in re.findall(r"§([0-9][0-9a-z.]*)", group):
                        cited.setdefault(ref.rstrip("."), []).append(
                            f"{f.relative_to(REPO_ROOT)}:{n}")
    assert len(cited) >= 5, cited  # the pattern still finds the code's citations
    missing = {ref: where for ref, where in cited.items() if ref not in sections}
    assert missing == {}


def test_slug_follows_github():
    assert slug("6b. Grounded fitness (beyond the report)") == \
        "6b-grounded-fitness-beyond-the-report"
    assert slug("6. Fitness (report §4)") == "6-fitness-report-4"
    assert slug("Hardware, calibration, runtime") == "hardware-calibration-runtime"


def _architecture_tree() -> dict[str, set[str]]:
    """The modules docs/ARCHITECTURE.md's layout tree names, per package folder: a line
    ``      name/`` opens a package, ``        file.py`` under it names a module."""
    tree: dict[str, set[str]] = {}
    package = None
    for line in (REPO_ROOT / "docs" / "ARCHITECTURE.md").read_text().splitlines():
        m = re.match(r"^ {6}([a-z_]+)/\s", line + " ")
        if m:
            package = m.group(1)
            tree.setdefault(package, set())
            continue
        m = re.match(r"^ {8}([a-z_]+\.py)\s", line + " ")
        if m and package is not None:
            tree[package].add(m.group(1))
        elif re.match(r"^ {4}\S", line):
            package = None
    return tree


def test_architecture_names_every_module_under_its_package():
    """The layout in docs/ARCHITECTURE.md is the code's: every module of every package is
    named under it (a new module without its line fails here), and no line names a module
    that is gone. The CLI's are the subcommands: every ``cli/NAME.py`` is a COMMANDS key."""
    from firmware_tools.cli import COMMANDS

    tree = _architecture_tree()
    pkg_root = REPO_ROOT / "firmware_tools"
    missing, stale = [], []
    for folder in sorted(p for p in pkg_root.iterdir() if (p / "__init__.py").exists()):
        modules = {f.name for f in folder.glob("*.py") if f.name != "__init__.py"}
        if folder.name == "cli":
            missing += [f"cli/{m}" for m in modules
                        if not m.startswith("_") and m[:-3] not in COMMANDS]
            continue
        named = tree.get(folder.name, set())
        missing += [f"{folder.name}/{m}" for m in sorted(modules - named)]
        stale += [f"{folder.name}/{m}" for m in sorted(named - modules)]
    assert not missing, f"docs/ARCHITECTURE.md does not name: {missing}"
    assert not stale, f"docs/ARCHITECTURE.md names modules that do not exist: {stale}"


def test_the_architecture_check_sees_a_module_it_does_not_name():
    tree = _architecture_tree()
    assert "plant.py" in tree["physics"] and "stop.py" in tree["runtime"]
    assert "nonexistent.py" not in tree["physics"]
