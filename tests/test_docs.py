"""The documentation's own contract (issue 36): the README stays short, the results index stays an
index, every relative link resolves, and no page cites a commit hash. Reads files only; no training."""

from __future__ import annotations

import bisect
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
RESULTS_INDEX = DOCS / "results" / "README.md"

#: A Markdown link or image: ``[text](target)`` or ``[text](target "title")``.
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
#: A word that could be an abbreviated or full git object name.
HEX_WORD = re.compile(r"(?<![0-9a-zA-Z_])[0-9a-f]{7,40}(?![0-9a-zA-Z_])")
FENCE = re.compile(r"^\s*(```|~~~)")


def doc_files() -> list[Path]:
    return [README, *sorted(DOCS.rglob("*.md"))]


def relative_links(text: str) -> list[str]:
    """The relative link targets of a Markdown text, outside fenced code blocks, anchors cut off."""
    targets: list[str] = []
    in_fence = False
    for line in text.splitlines():
        if FENCE.match(line):
            in_fence = not in_fence
            continue
        if in_fence:
            continue
        for target in LINK.findall(line):
            if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target):  # http:, https:, mailto:, ...
                continue
            path = target.split("#", 1)[0]
            if path:
                targets.append(path)
    return targets


def test_relative_links_parsed_as_expected() -> None:
    text = (
        "See [a](docs/a.md#x), ![fig](b.png), [web](https://example.org/c.md),\n"
        "[anchor](#only) and [t](<d e.md>).\n```\n[in code](nowhere.md)\n```\n"
    )
    assert relative_links(text) == ["docs/a.md", "b.png"]


def test_readme_is_under_1500_words() -> None:
    words = len(README.read_text(encoding="utf-8").split())
    assert words < 1500, f"README.md has {words} words"


def test_results_index_is_at_most_200_lines() -> None:
    lines = RESULTS_INDEX.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 200, f"docs/results/README.md has {len(lines)} lines"


def test_results_index_links_one_page_per_study() -> None:
    """Each study page the index links exists and says near its top which reference set its
    numbers are scored on: the held-out test-v1 (test-2dof-v1 on the 2-DoF plant), or
    validation-v1 (the episode that also selected the policies)."""
    pages = {
        (RESULTS_INDEX.parent / t).resolve()
        for t in relative_links(RESULTS_INDEX.read_text(encoding="utf-8"))
        if t.endswith(".md") and "/" not in t
    }
    pages.discard((DOCS / "results" / "method.md").resolve())
    assert len(pages) >= 5
    for page in sorted(pages):
        top = "\n".join(page.read_text(encoding="utf-8").splitlines()[:15])
        assert any(s in top for s in ("validation-v1", "test-v1", "test-2dof-v1")), (
            f"{page.relative_to(ROOT)} does not name the set it is scored on at its top"
        )


@pytest.mark.parametrize("path", doc_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_point_to_existing_files(path: Path) -> None:
    missing = [
        target
        for target in relative_links(path.read_text(encoding="utf-8"))
        if not (path.parent / target).exists()
    ]
    assert not missing, f"{path.relative_to(ROOT)} links to missing files: {missing}"


@pytest.mark.parametrize(
    "path",
    [README, *sorted(DOCS.glob("*.md")), *sorted((DOCS / "results").glob("*.md"))],
    ids=lambda p: str(p.relative_to(ROOT)),
)
def test_first_line_says_what_the_page_is_for(path: Path) -> None:
    first = path.read_text(encoding="utf-8").splitlines()[0]
    assert first.startswith("# "), f"{path.relative_to(ROOT)}: first line is not a title"
    if path != README:
        assert len(first[2:].split()) >= 6, (
            f"{path.relative_to(ROOT)}: first line too short to say what the page is for: {first!r}"
        )


def _commits() -> list[str]:
    git = shutil.which("git")
    if git is None:
        pytest.skip("git is not available")
    done = subprocess.run(
        [git, "rev-list", "--all"], cwd=ROOT, capture_output=True, text=True, check=False
    )
    if done.returncode != 0 or not done.stdout.strip():
        pytest.skip("not a git checkout with history")
    return sorted(done.stdout.split())


def is_commit_prefix(word: str, commits: list[str]) -> bool:
    i = bisect.bisect_left(commits, word)
    return i < len(commits) and commits[i].startswith(word)


def test_is_commit_prefix() -> None:
    commits = sorted(
        ["0123456789abcdef0123456789abcdef01234567", "fedcba9876543210fedcba9876543210fedcba98"]
    )
    assert is_commit_prefix("0123456", commits)
    assert is_commit_prefix("fedcba9876543210fedcba9876543210fedcba98", commits)
    assert not is_commit_prefix("0123457", commits)
    assert HEX_WORD.findall("at 35becb4, not 35becb4x or a 64-hex " + "a" * 64) == ["35becb4"]


def test_no_docs_page_cites_a_commit() -> None:
    commits = _commits()
    cited = [
        f"{path.relative_to(ROOT)}: {word}"
        for path in doc_files()
        for word in set(HEX_WORD.findall(path.read_text(encoding="utf-8")))
        if is_commit_prefix(word, commits)
    ]
    assert not cited, f"docs cite commits: {cited}"
