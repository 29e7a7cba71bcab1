#!/usr/bin/env bash
# VNN-COMP: run_instance.sh v1 CATEGORY ONNX VNNLIB RESULTS TIMEOUT
# Writes RESULTS: `sat` and the witness `((X_0 v) ... (Y_0 v) ...)`, `unsat`, `timeout`,
# `unknown`, or `error` (bad input or a crash). `unsat` is written only for certified verdicts.
# DLGUARD overrides the binary (default: this checkout's target/release/dlguard).
# DLGUARD_CERTIFICATES=DIR also writes, for an `unsat` verdict, the proof certificate
# DIR/<RESULTS file name>.cert (docs/certificate.md), to be checked by
# `dlguard-certcheck ONNX VNNLIB CERT`.
set -uo pipefail
if [ "$#" -ne 6 ] || [ "$1" != "v1" ]; then
  echo "usage: run_instance.sh v1 CATEGORY ONNX VNNLIB RESULTS TIMEOUT" >&2
  exit 1
fi
onnx=$3
vnnlib=$4
results=$5
timeout=$6
bin=${DLGUARD:-"$(cd "$(dirname "$0")/.." && pwd)/target/release/dlguard"}
rm -f "$results"
cert=()
if [ -n "${DLGUARD_CERTIFICATES:-}" ]; then
  mkdir -p "$DLGUARD_CERTIFICATES"
  cert=(--certificate "$DLGUARD_CERTIFICATES/$(basename "$results").cert")
fi
"$bin" verify --net "$onnx" --vnnlib "$vnnlib" --timeout "$timeout" --quiet \
  --vnncomp-result "$results" "${cert[@]}"
status=$?
# Exit 0/1/3 are verdicts (the result file is written); anything else is an error.
if [ ! -s "$results" ] || { [ "$status" -ne 0 ] && [ "$status" -ne 1 ] && [ "$status" -ne 3 ]; }; then
  echo "error" > "$results"
fi
exit 0
