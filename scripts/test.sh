#!/usr/bin/env bash
# Set up the environment, then run the full test suite: unit tests and every notebook (quick profile).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh
export NERFFEAT_PROFILE=quick
exec .venv/bin/python -m pytest "$@"
