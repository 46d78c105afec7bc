#!/usr/bin/env bash
# Installs everything Isohypse needs on a fresh Debian 12 machine (run as root):
# system packages, the Python environment (uv, locked), the npm packages
# (locked) and the built web app. Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(chromium fonts-dejavu-core libegl1 libgl1-mesa-dri libegl-mesa0 libgles2 postgresql wrk)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

command -v uv >/dev/null 2>&1 || python3 -m pip install -q uv
# uv must use this machine's Python 3.11: it cannot download interpreters here.
export UV_PYTHON_DOWNLOADS=never
uv sync --frozen --python "$(command -v python3)" -q

if [ ! -d node_modules ] || [ package-lock.json -nt node_modules/.package-lock.json ]; then
  npm ci --no-audit --no-fund --loglevel=error
fi
npm run -s build >/dev/null
echo "setup: done"
