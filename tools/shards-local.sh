#!/usr/bin/env bash
# Runs a `dlguard verify` property as N shards in background processes on this machine, then
# merges them: the same commands a Slurm array job or a Kubernetes Indexed Job runs, one per
# task (docs/cluster.md).
#
#   tools/shards-local.sh [--jobs J] [--certificate] N OUT VERIFY-ARGS...
#
# Part k runs `dlguard verify VERIFY-ARGS --shard k/N --json --regions OUT/part-k.jsonl
# [--certificate OUT/part-k.cert]` > OUT/part-k.json (at most J at a time, default N), then
# `dlguard merge OUT/merged OUT/part-*.json` writes OUT/merged/{summary.json,regions.jsonl,
# certificate.cert}. The exit status is the merge's (0 safe, 1 unsafe, 3 unknown, 2 refused);
# a part that fails with bad input (2) or crashes stops the script with its status before the
# merge. DLGUARD names the binary (default: `dlguard` on PATH).
set -euo pipefail

dlguard="${DLGUARD:-dlguard}"
jobs=""
cert=0
while [ $# -gt 0 ]; do
  case "$1" in
    --jobs) jobs="$2"; shift 2 ;;
    --certificate) cert=1; shift ;;
    *) break ;;
  esac
done
if [ $# -lt 3 ]; then
  echo "usage: $0 [--jobs J] [--certificate] N OUT VERIFY-ARGS..." >&2
  exit 2
fi
n="$1"; out="$2"; shift 2
case "$n" in
  ''|*[!0-9]*|0) echo "error: N must be a positive integer, got '$n'" >&2; exit 2 ;;
esac
jobs="${jobs:-$n}"
mkdir -p "$out"

run_part() {
  local k="$1"
  shift
  local extra=(--shard "$k/$n" --json --quiet --regions "$out/part-$k.jsonl")
  if [ "$cert" = 1 ]; then extra+=(--certificate "$out/part-$k.cert"); fi
  local status=0
  "$dlguard" verify "$@" "${extra[@]}" > "$out/part-$k.json" 2> "$out/part-$k.err" || status=$?
  echo "$status" > "$out/part-$k.status"
}

for k in $(seq 0 $((n - 1))); do
  rm -f "$out/part-$k.status"
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || true; done
  run_part "$k" "$@" &
done
wait
# 0 safe, 1 unsafe, 3 unknown are verdicts (the merge decides); anything else is a failure.
for k in $(seq 0 $((n - 1))); do
  status="$(cat "$out/part-$k.status" 2>/dev/null || echo 125)"
  case "$status" in
    0|1|3) ;;
    *) echo "error: part $k/$n exited with status $status:" >&2
       cat "$out/part-$k.err" >&2 || true
       exit "$status" ;;
  esac
done

parts=()
for k in $(seq 0 $((n - 1))); do parts+=("$out/part-$k.json"); done
exec "$dlguard" merge "$out/merged" "${parts[@]}"
