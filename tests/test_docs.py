"""The documentation site builds with ``mkdocs build --strict`` (every generated page, every
cross-reference of the API index, every link and anchor), and the README stays short, keeps its
two commands and links only to files that exist."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"

def test_mkdocs_build_strict(tmp_path):
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", JAX_PLATFORMS="cpu")
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site"),
         "--config-file", str(ROOT / "mkdocs.yml")],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-8000:]
    site = tmp_path / "site"
    for page in ["index.html", "getting-started/index.html", "reference/cli/index.html",
                 "reference/api/index.html", "reference/api/objective/index.html",
                 "benchmarks/index.html", "reproduction/index.html",
                 "notebooks/01_pipeline/index.html"]:
        assert (site / page).is_file(), page
    cli = (site / "reference/cli/index.html").read_text()
    for command in ["kfjax calibrate", "kfjax import csv", "kfjax navigate", "kfjax inspect"]:
        assert command in cli
    bench = (site / "benchmarks/index.html").read_text()
    assert "benchmarks/results/run.json" in bench and "gen:" not in bench  # every marker rendered


def test_readme_short_and_links_resolve():
    text = README.read_text()
    assert len(text.splitlines()) < 150
    # the two commands CI runs (.ci/run) are in the README as they are
    assert '.venv/bin/pip install -e ".[dev]" && .venv/bin/kfjax demo' in text
    assert ".venv/bin/python -m pytest --nbmake tests notebooks" in text
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    assert any(link.startswith("docs/") for link in links)
    for link in links:
        if re.match(r"[a-z]+://", link):
            continue
        target = (ROOT / link.split("#")[0]).resolve()
        assert target.exists(), link
        assert ROOT in target.parents, link  # nothing outside the repository


def _shipped_markdown() -> set[str]:
    """The names of the repository's own Markdown files (hidden and build folders pruned) and of
    the pages the site generates (its navigation in mkdocs.yml)."""
    names = set(re.findall(r"[\w-]+\.md\b", (ROOT / "mkdocs.yml").read_text()))
    for folder, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if not d.startswith(".") and d not in ("site", "__pycache__")]
        names.update(f for f in files if f.endswith(".md"))
    return names


def test_docs_cite_nothing_outside_the_repository():
    """Every relative path climbing out of a page stays inside the repository, and every Markdown
    file a page names is one the repository ships (a user's clone has nothing beside it)."""
    shipped = _shipped_markdown()
    for path in [README, *sorted((ROOT / "docs").rglob("*.md"))]:
        text = path.read_text()
        where = path.relative_to(ROOT)
        for rel in re.findall(r"(?:\.\./)+[\w./-]*", text):
            target = (path.parent / rel).resolve()
            assert target == ROOT or ROOT in target.parents, f"{where} cites {rel}"
        for name in re.findall(r"[\w-]+\.md\b", text):
            assert name in shipped, f"{where} cites {name}, which the repository does not ship"
