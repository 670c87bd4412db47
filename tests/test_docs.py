"""Every Python block of the docs pages runs as written: the blocks of a page run in
order, in one fresh interpreter per page (as a reader would paste them; pages that load
MuJoCo's or PyBullet's native libraries stay apart from those that load torch). A page whose
code needs an optional extra says so in a comment, `<!-- docs test needs: MODULE -->`, and is
skipped where that module is not installed (docs/rllib.md: tests/run_rllib.sh runs it)."""

import importlib.util
import os
import pathlib
import re
import subprocess
import sys

import pytest

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs"
PAGES = sorted(p for p in DOCS.rglob("*.md") if "```python" in p.read_text())


def blocks(page):
    return re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)


def test_pages_with_code_are_found():
    assert {"other-libraries.md", "adding-a-task.md", "rllib.md"} <= {p.name for p in PAGES}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_docs_python_blocks_run(page, tmp_path):
    missing = [
        m
        for m in re.findall(r"<!-- docs test needs: ([\w.]+) -->", page.read_text())
        if importlib.util.find_spec(m) is None
    ]
    if missing:
        pytest.skip(f"{page.name} needs {', '.join(missing)}, an optional extra, which is not installed")
    code = "\n".join(f"exec(compile({b!r}, {f'{page.name} block {k}'!r}, 'exec'))" for k, b in enumerate(blocks(page)))
    env = dict(os.environ, MUJOCO_GL="egl")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-4000:]
