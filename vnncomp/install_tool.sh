#!/usr/bin/env bash
# VNN-COMP: install_tool.sh v1 — builds dlguard (needs Rust and libz3-dev; see CONTRIBUTING.md).
set -euo pipefail
if [ "${1:-}" != "v1" ]; then
  echo "expected the script version v1, got '${1:-}'" >&2
  exit 1
fi
cd "$(dirname "$0")/.."
cargo build --release --locked -p dlguard -p dlguard-certcheck
