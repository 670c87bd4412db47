#!/usr/bin/env bash
# Every test of the project: Rust formatting, lints and tests, then the Python tests.
# Needs the package installed (`pip install -e '.[dev]'`); `.ci/run` does both.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings
# The binding crate links libpython, so its (nonexistent) Rust tests are skipped here;
# it is exercised by pytest.
cargo test --workspace --exclude deltahands-py
python -m pytest
