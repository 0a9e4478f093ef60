#!/usr/bin/env bash
# Build the static HTML book of the executed notebooks into outputs/book/html and check its pages.
set -euo pipefail
cd "$(dirname "$0")/.."
exec .venv/bin/python -m nerffeat_lite.course.book --out outputs/book "$@"
