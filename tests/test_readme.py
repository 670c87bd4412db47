"""The README: its Python examples run as written, its links resolve, it stays a front door,
and every docs page it leads to is in the site's navigation."""

import pathlib
import re

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_examples_run(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) >= 2, "the README has its Python examples"
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "4 9" in out and "124.1" in out and "expected shape (..., 9)" in out


def test_readme_is_a_front_door():
    lines = README.read_text().splitlines()
    assert len(lines) <= 300, f"README.md has {len(lines)} lines; details belong in docs/"


def test_every_docs_page_is_in_the_site_nav():
    # reliability.md is added to the nav by docs/hooks.py when it exists.
    docs = README.parent / "docs"
    nav = (README.parent / "mkdocs.yml").read_text()
    pages = {p.name for p in docs.glob("*.md")} - {"reliability.md"}
    missing = sorted(p for p in pages if f": {p}" not in nav)
    assert not missing, f"pages missing from the nav of mkdocs.yml: {missing}"


def test_readme_links_resolve():
    # The docs site checks its own links (mkdocs build --strict); the README is not part of
    # it, so its relative links and pictures are checked here.
    text = README.read_text()
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text) + re.findall(r'<img src="([^"]+)"', text)
    relative = [t for t in targets if "://" not in t]
    assert relative, "the README links into the repository"
    missing = [t for t in relative if not (README.parent / t).exists()]
    assert not missing, f"README links to missing files: {missing}"
