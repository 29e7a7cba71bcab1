#!/usr/bin/env bash
# Runs every fuzz target for SECONDS seconds (default 120) and prints the run counts that
# BENCHMARKS.md records. Needs cargo-fuzz (`cargo install cargo-fuzz`); the stable toolchain is
# enough with RUSTC_BOOTSTRAP=1 (cargo-fuzz passes nightly-only -Z flags).
#   bash fuzz/run.sh [SECONDS] [TARGET...]
set -euo pipefail
cd "$(dirname "$0")"
secs=${1:-120}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(parse_archive parse_formula ncubev_spec vnnlib onnx train_config regions_line certcheck certcheck_poly)
fi
export RUSTC_BOOTSTRAP=1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# Seed corpora from the repository's own files (fresh each run; nothing is written back).
mkdir -p "$work"/{parse_archive,parse_formula,ncubev_spec,vnnlib,onnx,train_config,regions_line,certcheck,certcheck_poly}
cp ../models/highway/*.kyx ../crates/logic/tests/data/*.kyx "$work/parse_archive/"
cp seeds/parse_formula/* "$work/parse_formula/" 2>/dev/null || true
printf 'x <= 1 & y >= 0 -> y <= x + 2\0"c" => 2.5e-1\0"x" => (Input, 1),\n"y" => (Output, 1)\n' > "$work/ncubev_spec/seed"
printf '(declare-const X_0 Real)\n(declare-const Y_0 Real)\n(assert (>= X_0 -1.5e0))\n(assert (<= X_0 1))\n(assert (or (and (>= Y_0 0.5)) (<= Y_0 -2)))\n' > "$work/vnnlib/seed"
cp ../nets/first.onnx ../crates/nn/tests/data/*.onnx "$work/onnx/"
cp ../configs/train/*.toml "$work/train_config/"
head -n 1 ../crates/replay/tests/data/improved-regions.jsonl > "$work/regions_line/seed"
cp seeds/certcheck/* "$work/certcheck/"
cp seeds/certcheck_poly/* "$work/certcheck_poly/"
cargo fuzz build -O >/dev/null
for t in "${targets[@]}"; do
  log="$work/$t.log"
  cargo fuzz run -O "$t" "$work/$t" -- -max_total_time="$secs" -rss_limit_mb=2048 -max_len=65536 >"$log" 2>&1 || {
    echo "$t: FAILED (see the crash artifact under fuzz/artifacts/$t)"; tail -40 "$log"; exit 1; }
  runs=$(grep -o 'Done [0-9]* runs' "$log" | grep -o '[0-9]*' || echo '?')
  echo "$t: $runs runs in $secs s, no crash"
done
