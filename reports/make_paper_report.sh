#!/usr/bin/env bash
# Rebuild reports/paper/: the four paper scenarios, each replayed with pafartna, fartna and grid.
set -euo pipefail
cd "$(dirname "$0")/.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
bundles=()
for s in exp1-sim-central-changes exp2-object-removed exp3-five-trials exp4-path-opened; do
  pafart record "$s" -o "$work/$s.mcap" > /dev/null
  for m in pafartna fartna grid; do
    pafart replay "$work/$s.mcap" -o "$work/$s-$m" --model "$m" > /dev/null
    bundles+=("$work/$s-$m")
  done
done
mkdir -p reports/paper
pafart report "${bundles[@]}" -o reports/paper/report.html --save-table reports/paper/table.md
