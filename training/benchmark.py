"""Run a benchmark suite, then write its report: the same as `deltahands benchmark`.

    python training/benchmark.py training/suites/paper.yaml --out training/results/benchmark_paper [--tasks cube cap]
    python training/benchmark.py report training/results/benchmark_paper

Everything else (`--no-progress`, `--no-random-actions`, `--no-report`) is as for
`deltahands benchmark --help`.
"""

import sys

from deltahands.cli import main

if __name__ == "__main__":
    argv = sys.argv[1:]
    sys.exit(main(argv if argv[:1] == ["report"] else ["benchmark", *argv]))
