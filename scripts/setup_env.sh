#!/usr/bin/env bash
# Create .venv (Python 3.11) if missing and install the pinned environment into it.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
if [ ! -x .venv/bin/python ]; then
  echo "[setup] creating .venv with $($PYTHON --version)"
  "$PYTHON" -m venv .venv
fi
echo "[setup] installing environment.txt into .venv"
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r environment.txt
