#!/usr/bin/env bash
# Set up (if needed) and clear a 30-object bin once: prints the table, writes logs/<timestamp>/.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
.venv/bin/binpick run --objects 30 "$@"
