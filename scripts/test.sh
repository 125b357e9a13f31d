#!/usr/bin/env bash
# Set up (if needed) and run the default test suite. Slow end-to-end checks: add `-m slow`.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
# Headless Chromium renders the sweep report in a test; Debian's package, where this machine can install it.
if ! command -v chromium >/dev/null && command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
  apt-get install -y -q chromium >/dev/null 2>&1 || { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q chromium >/dev/null 2>&1; } || echo "chromium not installed; its test will skip"
fi
.venv/bin/python -m ruff check binpick tests benchmarks scripts
.venv/bin/lint-imports --no-cache  # the layers: pyproject.toml [tool.importlinter]
# Two workers, one per core of the CI machine: most tests are one process each (pass -n N after to change it).
.venv/bin/python -m pytest -q -n 2 "$@"
