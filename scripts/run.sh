#!/usr/bin/env bash
# First command of the README: set everything up, then serve the viewer with
# the embedded defaults (SQLite, local files, demo datasets) on port 8000.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/isohypse serve --host "${ISOHYPSE_HOST:-127.0.0.1}" --port "${ISOHYPSE_PORT:-8000}" "$@"
