#!/usr/bin/env bash
# Certificates for a VNN-COMP benchmark folder, checked by the independent checker.
# usage: tools/certificates.sh BENCH_DIR OUT.csv [THREADS [RUNS]]
#   BENCH_DIR holds instances.csv (ONNX,VNNLIB,TIMEOUT, paths relative to it).
# Per instance: verify without a certificate (baseline time), verify --certificate (time,
# verdict, size), and for unsat the checker's answer and time. Wall times in seconds of whole
# process runs (start-up and file reading included), each the fastest of RUNS (default 1;
# single runs of 20 ms processes vary by a few ms, which is 20 % of them).
set -uo pipefail
bench=$1
out=$2
threads=${3:-1}
runs=${4:-1}
root="$(cd "$(dirname "$0")/.." && pwd)"
dl="$root/target/release/dlguard"
cc="$root/target/release/dlguard-certcheck"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
now() { date +%s.%N; }
# The fastest of $runs runs of the command, in seconds.
fastest() {
  local best="" t0 t1 d
  for _ in $(seq "$runs"); do
    t0=$(now); "$@" >/dev/null 2>&1; t1=$(now)
    d=$(echo "$t1 - $t0" | bc)
    if [ -z "$best" ] || [ "$(echo "$d < $best" | bc)" = 1 ]; then best=$d; fi
  done
  echo "$best"
}
echo "onnx,vnnlib,verdict,verify_s,verify_cert_s,cert_bytes,check,check_s" > "$out"
while IFS=, read -r onnx vnnlib _timeout; do
  net="$bench/$onnx"
  prop="$bench/$vnnlib"
  plain_s=$(fastest "$dl" verify --net "$net" --vnnlib "$prop" --threads "$threads" --quiet)
  rm -f "$tmp/c.cert"
  verdict=$("$dl" verify --net "$net" --vnnlib "$prop" --threads "$threads" --quiet \
    --certificate "$tmp/c.cert" 2>/dev/null | head -1)
  cert_s=$(fastest "$dl" verify --net "$net" --vnnlib "$prop" --threads "$threads" --quiet \
    --certificate "$tmp/c2.cert")
  bytes=0
  check=none
  check_s=0
  if [ -s "$tmp/c.cert" ]; then
    bytes=$(stat -c %s "$tmp/c.cert")
    check=$("$cc" "$net" "$prop" "$tmp/c.cert" 2>&1 | head -1 | cut -c1-200 | tr ',' ';')
    check_s=$(fastest "$cc" "$net" "$prop" "$tmp/c.cert")
  fi
  echo "$onnx,$vnnlib,$verdict,$plain_s,$cert_s,$bytes,$check,$check_s" >> "$out"
done < <(grep -v '^\s*$' "$bench/instances.csv")
awk -F, 'NR > 1 {
  n++; v[$3]++
  if ($3 == "unsat") { u++; if ($7 ~ /^valid/) ok++; if ($8 > $5) slower++;
    over = ($5 - $4) / ($4 > 0 ? $4 : 1); if (over > 0.2) heavy++ }
  tv += $4; tc += $5; tk += $8 }
END {
  printf "instances %d; verdicts:", n; for (k in v) printf " %s %d", k, v[k]; printf "\n"
  printf "unsat %d, certificates checked valid %d\n", u, ok
  printf "instances where checking took longer than verifying with the certificate: %d\n", slower
  printf "instances where the certificate run took over 20 %% longer than the plain one: %d\n", heavy
  printf "total s: verify %.2f, verify+certificate %.2f, check %.2f\n", tv, tc, tk
}' "$out"
