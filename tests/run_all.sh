#!/usr/bin/env bash
# Every test of the project: Rust and Python formatting and lints, the docs site's links,
# Rust tests, then the Python tests. Needs the package installed (`pip install -e '.[dev,train,docs,view]'`);
# `.ci/run` does both.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
# Python: ruff (pyproject.toml's [tool.ruff]), as cargo fmt and clippy for Rust.
ruff format --check .
ruff check .
# The docs site (mkdocs.yml) with --strict: a link to a missing page or file fails it.
NO_MKDOCS_2_WARNING=1 python -m mkdocs build --strict --quiet
cargo clippy --workspace --all-targets -- -D warnings
# The binding crate links libpython, so its (nonexistent) Rust tests are skipped here;
# it is exercised by pytest.
cargo test --workspace --exclude deltahands-py
python -m pytest
