#!/usr/bin/env bash
# The main job: installs what is needed, builds the release binaries, runs the paper's experiments on the simulated
# robot with each controller (`softankle reproduce`) and says where the report is (results/report.md, or the
# directory given with --out), replacing an earlier result there (--overwrite: only what `reproduce` writes is
# removed). Extra arguments go to `softankle reproduce` (see docs/experiments.md), e.g.
#   bash scripts/reproduce.sh --out results/seed7 --seed 7
#   bash scripts/reproduce.sh --sweep-frequency 0.05:0.5:10
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)" --target softankle_cli softankle_python  # the command and import softankle
out=results
args=("$@")
for ((i = 0; i < ${#args[@]}; i++)); do
  case "${args[i]}" in
    --out) out="${args[i + 1]:-results}" ;;
    --out=*) out="${args[i]#--out=}" ;;
  esac
done
overwrite=(--overwrite)
for a in "$@"; do [ "$a" = "--overwrite" ] && overwrite=(); done
build/release/softankle reproduce "${overwrite[@]}" "$@"
echo
echo "The report: $out/report.md (tables, figures in $out/figures/, logs in $out/logs/, every figure in $out/summary.json)"
