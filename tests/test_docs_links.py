"""The documentation holds together in a clone: every relative Markdown link in a tracked file
resolves (the file, and the heading an ``#anchor`` names), and nothing tracked refers to the
briefs outside the repository (``../shared/``), which a clone does not have."""

from __future__ import annotations

import re
import subprocess
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^()\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^(```|~~~).*?^\1", flags=re.M | re.S)


def _tracked(suffixes: tuple[str, ...] = ()) -> list[Path]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:  # not a git checkout (an sdist): every file on disk
        files = [p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*") if p.is_file()]
    else:
        files = out.stdout.split()
    keep = [ROOT / f for f in files if not suffixes or f.endswith(suffixes)]
    return [p for p in keep if p.is_file()]


def _slug(heading: str) -> str:
    """The anchor Python-Markdown's ``toc`` (MkDocs) gives a heading."""
    text = re.sub(r"[`*_]|\[([^\]]*)\]\([^)]*\)", r"\1", heading).strip()
    text = unicodedata.normalize("NFKD", text)
    text = re.sub(r"[^\w\s-]", "", text).strip().lower()
    return re.sub(r"[-\s]+", "-", text)


def _anchors(page: Path) -> set[str]:
    text = FENCE.sub("", page.read_text(encoding="utf-8"))
    headings = {_slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.+?)\s*#*\s*$", text, re.M)}
    # an API page's `::: dotted.path` (mkdocstrings) is anchored at the object's path
    return headings | set(re.findall(r"^:::\s+([\w.]+)\s*$", text, re.M))


def _links(page: Path) -> list[tuple[int, str]]:
    text = page.read_text(encoding="utf-8")
    masked = FENCE.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)  # no code blocks
    masked = re.sub(r"`[^`\n]*`", lambda m: " " * len(m.group(0)), masked)  # nor code spans
    return [(masked.count("\n", 0, m.start()) + 1, m.group(1)) for m in LINK.finditer(masked)]


PAGES = _tracked((".md",))


def test_there_are_pages_to_check():
    names = {p.relative_to(ROOT).as_posix() for p in PAGES}
    assert {"README.md", "docs/index.md", "docs/code-organisation.md"} <= names


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(page):
    broken = []
    for line, target in _links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # http:, https:, mailto: ...
            continue
        path, _, anchor = target.partition("#")
        dest = page if not path else (page.parent / path).resolve()
        where = f"{page.relative_to(ROOT)}:{line}: {target}"
        if not dest.exists():
            broken.append(f"{where} (no such file)")
        elif not dest.is_relative_to(ROOT):
            broken.append(f"{where} (outside the repository)")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            broken.append(f"{where} (no heading #{anchor} in {dest.relative_to(ROOT)})")
    assert not broken, "\n".join(broken)


def test_the_link_finder_finds_links(tmp_path):
    """The check above can fail: the finder sees inline links and images, not code."""
    text = "See [a](x.md#b), ![p](i.png) and `[c](not-a-link.md)`.\n```\n[d](code.md)\n```\n"
    (tmp_path / "sample.md").write_text(text, encoding="utf-8")
    assert [t for _, t in _links(tmp_path / "sample.md")] == ["x.md#b", "i.png"]
    assert _slug("The import order") == "the-import-order"
    assert _slug("`fit-light` on an area light") == "fit-light-on-an-area-light"


def test_nothing_tracked_refers_to_the_briefs_outside_the_repository():
    offenders = []
    for path in _tracked():
        if path.suffix in (".png", ".npy", ".jpg", ".pyc") or path.name == "test_docs_links.py":
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if re.search(r"\.\./shared\b|\bshared/(spec|design|papers)\b", line):
                offenders.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:100]}")
    assert not offenders, "\n".join(offenders)
