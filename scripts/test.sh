#!/usr/bin/env bash
# Set up everything (see setup.sh), then run the test suite. Extra arguments go to pytest,
# e.g. `bash scripts/test.sh -m slow` or `bash scripts/test.sh tests/test_recipes.py -q`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/python -m pytest "$@"
