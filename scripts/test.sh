#!/usr/bin/env bash
# Second command of the README: set up, lint, type-check and run every test.
# pytest runs last so that its closing line is the last line printed.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
echo "== ruff"; .venv/bin/ruff check server tests bench scripts
echo "== mypy"; .venv/bin/mypy
echo "== eslint"; npx eslint web/src web/test
echo "== tsc"; npx tsc --noEmit -p tsconfig.json
echo "== vitest"; npx vitest run --reporter=dot
echo "== pytest"; .venv/bin/pytest "$@"
