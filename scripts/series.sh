#!/usr/bin/env bash
# Set up the environment, then execute the whole notebook series headless into outputs/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh
exec .venv/bin/python -m nerffeat_lite.experiments.series --out outputs "$@"
