#!/usr/bin/env bash
# The env conformance tests (envs and contracts), the RLlib tests and docs/rllib.md's code under Ray RLlib's
# gymnasium pin (1.2.2), in a venv that has the [rllib] extra over the system site's packages
# (torch, stable-baselines3, and the editable install of this checkout). `.ci/run` makes the
# venv and runs this after tests/run_all.sh (the main suite, on the latest gymnasium).
# Usage: bash tests/run_rllib.sh [VENV]   (default target/venv-rllib)
set -euo pipefail
cd "$(dirname "$0")/.."
py="${1:-target/venv-rllib}/bin/python"
"$py" - <<'PY'
import os

import deltahands
import gymnasium
import ray

assert gymnasium.__version__ == "1.2.2", f"gymnasium {gymnasium.__version__}, expected RLlib's pin 1.2.2"
assert os.path.realpath(deltahands.__file__).startswith(os.path.realpath("python")), f"deltahands from {deltahands.__file__}, not from this checkout"
print(f"gymnasium {gymnasium.__version__}, ray {ray.__version__}, deltahands from {os.path.dirname(deltahands.__file__)}")
PY
"$py" -m pytest tests/test_envs.py tests/test_contracts.py tests/test_rllib.py "tests/test_docs.py::test_docs_python_blocks_run[rllib.md]"
