#!/usr/bin/env bash
# Set up everything (see setup.sh), then run the quickstart recipe. Extra arguments are recipe
# overrides, e.g. `bash scripts/quickstart.sh seed=3`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/topovln run recipes/quickstart.yaml "$@"
