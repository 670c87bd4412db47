"""Figures the docs state, tied to the command that prints them (cheap ones only)."""

from __future__ import annotations

import pathlib
import re

import deltahands as dh
from deltahands import characterize

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs"


def _row(page: str, name: str) -> str:
    for line in (DOCS / page).read_text().splitlines():
        if line.startswith(f"| {name} |"):
            return line.split("|")[2].strip()
    raise AssertionError(f"{page} has no row {name!r}")


def test_physics_md_states_what_characterize_forces_prints():
    lines: list[str] = []
    characterize.forces(dh.HandSpec.preset("paper-9"), out=lines.append)
    text = "\n".join(lines)
    buckling = re.findall(r"buckling force, point \d .*?: ([\d.]+) N", text)
    assert _row("physics.md", "buckling force at 4 points, outer to inner") == ", ".join(buckling) + " N"
    normal = re.search(r"normal average: ([\d.]+) N", text).group(1)
    assert _row("physics.md", "normal average (5 x 5 x 5 grid)") == f"{normal} N"
    lateral = [re.search(rf"lateral {d} average: ([\d.]+) N", text).group(1) for d in ("\\+X", "-X", "\\+Y", "-Y")]
    assert _row("physics.md", "lateral +X / -X / +Y / -Y average") == " / ".join(lateral) + " N"


def test_the_cable_table_s_best_evaluation_is_of_the_64_episode_ones():
    import csv

    root = DOCS.parent / "training"
    lines = (root / "README.md").read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if "| best 64-episode evaluation during training" in line)
    checked = 0
    for line in lines[i + 2 :]:
        if not line.startswith("| "):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        path = root / "results" / "benchmark_paper" / "runs" / "cable" / cells[0].replace(":", "_") / f"s{cells[1]}"
        rows = list(csv.DictReader(open(path / "eval.csv")))[:-1]  # the last is the final evaluation
        best = max(rows, key=lambda r: float(r["success_rate"]))
        assert cells[6] == f"{100 * float(best['success_rate']):.0f}% at {round(int(best['timesteps']) / 1000)}k", cells
        checked += 1
    assert checked == 12
