"""The README is a landing page, the results pages say where things stand, and what they point to exists.

These read the repository's own files: a page that grows into a diary again, a link to a moved file or
an absolute path of the machine that wrote ``results/`` fails here.
"""

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
PAGES = sorted(
    [REPO / "README.md", REPO / "CHANGELOG.md", *REPO.glob("docs/**/*.md"), *REPO.glob("results/**/*.md")]
)


def test_the_readme_is_a_landing_page_with_short_status_lines_and_both_commands():
    readme = (REPO / "README.md").read_text()
    assert len(readme.splitlines()) <= 150
    status = readme[readme.index("## Status") : readme.index("## Results")]
    rows = [line for line in status.splitlines() if line.startswith("| ")]
    assert len(rows) >= 5 and max(len(row) for row in rows) <= 200
    for needed in ("make reproduce", "make test", "dqn-btom-train", "gym.make(", "tensorboard"):
        assert needed in readme, needed


@pytest.mark.parametrize("page", sorted((REPO / "docs" / "results").glob("*.md")), ids=lambda p: p.name)
def test_each_results_page_is_short_and_links_its_lab_notes(page):
    text = page.read_text()
    assert len(text.splitlines()) <= 150
    assert f"../notebook/{page.name}" in text


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_of_a_page_exists(page):
    missing = [
        target
        for target in LINK.findall(page.read_text())
        if "://" not in target and not (page.parent / target).exists()
    ]
    assert missing == []


def test_nothing_in_results_records_an_absolute_path():
    absolute = re.compile(r"(?<![\w.])/(?:work|home|root|tmp|Users|mnt|data)/")
    found = [
        str(path.relative_to(REPO))
        for path in (REPO / "results").rglob("*")
        if path.suffix in {".json", ".md", ".csv"} and absolute.search(path.read_text())
    ]
    assert found == []
