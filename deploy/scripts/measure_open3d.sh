#!/usr/bin/env bash
# Install size, install time and import memory of open3d against open3d-cpu, each in a fresh
# venv in a temporary folder (the figures behind the choice of open3d-cpu in pyproject.toml).
# Usage: deploy/scripts/measure_open3d.sh [version]   (default 0.20.0; needs the network)
set -euo pipefail
version="${1:-0.20.0}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
for pkg in open3d open3d-cpu; do
  python3 -m venv "$work/$pkg"
  start=$(date +%s.%N)
  "$work/$pkg/bin/pip" install -q --no-cache-dir "$pkg==$version" >/dev/null 2>&1
  end=$(date +%s.%N)
  size=$(du -sm "$work/$pkg/lib/python3"*/site-packages | cut -f1)
  echo "$pkg: install $(echo "$end - $start" | bc) s, venv site-packages ${size} MB"
  for _ in 1 2 3; do
    /usr/bin/time -f "$pkg: import open3d %e s, max RSS %M kB" "$work/$pkg/bin/python" -c "import open3d"
  done
done
