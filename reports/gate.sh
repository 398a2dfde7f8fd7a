#!/usr/bin/env bash
# The CI map-quality gate: record the paper scenarios, replay each with every model and compare
# the bundles with reports/baseline (pafart compare: exit 1 when a metric got worse beyond its
# tolerance). When a change is an intended improvement, refresh the baseline and commit it:
#     bash reports/gate.sh --refresh
set -euo pipefail
cd "$(dirname "$0")/.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
scenarios="exp1-sim-central-changes exp2-object-removed exp3-five-trials exp4-path-opened
  object-before-wall"
for s in $scenarios; do
  pafart record "$s" -o "$work/$s.mcap" > /dev/null
  for m in pafartna fartna grid; do
    pafart replay "$work/$s.mcap" -o "$work/new/$s-$m" --model "$m" > /dev/null
  done
done
if [ "${1:-}" = "--refresh" ]; then
  rm -rf reports/baseline
  mkdir -p reports/baseline
  for b in "$work"/new/*; do
    dest="reports/baseline/$(basename "$b")"
    mkdir "$dest"
    cp "$b/info.json" "$b/summary.json" "$b/timeseries.csv" "$b/trials.csv" "$dest/"
  done
  echo "Baseline refreshed: reports/baseline ($(ls reports/baseline | wc -l) bundles, map.mcap dropped)"
else
  pafart compare reports/baseline "$work/new"
fi
