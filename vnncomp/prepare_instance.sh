#!/usr/bin/env bash
# VNN-COMP: prepare_instance.sh v1 CATEGORY ONNX VNNLIB
# dlguard needs no preparation per instance; this checks the arguments and that both files are
# readable.
set -euo pipefail
if [ "$#" -ne 4 ] || [ "$1" != "v1" ]; then
  echo "usage: prepare_instance.sh v1 CATEGORY ONNX VNNLIB" >&2
  exit 1
fi
for f in "$3" "$4"; do
  if [ ! -r "$f" ]; then
    echo "prepare_instance.sh: cannot read $f" >&2
    exit 1
  fi
done
exit 0
