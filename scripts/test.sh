#!/usr/bin/env bash
# Set up (if needed) and run the default test suite. Slow end-to-end checks: add `-m slow`.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
.venv/bin/python -m ruff check binpick tests benchmarks
.venv/bin/python -m pytest -q "$@"
