"""The soak command on a tiny budget: it reports every block, resumes where its file ends, and
its table sums the blocks."""

import json

from deltahands.tools import soak


def test_soak_reports_resumes_and_tabulates(tmp_path):
    lines = soak.soak_task("cube", 1024, str(tmp_path), num_envs=8, every=512, log=lambda m: None)
    assert [x["env_steps"] for x in lines] == [512, 1024]
    assert all(x["physics_errors"] == 0 and x["rss_mb"] > 0 and x["env_steps_per_s"] > 0 for x in lines)
    again = soak.soak_task("cube", 1536, str(tmp_path), num_envs=8, every=512, log=lambda m: None)
    assert [x["env_steps"] for x in again] == [512, 1024, 1536] and again[-1]["segment"] == 1
    on_disk = [json.loads(s) for s in (tmp_path / "cube.jsonl").read_text().splitlines()]
    assert on_disk == again
    t = soak.table(str(tmp_path))
    row = [r for r in t.splitlines() if r.startswith("| cube")][0]
    assert "| 1,536 |" in row and f"| {sum(x['episodes'] for x in again):,} |" in row
