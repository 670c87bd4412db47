"""MkDocs hooks of the docs site (mkdocs.yml names this file; it is not a page).

- Files outside docs/ that the pages link to (training/README.md, training/results/...,
  training/configs/...) are copied into the site at build time under repo/, at their path in
  the repository (repo/training/...; the prefix keeps training/README.md apart from the
  page training.md), and links to them (`../training/...` from a page) are rewritten to the
  copy, so one link works on the repository browser and on the site; the copies' own
  links into docs/ (`../docs/training.md`) are pointed at the pages.
- `<!-- env-docstring: NAME -->` in a page is replaced by the `DOC` string of
  python/deltahands/envs/NAME.py (the env's docstring), read from the source with `ast`,
  so the site needs no built extension.
- reliability.md is added to the navigation when the page exists.
"""

from __future__ import annotations

import ast
import pathlib
import posixpath
import re
import textwrap

from mkdocs.structure.files import File

ROOT = pathlib.Path(__file__).resolve().parents[1]
# The trees outside docs/ that the site carries, and the kinds of files copied from them
# (run outputs such as models are not in git and not linked).
OUTSIDE = ("training",)
SUFFIXES = {".md", ".png", ".gif", ".csv", ".json", ".yaml", ".yml", ".py"}
PREFIX = "repo/"
MARKER = re.compile(r"<!-- env-docstring: (\w+) -->")
LINK = re.compile(r"(\]\()([^)#\s]+)((?:#[^)\s]*)?\))")


def on_config(config):
    if (ROOT / "docs" / "reliability.md").exists():
        nav = config["nav"]
        if not any(isinstance(item, dict) and "Reliability" in item for item in nav):
            nav.insert(len(nav) - 2, {"Reliability": "reliability.md"})
    return config


def on_files(files, config):
    for tree in OUTSIDE:
        for path in sorted((ROOT / tree).rglob("*")):
            rel = path.relative_to(ROOT).as_posix()
            if path.is_file() and path.suffix in SUFFIXES and "__pycache__" not in rel:
                copy = File(rel, str(ROOT), config["site_dir"], config["use_directory_urls"])
                # Served from PREFIX + its repository path, read from the repository.
                copy.src_uri = PREFIX + rel
                copy.abs_src_path = str(path)
                files.append(copy)
    seen = {}
    for f in files:
        if f.dest_uri in seen:
            raise ValueError(f"{f.src_uri} and {seen[f.dest_uri]} would both be built to {f.dest_uri}")
        seen[f.dest_uri] = f.src_uri
    return files


def on_page_markdown(markdown, page, config, files):
    src = page.file.src_uri
    if not src.startswith(PREFIX):
        # A page at depth d reaches the repository root with d + 1 times "../" and the
        # copies with d times "../" and the prefix.
        up = "../" * (src.count("/") + 1)
        for tree in OUTSIDE:
            markdown = markdown.replace(f"]({up}{tree}/", f"]({up[3:]}{PREFIX}{tree}/")
    else:
        markdown = LINK.sub(lambda m: to_docs_page(m, src), markdown)
    return MARKER.sub(lambda m: env_docstring(m.group(1)), markdown)


def to_docs_page(match, src):
    """A copy's link into docs/ (`../docs/training.md` from training/README.md), rewritten
    to the page itself: the copy sits under PREFIX, the pages at the site's root."""
    target = match.group(2)
    repo_path = posixpath.normpath(posixpath.join(posixpath.dirname(src[len(PREFIX) :]), target))
    if "://" in target or not repo_path.startswith("docs/"):
        return match.group(0)
    page = repo_path[len("docs/") :]
    return match.group(1) + posixpath.relpath(page, posixpath.dirname(src)) + match.group(3)


def _string(path, name):
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise ValueError(f"{path}: no {name} string")


def env_docstring(name):
    envs = ROOT / "python" / "deltahands" / "envs"
    source = envs / f"{name}.py"
    doc = _string(source, "DOC")
    if "DOC += VERSION_HISTORY_SHARED" in source.read_text():
        # The Version History entries every task shares (envs/_common.py), as the env's
        # __doc__ has them.
        doc += _string(envs / "_common.py", "VERSION_HISTORY_SHARED")
    doc = textwrap.dedent(doc).strip()
    # The docstring's sections become subsections of the page's section.
    return re.sub(r"^## ", "### ", doc, flags=re.M)
