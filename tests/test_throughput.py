"""The speed bench's machinery (`deltahands.tools.throughput`, `bench_probe.py`): its figures are
benchmarks, not tests, so this checks only that they are produced and compared."""

import math
import os
import sys

import deltahands
from deltahands.tools import throughput


def test_the_probe_measures_every_figure_of_the_installed_build():
    r = throughput.run_probe(sys.executable, "cube", 0.05)
    assert r["task"] == "cube"
    assert r["deltahands"] == os.path.dirname(os.path.abspath(deltahands.__file__))
    for f in throughput.FIGURES:
        if f == "python_overhead_us":
            # A difference of two timings: near zero it can come out negative by noise.
            assert math.isfinite(r[f]), (f, r)
        else:
            assert r[f] > 0, (f, r)
    assert r["scaling"] == r["random_64"] / r["random_64_one_thread"]


def test_compare_prints_medians_and_their_ratio():
    cur = {
        "cube": [
            {"random_64": 30.0, "scaling": 1.8},
            {"random_64": 20.0, "scaling": 1.6},
            {"random_64": 28.0, "scaling": 1.9},
        ]
    }
    base = {
        "cube": [
            {"random_64": 14.0, "scaling": 1.5},
            {"random_64": 10.0, "scaling": 1.5},
            {"random_64": 12.0, "scaling": 1.5},
        ]
    }
    table = throughput.compare(cur, base).splitlines()
    assert table[2] == "| cube | random_64 | 28 | 12 | 2.33x |"
    assert table[3] == "| cube | scaling | 1.80 | 1.50 | 1.20x |"
    assert len(table) == 4  # figures missing on a side are left out
