"""MkDocs hooks of the docs site (mkdocs.yml names this file; it is not a page).

- Files outside docs/ that the pages link to (training/README.md, training/results/...,
  training/configs/...) are copied into the site at build time under repo/, at their path in
  the repository (repo/training/...; the prefix keeps training/README.md apart from the
  page training.md), and links to them (`../training/...` from a page) are rewritten to the
  copy, so one link works on the repository browser and on the site.
- `<!-- env-docstring: NAME -->` in a page is replaced by the `DOC` string of
  python/deltahands/envs/NAME.py (the env's docstring), read from the source with `ast`,
  so the site needs no built extension.
- reliability.md is added to the navigation when the page exists.
"""

from __future__ import annotations

import ast
import pathlib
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
    return MARKER.sub(lambda m: env_docstring(m.group(1)), markdown)


def env_docstring(name):
    source = ROOT / "python" / "deltahands" / "envs" / f"{name}.py"
    for node in ast.parse(source.read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "DOC" for t in node.targets):
            doc = textwrap.dedent(ast.literal_eval(node.value)).strip()
            # The docstring's sections become subsections of the page's section.
            return re.sub(r"^## ", "### ", doc, flags=re.M)
    raise ValueError(f"{source}: no DOC string")
